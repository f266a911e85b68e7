"""The documented columns of each lake table, declared on its asset: the UI's asset
catalogue shows them before anything is made, the IO manager (pipelines.io_managers) writes
them with the real types into each Parquet file and each materialisation, and the docs'
column tables are made from them (``<!-- skillbank columns: TABLE -->`` blocks). Library-wide
tables carry their content as their data version (``content_output``)."""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import dagster as dg
import pandas as pd

from skillbank.columns import Column, Columns, column, column_table, content_version

SCHEMA_KEY = "dagster/column_schema"
COLUMNS_BLOCK = "skillbank columns"  # <!-- skillbank columns: TABLE --> ... <!-- end --> in the docs


def column_schema(columns: Columns) -> dict[str, dg.TableSchema]:
    """An asset's (or an AssetOut's) metadata declaring its columns."""
    return {SCHEMA_KEY: table_schema({name: (column(doc), "") for name, doc in columns.items()})}


def table_schema(columns: Mapping[str, tuple[Column, str]]) -> dg.TableSchema:
    """``{name: (what it means, its type)}`` as Dagster shows it; the unit as a column tag."""
    return dg.TableSchema(
        columns=[
            dg.TableColumn(
                name, type=type_ or "?", description=doc.description, tags={"unit": doc.unit} if doc.unit else None
            )
            for name, (doc, type_) in columns.items()
        ]
    )


def declared_columns(metadata: Mapping) -> Columns:
    """The columns an asset declared (``column_schema``), back as a Columns dict."""
    schema = metadata.get(SCHEMA_KEY)
    if not isinstance(schema, dg.TableSchema):
        return {}
    return {c.name: Column(c.description or "", (c.tags or {}).get("unit", "")) for c in schema.columns}


def lake_tables() -> dict[str, Columns]:
    """Every lake table with the columns its asset declares, by table name (the asset key as
    the lake writes it: ``reports/headline``)."""
    from assets import annotations, ingest, library, preprocess, raw, reports, segmentation

    tables: dict[str, Columns] = {}
    for module in (raw, ingest, preprocess, library, segmentation, annotations, reports):
        for definition in vars(module).values():
            if isinstance(definition, dg.AssetSpec):  # a table made outside the pipeline (a benchmark's report)
                specs = [definition]
            elif isinstance(definition, dg.AssetsDefinition):
                specs = list(definition.specs)
            else:
                continue
            for spec in specs:
                if SCHEMA_KEY in spec.metadata:
                    tables[spec.key.to_user_string()] = declared_columns(spec.metadata)
    return tables


def column_blocks() -> dict[str, str]:
    """Each ``<!-- skillbank columns: TABLE -->`` block's text."""
    return {name: column_table(columns) for name, columns in lake_tables().items()}


def content_output(table: pd.DataFrame, metadata: dict | None = None) -> dg.Output:
    """``table`` as an output whose data version is what it holds (``content_version``): a
    table rebuilt the same is no change for what is downstream (assets/automation.py)."""
    with warnings.catch_warnings():  # Output's data_version is beta in 1.13; what we rely on is tested
        warnings.simplefilter("ignore", dg.BetaWarning)
        return dg.Output(table, metadata=metadata, data_version=dg.DataVersion(content_version(table)))
