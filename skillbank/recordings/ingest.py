"""A recording (MCAP or imported tabular) as one trajectory table: the lake's ``trajectories``.

One row per sample at the recording's own rate, SI units, base frame ``fr3_link0``. A
sample with a non-finite value, a TCP farther from the base than any arm reaches, or a
stamp already seen, is dropped and counted: a recorder glitch must not poison every later
stage, nor fail the checks of a whole batch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

REQUIRED_COLUMNS = ("recording_id", "t", "x", "y", "z")
# The FR3 reaches 0.855 m; 10 m leaves room for any base offset and tool, and is still far
# below the garbage a broken recorder writes (1e30, uninitialised memory).
MAX_TCP_DISTANCE_M = 10.0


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
