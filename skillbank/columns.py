"""What a table's columns mean, written once beside the code that makes the table, and
carried by the table itself: every Parquet file of the lake holds, in its key-value
metadata under ``skillbank.table``, who made it and each column's type, unit and meaning, so a
file copied out of the lake still explains itself.

A table's columns are a dict ``{name: meaning}``; a meaning is a plain string, or a
:class:`Column` when the values have a unit (SI, as ROS writes them: s, m, rad, rad/s, N,
N m, Hz, ns)."""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import dataclass
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

import skillbank

METADATA_KEY = b"skillbank.table"  # not "skillbank": that key marks an imported recording
TABLE_SCHEMA = "skillbank.table/1"
PRODUCER = f"skillbank {skillbank.__version__}"


@dataclass(frozen=True)
class Column:
    description: str
    unit: str = ""


Columns = dict[str, "str | Column"]


def column(meaning: str | Column) -> Column:
    return meaning if isinstance(meaning, Column) else Column(meaning)


def type_name(arrow_type: pa.DataType) -> str:
    """An Arrow type as an analyst reads it: ``string`` for Arrow's large_string, lists of their items."""
    if pa.types.is_large_string(arrow_type) or pa.types.is_string(arrow_type):
        return "string"
    if pa.types.is_list(arrow_type) or pa.types.is_large_list(arrow_type):
        return f"list<{type_name(arrow_type.value_type)}>"
    return str(arrow_type)


def frame(rows: list[dict], columns: Columns) -> pd.DataFrame:
    """``rows`` as a table of exactly the documented ``columns``, in their order (also when
    there are no rows); a row with a column nobody documented is a mistake, said here."""
    for row in rows:
        if undocumented := set(row) - set(columns):
            raise ValueError(f"columns {sorted(undocumented)} are not documented (add them to the table's columns)")
    return pd.DataFrame(rows, columns=list(columns))


def describe_columns(schema: pa.Schema, columns: Columns) -> dict[str, dict[str, str]]:
    """Each column of ``schema`` with its type, and its unit and meaning when ``columns``
    documents it (an imported table's extra channels are not known in advance)."""
    out = {}
    for field in schema:
        doc = column(columns.get(field.name, ""))
        out[field.name] = {"type": type_name(field.type), "unit": doc.unit, "description": doc.description}
    return out


def parquet_bytes(data: pd.DataFrame, columns: Columns, **about: Any) -> bytes:
    """``data`` as zstd Parquet carrying its own description: the producer, ``about`` (the
    table's name, partition, model version...) and every column's type, unit and meaning.
    Nothing of the moment it is written (no run id, no clock): the same table gives the same bytes."""
    table = pa.Table.from_pandas(data, preserve_index=False)
    described = {
        "schema": TABLE_SCHEMA,
        "producer": PRODUCER,
        **{k: v for k, v in about.items() if v not in (None, "")},
        "columns": describe_columns(table.schema, columns),
    }
    table = table.replace_schema_metadata(
        {**(table.schema.metadata or {}), METADATA_KEY: json.dumps(described).encode()}
    )
    buffer = io.BytesIO()
    pq.write_table(table, buffer, compression="zstd")
    return buffer.getvalue()


def content_version(data: pd.DataFrame) -> str:
    """A table's version by what it holds (SHA-256 of its Arrow stream, first 16 hex): equal
    tables, equal versions, however and whenever they were made. What a Dagster data version
    needs so that a rebuilt table that came out the same does not count as a change."""
    table = pa.Table.from_pandas(data, preserve_index=False)
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    return hashlib.sha256(sink.getvalue().to_pybytes()).hexdigest()[:16]


def table_description(source) -> dict[str, Any]:
    """What a skillbank table says about itself (``{}`` for Parquet made elsewhere); ``source``
    is a path or an open binary file."""
    raw = (pq.read_schema(source).metadata or {}).get(METADATA_KEY)
    return json.loads(raw) if raw else {}


def column_table(columns: Columns) -> str:
    """The columns as the docs show them (Markdown: a meaning's ``<plan>`` is text, not a tag)."""
    lines = ["| column | unit | meaning |", "|---|---|---|"]
    for name, meaning in columns.items():
        doc = column(meaning)
        text = doc.description.replace("<", "&lt;").replace(">", "&gt;").replace("|", "\\|")
        lines.append(f"| `{name}` | {doc.unit or '-'} | {text} |")
    return "\n".join(lines)
