"""A recording (MCAP or imported tabular) as one trajectory table: the lake's ``trajectories``.

One row per sample at the recording's own rate, SI units, base frame ``fr3_link0``. A
sample with a non-finite value, a TCP farther from the base than any arm reaches, or a
stamp already seen, is dropped and counted: a recorder glitch must not poison every later
stage, nor fail the checks of a whole batch.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from skillbank.columns import Column, Columns
from skillbank.errors import RecordingError

REQUIRED_COLUMNS = ("recording_id", "t", "x", "y", "z")
JOINTS = range(1, 8)
TRAJECTORY_COLUMNS: Columns = {
    "recording_id": "partition key",
    "stamp_ns": Column("header.stamp of the pose message (MCAP recordings only)", "ns"),
    "t": Column("time since the first sample", "s"),
    **{axis: Column(f"TCP fr3_hand_tcp in fr3_link0, {axis}", "m") for axis in "xyz"},
    **{q: "TCP orientation quaternion (where recorded)" for q in ("qx", "qy", "qz", "qw")},
    **{f"q{j}": Column(f"position of fr3_joint{j} (where recorded, on the pose stamps)", "rad") for j in JOINTS},
    **{f"dq{j}": Column(f"velocity of fr3_joint{j} (where recorded)", "rad/s") for j in JOINTS},
    **{f"tau{j}": Column(f"measured torque of fr3_joint{j} (where recorded)", "N m") for j in JOINTS},
    **{f: Column(f"external force at the TCP, base frame, {f[1]} (where recorded)", "N") for f in ("fx", "fy", "fz")},
    **{
        m: Column(f"external torque at the TCP, base frame, {m[1]} (where recorded)", "N m") for m in ("mx", "my", "mz")
    },
}  # an imported table's extra channels follow, undocumented: they are the lab's own
DEMONSTRATION_SUFFIXES = (".mcap", ".parquet", ".csv")
# The FR3 reaches 0.855 m; 10 m leaves room for any base offset and tool, and is still far
# below the garbage a broken recorder writes (1e30, uninitialised memory).
MAX_TCP_DISTANCE_M = 10.0


def demonstration_file_problem(path: Path) -> str | None:
    """Why ``path`` cannot be a file of demonstrations, or None: looked at before reading,
    so the message says what is wrong with the file, not what failed inside a reader."""
    if not path.exists():
        return "no such file"
    if path.is_dir():
        return "a folder, not a file: give one recording or table"
    if not path.is_file():
        return "not a regular file"
    if path.suffix.lower() not in DEMONSTRATION_SUFFIXES:
        return f"not a recording or table ({path.suffix or 'no suffix'}): .mcap, .parquet or .csv files are read"
    if not os.access(path, os.R_OK):
        return "not readable (permission denied)"
    if path.stat().st_size == 0:
        return "empty file (0 bytes)"
    return None


def read_demonstrations(path: Path) -> tuple[list[tuple[str, np.ndarray, np.ndarray]], list[str]]:
    """(demo_id, t s, positions (n, 3) m) of each demonstration in a file: one for a
    recording (MCAP, or one imported by ``skillbank import``), one per demo_id of a tabular
    file; and an error line per demonstration that cannot be used. A file that cannot be
    read at all raises RecordingError naming it."""
    import pyarrow as pa

    from skillbank.names import shown
    from skillbank.recordings.tabular import demonstration_problem, read_tabular_file, tabular_meta

    path = Path(path)
    problem = demonstration_file_problem(path)
    if problem:
        raise RecordingError(path, problem)
    suffix = path.suffix.lower()
    try:  # only the readers of pandas and pyarrow: what they raise on a damaged table
        recording = suffix == ".mcap" or (suffix == ".parquet" and bool(tabular_meta(path)))
        table = None if recording else read_tabular_file(path)
    except (ValueError, OSError, pa.ArrowException) as exc:
        raise RecordingError(path, f"not a readable {'CSV' if suffix == '.csv' else 'Parquet'} file: {exc}") from None
    if table is None:  # a recording
        trajectory, _ = load_trajectory(path.stem, path)
        return [(path.stem, trajectory["t"].to_numpy(), trajectory[["x", "y", "z"]].to_numpy())], []
    missing = [c for c in ("demo_id", "t", "x", "y") if c not in table.columns]
    if missing:
        raise RecordingError(path, f"missing columns: {', '.join(missing)}")
    if table.empty:
        raise RecordingError(path, "no rows: no demonstration in it")
    demos, errors = [], []
    position = ["x", "y", "z"] if "z" in table.columns else ["x", "y"]
    for demo_id, demo in table.groupby(table["demo_id"].astype(str), sort=False):
        problem = demonstration_problem(demo, position)
        if problem:
            errors.append(f"{path} [{shown(demo_id)}]: {problem}")  # ids come from the file
            continue
        xyz = demo[position].to_numpy(dtype=float)
        if xyz.shape[1] == 2:
            xyz = np.column_stack([xyz, np.zeros(len(xyz))])
        demos.append((demo_id, demo["t"].to_numpy(dtype=float), xyz))
    return demos, errors


def load_trajectory(key: str, path: Path) -> tuple[pd.DataFrame, dict]:
    """The trajectory table of one recording and what was learnt reading it."""
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        from skillbank.recordings.tabular import tabular_meta

        table = pd.read_parquet(path)
        info = {"source": "tabular", "decoder": "tabular", "truncated": False, "problem": "", **tabular_meta(path)}
    else:
        from skillbank.recordings.bag import read_recording

        rec = read_recording(path)
        s = rec.state
        columns = {
            "stamp_ns": rec.stamp_ns,
            "t": s.t,
            "x": s.tcp_position[:, 0],
            "y": s.tcp_position[:, 1],
            "z": s.tcp_position[:, 2],
        }
        if s.tcp_orientation is not None:
            columns.update(zip(("qx", "qy", "qz", "qw"), s.tcp_orientation.T))
        for prefix, values in (("q", s.q), ("dq", s.dq), ("tau", s.tau)):
            if values is not None:
                columns.update({f"{prefix}{i + 1}": values[:, i] for i in range(values.shape[1])})
        if s.wrench is not None:
            columns.update(zip(("fx", "fy", "fz", "mx", "my", "mz"), s.wrench.T))
        table = pd.DataFrame(columns)
        info = {"source": "mcap", "decoder": rec.decoder, "truncated": rec.truncated, "problem": rec.problem}
    numeric = table.select_dtypes(include="number").drop(columns=["stamp_ns"], errors="ignore")
    finite = np.isfinite(numeric.to_numpy(dtype=float)).all(axis=1)
    table = table[finite]
    reachable = np.linalg.norm(table[["x", "y", "z"]].to_numpy(dtype=float), axis=1) <= MAX_TCP_DISTANCE_M
    table = table[reachable]
    repeated = table["t"].duplicated().to_numpy()  # a stamp sent twice: the first one counts
    table = table[~repeated].reset_index(drop=True)
    if len(table):
        table["t"] = table["t"] - table["t"].iloc[0]
    table.insert(0, "recording_id", key)
    dt = np.diff(table["t"].to_numpy())
    info.update(
        samples=len(table),
        dropped_non_finite=int((~finite).sum()),
        dropped_out_of_reach=int((~reachable).sum()),
        dropped_repeated_stamps=int(repeated.sum()),
        duration_s=float(table["t"].iloc[-1]) if len(table) else 0.0,
        rate_hz=float(1.0 / np.median(dt)) if len(dt) else 0.0,
    )
    return table, info
