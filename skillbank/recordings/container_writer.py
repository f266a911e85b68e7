"""A vectorised writer of the MCAP container for recordings whose messages all have fixed
layouts (any messages; the FR3's ROS 2 bag on top of it is ``bag``).

The ``mcap`` library's Writer spends ~6 us of Python per message; a 1 kHz recording has
three messages per millisecond. Here the message records of a whole recording are one
numpy byte array: every time step is one row holding one Message record per channel (all
rows have the same layout), so chunks are row slices, and message indexes are arithmetic.
Structural records (header, schemas, channels, chunks, statistics, indexes, footer) are
written with ``mcap.records`` exactly as the library's Writer writes them, so any MCAP
reader opens the result; the tests read it with ``mcap`` and with ``rosbags``.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass

import numpy as np

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE, _MESSAGE_INDEX = 0x05, 0x07  # MCAP opcodes
_MESSAGE_HEADER = 31  # opcode u8, length u64, channel u16, sequence u32, log u64, publish u64


@dataclass(frozen=True)
class ChannelData:
    topic: str
    schema_name: str
    schema_encoding: str
    schema: bytes
    message_encoding: str
    metadata: dict[str, str]
    payloads: np.ndarray  # (n, size) uint8: one serialised message per time step


def _put(rows: np.ndarray, offset: int, values, dtype: str) -> None:
    raw = np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype=dtype), (len(rows),))).view(np.uint8)
    rows[:, offset : offset + np.dtype(dtype).itemsize] = raw.reshape(len(rows), -1)


def _message_rows(channels: list[ChannelData], stamps: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """(n, row_size) bytes: per time step one Message record per channel; and where each starts."""
    n = len(stamps)
    sizes = [_MESSAGE_HEADER + c.payloads.shape[1] for c in channels]
    starts = list(np.cumsum([0] + sizes[:-1]))
    rows = np.empty((n, sum(sizes)), dtype=np.uint8)
    sequence = np.arange(n, dtype="<u4")
    for channel_id, (c, start, size) in enumerate(zip(channels, starts, sizes), start=1):
        _put(rows, start, _MESSAGE, "<u1")
        _put(rows, start + 1, size - 9, "<u8")  # record length excludes opcode and length
        _put(rows, start + 9, channel_id, "<u2")
        _put(rows, start + 11, sequence, "<u4")
        _put(rows, start + 15, stamps, "<u8")  # log time
        _put(rows, start + 23, stamps, "<u8")  # publish time
        rows[:, start + _MESSAGE_HEADER : start + size] = c.payloads
    return rows, starts


def _message_index(channel_id: int, stamps: np.ndarray, offsets: np.ndarray) -> bytes:
    pairs = np.empty((len(stamps), 2), dtype="<u8")
    pairs[:, 0], pairs[:, 1] = stamps, offsets
    body = pairs.tobytes()
    return struct.pack("<BQHI", _MESSAGE_INDEX, 2 + 4 + len(body), channel_id, len(body)) + body


def _write(out: io.BytesIO, *records) -> int:
    """Append ``records`` to ``out`` as the mcap library writes them; the bytes written."""
    from mcap.data_stream import RecordBuilder

    builder = RecordBuilder()
    for record in records:
        record.write(builder)
    data = builder.end()
    out.write(data)
    return len(data)


def write_mcap(
    stamps: np.ndarray,
    channels: list[ChannelData],
    metadata: list[tuple[str, dict[str, str]]],
    profile: str,
    library: str,
    chunk_size: int = 256 * 1024,
) -> bytes:
    """An MCAP file of ``channels`` sampled at ``stamps`` (ns, one message per channel and
    stamp), zstd chunks of about ``chunk_size`` bytes, metadata records, full summary."""
    from mcap.records import Channel, DataEnd, Header, Schema

    out = io.BytesIO()
    stamps = np.asarray(stamps, dtype=np.int64)
    out.write(MAGIC)
    _write(out, Header(profile=profile, library=library))
    schemas = [
        Schema(id=i, name=c.schema_name, encoding=c.schema_encoding, data=c.schema) for i, c in enumerate(channels, 1)
    ]
    mcap_channels = [
        Channel(id=i, topic=c.topic, message_encoding=c.message_encoding, schema_id=i, metadata=c.metadata)
        for i, c in enumerate(channels, 1)
    ]
    _write(out, *schemas, *mcap_channels)
    chunk_indexes = _write_chunks(out, channels, stamps, chunk_size)
    metadata_indexes = _write_metadata(out, metadata)
    _write(out, DataEnd(data_section_crc=0))
    _write_summary(out, schemas, mcap_channels, chunk_indexes, metadata_indexes, stamps)
    out.write(MAGIC)
    return out.getvalue()


def _write_chunks(out: io.BytesIO, channels: list[ChannelData], stamps: np.ndarray, chunk_size: int) -> list:
    """The messages as zstd chunks of whole time steps, each followed by its message indexes;
    the chunks' ChunkIndex records."""
    import zstandard
    from mcap.records import Chunk, ChunkIndex

    rows, starts = _message_rows(channels, stamps)
    steps = max(1, chunk_size // rows.shape[1])
    compressor = zstandard.ZstdCompressor(level=1)  # as small as level 3 on these messages, faster
    chunk_indexes = []
    for a in range(0, len(rows), steps):
        b = min(a + steps, len(rows))
        data = rows[a:b].tobytes()
        chunk_start = out.tell()
        compressed = compressor.compress(data)
        chunk_length = _write(
            out,
            Chunk(
                compression="zstd",
                data=compressed,
                message_start_time=int(stamps[a]),
                message_end_time=int(stamps[b - 1]),
                uncompressed_crc=zlib.crc32(data),
                uncompressed_size=len(data),
            ),
        )
        index_start, offsets = out.tell(), {}
        local = np.arange(b - a, dtype=np.int64) * rows.shape[1]
        for channel_id, start in enumerate(starts, start=1):
            offsets[channel_id] = out.tell()
            out.write(_message_index(channel_id, stamps[a:b], local + start))
        chunk_indexes.append(
            ChunkIndex(
                message_start_time=int(stamps[a]),
                message_end_time=int(stamps[b - 1]),
                chunk_start_offset=chunk_start,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=out.tell() - index_start,
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
    return chunk_indexes


def _write_metadata(out: io.BytesIO, metadata: list[tuple[str, dict[str, str]]]) -> list:
    """One Metadata record per (name, values); their MetadataIndex records."""
    from mcap.records import Metadata, MetadataIndex

    metadata_indexes = []
    for name, values in metadata:
        offset = out.tell()
        metadata_indexes.append(
            MetadataIndex(offset=offset, length=_write(out, Metadata(name=name, metadata=values)), name=name)
        )
    return metadata_indexes


def _write_summary(
    out: io.BytesIO, schemas: list, channels: list, chunk_indexes: list, metadata_indexes: list, stamps: np.ndarray
) -> None:
    """The summary section (schemas, channels, statistics, chunk and metadata indexes), its
    offsets and the footer with the summary's CRC."""
    from mcap.opcode import Opcode
    from mcap.records import Footer, Statistics, SummaryOffset

    summary_start = out.tell()
    n = len(stamps)
    statistics = Statistics(
        message_count=n * len(channels),
        schema_count=len(schemas),
        channel_count=len(channels),
        attachment_count=0,
        metadata_count=len(metadata_indexes),
        chunk_count=len(chunk_indexes),
        message_start_time=int(stamps[0]) if n else 0,
        message_end_time=int(stamps[-1]) if n else 0,
        channel_message_counts={i: n for i in range(1, len(channels) + 1)},
    )
    groups: list[tuple[Opcode, list]] = [
        (Opcode.SCHEMA, schemas),
        (Opcode.CHANNEL, channels),
        (Opcode.STATISTICS, [statistics]),
        (Opcode.CHUNK_INDEX, chunk_indexes),
        (Opcode.METADATA_INDEX, metadata_indexes),
    ]
    summary_offsets = []
    for opcode, records in groups:
        start = out.tell()
        length = _write(out, *records)
        summary_offsets.append(SummaryOffset(group_opcode=opcode, group_start=start, group_length=length))
    summary_offset_start = out.tell()
    _write(out, *summary_offsets)
    summary = out.getbuffer()[summary_start:].tobytes()
    crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), zlib.crc32(summary))
    _write(out, Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc))
