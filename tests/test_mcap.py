"""Recordings as ROS 2 MCAP: what rosbags reads equals what skillbank wrote and reads."""

import hashlib
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from skillbank.errors import RecordingError
from skillbank.recordings import cdr, ros2
from skillbank.recordings.bag import encode_recording, read_recording
from skillbank.recordings.state import RobotStateLog
from skillbank.robot import fr3
from skillbank.sim.session import simulate_plan


def _rosbags_read(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """Every message decoded by rosbags with its own ROS 2 Humble type definitions."""
    out = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        for conn in reader.connections:
            rows = {"stamp": [], "values": []}
            for c, _, raw in reader.messages(connections=[conn]):
                m = reader.deserialize(raw, c.msgtype)
                rows["stamp"].append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
                if c.msgtype == "sensor_msgs/msg/JointState":
                    assert list(m.name) == list(fr3.JOINT_NAMES)
                    rows["values"].append(np.concatenate([m.position, m.velocity, m.effort]))
                elif c.msgtype == "geometry_msgs/msg/PoseStamped":
                    assert m.header.frame_id == "fr3_link0"
                    p, o = m.pose.position, m.pose.orientation
                    rows["values"].append([p.x, p.y, p.z, o.x, o.y, o.z, o.w])
                else:
                    f, t = m.wrench.force, m.wrench.torque
                    rows["values"].append([f.x, f.y, f.z, t.x, t.y, t.z])
            out[conn.topic] = {k: np.asarray(v) for k, v in rows.items()}
    return out


def test_independent_reader_gets_the_same_values(small_session):
    home, specs, results = small_session
    path = results[0].path
    ours = read_recording(path)
    theirs = _rosbags_read(path)
    assert ours.decoder == "fixed-layout"
    assert set(theirs) == set(ros2.TOPIC_TYPES)
    pose = theirs[ros2.CURRENT_POSE]
    np.testing.assert_array_equal(pose["stamp"], ours.stamp_ns)
    np.testing.assert_array_equal(pose["values"][:, :3], ours.state.tcp_position)
    np.testing.assert_array_equal(pose["values"][:, 3:], ours.state.tcp_orientation)
    joints = theirs[ros2.JOINT_STATES]["values"]
    np.testing.assert_array_equal(joints, np.hstack([ours.state.q, ours.state.dq, ours.state.tau]))
    np.testing.assert_array_equal(theirs[ros2.EXTERNAL_WRENCH]["values"], ours.state.wrench)
    np.testing.assert_allclose(np.linalg.norm(ours.state.tcp_orientation, axis=1), 1.0, atol=1e-9)


def test_file_is_a_rosbag2_style_mcap_with_ground_truth(small_session):
    home, specs, results = small_session
    task = next(r for r, s in zip(results, specs) if s.kind == "task")
    with open(task.path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert sum(1 for _ in reader.iter_messages()) == 3 * len(read_recording(task.path).stamp_ns)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert all("offered_qos_profiles" in c.metadata for c in summary.channels.values())
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert len(summary.chunk_indexes) > 1
    assert "rosbag2_bagfile_information" in metadata["rosbag2"]["serialized_metadata"]
    truth = read_recording(task.path).ground_truth
    assert truth["kind"] == "task" and truth["label"] == "flow"
    assert [s["skill"] for s in truth["skills"]] == ["line_px", "updown_z", "circle_ccw"]
    assert truth["demonstrator"] == "novice" and truth["plan"] == "small" and truth["plan_seed"] == 11
    stamps = read_recording(task.path).stamp_ns
    assert np.all(np.diff(stamps) == 1_000_000)  # the simulation clock, 1 kHz


def test_same_plan_and_seed_give_byte_identical_files(small_session, tmp_path):
    home, specs, results = small_session
    again = simulate_plan(specs[:2], tmp_path / "raw", workers=1)  # another worker count
    for a, b in zip(results[:2], again):
        assert hashlib.sha256(a.path.read_bytes()).digest() == hashlib.sha256(b.path.read_bytes()).digest()


def test_simulate_again_skips_recordings_that_are_up_to_date(small_session):
    home, specs, results = small_session
    before = results[0].path.stat().st_mtime_ns
    again = simulate_plan(specs[:1], home.raw, workers=1)
    assert again[0].skipped and results[0].path.stat().st_mtime_ns == before


def _write(path: Path, topics: dict[str, list[bytes]], stamps) -> Path:
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="test")
        for topic, messages in topics.items():
            msgtype = ros2.TOPIC_TYPES[topic.split("/fr3")[-1] if topic.startswith("/fr3") else topic]
            sid = w.register_schema(msgtype, "ros2msg", ros2.SCHEMAS[msgtype])
            cid = w.register_channel(topic, "cdr", sid)
            for stamp, data in zip(stamps, messages):
                w.add_message(cid, log_time=int(stamp), data=data, publish_time=int(stamp))
        w.finish()
    return path


def test_varying_layout_falls_back_to_the_generic_decoder_and_namespaces_match(tmp_path):
    n = 50
    stamps = 1_700_000_000_000_000_000 + np.arange(n) * 1_000_000
    position = np.random.default_rng(0).normal(size=(n, 3))
    orientation = np.tile([0.0, 1.0, 0.0, 0.0], (n, 1))
    messages = []
    for i in range(n):  # the frame id changes half way: no fixed layout
        layout = cdr.pose_stamped_layout("fr3_link0" if i < n // 2 else "world")
        cols = {
            **cdr.stamp_columns(stamps[i : i + 1]),
            "position": position[i : i + 1],
            "orientation": orientation[i : i + 1],
        }
        messages.append(bytes(layout.encode(cols)[0]))
    path = _write(tmp_path / "varying.mcap", {"/fr3" + ros2.CURRENT_POSE: messages}, stamps)
    rec = read_recording(path)
    assert rec.decoder == "generic"
    np.testing.assert_array_equal(rec.state.tcp_position, position)
    np.testing.assert_array_equal(rec.stamp_ns, stamps)
    assert rec.state.q is None and rec.state.wrench is None


def test_missing_pose_topic_and_non_mcap_files_are_named_in_the_error(tmp_path):
    layout = cdr.wrench_stamped_layout("fr3_link0")
    stamps = np.arange(5) * 1_000_000
    data = layout.encode({**cdr.stamp_columns(stamps), "force": np.zeros((5, 3)), "torque": np.zeros((5, 3))})
    path = _write(tmp_path / "no_pose.mcap", {ros2.EXTERNAL_WRENCH: [bytes(d) for d in data]}, stamps)
    with pytest.raises(RecordingError, match=r"no_pose\.mcap: required topic .*current_pose is missing"):
        read_recording(path)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not a recording")
    with pytest.raises(RecordingError, match=r"junk\.mcap: not a readable MCAP"):
        read_recording(junk)


def test_encoding_is_deterministic():
    n = 100
    log = RobotStateLog(
        t=np.arange(n) * 1e-3,
        tcp_position=np.ones((n, 3)),
        tcp_orientation=np.tile([0, 1.0, 0, 0], (n, 1)),
        q=np.zeros((n, 7)),
        dq=np.zeros((n, 7)),
        tau=np.zeros((n, 7)),
        wrench=np.zeros((n, 6)),
    )
    assert encode_recording(log, 5, {"a": 1}) == encode_recording(log, 5, {"a": 1})
