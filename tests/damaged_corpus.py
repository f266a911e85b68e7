"""The damaged-input corpus: every way a lab's files arrive broken, made from one good
simulated recording, each with the outcome skillbank must give (listed in the README).

Outcomes:
- ``quarantined``: moved to ``quarantine/`` (same relative path) with a ``.reason.json``
  containing ``message``; never deleted, never a partition.
- ``refused``: registered (the file stays where it is), but its trajectory or preprocessed
  table is empty and the asset check names the recording with ``message``.
- ``processed``: registered and preprocessed; ``message`` (if any) is what the
  trajectory's metadata says was wrong: ``flag`` (true), ``count=N``, or ``field:text``
  (the field contains the text).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from skillbank.recordings import ros2
from skillbank.recordings.bag import read_recording, write_recording
from skillbank.recordings.state import RobotStateLog

START_NS = 1_767_600_000_000_000_000


@dataclass(frozen=True)
class Case:
    name: str  # file name in the inbox
    what: str  # the damage, for the README
    outcome: str  # quarantined | refused | processed
    message: str  # a fragment of the reason, the check's text, or the flag
    make: Callable[[Path, Path], None]  # (good recording, target path)


def _log(good: Path) -> RobotStateLog:
    return read_recording(good).state


def _write_changed(change: Callable[[RobotStateLog], RobotStateLog]):
    def make(good: Path, path: Path) -> None:
        write_recording(path, change(_log(good)), START_NS)

    return make


def _bytes(data: bytes):
    return lambda good, path: path.write_bytes(data)


def _truncated(good: Path, path: Path) -> None:
    data = good.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.6)])


def _copy(good: Path, path: Path) -> None:
    path.write_bytes(good.read_bytes())


def _shifted(dt_ns: int):
    """The good recording re-stamped: same motion, other bytes (a distinct file)."""
    return lambda good, path: write_recording(path, _log(good), START_NS + dt_ns)


def _with_rows(fn: Callable[[RobotStateLog, np.ndarray], None]):
    def change(log: RobotStateLog) -> RobotStateLog:
        p = log.tcp_position.copy()
        fn(log, p)
        return RobotStateLog(log.t, p, log.tcp_orientation, log.q, log.dq, log.tau, log.wrench)

    return change


def _nan(log, p):
    p[100:110, 0] = np.nan


def _inf(log, p):
    p[200, 2] = np.inf
    p[201, 1] = -np.inf


def _absurd(log, p):
    p[300:305] = 1e30  # a recorder writing garbage: 10^30 m from the base


def _frozen(log, p):
    p[:] = p[0]  # the pose never changes: a stuck publisher


def _short(log: RobotStateLog) -> RobotStateLog:
    # 40 ms moving: fewer samples after downsampling to 100 Hz than a kernel is long (9)
    n = 40
    t = log.t[:n]
    p = log.tcp_position[0] + np.outer(np.linspace(0, 1, n), [0.05, 0.0, 0.0])

    def cut(a):
        return None if a is None else a[:n]

    return RobotStateLog(t, p, cut(log.tcp_orientation), cut(log.q), cut(log.dq), cut(log.tau), cut(log.wrench))


def _ros2_bag(pose_type: str | None):
    """A bag written with mcap_ros2's writer: joint states, and the pose topic with
    ``pose_type`` (None: no pose topic at all)."""

    def make(good: Path, path: Path) -> None:
        from mcap_ros2.writer import Writer

        log = _log(good)
        point = "float64 x\nfloat64 y\nfloat64 z\n"
        schemas = {
            "geometry_msgs/msg/PointStamped": "std_msgs/Header header\nPoint point\n"
            + "=" * 80
            + "\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
            + "=" * 80
            + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
            + "=" * 80
            + "\nMSG: geometry_msgs/Point\n"
            + point,
        }
        with open(path, "wb") as f:
            w = Writer(f)
            js = w.register_msgdef("sensor_msgs/msg/JointState", ros2.SCHEMAS["sensor_msgs/msg/JointState"].decode())
            ps = w.register_msgdef(pose_type, schemas[pose_type]) if pose_type else None
            for i in range(0, len(log.t), 10):
                ns = START_NS + int(log.t[i] * 1e9)
                header = {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": "fr3_link0"}
                w.write_message(
                    ros2.JOINT_STATES,
                    js,
                    {
                        "header": header,
                        "name": [f"fr3_joint{j}" for j in range(1, 8)],
                        "position": log.q[i].tolist(),
                        "velocity": [0.0] * 7,
                        "effort": [0.0] * 7,
                    },
                    log_time=ns,
                )
                if ps is not None:
                    w.write_message(
                        ros2.CURRENT_POSE,
                        ps,
                        {"header": header, "point": dict(zip("xyz", log.tcp_position[i]))},
                        log_time=ns,
                    )
            w.finish()

    return make


def _parquet(table: pd.DataFrame, meta: bool):
    def make(good: Path, path: Path) -> None:
        from skillbank.recordings.tabular import write_tabular_recording

        if meta:
            write_tabular_recording(path, table, {"schema": "skillbank.tabular/1"})
        else:
            table.to_parquet(path)

    return make


def _bomb(good: Path, path: Path) -> None:
    """12 KB of MCAP whose one zstd chunk honestly declares and holds 512 MiB of zeros: what
    a reader decompresses without looking first (a compression bomb)."""
    import zstandard
    from mcap.data_stream import RecordBuilder
    from mcap.records import Channel, Chunk, Header, Schema

    squeeze = zstandard.ZstdCompressor(level=19).compressobj()
    block = bytes(1 << 20)
    data = b"".join(squeeze.compress(block) for _ in range(512)) + squeeze.flush()
    out = RecordBuilder()
    schema = ros2.TOPIC_TYPES[ros2.CURRENT_POSE]
    for record in (
        Header(profile="ros2", library="bomb"),
        Schema(id=1, name=schema, encoding="ros2msg", data=ros2.SCHEMAS[schema]),
        Channel(id=1, schema_id=1, topic=ros2.CURRENT_POSE, message_encoding="cdr", metadata={}),
        Chunk(
            message_start_time=0,
            message_end_time=0,
            uncompressed_size=512 << 20,
            uncompressed_crc=0,
            compression="zstd",
            data=data,
        ),
    ):
        record.write(out)
    path.write_bytes(b"\x89MCAP0\r\n" + out.end())


def _damaged_metadata(good: Path, path: Path) -> None:
    """The good recording with one byte of its ground-truth metadata record made invalid
    UTF-8 (the MCAP library raises on it): the messages are all there."""
    data = bytearray(good.read_bytes())
    data[data.index(b"demonstrator")] = 0xFF  # a key of the skillbank metadata record
    path.write_bytes(bytes(data))


LATIN1 = os.fsdecode("Müller-Aufnahme.mcap".encode("latin-1"))  # from a Windows share: not UTF-8

_T = np.arange(300) * 0.01
_PLANAR = pd.DataFrame({"t": _T, "x": 0.3 + 0.1 * np.sin(_T), "y": 0.1 * np.cos(_T)})  # no z
_NS = pd.DataFrame({"t": _T * 1e9, "x": 0.3 + 0.1 * np.sin(_T), "y": 0.1 * np.cos(_T), "z": 0.1})  # t in ns, read as s

LONG = "a" * 200 + ".mcap"

CASES: list[Case] = [
    Case("truncated.mcap", "cut at 60 % of its bytes (recorder killed)", "processed", "truncated", _truncated),
    Case("empty.mcap", "0 bytes", "quarantined", "empty file (0 bytes)", _bytes(b"")),
    Case(
        "not_mcap.mcap",
        "a text file named .mcap",
        "quarantined",
        "not a readable MCAP file",
        _bytes(b"hello, this is a CSV\n1,2,3\n"),
    ),
    Case(
        "wrong_schema.mcap",
        "the pose topic carries geometry_msgs/msg/PointStamped",
        "quarantined",
        "has type geometry_msgs/msg/PointStamped, not geometry_msgs/msg/PoseStamped",
        _ros2_bag("geometry_msgs/msg/PointStamped"),
    ),
    Case(
        "missing_topic.mcap",
        "joint states only, no current_pose topic",
        "quarantined",
        "current_pose is missing",
        _ros2_bag(None),
    ),
    Case(
        "nan_samples.mcap", "10 poses with NaN", "processed", "dropped_non_finite=10", _write_changed(_with_rows(_nan))
    ),
    Case(
        "inf_samples.mcap", "2 poses with +-inf", "processed", "dropped_non_finite=2", _write_changed(_with_rows(_inf))
    ),
    Case(
        "absurd_samples.mcap",
        "5 poses 1e30 m from the base",
        "processed",
        "dropped_out_of_reach=5",
        _write_changed(_with_rows(_absurd)),
    ),
    Case(
        "frozen.mcap",
        "the pose never changes",
        "refused",
        "never moves (the position is constant)",
        _write_changed(_with_rows(_frozen)),
    ),
    Case(
        "too_short.mcap",
        "40 ms of motion, shorter than a kernel",
        "refused",
        "never moves for 0.15 s on end (0.04 s recorded)",
        _write_changed(_short),
    ),
    Case(
        "good_copy.mcap",
        "the same bytes as good.mcap under another name",
        "quarantined",
        "same content as inbox/good.mcap",
        _copy,
    ),
    Case("with space.mcap", "a space in the name", "processed", "", _shifted(1)),
    Case("ünïcode-名前.mcap", "unicode in the name", "processed", "", _shifted(2)),
    Case("a..b.mcap", "'..' in the name", "processed", "", _shifted(3)),
    Case("pipe|x.mcap", "'|' in the name (breaks Dagster multi-partitions)", "processed", "", _shifted(4)),
    Case(LONG, "a 205-character name", "processed", "", _shifted(5)),
    Case(
        "planar.parquet",
        "a tabular recording without z",
        "quarantined",
        "missing one of the columns t, x, y, z",
        _parquet(_PLANAR, meta=True),
    ),
    Case(
        "foreign.parquet",
        "Parquet not written by `skillbank import`",
        "quarantined",
        "import it with `skillbank import`",
        _parquet(_PLANAR, meta=False),
    ),
    Case("demos.csv", "a CSV dropped into the inbox", "quarantined", "skillbank import", _bytes(b"demo_id,t,x,y\n")),
    Case(LATIN1, "a Latin-1 file name (not UTF-8)", "processed", "", _shifted(6)),
    Case(
        "bad_metadata.mcap",
        "one byte of the metadata record not UTF-8",
        "processed",
        "problem:metadata: UnicodeDecodeError",
        _damaged_metadata,
    ),
    Case(
        "ns_time.parquet",
        "a tabular recording (made by a tool, not `skillbank import`) with t in ns",
        "refused",
        "longer than the 600 s a demonstration may last",
        _parquet(_NS, meta=True),
    ),
    Case("bomb.mcap", "12 KB whose zstd chunk expands to 512 MiB", "quarantined", "compression bomb", _bomb),
]


def write_corpus(good: Path, inbox: Path) -> list[Case]:
    """Every case into ``inbox``, plus the good recording itself as ``good.mcap``."""
    inbox.mkdir(parents=True, exist_ok=True)
    _copy(good, inbox / "good.mcap")
    for case in CASES:
        case.make(good, inbox / case.name)
    return CASES
