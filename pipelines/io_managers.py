"""Parquet in the lake: ``<lake>/<asset>/<recording>.parquet`` per partition,
``<lake>/<asset>.parquet`` otherwise, the layout skillbank.lake writes down for its readers
(tests/test_lake_layout.py checks these paths are its table_path); the lake is a local
folder (written atomically) or object storage (``SKILLBANK_LAKE=s3://bucket/lake``,
whole-object puts). Every file carries its own description (skillbank.columns): the
producer, the table, partition and model version, and each column's type, unit and
meaning as its asset declares them (assets.schema); the materialisation shows the same
columns with their types."""

from __future__ import annotations

import dagster as dg
import pandas as pd
import pyarrow as pa
from upath import UPath

from assets.schema import SCHEMA_KEY, declared_columns, table_schema
from skillbank.columns import column, describe_columns, parquet_bytes
from skillbank.home import Home
from skillbank.io import is_local, read_table, write_lake_bytes


class LakeParquetIOManager(dg.UPathIOManager):
    extension = ".parquet"

    def __init__(self, base_path: UPath, home: Home | None = None):
        super().__init__(base_path=base_path)
        self.home = home or Home.from_env()  # paths in the metadata are shown relative to it

    def handle_output(self, context: dg.OutputContext, obj) -> None:
        # A batch of recordings (single-run backfill) hands over {partition: table}: the base
        # class would store only one partition per output, so this writes each one itself.
        paths: dict[str | None, UPath]
        if context.has_asset_partitions:
            paths = {key: path for key, path in self._get_paths_for_partitions(context).items()}
            tables = obj if len(paths) > 1 else {key: obj for key in paths}
        else:
            paths, tables = {None: self._get_path(context)}, {None: obj}
        for key, path in paths.items():
            self.write(context, tables[key], path, key)
        context.add_output_metadata(self.columns_and_path(context, tables, paths))

    def dump_to_path(self, context: dg.OutputContext, obj: pd.DataFrame, path: UPath) -> None:
        self.write(context, obj, path, context.partition_key if context.has_partition_key else None)  # not used here

    def write(self, context: dg.OutputContext, table: pd.DataFrame, path: UPath, partition: str | None) -> None:
        data = parquet_bytes(
            table,
            declared_columns(context.definition_metadata),
            table=context.asset_key.to_user_string(),
            partition=partition,
            code_version=context.version,
            model_version=_model_version(context, table),
        )
        write_lake_bytes(path, data)  # readers see the old table or the new one

    def columns_and_path(self, context: dg.OutputContext, tables: dict, paths: dict) -> dict:
        """The columns with their real types, and the file relative to the home (the base
        class would show the absolute path; a batch shows its folder)."""
        declared = declared_columns(context.definition_metadata)
        first = next(iter(tables.values()))
        described = describe_columns(pa.Schema.from_pandas(first, preserve_index=False), declared)
        columns = {name: (column(declared.get(name, "")), c["type"]) for name, c in described.items()}
        path = next(iter(paths.values())) if len(paths) == 1 else next(iter(paths.values())).parent
        shown = self.home.relative(path.path) if is_local(path) else str(path)
        return {SCHEMA_KEY: table_schema(columns), "path": dg.MetadataValue.path(shown)}

    def load_from_path(self, context: dg.InputContext, path: UPath) -> pd.DataFrame:
        return read_table(path)


def _model_version(context: dg.OutputContext, table: pd.DataFrame) -> str | None:
    """The model that made the table: its ``model_version`` column, or the asset's output metadata."""
    if "model_version" in table.columns:
        versions = table["model_version"].dropna().unique()
        if len(versions) == 1:
            return str(versions[0])
    value = (context.output_metadata or {}).get("model_version")
    return str(getattr(value, "value", value)) if value is not None else None


class LakeIOManager(dg.ConfigurableIOManagerFactory):
    """The lake of the home (SKILLBANK_LAKE, else lake/ under SKILLBANK_HOME), or ``base_path`` when given."""

    base_path: str = ""

    def create_io_manager(self, context) -> LakeParquetIOManager:
        home = Home.from_env()
        return LakeParquetIOManager(UPath(self.base_path) if self.base_path else home.lake, home)
