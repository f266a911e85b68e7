"""Ingest: every recording as one trajectory table at its own rate (``trajectories``)."""

import dagster as dg

from assets.checks import empty_table, table_check_specs, table_checks
from assets.partitions import as_batch, for_each_recording, per_recording
from assets.raw import raw_recording
from assets.resources import SkillbankHome
from assets.schema import column_schema
from skillbank.errors import SkillbankError
from skillbank.recordings.trajectory import REQUIRED_COLUMNS, TRAJECTORY_COLUMNS, load_trajectory


@dg.asset(
    **per_recording,
    deps=[raw_recording],
    group_name="ingest",
    kinds={"parquet"},
    metadata=column_schema(TRAJECTORY_COLUMNS),
    check_specs=table_check_specs("trajectories", REQUIRED_COLUMNS),
)
def trajectories(context: dg.AssetExecutionContext, home: SkillbankHome):
    """TCP position (and orientation, joints, torques, wrench where recorded) at the
    recording's own rate, on header.stamp; damaged files salvaged chunk by chunk."""
    found = home.recordings()

    def load(key: str):
        if key not in found:
            raise SkillbankError(f"{key}: not registered")
        table, info = load_trajectory(key, found[key])
        return table, {
            "samples": info["samples"],
            "duration_s": info["duration_s"],
            "rate_hz": round(info["rate_hz"], 3),
            "decoder": info["decoder"],
            "truncated": info["truncated"],
            "dropped_non_finite": info["dropped_non_finite"],
            "dropped_out_of_reach": info["dropped_out_of_reach"],
            "dropped_repeated_stamps": info["dropped_repeated_stamps"],
            "problem": info["problem"],
            "dagster/row_count": info["samples"],
        }

    out, errors = for_each_recording(context, load, lambda key, problem: empty_table(REQUIRED_COLUMNS))
    yield dg.Output(out)
    yield from table_checks(as_batch(context, out), REQUIRED_COLUMNS, errors)
