"""Parquet in the lake: ``<lake>/<asset>/<recording>.parquet`` per partition,
``<lake>/<asset>.parquet`` otherwise, the layout skillbank.lake writes down for its readers
(tests/test_lake_layout.py checks these paths are its table_path); the lake is a local
folder (written atomically) or object storage (``SKILLBANK_LAKE=s3://bucket/lake``,
whole-object puts)."""

from __future__ import annotations

import io

import dagster as dg
import pandas as pd
from upath import UPath

from skillbank.home import Home
from skillbank.io import read_table, write_lake_bytes


class LakeParquetIOManager(dg.UPathIOManager):
    extension = ".parquet"

    def handle_output(self, context: dg.OutputContext, obj) -> None:
        # A batch of recordings (single-run backfill) hands over {partition: table}; the
        # base class stores only one partition per output.
        if context.has_asset_partitions and len(context.asset_partition_keys) > 1:
            folder = self._base_path / self.get_asset_relative_path(context)
            for key in context.asset_partition_keys:
                self.dump_to_path(
                    context, obj[key], self._with_extension(self.get_path_for_partition(context, folder, key))
                )
            return
        super().handle_output(context, obj)

    def dump_to_path(self, context: dg.OutputContext, obj: pd.DataFrame, path: UPath) -> None:
        buffer = io.BytesIO()
        obj.to_parquet(buffer, index=False, compression="zstd")
        write_lake_bytes(path, buffer.getvalue())  # readers see the old table or the new one

    def load_from_path(self, context: dg.InputContext, path: UPath) -> pd.DataFrame:
        return read_table(path)


class LakeIOManager(dg.ConfigurableIOManagerFactory):
    """The lake of the home (SKILLBANK_LAKE, else lake/ under SKILLBANK_HOME), or ``base_path`` when given."""

    base_path: str = ""

    def create_io_manager(self, context) -> LakeParquetIOManager:
        return LakeParquetIOManager(base_path=UPath(self.base_path) if self.base_path else Home.from_env().lake)
