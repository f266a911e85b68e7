"""Read the messages of chosen topics from an MCAP container (any messages; the FR3's
ROS 2 bag on top of it is ``bag``), as fast as the file allows.

Three ways in, tried in order:
  indexed   the summary's chunk indexes and each chunk's message indexes give every
            message's offset, so a chunk is decompressed once and its messages are cut out
            with numpy (no Python per message);
  records   a file with a summary but no message indexes: the ``mcap`` library's reader;
  salvage   a file whose summary cannot be read (cut short, recorder killed): whole chunks
            are read one after another until the damage; the recording is marked truncated.
The file is only ever opened for reading.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skillbank.errors import RecordingError

_CHUNK_HEADER = struct.Struct("<BQQQQI")  # opcode, length, start, end, uncompressed size, crc
_INDEX_HEADER = struct.Struct("<BQHI")  # opcode, length, channel id, records length
_RECORD_HEADER = struct.Struct("<BQ")  # opcode, length
_CHUNK_SIZES = struct.Struct("<QQQI")  # start, end, uncompressed size, crc (after the record header)
_MAGIC = b"\x89MCAP0\r\n"
_CHUNK, _FOOTER = 0x06, 0x02
# Bounds on what a file's chunks may decode to, checked from their headers before anything
# is decompressed, so a small file cannot expand to gigabytes in memory (a zstd bomb).
# Recorders write chunks of about 1 MiB (rosbag2: 768 KiB) that compress 2-10x; a chunk
# larger than MAX_CHUNK_BYTES, or a file decoding to more than MAX_EXPANSION times its size
# (and more than MIN_DECODE_BUDGET), is no recording of an arm.
MAX_CHUNK_BYTES = 256 * 2**20
MAX_EXPANSION = 50
MIN_DECODE_BUDGET = 64 * 2**20


@dataclass
class TopicMessages:
    """The serialised messages of one topic, in file order."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema: bytes
    message_encoding: str
    payloads: np.ndarray | None = None  # (n, size) uint8 when all messages have one size
    messages: list[bytes] | None = None  # otherwise

    def __len__(self) -> int:
        return len(self.payloads) if self.payloads is not None else len(self.messages or [])

    def as_list(self) -> list[bytes]:
        return [bytes(row) for row in self.payloads] if self.payloads is not None else list(self.messages or [])


@dataclass
class RawRecording:
    path: Path
    topics: dict[str, TopicMessages]  # the topics asked for that have messages
    all_topics: dict[str, int]  # every topic of the file -> message count (-1: not known)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    truncated: bool = False
    method: str = "indexed"  # "indexed", "records" or "salvage"
    problem: str = ""  # what was damaged, for a truncated file
    start_ns: int = 0  # log time of the first and last message
    end_ns: int = 0
    types: dict[str, str] = field(default_factory=dict)  # every topic of the file -> its schema name


def _gather(data: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    return data[starts[:, None] + np.arange(width)]


def _payloads(data: np.ndarray, offsets: np.ndarray):
    """Message payloads at record ``offsets`` of an uncompressed chunk: an (n, size) array
    when they all have one size, else a list of bytes."""
    if len(offsets) == 0:
        return np.empty((0, 0), dtype=np.uint8)
    lengths = np.ascontiguousarray(_gather(data, offsets + 1, 8)).view("<u8")[:, 0].astype(np.int64) - 22
    if np.all(lengths == lengths[0]):
        return _gather(data, offsets + 31, int(lengths[0]))
    return [data[o + 31 : o + 31 + n].tobytes() for o, n in zip(offsets, lengths)]


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    """A chunk's records, never more than the ``size`` its header claims (checked bounded)."""
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        out = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size)
        if len(out) > size:
            raise ValueError(f"lz4 chunk decodes to more than the {size} bytes its header says")
        return out
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _chunk_sizes(f, file_size: int):
    """(offset, decoded size) of every chunk, from the chunk records' headers alone (nothing
    is decompressed), for a file without a usable summary. The walk stops quietly at damage:
    what lies beyond it is never decoded by the salvage either."""
    f.seek(0)
    if f.read(len(_MAGIC)) != _MAGIC:
        return  # not MCAP: the reader says so
    at = len(_MAGIC)
    while at + _RECORD_HEADER.size <= file_size:
        f.seek(at)
        opcode, length = _RECORD_HEADER.unpack(f.read(_RECORD_HEADER.size))
        if opcode == _FOOTER or at + _RECORD_HEADER.size + length > file_size:
            return
        if opcode == _CHUNK and length >= _CHUNK_SIZES.size:
            yield at, _CHUNK_SIZES.unpack(f.read(_CHUNK_SIZES.size))[2]
        at += _RECORD_HEADER.size + length


