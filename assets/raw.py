"""Raw recordings: one catalogue row per MCAP file, and the catalogue of all of them."""

import dagster as dg
import pandas as pd

from assets.automation import after_upstream, can_be_made
from assets.partitions import all_partitions, for_each_recording, per_recording
from assets.resources import SkillbankHome
from assets.schema import column_schema, content_output
from skillbank.errors import SkillbankError
from skillbank.names import as_text
from skillbank.recordings.catalog import CATALOGUE_COLUMNS, describe

_PREVIEW = ["recording_id", "kind", "label", "demonstrator", "role", "duration_s", "n_messages", "truncated"]


@dg.asset(**per_recording, group_name="ingest", kinds={"mcap", "parquet"}, metadata=column_schema(CATALOGUE_COLUMNS))
def raw_recording(context: dg.AssetExecutionContext, home: SkillbankHome):
    """What one recording file is: hash, size, duration, topics, message counts, and the
    ground truth of a simulated session (one row)."""
    registry = home.registry()
    found = registry.recordings()
    sha_of = {e["key"]: e["sha256"] for e in registry.load().values()}

    def unreadable(key: str, problem: str) -> pd.DataFrame:
        r = {c: None for c in CATALOGUE_COLUMNS} | {
            "recording_id": key,
            "truncated": True,
            "n_messages": 0,
            "duration_s": 0.0,
            "error": problem,
            "path": as_text(home.get().relative(found[key]) if key in found else ""),
        }
        return pd.DataFrame([r])

    def row(key: str):
        path = found.get(key)
        if path is None or not path.exists():
            raise SkillbankError(f"file {as_text(str(path or '(not registered)'))} is gone")
        r = describe(key, path, sha_of.get(key), home.get().relative(path))
        return pd.DataFrame([r]), {
            "file": dg.MetadataValue.path(r["path"]),  # relative to the home, as in the catalogue
            "original_name": r["file_name"],
            "sha256": r["sha256"],
            "duration_s": float(r["duration_s"]),
            "kind": r["kind"],
            "label": r["label"],
            "demonstrator": r["demonstrator"],
            "truncated": bool(r["truncated"]),
            "error": r["error"],
        }

    out, _ = for_each_recording(context, row, unreadable)
    return out


@dg.asset(
    ins={"raw_recording": dg.AssetIn(metadata={"allow_missing_partitions": True})},
    group_name="ingest",
    kinds={"parquet"},
    metadata=column_schema(CATALOGUE_COLUMNS),
    automation_condition=after_upstream,
)
def raw_recordings(context: dg.AssetExecutionContext, raw_recording):
    """The catalogue of every registered recording, one row each (columns in the README);
    its data version is its content."""
    rows = [df for _, df in sorted(all_partitions(context, "raw_recording", raw_recording).items())]
    table = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=list(CATALOGUE_COLUMNS))
    metadata = {
        "dagster/row_count": len(table),
        "total_duration_s": float(table["duration_s"].sum()) if len(table) else 0.0,
        "truncated": int(table["truncated"].sum()) if len(table) else 0,
        "preview": dg.MetadataValue.md(table[_PREVIEW].head(30).to_markdown(index=False)),
    }
    return content_output(table, metadata)


@dg.asset(
    group_name="ingest",
    kinds={"parquet"},
    metadata=column_schema(CATALOGUE_COLUMNS),
    automation_condition=after_upstream | can_be_made,  # made on a home of an earlier version too
)
def evaluation_recordings(raw_recordings: pd.DataFrame):
    """The catalogue's recordings whose skills are known (a plan's simulated sessions: the
    reports score against their ground truth). Its data version is its content: a lab's new
    recording leaves it, and so the reports, as they are."""
    table = raw_recordings[raw_recordings["plan"].fillna("") != ""].reset_index(drop=True)
    metadata = {"dagster/row_count": len(table), "plans": dg.MetadataValue.json(sorted(set(table["plan"])))}
    return content_output(table, metadata)
