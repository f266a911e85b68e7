"""How well the confirmed task programs executed (the report ``execution_quality``): one row
per program as ``program_executions`` made it, and what the whole says: how many executed,
how many were read back as the skills that were taught, the worst tracking and margins."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from skillbank.columns import Columns
from skillbank.execution.programs import EXECUTION_COLUMNS

QUALITY_COLUMNS: Columns = {
    name: meaning for name, meaning in EXECUTION_COLUMNS.items() if name not in ("model_version", "made_from")
}


def execution_quality(executions: Mapping[str, pd.DataFrame]) -> pd.DataFrame:
    """Every recording's program_executions rows in one table, by recording (a single
    skill's empty table adds nothing)."""
    tables = [executions[key] for key in sorted(executions) if len(executions[key])]
    if not tables:
        return pd.DataFrame(columns=list(QUALITY_COLUMNS))
    return pd.concat(tables, ignore_index=True)[list(QUALITY_COLUMNS)]


def quality_summary(quality: pd.DataFrame) -> dict:
    """The report's figures: programs, executed, read back as taught (count and fraction of
    the executed), worst tracking (mm), limits reached (samples), smallest margins, distance
    to the demonstrated path (median and max of the programs' means, mm)."""
    done = quality[quality["executed"].astype(bool)]
    summary: dict = {"programs": len(quality), "executed": len(done), "refused": len(quality) - len(done)}
    if done.empty:
        return summary
    same = int(done["same_sequence"].astype(bool).sum())
    return summary | {
        "same_sequence": same,
        "same_sequence_fraction": round(same / len(done), 4),
        "worst_tracking_rms_mm": float(done["tracking_rms_mm"].max()),
        "worst_tracking_max_mm": float(done["tracking_max_mm"].max()),
        "joint_limit_samples": int(done["joint_limit_samples"].sum()),
        "torque_limit_samples": int(done["torque_limit_samples"].sum()),
        "min_joint_margin_rad": float(done["min_joint_margin_rad"].min()),
        "min_torque_margin": float(done["min_torque_margin"].min()),
        "median_path_distance_mm": float(np.median(done["path_distance_mm"])),
        "max_path_distance_mm": float(done["path_distance_max_mm"].max()),
    }


def summary_line(summary: Mapping) -> str:
    """The summary in one sentence, as the report's metadata and `skillbank run` say it."""
    if not summary.get("executed"):
        return f"{summary['programs']} task programs, none executed"
    return (
        f"{summary['executed']} of {summary['programs']} task programs executed, "
        f"{summary['same_sequence']} read back as the skills taught; tracking RMS at most "
        f"{summary['worst_tracking_rms_mm']:.2f} mm (max {summary['worst_tracking_max_mm']:.2f}), "
        f"{summary['joint_limit_samples']} samples beyond a joint limit, {summary['torque_limit_samples']} at a "
        f"torque limit (smallest margin {100 * summary['min_torque_margin']:.0f} %); distance to the "
        f"demonstrated path median {summary['median_path_distance_mm']:.1f} mm"
    )
