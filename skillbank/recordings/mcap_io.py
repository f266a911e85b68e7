"""Write and read FR3 recordings as ROS 2 MCAP, the way rosbag2 stores them.

Profile ``ros2``, ``ros2msg`` schemas, ``cdr`` messages on the franka_ros2 state
broadcaster's topics, ``header.stamp`` as the time base, zstd chunks. Two metadata
records: ``rosbag2`` (the bag's metadata YAML, as rosbag2 writes it) and ``skillbank``
(ground truth of simulated sessions; a real bag simply lacks it).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skillbank import __version__
from skillbank.errors import RecordingError
from skillbank.io import atomic_write_bytes
from skillbank.recordings import cdr, ros2
from skillbank.recordings.mcap_writer import ChannelData, write_mcap
from skillbank.recordings.state import RobotStateLog
from skillbank.sim import fr3

CHUNK_SIZE = 256 * 1024  # smaller than rosbag2's 768 KiB: a dying recorder loses less
GROUND_TRUTH = "skillbank"


def _layouts() -> dict[str, cdr.Layout]:
    return {
        ros2.JOINT_STATES: cdr.joint_state_layout("", list(fr3.JOINT_NAMES)),
        ros2.CURRENT_POSE: cdr.pose_stamped_layout(fr3.BASE_FRAME),
        ros2.EXTERNAL_WRENCH: cdr.wrench_stamped_layout(fr3.BASE_FRAME),
    }


def _bag_metadata_yaml(start_ns: int, duration_ns: int, counts: dict[str, int]) -> str:
    topics = "".join(
        f"    - topic_metadata:\n        name: {topic}\n        type: {ros2.TOPIC_TYPES[topic]}\n"
        f"        serialization_format: cdr\n        offered_qos_profiles: \"\"\n"
        f"      message_count: {n}\n"
        for topic, n in counts.items()
    )
    return (
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
        f"  duration:\n    nanoseconds: {duration_ns}\n"
        f"  starting_time:\n    nanoseconds_since_epoch: {start_ns}\n"
        f"  message_count: {sum(counts.values())}\n  topics_with_message_count:\n{topics}"
        "  compression_format: \"\"\n  compression_mode: \"\"\n"
    )


def encode_recording(log: RobotStateLog, start_ns: int, ground_truth: dict | None = None) -> bytes:
    """The MCAP bytes of ``log``; stamps are ``start_ns`` + t. Deterministic."""
    stamps = start_ns + np.round(log.t * 1e9).astype(np.int64)
    columns = {
        ros2.JOINT_STATES: {"position": log.q, "velocity": log.dq, "effort": log.tau},
        ros2.CURRENT_POSE: {"position": log.tcp_position, "orientation": log.tcp_orientation},
        ros2.EXTERNAL_WRENCH: {"force": log.wrench[:, :3], "torque": log.wrench[:, 3:]},
    }
    channels = [
        ChannelData(
            topic=topic,
            schema_name=ros2.TOPIC_TYPES[topic],
            schema_encoding="ros2msg",
            schema=ros2.SCHEMAS[ros2.TOPIC_TYPES[topic]],
            message_encoding="cdr",
            metadata={"offered_qos_profiles": ros2.QOS_PROFILES},
            payloads=layout.encode({**cdr.stamp_columns(stamps), **columns[topic]}),
        )
        for topic, layout in _layouts().items()
    ]
    n = len(stamps)
    duration = int(stamps[-1] - stamps[0]) if n else 0
    metadata = [("rosbag2", {"serialized_metadata": _bag_metadata_yaml(int(start_ns), duration, {c.topic: n for c in channels})})]
    if ground_truth:
        metadata.append((GROUND_TRUTH, {k: json.dumps(v) for k, v in ground_truth.items()}))
    return write_mcap(stamps, channels, metadata, profile="ros2", library=f"skillbank {__version__}", chunk_size=CHUNK_SIZE)


def write_recording(path: Path, log: RobotStateLog, start_ns: int, ground_truth: dict | None = None) -> Path:
    """Write ``log`` as one MCAP file at ``path`` atomically."""
    return atomic_write_bytes(Path(path), encode_recording(log, start_ns, ground_truth))


@dataclass
class Recording:
    """A recording as read back: the robot state on the pose stamps, and what is known of it."""

    path: Path
    stamp_ns: np.ndarray
    state: RobotStateLog
    topics: dict[str, int]  # topic -> message count
    ground_truth: dict = field(default_factory=dict)
    decoder: str = "fixed-layout"  # or "generic" when some topic's layout varied


def read_ground_truth(path: Path) -> dict:
    """The ``skillbank`` metadata record of a recording ({} for a real bag)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        for record in reader.iter_metadata():
            if record.name == GROUND_TRUTH:
                return {k: json.loads(v) for k, v in record.metadata.items()}
    return {}


def _raw_messages(reader, topic: str) -> tuple[np.ndarray, list[bytes]]:
    stamps, data = [], []
    for _, _, message in reader.iter_messages(topics=[topic], log_time_order=True):
        stamps.append(message.log_time)
        data.append(message.data)
    return np.asarray(stamps, dtype=np.int64), data