def decode_size_problem(chunks, file_size: int) -> str | None:
    """Why chunks, given as (offset, decoded size), would decode to more than a recording
    may, or None."""
    total, budget = 0, max(MIN_DECODE_BUDGET, MAX_EXPANSION * file_size)
    for at, size in chunks:
        if size > MAX_CHUNK_BYTES:
            return (
                f"chunk at byte {at} would decode to {size:,} bytes, more than the {MAX_CHUNK_BYTES:,} "
                "a recording's chunk may (a compression bomb, or a damaged header)"
            )
        total += size
        if total > budget:
            return (
                f"its chunks would decode to more than {total:,} bytes, over {MAX_EXPANSION} times "
                f"the file's {file_size:,} (a compression bomb, or damaged headers)"
            )
    return None


class _Collector:
    """Per-channel pieces of payloads, joined into one TopicMessages per topic at the end."""

    def __init__(self):
        self.pieces: dict[int, list] = {}

    def add(self, channel_id: int, piece) -> None:
        self.pieces.setdefault(channel_id, []).append(piece)

    def topic(self, channel, schema) -> TopicMessages:
        pieces = [p for p in self.pieces.get(channel.id, []) if len(p)]
        arrays = [p for p in pieces if isinstance(p, np.ndarray)]
        out = TopicMessages(
            topic=channel.topic,
            schema_name=schema.name if schema else "",
            schema_encoding=schema.encoding if schema else "",
            schema=schema.data if schema else b"",
            message_encoding=channel.message_encoding,
        )
        if len(arrays) == len(pieces) and len({a.shape[1] for a in arrays}) <= 1:
            out.payloads = np.concatenate(arrays) if arrays else np.empty((0, 0), np.uint8)
        else:
            out.messages = [m for p in pieces for m in (p if isinstance(p, list) else [bytes(r) for r in p])]
        return out


def _read_indexed(f, summary, channel_ids: set[int], collector: _Collector) -> str:
    problems = []
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        wanted = [cid for cid in channel_ids if cid in ci.message_index_offsets]
        if not wanted:
            continue
        f.seek(ci.chunk_start_offset)
        raw = f.read(ci.chunk_length + ci.message_index_length)
        try:
            _, _, _, _, size, _ = _CHUNK_HEADER.unpack_from(raw, 0)
            if (
                size > max(ci.uncompressed_size, 0) or size > MAX_CHUNK_BYTES
            ):  # a header that claims more than its index
                raise ValueError(
                    f"the chunk's header claims {size:,} decoded bytes, its index {ci.uncompressed_size:,}"
                )
            p = _CHUNK_HEADER.size
            (n,) = struct.unpack_from("<I", raw, p)
            compression = raw[p + 4 : p + 4 + n].decode()
            p += 4 + n
            (records_length,) = struct.unpack_from("<Q", raw, p)
            chunk = _decompress(compression, raw[p + 8 : p + 8 + records_length], size)
            data = np.frombuffer(chunk, dtype=np.uint8)
            pieces = {}
            for cid in wanted:
                at = ci.message_index_offsets[cid] - ci.chunk_start_offset
                _, _, _, records_len = _INDEX_HEADER.unpack_from(raw, at)
                pairs = np.frombuffer(raw, dtype="<u8", count=records_len // 8, offset=at + _INDEX_HEADER.size).reshape(
                    -1, 2
                )
                pieces[cid] = _payloads(data, pairs[:, 1].astype(np.int64))
        except Exception as exc:  # a damaged chunk or index: skip the chunk, keep the rest
            problems.append(f"chunk at byte {ci.chunk_start_offset}: {type(exc).__name__}: {exc}")
            continue
        for cid, piece in pieces.items():
            collector.add(cid, piece)
    return "; ".join(problems)


def read_topics(path: Path, wanted: Callable[[str], bool]) -> RawRecording:
    """Messages of every topic for which ``wanted(topic)`` is true. Raises RecordingError
    naming the file when nothing of it is readable as MCAP."""
    path = Path(path)
    with open(path, "rb") as f:
        summary, summary_problem, indexed = _bounded_summary(path, f)
        if summary is None:
            return _salvage(path, f, wanted, summary_problem or "no summary section")
        channels = {cid: c for cid, c in summary.channels.items()}
        stats = summary.statistics
        counts = {
            c.topic: int(stats.channel_message_counts.get(cid, 0)) if stats else -1 for cid, c in channels.items()
        }
        ids = {cid for cid, c in channels.items() if wanted(c.topic)}
        collector = _Collector()
        problem, method = _collect_messages(f, summary, ids, indexed, collector)
        truncated = bool(problem)  # messages lost; a damaged metadata record loses none
        metadata, metadata_problem = read_metadata(f)
        problem = "; ".join(p for p in (problem, metadata_problem) if p)
    topics = {channels[i].topic: collector.topic(channels[i], summary.schemas.get(channels[i].schema_id)) for i in ids}
    topics = {t: m for t, m in topics.items() if len(m)}
    for topic, messages in topics.items():
        counts[topic] = len(messages) if counts[topic] < 0 else counts[topic]  # no statistics record
    start, end = (stats.message_start_time, stats.message_end_time) if stats else (0, 0)
    types = {c.topic: _schema_name(summary.schemas, c) for c in channels.values()}
    return RawRecording(path, topics, counts, metadata, truncated, method, problem, start, end, types)


