"""Preprocessing: each trajectory trimmed of its idle start and end and downsampled."""

from dataclasses import asdict

import dagster as dg
import pandas as pd
from pydantic import Field

from assets.checks import empty_table, table_check_specs, table_checks
from assets.partitions import as_batch, for_each_recording, per_recording
from skillbank.learning.preprocess import PreprocessConfig, PreprocessError, preprocess

_D = PreprocessConfig()
COLUMNS = ("recording_id", "t", "x", "y", "z")


class PreprocessParams(dg.Config):
    """Preprocessing parameters (the thesis' values by default)."""

    idle_speed_fraction: float = Field(_D.idle_speed_fraction, description="idle while slower than this fraction of the peak speed")
    idle_smoothing_s: float = Field(_D.idle_smoothing_s, description="speed smoothed over this window, s")
    min_motion_s: float = Field(_D.min_motion_s, description="motion must last this long to count, s")
    target_rate_hz: float = Field(_D.target_rate_hz, description="rate after downsampling, Hz (x10 at 1 kHz)")
    min_samples: int = Field(_D.min_samples, description="fewer samples than this after preprocessing is refused")
    max_duration_s: float = Field(_D.max_duration_s, description="a demonstration longer than this is refused, s (bounds memory)")

    def to_config(self) -> PreprocessConfig:
        return PreprocessConfig(**self.model_dump())


@dg.asset(**per_recording, group_name="preprocess", kinds={"parquet"}, check_specs=table_check_specs("preprocessed", COLUMNS))
def preprocessed(context: dg.AssetExecutionContext, config: PreprocessParams, trajectories):
    """TCP position trimmed of the rest at both ends and resampled at ``target_rate_hz``
    (100 Hz by default) from the stamps (t on the trajectory's clock: the first row is the
    first moving sample). Each recording's metadata keeps the settings (``preprocess``): the
    classifier records those of its templates, and classifies with them."""
    settings = config.to_config()
    used = dg.MetadataValue.json(asdict(settings))

    def run(key: str):
        table = as_batch(context, trajectories)[key]
        if len(table) == 0:
            raise PreprocessError("no trajectory")
        t, series = preprocess(table["t"].to_numpy(), table[["x", "y", "z"]].to_numpy(), settings)
        out = pd.DataFrame({"recording_id": key, "t": t, "x": series[:, 0], "y": series[:, 1], "z": series[:, 2]})
        kept = float(t[-1] - t[0]) / max(float(table["t"].iloc[-1]), 1e-9)
        return out, {"samples": len(out), "duration_s": float(t[-1] - t[0]), "kept_fraction": round(kept, 3), "dagster/row_count": len(out),
                     "preprocess": used}

    out, errors = for_each_recording(context, run, lambda key, problem: empty_table(COLUMNS))
    yield dg.Output(out)
    yield from table_checks(as_batch(context, out), COLUMNS, errors)