def _decode_fixed(layout_of_first, data: list[bytes]) -> dict[str, np.ndarray] | None:
    if not data:
        return None
    size = len(data[0])
    if any(len(d) != size for d in data):
        return None
    messages = np.frombuffer(b"".join(data), dtype=np.uint8).reshape(len(data), size)
    layout = layout_of_first
    if layout is None or layout.size != size or not layout.matches(messages):
        return None
    return layout.decode(messages)


def _layout_for(msgtype: str, first) -> cdr.Layout | None:
    if msgtype == "sensor_msgs/msg/JointState":
        return cdr.joint_state_layout(first.header.frame_id, list(first.name))
    if msgtype == "geometry_msgs/msg/PoseStamped":
        return cdr.pose_stamped_layout(first.header.frame_id)
    if msgtype == "geometry_msgs/msg/WrenchStamped":
        return cdr.wrench_stamped_layout(first.header.frame_id)
    return None


def _decode_generic(msgtype: str, decoded: list) -> dict[str, np.ndarray]:
    sec = np.array([[m.header.stamp.sec] for m in decoded])
    nsec = np.array([[m.header.stamp.nanosec] for m in decoded])
    out = {"sec": sec, "nanosec": nsec}
    if msgtype == "sensor_msgs/msg/JointState":
        for name in ("position", "velocity", "effort"):
            out[name] = np.array([list(getattr(m, name)) for m in decoded], dtype=float)
    elif msgtype == "geometry_msgs/msg/PoseStamped":
        out["position"] = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in decoded])
        o = [m.pose.orientation for m in decoded]
        out["orientation"] = np.array([[q.x, q.y, q.z, q.w] for q in o])
    else:
        f = [m.wrench.force for m in decoded]
        t = [m.wrench.torque for m in decoded]
        out["force"] = np.array([[v.x, v.y, v.z] for v in f])
        out["torque"] = np.array([[v.x, v.y, v.z] for v in t])
    return out


def read_recording(path: Path) -> Recording:
    """Read an FR3 recording (MCAP, ROS 2): the TCP pose is required, joints and wrench optional.

    Raises RecordingError naming the file when it is not MCAP or lacks the pose topic.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise RecordingError(path, "MCAP file has no summary section")
            by_topic = {c.topic: c for c in summary.channels.values()}
            counts = {}
            if summary.statistics is not None:
                counts = {by_topic_id.topic: int(summary.statistics.channel_message_counts.get(cid, 0))
                          for cid, by_topic_id in summary.channels.items()}
            found = {want: ros2.match_topic(list(by_topic), want) for want in ros2.TOPIC_TYPES}
            if found[ros2.CURRENT_POSE] is None:
                raise RecordingError(path, f"missing required topic {ros2.CURRENT_POSE} (found: {sorted(by_topic) or 'none'})")
            factory = DecoderFactory()
            tables, generic = {}, False
            for want, topic in found.items():
                if topic is None:
                    continue
                channel = by_topic[topic]
                schema = summary.schemas[channel.schema_id]
                _, data = _raw_messages(reader, topic)
                if not data:
                    continue
                decode = factory.decoder_for(channel.message_encoding, schema)
                first = decode(data[0])
                table = _decode_fixed(_layout_for(schema.name, first), data)
                if table is None:
                    table = _decode_generic(schema.name, [decode(d) for d in data])
                    generic = True
                tables[want] = table
            ground_truth = {}
            for record in reader.iter_metadata():
                if record.name == GROUND_TRUTH:
                    ground_truth = {k: json.loads(v) for k, v in record.metadata.items()}
    except McapError as exc:
        raise RecordingError(path, f"not a readable MCAP file ({type(exc).__name__}: {exc})") from exc

    pose = tables.get(ros2.CURRENT_POSE)
    if pose is None:
        raise RecordingError(path, f"topic {ros2.CURRENT_POSE} has no messages")
    stamp_ns = cdr.stamps_ns(pose)
    t = (stamp_ns - stamp_ns[0]) / 1e9

    def on_pose_time(table, *names):
        if table is None:
            return None
        values = np.hstack([table[n] for n in names])
        s = cdr.stamps_ns(table)
        if len(s) == len(stamp_ns) and np.array_equal(s, stamp_ns):
            return values
        ts = (s - stamp_ns[0]) / 1e9
        return np.column_stack([np.interp(t, ts, values[:, i]) for i in range(values.shape[1])])

    joints = tables.get(ros2.JOINT_STATES)
    wrench = tables.get(ros2.EXTERNAL_WRENCH)
    state = RobotStateLog(
        t=t,
        tcp_position=pose["position"],
        tcp_orientation=pose["orientation"],
        q=on_pose_time(joints, "position"),
        dq=on_pose_time(joints, "velocity"),
        tau=on_pose_time(joints, "effort"),
        wrench=on_pose_time(wrench, "force", "torque"),
    )
    topic_counts = counts or {found[w]: len(tables[w]["sec"]) for w in tables}
    return Recording(path, stamp_ns, state, topic_counts, ground_truth, "generic" if generic else "fixed-layout")
