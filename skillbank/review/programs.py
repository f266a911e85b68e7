"""Task programs: the confirmed sequence of library skills of a task demonstration, each
step with the parameters a robot program needs, measured from the demonstration (SI
units, positions in the base frame fr3_link0)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from skillbank.columns import Column, Columns

PROGRAM_COLUMNS: Columns = {
    "recording_id": "the task demonstration",
    "step": "0, 1, ... in the order the skills are executed",
    "skill": "the confirmed library skill",
    "new_skill": "the skill was declared new in this demonstration (it is a template of it)",
    "start_s": Column("step start, on the recording's clock", "s"),
    "end_s": Column("step end, on the recording's clock", "s"),
    "duration_s": Column("end_s - start_s", "s"),
    **{f"start_{axis}": Column(f"TCP position at the start, {axis}", "m") for axis in "xyz"},
    **{f"end_{axis}": Column(f"TCP position at the end, {axis}", "m") for axis in "xyz"},
    "size_m": Column("diagonal of the box the step's path fills", "m"),
    "path_length_m": Column("length of the TCP path of the step", "m"),
    "reviewer": "who confirmed it",
    "decision_sha256": "the decision it comes from",
}


def task_program(segments: pd.DataFrame, t: np.ndarray, xyz: np.ndarray) -> pd.DataFrame:
    """One row per confirmed segment (a confirmed_segments table) measured on the
    preprocessed demonstration (t s, positions (n, 3) m)."""
    rows = []
    for step, s in enumerate(segments.sort_values("segment").itertuples()):
        inside = (t >= s.start_s) & (t <= s.end_s)
        path = xyz[inside] if inside.sum() >= 2 else xyz[[np.searchsorted(t, s.start_s).clip(0, len(t) - 1)]]
        extent = path.max(axis=0) - path.min(axis=0)
        rows.append(
            {
                "recording_id": s.recording_id,
                "step": step,
                "skill": s.skill,
                "new_skill": bool(s.template),
                "start_s": float(s.start_s),
                "end_s": float(s.end_s),
                "duration_s": float(s.end_s - s.start_s),
                **{f"start_{c}": float(v) for c, v in zip("xyz", path[0])},
                **{f"end_{c}": float(v) for c, v in zip("xyz", path[-1])},
                "size_m": float(np.linalg.norm(extent)),
                "path_length_m": float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
                "reviewer": s.reviewer,
                "decision_sha256": s.decision_sha256,
            }
        )
    return pd.DataFrame(rows, columns=list(PROGRAM_COLUMNS))
