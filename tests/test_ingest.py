"""Ingest: simulated files, damaged files and real-style franka_ros2 bags to trajectories."""

import numpy as np
import pytest
from mcap_ros2.writer import Writer as Ros2Writer

from skillbank.errors import RecordingError
from skillbank.recordings import ros2
from skillbank.recordings.bag import read_recording
from skillbank.recordings.trajectory import load_trajectory
from skillbank.robot import fr3


def write_bag(path, pose=True, namespace="/fr3", n=400, wrench=False):
    """A bag as franka_ros2 + rosbag2 write it: a namespace, the library's own writer, one
    message at a time, joint names and frame ids in every message."""
    q = np.tile(fr3.Q_HOME, (n, 1)) + 0.1 * np.sin(np.linspace(0, 3, n))[:, None]
    stamps = 1_700_000_000_000_000_000 + np.arange(n) * 1_000_000 + np.random.default_rng(0).integers(0, 50_000, n)
    tcp = np.array([fr3.forward_kinematics(qi)[:3, 3] for qi in q])
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", ros2.SCHEMAS["sensor_msgs/msg/JointState"].decode())
        ps = w.register_msgdef("geometry_msgs/msg/PoseStamped", ros2.SCHEMAS["geometry_msgs/msg/PoseStamped"].decode())
        for i in range(n):
            header = {"stamp": {"sec": int(stamps[i] // 10**9), "nanosec": int(stamps[i] % 10**9)}, "frame_id": ""}
            w.write_message(
                namespace + ros2.JOINT_STATES,
                js,
                {
                    "header": header,
                    "name": list(fr3.JOINT_NAMES),
                    "position": q[i].tolist(),
                    "velocity": [0.0] * 7,
                    "effort": [1.0] * 7,
                },
                log_time=int(stamps[i]) + 200_000,
            )
            if pose:
                w.write_message(
                    namespace + ros2.CURRENT_POSE,
                    ps,
                    {
                        "header": {**header, "frame_id": "fr3_link0"},
                        "pose": {"position": dict(zip("xyz", tcp[i])), "orientation": {"x": 0, "y": 1, "z": 0, "w": 0}},
                    },
                    log_time=int(stamps[i]) + 300_000,
                )
        w.finish()
    return stamps, tcp, q


def test_simulated_recording_to_trajectory(small_session):
    _, specs, results = small_session
    table, info = load_trajectory(specs[0].recording_id, results[0].path)
    rec = read_recording(results[0].path)
    assert info["decoder"] == "fixed-layout" and not info["truncated"] and info["rate_hz"] == pytest.approx(1000.0)
    assert list(table.columns[:6]) == ["recording_id", "stamp_ns", "t", "x", "y", "z"]
    assert {"qw", "q7", "dq7", "tau7", "fz", "mz"} <= set(table.columns)
    np.testing.assert_array_equal(table[["x", "y", "z"]].to_numpy(), rec.state.tcp_position)
    assert (table["recording_id"] == specs[0].recording_id).all()


def test_namespaced_real_style_bag(tmp_path):
    stamps, tcp, q = write_bag(tmp_path / "lab" / "real.mcap")
    table, info = load_trajectory("real", tmp_path / "lab" / "real.mcap")
    assert info["source"] == "mcap" and len(table) == len(stamps)
    np.testing.assert_array_equal(table["stamp_ns"].to_numpy(), stamps)  # header.stamp, not log time
    np.testing.assert_allclose(table[["x", "y", "z"]].to_numpy(), tcp)
    np.testing.assert_allclose(table[[f"q{i}" for i in range(1, 8)]].to_numpy(), q)
    assert "fx" not in table.columns  # no wrench topic: no wrench columns


def test_truncated_file_is_salvaged_and_flagged(small_session, tmp_path):
    _, specs, results = small_session
    data = results[0].path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    table, info = load_trajectory("cut", cut)
    full, _ = load_trajectory("full", results[0].path)
    assert info["truncated"] and "stopped at" in info["problem"]
    assert 0.4 * len(full) < len(table) < 0.7 * len(full)
    np.testing.assert_array_equal(table[["x", "y", "z"]].to_numpy(), full[["x", "y", "z"]].to_numpy()[: len(table)])
    assert cut.read_bytes() == data[: int(len(data) * 0.6)]  # the original is untouched


def test_file_without_the_pose_topic_names_file_and_topic(tmp_path):
    write_bag(tmp_path / "no_pose.mcap", pose=False)
    with pytest.raises(
        RecordingError, match=r"no_pose\.mcap: required topic .*current_pose is missing \(topics: /fr3/franka"
    ):
        load_trajectory("x", tmp_path / "no_pose.mcap")


def test_non_finite_samples_are_dropped_and_counted(tmp_path):
    import pandas as pd

    from skillbank.recordings.tabular import write_tabular_recording

    t = np.arange(50) * 0.01
    table = pd.DataFrame({"t": t, "x": np.sin(t), "y": t, "z": 0.0})
    table.loc[[3, 17], "x"] = np.nan
    path = write_tabular_recording(tmp_path / "r.parquet", table, {"schema": "skillbank.tabular/1"})
    out, info = load_trajectory("r", path)
    assert info["dropped_non_finite"] == 2 and len(out) == 48 and np.isfinite(out["x"]).all()
