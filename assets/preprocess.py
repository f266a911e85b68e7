"""Preprocessing: each trajectory trimmed of its idle start and end and downsampled."""

from dataclasses import asdict
from typing import TYPE_CHECKING

import dagster as dg
import pandas as pd

from assets.checks import empty_table, table_check_specs, table_checks
from assets.params import DomainConfig, config_class
from assets.partitions import as_batch, for_each_recording, per_recording
from assets.schema import column_schema
from skillbank.learning.preprocess import PREPROCESSED_COLUMNS, PreprocessConfig, PreprocessError, preprocess

COLUMNS = tuple(PREPROCESSED_COLUMNS)


if TYPE_CHECKING:  # made at run time by config_class: the type checker knows its base
    PreprocessParams = DomainConfig
else:
    PreprocessParams = config_class(
        PreprocessConfig, "PreprocessParams", "Preprocessing parameters (the thesis' values by default)."
    )


@dg.asset(
    **per_recording,
    group_name="preprocess",
    kinds={"parquet"},
    metadata=column_schema(PREPROCESSED_COLUMNS),
    check_specs=table_check_specs("preprocessed", COLUMNS),
)
def preprocessed(context: dg.AssetExecutionContext, config: PreprocessParams, trajectories):
    """TCP position trimmed of the rest at both ends and resampled at ``target_rate_hz``
    (100 Hz by default) from the stamps (t on the trajectory's clock: the first row is the
    first moving sample). Each recording's metadata keeps the settings (``preprocess``): the
    classifier records those of its templates, and classifies with them."""
    settings = config.to_domain()
    used = dg.MetadataValue.json(asdict(settings))

    def run(key: str):
        table = as_batch(context, trajectories)[key]
        if len(table) == 0:
            raise PreprocessError("no trajectory")
        t, series = preprocess(table["t"].to_numpy(), table[["x", "y", "z"]].to_numpy(), settings)
        out = pd.DataFrame({"recording_id": key, "t": t, "x": series[:, 0], "y": series[:, 1], "z": series[:, 2]})
        kept = float(t[-1] - t[0]) / max(float(table["t"].iloc[-1]), 1e-9)
        return out, {
            "samples": len(out),
            "duration_s": float(t[-1] - t[0]),
            "kept_fraction": round(kept, 3),
            "dagster/row_count": len(out),
            "preprocess": used,
        }

    out, errors = for_each_recording(context, run, lambda key, problem: empty_table(COLUMNS))
    yield dg.Output(out)
    yield from table_checks(as_batch(context, out), COLUMNS, errors)
