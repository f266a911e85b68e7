"""A recording (MCAP or imported tabular) as one trajectory table: the lake's ``trajectories``.

One row per sample at the recording's own rate, SI units, base frame ``fr3_link0``. A
sample whose TCP position is not finite is dropped and counted (a recorder glitch must
not poison every later stage).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

JOINTS = [f"q{i}" for i in range(1, 8)]
TRAJECTORY_COLUMNS = {
    "recording_id": "partition key of the recording",
    "stamp_ns": "header.stamp of the pose message, ns since the epoch (MCAP recordings)",
    "t": "time since the first sample, s",
    "x": "TCP position in fr3_link0, m", "y": "", "z": "",
    "qx": "TCP orientation, quaternion x, y, z, w (where recorded)", "qy": "", "qz": "", "qw": "",
    **{f"q{i}": "joint positions fr3_joint1..7, rad (where recorded)" if i == 1 else "" for i in range(1, 8)},
    **{f"dq{i}": "joint velocities, rad/s" if i == 1 else "" for i in range(1, 8)},
    **{f"tau{i}": "measured joint torques, N m" if i == 1 else "" for i in range(1, 8)},
    "fx": "external wrench at the TCP in the base frame: force N, torque N m", "fy": "", "fz": "", "mx": "", "my": "", "mz": "",
}
REQUIRED_COLUMNS = ("recording_id", "t", "x", "y", "z")


def read_demonstrations(path: Path) -> tuple[list[tuple[str, np.ndarray, np.ndarray]], list[str]]:
    """(demo_id, t s, positions (n, 3) m) of each demonstration in a file: one for a
    recording (MCAP, or one imported by ``skillbank import``), one per demo_id of a tabular
    file; and an error line per demonstration that cannot be used."""
    from skillbank.recordings.tabular import demonstration_problem, read_table, tabular_meta

    path = Path(path)
    if path.suffix == ".mcap" or (path.suffix == ".parquet" and tabular_meta(path)):
        table, _ = load_trajectory(path.stem, path)
        return [(path.stem, table["t"].to_numpy(), table[["x", "y", "z"]].to_numpy())], []
    table = read_table(path)
    missing = [c for c in ("demo_id", "t", "x", "y") if c not in table.columns]
    if missing:
        return [], [f"{path}: missing columns: {', '.join(missing)}"]
    demos, errors = [], []
    position = ["x", "y", "z"] if "z" in table.columns else ["x", "y"]
    for demo_id, demo in table.groupby(table["demo_id"].astype(str), sort=False):
        problem = demonstration_problem(demo, position)
        if problem:
            errors.append(f"{path} [{demo_id}]: {problem}")
            continue
        xyz = demo[position].to_numpy(dtype=float)
        if xyz.shape[1] == 2:
            xyz = np.column_stack([xyz, np.zeros(len(xyz))])
        demos.append((demo_id, demo["t"].to_numpy(dtype=float), xyz))
    return demos, errors


def load_trajectory(key: str, path: Path) -> tuple[pd.DataFrame, dict]:
    """The trajectory table of one recording and what was learnt reading it."""
    path = Path(path)
    if path.suffix == ".parquet":
        from skillbank.recordings.tabular import tabular_meta

        table = pd.read_parquet(path)
        info = {"source": "tabular", "decoder": "tabular", "truncated": False, "problem": "", **tabular_meta(path)}
    else:
        from skillbank.recordings.mcap_io import read_recording

        rec = read_recording(path)
        s = rec.state
        columns = {"stamp_ns": rec.stamp_ns, "t": s.t, "x": s.tcp_position[:, 0], "y": s.tcp_position[:, 1], "z": s.tcp_position[:, 2]}
        if s.tcp_orientation is not None:
            columns.update(zip(("qx", "qy", "qz", "qw"), s.tcp_orientation.T))
        for prefix, values in (("q", s.q), ("dq", s.dq), ("tau", s.tau)):
            if values is not None:
                columns.update({f"{prefix}{i + 1}": values[:, i] for i in range(values.shape[1])})
        if s.wrench is not None:
            columns.update(zip(("fx", "fy", "fz", "mx", "my", "mz"), s.wrench.T))
        table = pd.DataFrame(columns)
        info = {"source": "mcap", "decoder": rec.decoder, "truncated": rec.truncated, "problem": rec.problem}
    finite = np.isfinite(table[["t", "x", "y", "z"]].to_numpy()).all(axis=1)
    table = table[finite].reset_index(drop=True)
    if len(table):
        table["t"] = table["t"] - table["t"].iloc[0]
    table.insert(0, "recording_id", key)
    dt = np.diff(table["t"].to_numpy())
    info.update(
        samples=len(table),
        dropped_non_finite=int((~finite).sum()),
        duration_s=float(table["t"].iloc[-1]) if len(table) else 0.0,
        rate_hz=float(1.0 / np.median(dt)) if len(dt) else 0.0,
    )
    return table, info
