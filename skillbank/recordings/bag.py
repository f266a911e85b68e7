"""An FR3 recording as a ROS 2 bag: written and read as MCAP, the way rosbag2 stores them
(the container itself is ``container_writer`` and ``container_reader``).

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
from skillbank.recordings.container_reader import RawRecording, TopicMessages, read_topics
from skillbank.recordings.container_writer import ChannelData, write_mcap
from skillbank.recordings.state import RobotStateLog
from skillbank.robot import fr3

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
        f'        serialization_format: cdr\n        offered_qos_profiles: ""\n'
        f"      message_count: {n}\n"
        for topic, n in counts.items()
    )
    return (
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
        f"  duration:\n    nanoseconds: {duration_ns}\n"
        f"  starting_time:\n    nanoseconds_since_epoch: {start_ns}\n"
        f"  message_count: {sum(counts.values())}\n  topics_with_message_count:\n{topics}"
        '  compression_format: ""\n  compression_mode: ""\n'
    )


def encode_recording(log: RobotStateLog, start_ns: int, ground_truth: dict | None = None) -> bytes:
    """The MCAP bytes of ``log`` (every field given); stamps are ``start_ns`` + t. Deterministic."""
    if log.tcp_orientation is None or log.q is None or log.dq is None or log.tau is None or log.wrench is None:
        raise ValueError("a recording is written with every topic: tcp_orientation, q, dq, tau and wrench")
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
    metadata = [
        (
            "rosbag2",
            {"serialized_metadata": _bag_metadata_yaml(int(start_ns), duration, {c.topic: n for c in channels})},
        )
    ]
    if ground_truth:
        metadata.append((GROUND_TRUTH, {k: json.dumps(v) for k, v in ground_truth.items()}))
    return write_mcap(
        stamps, channels, metadata, profile="ros2", library=f"skillbank {__version__}", chunk_size=CHUNK_SIZE
    )


def write_recording(path: Path, log: RobotStateLog, start_ns: int, ground_truth: dict | None = None) -> Path:
    """Write ``log`` as one MCAP file at ``path`` atomically."""
    return atomic_write_bytes(Path(path), encode_recording(log, start_ns, ground_truth))


@dataclass
class Recording:
    """A recording as read back: the robot state on the pose stamps, and what is known of it."""

    path: Path
    stamp_ns: np.ndarray
    state: RobotStateLog
    topics: dict[str, int]  # every topic of the file -> message count
    ground_truth: dict = field(default_factory=dict)
    decoder: str = "fixed-layout"  # or "generic" when some topic's layout varied
    truncated: bool = False
    problem: str = ""  # what was damaged in a truncated file


def parse_ground_truth(record: dict[str, str]) -> dict:
    """The ground truth from a ``skillbank`` metadata record ({} when it is not ours)."""
    try:
        return {k: json.loads(v) for k, v in record.items()}
    except ValueError:  # a foreign record of the same name: the file is still a recording
        return {}


def read_ground_truth(path: Path) -> dict:
    """The ``skillbank`` metadata record of a recording ({} for a real bag, or when the
    metadata is damaged)."""
    from skillbank.recordings.container_reader import read_metadata

    with open(path, "rb") as f:
        return parse_ground_truth(read_metadata(f)[0].get(GROUND_TRUTH, {}))


def _layout_for(msgtype: str, first) -> cdr.Layout | None:
    if msgtype == "sensor_msgs/msg/JointState":
        return cdr.joint_state_layout(first.header.frame_id, list(first.name))
    if msgtype == "geometry_msgs/msg/PoseStamped":
        return cdr.pose_stamped_layout(first.header.frame_id)
    if msgtype == "geometry_msgs/msg/WrenchStamped":
        return cdr.wrench_stamped_layout(first.header.frame_id)
    return None


def _decode_generic(msgtype: str, decoded: list) -> dict[str, np.ndarray]:
    out = {
        "sec": np.array([[m.header.stamp.sec] for m in decoded]),
        "nanosec": np.array([[m.header.stamp.nanosec] for m in decoded]),
    }
    if msgtype == "sensor_msgs/msg/JointState":
        for name in ("position", "velocity", "effort"):
            out[name] = np.array([list(getattr(m, name)) for m in decoded], dtype=float)
    elif msgtype == "geometry_msgs/msg/PoseStamped":
        out["position"] = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in decoded])
        out["orientation"] = np.array(
            [[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w] for m in decoded]
        )
    elif msgtype == "geometry_msgs/msg/WrenchStamped":
        out["force"] = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in decoded])
        out["torque"] = np.array([[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for m in decoded])
    else:
        raise ValueError(f"no decoder for {msgtype}")
    return out


def decode_topic(messages: TopicMessages) -> tuple[dict[str, np.ndarray], bool]:
    """Fields of every message of a franka_ros2 topic, and whether the fixed layout held."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=0, name=messages.schema_name, encoding=messages.schema_encoding, data=messages.schema)
    decode = DecoderFactory().decoder_for(messages.message_encoding, schema)
    if decode is None:
        raise ValueError(
            f"{messages.topic}: cannot decode {messages.message_encoding!r} / {messages.schema_encoding!r}"
        )
    if messages.payloads is not None:
        layout = _layout_for(messages.schema_name, decode(bytes(messages.payloads[0])))
        if layout is not None and layout.size == messages.payloads.shape[1] and layout.matches(messages.payloads):
            return layout.decode(messages.payloads), True
    return _decode_generic(messages.schema_name, [decode(m) for m in messages.as_list()]), False


