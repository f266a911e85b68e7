"""skillbank.lake and the pipeline agree: every table it names is an asset, partitioned per
recording exactly when it says so, and the IO manager writes where it says."""

import subprocess
import sys

import dagster as dg
import pandas as pd
from upath import UPath

from skillbank import lake
from skillbank.columns import table_description
from skillbank.home import REPO_ROOT

# the constants that name a table (REPORTS is a folder, PER_RECORDING a set of names)
TABLES = {
    name: value for name, value in vars(lake).items() if name.isupper() and isinstance(value, str) and name != "REPORTS"
}


def test_every_table_named_by_the_lake_is_an_asset_partitioned_as_it_says():
    from pipelines.definitions import defs

    graph = defs.resolve_asset_graph()
    keys = {k.to_user_string(): k for k in graph.get_all_asset_keys()}
    assert TABLES, "no table constants found"
    for name, table in TABLES.items():
        assert table in keys, f"lake.{name} = {table!r} is no asset (renamed? update skillbank/lake.py)"
        assert graph.get(keys[table]).is_partitioned == (table in lake.PER_RECORDING), table
    assert lake.PER_RECORDING <= set(TABLES.values())
    reports = [k for k in keys.values() if k.path[0] == lake.REPORTS]
    assert reports and all(len(k.path) == 2 for k in reports)  # reports/<report>: one folder of tables


def test_paths_per_recording_and_of_one_table(tmp_path):
    assert lake.table_path(tmp_path, lake.PREPROCESSED, "rec-1.v2") == tmp_path / "preprocessed" / "rec-1.v2.parquet"
    assert lake.table_path(tmp_path, lake.HEADLINE) == tmp_path / "reports" / "headline.parquet"
    assert lake.figure_path(tmp_path, lake.SEGMENT_PREDICTIONS, "r") == tmp_path / "segment_predictions" / "r.png"
    assert lake.figure_path(tmp_path, lake.TRAINING_SET) == tmp_path / "training_set.png"
    assert lake.table_folder(tmp_path, lake.REPORTS) == tmp_path / "reports"
    object_store = UPath("memory://bucket/lake")
    assert str(lake.table_path(object_store, lake.HEADLINE, None)) == "memory://bucket/lake/reports/headline.parquet"
    assert str(lake.table_path(object_store, lake.TRAJECTORIES, "r")) == "memory://bucket/lake/trajectories/r.parquet"


def test_recording_tables_are_the_per_recording_files_sorted(tmp_path):
    folder = lake.table_folder(tmp_path, lake.SEGMENT_PROPOSALS)
    folder.mkdir()
    for name in ("b.parquet", "a.parquet", "a.png"):
        (folder / name).write_bytes(b"")
    assert lake.recording_tables(tmp_path, lake.SEGMENT_PROPOSALS) == [folder / "a.parquet", folder / "b.parquet"]
    assert lake.recording_tables(tmp_path, lake.PREPROCESSED) == []


def test_the_io_manager_writes_where_the_lake_says(tmp_path):
    from pipelines.io_managers import LakeParquetIOManager

    manager, table = LakeParquetIOManager(base_path=UPath(tmp_path)), pd.DataFrame({"a": [1]})
    recordings = dg.StaticPartitionsDefinition(["rec-1", "rec-2.v2"])
    with dg.build_output_context(asset_key=dg.AssetKey.from_user_string(lake.HEADLINE)) as context:
        manager.handle_output(context, table)
    with dg.build_output_context(
        asset_key=dg.AssetKey(lake.PREPROCESSED), partition_key="rec-1", asset_partitions_def=recordings
    ) as context:
        manager.handle_output(context, table)
    # a batch of recordings (single-run backfill): the IO manager's own loop
    with dg.build_output_context(
        asset_key=dg.AssetKey(lake.SEGMENT_PREDICTIONS),
        asset_partitions_def=recordings,
        asset_partition_key_range=dg.PartitionKeyRange("rec-1", "rec-2.v2"),
    ) as context:
        manager.handle_output(context, {"rec-1": table, "rec-2.v2": table})
    expected = {
        lake.table_path(tmp_path, lake.HEADLINE),
        lake.table_path(tmp_path, lake.PREPROCESSED, "rec-1"),
        lake.table_path(tmp_path, lake.SEGMENT_PREDICTIONS, "rec-1"),
        lake.table_path(tmp_path, lake.SEGMENT_PREDICTIONS, "rec-2.v2"),
    }
    assert {p for p in tmp_path.rglob("*") if p.is_file()} == expected
    # each file says what it is, also a batch's
    described = table_description(lake.table_path(tmp_path, lake.SEGMENT_PREDICTIONS, "rec-2.v2"))
    assert described["table"] == lake.SEGMENT_PREDICTIONS and described["partition"] == "rec-2.v2"
    assert described["columns"] == {"a": {"type": "int64", "unit": "", "description": ""}}


def test_the_layout_needs_no_dagster():
    code = "import sys, skillbank.lake; assert not [m for m in sys.modules if m.split('.')[0] == 'dagster']"
    subprocess.run([sys.executable, "-c", code], cwd=REPO_ROOT, check=True)
