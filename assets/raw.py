"""Raw recordings: one catalogue row per MCAP file, and the catalogue of all of them."""


import dagster as dg
import pandas as pd

from assets.partitions import for_each_recording, per_recording
from assets.resources import SkillbankHome
from skillbank.recordings.catalog import CATALOGUE_COLUMNS, describe

_PREVIEW = ["recording_id", "kind", "label", "demonstrator", "role", "duration_s", "n_messages", "truncated"]


@dg.asset(**per_recording, group_name="ingest", kinds={"mcap", "parquet"})
def raw_recording(context: dg.AssetExecutionContext, home: SkillbankHome):
    """What one recording file is: hash, size, duration, topics, message counts, and the
    ground truth of a simulated session (one row)."""
    found = home.recordings()

    def row(key: str) -> pd.DataFrame:
        path = found.get(key)
        if path is None:
            raise dg.Failure(f"recording {key!r}: no such file under {home.get().raw} or {home.get().inbox}")
        return pd.DataFrame([describe(key, path)])

    out = for_each_recording(context, row)
    if isinstance(out, pd.DataFrame):
        r = out.iloc[0]
        context.add_output_metadata(
            {
                "path": dg.MetadataValue.path(r["path"]),
                "sha256": r["sha256"],
                "duration_s": float(r["duration_s"]),
                "label": r["label"],
                "truncated": bool(r["truncated"]),
            }
        )
    else:
        context.add_output_metadata({"recordings": len(out)})
    return out


@dg.asset(
    ins={"raw_recording": dg.AssetIn(metadata={"allow_missing_partitions": True})},
    group_name="ingest",
    kinds={"parquet"},
    automation_condition=dg.AutomationCondition.any_deps_updated().since_last_handled()
    & ~dg.AutomationCondition.in_progress(),
)
def raw_recordings(context: dg.AssetExecutionContext, raw_recording: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The catalogue of every registered recording, one row each (columns in the README)."""
    rows = [df for _, df in sorted(raw_recording.items())]
    table = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=list(CATALOGUE_COLUMNS))
    context.add_output_metadata(
        {
            "dagster/row_count": len(table),
            "total_duration_s": float(table["duration_s"].sum()) if len(table) else 0.0,
            "truncated": int(table["truncated"].sum()) if len(table) else 0,
            "preview": dg.MetadataValue.md(table[_PREVIEW].head(30).to_markdown(index=False)),
            "dagster/column_schema": dg.TableSchema(
                columns=[dg.TableColumn(name, description=doc) for name, doc in CATALOGUE_COLUMNS.items()]
            ),
        }
    )
    return table