def type_problem(topic: str, msgtype: str, want: str) -> str:
    return f"topic {topic} has type {msgtype}, not {ros2.TOPIC_TYPES[want]}"


def read_recording(path: Path) -> Recording:
    """Read an FR3 recording (MCAP, ROS 2): the TCP pose is required, joints and wrench optional.

    Topics are matched by suffix (a namespace may precede them); ``header.stamp`` is the
    time base and samples are ordered by it. A damaged file is salvaged chunk by chunk and
    marked truncated. Raises RecordingError naming the file when it is not MCAP, lacks the
    pose topic, or the pose topic holds nothing readable.
    """
    path = Path(path)
    raw = read_topics(path, lambda topic: any(topic.endswith(t) for t in ros2.TOPIC_TYPES))
    tables, generic = _decoded_topics(path, raw)
    stamp_ns, state = _on_pose_stamps(tables)
    truth = parse_ground_truth(raw.metadata.get(GROUND_TRUTH, {}))
    return Recording(
        path,
        stamp_ns,
        state,
        raw.all_topics,
        truth,
        "generic" if generic else "fixed-layout",
        raw.truncated,
        raw.problem,
    )


def _decoded_topics(path: Path, raw: RawRecording) -> tuple[dict[str, dict[str, np.ndarray]], bool]:
    """The decoded table of each wanted topic found (by its ros2 name), and whether some
    topic needed the generic decoder. The pose topic must be there, of its type and
    decodable (RecordingError otherwise); an optional topic that is not is left out."""
    found = {want: ros2.match_topic(list(raw.topics), want) for want in ros2.TOPIC_TYPES}
    if found[ros2.CURRENT_POSE] is None:
        listed = ", ".join(sorted(raw.all_topics)) or "none"
        why = "has no messages" if ros2.match_topic(list(raw.all_topics), ros2.CURRENT_POSE) else "is missing"
        raise RecordingError(path, f"required topic {ros2.CURRENT_POSE} {why} (topics: {listed})")
    tables, generic = {}, False
    for want, topic in found.items():
        if topic is None:
            continue
        msgtype = raw.topics[topic].schema_name
        if msgtype != ros2.TOPIC_TYPES[want]:
            if want == ros2.CURRENT_POSE:
                raise RecordingError(path, type_problem(topic, msgtype, want))
            continue  # an optional topic of another type is left out
        try:
            tables[want], fixed = decode_topic(raw.topics[topic])
        except Exception as exc:
            if want == ros2.CURRENT_POSE:
                raise RecordingError(path, f"cannot decode {topic}: {type(exc).__name__}: {exc}") from exc
            continue  # an optional topic that will not decode is left out
        generic |= not fixed
    return tables, generic


def _on_pose_stamps(tables: dict[str, dict[str, np.ndarray]]) -> tuple[np.ndarray, RobotStateLog]:
    """The pose stamps in time order, and the robot state on them: the joints and the wrench
    taken as they are when they share the pose's stamps, else interpolated onto them."""
    pose = tables[ros2.CURRENT_POSE]
    stamp_ns = cdr.stamps_ns(pose)
    order = np.argsort(stamp_ns, kind="stable")
    stamp_ns = stamp_ns[order]
    t = (stamp_ns - stamp_ns[0]) / 1e9

    def on_pose_time(table, *names):
        if table is None:
            return None
        s = cdr.stamps_ns(table)
        values = np.hstack([table[n] for n in names])
        if len(s) == len(stamp_ns) and np.array_equal(s[order], stamp_ns):
            return values[order]
        by_time = np.argsort(s, kind="stable")
        ts = (s[by_time] - stamp_ns[0]) / 1e9
        return np.column_stack([np.interp(t, ts, values[by_time, i]) for i in range(values.shape[1])])

    joints, wrench = tables.get(ros2.JOINT_STATES), tables.get(ros2.EXTERNAL_WRENCH)
    state = RobotStateLog(
        t=t,
        tcp_position=pose["position"][order],
        tcp_orientation=pose["orientation"][order],
        q=on_pose_time(joints, "position"),
        dq=on_pose_time(joints, "velocity"),
        tau=on_pose_time(joints, "effort"),
        wrench=on_pose_time(wrench, "force", "torque"),
    )
    return stamp_ns, state