def _bounded_summary(path: Path, f) -> tuple:
    """(the summary section or None, why there is none, whether every chunk is indexed), once
    the decoded sizes are known to be bounded: RecordingError naming ``path`` when a chunk
    would decode to too much."""
    from mcap.reader import make_reader

    file_size = os.fstat(f.fileno()).st_size
    summary, summary_problem = None, ""
    try:
        summary = make_reader(f).get_summary()
    except Exception as exc:
        summary_problem = f"{type(exc).__name__}: {exc}"
    # decoded sizes bounded before anything is decompressed: from the summary's chunk
    # indexes when we decode the chunks ourselves (each chunk's own header is checked
    # against its index before it is decoded, _read_indexed), else from the chunk records
    # (the mcap library decodes what their headers claim)
    chunk_indexes = summary.chunk_indexes if summary is not None else []
    indexed = bool(chunk_indexes) and all(ci.message_index_offsets for ci in chunk_indexes)
    chunks = (
        [(ci.chunk_start_offset, ci.uncompressed_size) for ci in chunk_indexes]
        if indexed
        else _chunk_sizes(f, file_size)
    )
    too_big = decode_size_problem(chunks, file_size)
    if too_big:
        raise RecordingError(path, too_big)
    return summary, summary_problem, indexed


def _collect_messages(f, summary, channel_ids: set[int], indexed: bool, collector: _Collector) -> tuple[str, str]:
    """The messages of ``channel_ids`` into ``collector``; (what was damaged, how they were
    read: "indexed" chunk by chunk, else "records" through the mcap library)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    if indexed:
        return _read_indexed(f, summary, channel_ids, collector), "indexed"
    problem = ""
    f.seek(0)
    try:
        for _, channel, message in make_reader(f).iter_messages(
            topics=[summary.channels[i].topic for i in channel_ids], log_time_order=False
        ):
            collector.add(channel.id, [message.data])
    except McapError as exc:
        problem = f"{type(exc).__name__}: {exc}"
    return problem, "records"


def read_metadata(f) -> tuple[dict[str, dict[str, str]], str]:
    """The metadata records by name, and what was wrong with them: a damaged record costs
    only the metadata (the ground truth of a simulated session), never the messages."""
    from mcap.reader import make_reader

    f.seek(0)
    metadata = {}
    try:
        for m in make_reader(f).iter_metadata():
            metadata[m.name] = dict(m.metadata)
    except Exception as exc:  # McapError, EndOfFile, UnicodeDecodeError, struct.error: all damage
        return metadata, f"metadata: {type(exc).__name__}: {exc}"
    return metadata, ""


def _salvage(path: Path, f, wanted, problem: str) -> RawRecording:
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    f.seek(0)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    metadata: dict[str, dict[str, str]] = {}
    counts: dict[str, int] = {}
    collector = _Collector()
    seen_any, first, last = False, None, None
    try:
        for record in StreamReader(f, skip_magic=False, emit_chunks=False).records:
            seen_any = True
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                first = record.log_time if first is None else min(first, record.log_time)
                last = record.log_time if last is None else max(last, record.log_time)
                if channel is not None:
                    counts[channel.topic] = counts.get(channel.topic, 0) + 1
                    if wanted(channel.topic):
                        collector.add(record.channel_id, [record.data])
            elif isinstance(record, Metadata):
                metadata[record.name] = dict(record.metadata)
    except Exception as exc:  # the damage: everything in whole chunks before it is kept
        problem = f"{problem}; stopped at {type(exc).__name__}: {exc}".rstrip(": ")
    if not seen_any or not channels:
        raise RecordingError(path, f"not a readable MCAP file ({problem.split('; stopped at ')[-1]})")
    topics = {c.topic: collector.topic(c, schemas.get(c.schema_id)) for cid, c in channels.items() if wanted(c.topic)}
    topics = {t: m for t, m in topics.items() if len(m)}
    types = {c.topic: _schema_name(schemas, c) for c in channels.values()}
    return RawRecording(path, topics, counts, metadata, True, "salvage", problem, first or 0, last or 0, types)


def _schema_name(schemas: dict, channel) -> str:
    schema = schemas.get(channel.schema_id)
    return schema.name if schema is not None else ""
