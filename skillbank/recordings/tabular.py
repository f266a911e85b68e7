"""Demonstrations that never were MCAP: the tabular format, validated and imported.

Input: Parquet or CSV, one row per sample, columns ``demo_id`` (string), ``skill``
(string, empty when unknown), ``t`` (s), ``x``, ``y`` and optionally ``z`` (m, base
frame); other numeric columns are extra channels. Any sampling rate.

Each valid demonstration becomes a recording of its own,
``raw/imported/<file>-<demo_id>.parquet`` (columns t, x, y, z and the extras; what is
known of it in the Parquet metadata under ``skillbank``). A bad demonstration gets one
error naming the file, the demonstration and the problem; the others are imported.
"""

from __future__ import annotations

import io
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from skillbank.io import atomic_write_bytes
from skillbank.recordings.registry import sha256_of

SCHEMA = "skillbank.tabular/1"
REQUIRED = ("demo_id", "skill", "t", "x", "y")
MIN_SAMPLES = 10
ROLES = ("library", "demo")


@dataclass
class ImportResult:
    imported: list[dict] = field(default_factory=list)  # {file, demo_id, skill, path, samples}
    rejected: list[dict] = field(default_factory=list)  # {file, demo_id, reason}


def read_table(path: Path) -> pd.DataFrame:
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return pd.read_csv(path, dtype={"demo_id": str, "skill": str}, keep_default_na=False, na_values=[""])
    if path.suffix.lower() == ".parquet":
        return pd.read_parquet(path)
    raise ValueError(f"unsupported file type {path.suffix!r} (Parquet or CSV)")


def _numeric(column: pd.Series) -> np.ndarray | None:
    values = pd.to_numeric(column, errors="coerce")
    if values.isna().any() and not column.isna().equals(values.isna()):
        return None  # text that is not a number
    return values.to_numpy(dtype=float)


def demonstration_problem(demo: pd.DataFrame, channels: list[str]) -> str | None:
    """Why a demonstration (its rows) cannot be used, or None."""
    if len(demo) < MIN_SAMPLES:
        return f"{len(demo)} samples, fewer than {MIN_SAMPLES}"
    for name in ["t", *channels]:
        values = _numeric(demo[name])
        if values is None:
            return f"column {name!r} has values that are not numbers"
        bad = ~np.isfinite(values)
        if bad.any():
            return f"column {name!r} has {int(bad.sum())} missing or non-finite values (first at row {int(np.argmax(bad))})"
    t = demo["t"].to_numpy(dtype=float)
    dt = np.diff(t)
    if (dt == 0).any():
        return f"duplicate time stamps (first at t = {t[1:][dt == 0][0]:g} s)"
    if (dt < 0).any():
        return f"time stamps not sorted (first decrease at t = {t[1:][dt < 0][0]:g} s)"
    return None


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_.-") or "demo"


def import_tabular(files: list[Path], raw_dir: Path, role: str = "demo") -> ImportResult:
    """Import every valid demonstration of ``files`` into ``raw_dir/imported/``."""
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}, not {role!r}")
    result = ImportResult()
    for file in map(Path, files):
        try:
            table = read_table(file)
        except Exception as exc:
            result.rejected.append({"file": str(file), "demo_id": "", "reason": f"cannot be read: {exc}"})
            continue
        missing = [c for c in REQUIRED if c not in table.columns]
        if missing:
            result.rejected.append({"file": str(file), "demo_id": "", "reason": f"missing columns: {', '.join(missing)}"})
            continue
        position = ["x", "y", "z"] if "z" in table.columns else ["x", "y"]
        extras = [c for c in table.columns if c not in (*REQUIRED, "z")]
        source_sha = sha256_of(file)
        for demo_id, demo in table.groupby(table["demo_id"].astype(str), sort=False):
            problem = demonstration_problem(demo, position + extras)
            if problem:
                result.rejected.append({"file": str(file), "demo_id": demo_id, "reason": problem})
                continue
            skill = str(demo["skill"].iloc[0]) if pd.notna(demo["skill"].iloc[0]) else ""
            labels = set(demo["skill"].fillna("").astype(str))
            if len(labels) > 1:
                result.rejected.append({"file": str(file), "demo_id": demo_id, "reason": f"more than one skill label: {sorted(labels)}"})
                continue
            out = pd.DataFrame({c: demo[c].to_numpy(dtype=float) for c in ["t", *position, *extras]})
            if "z" not in out:
                out.insert(3, "z", 0.0)  # a planar demonstration lies in z = 0
            out["t"] -= out["t"].iloc[0]
            meta = {
                "schema": SCHEMA, "demo_id": demo_id, "skill": skill, "role": role, "source_file": file.name,
                "source_sha256": source_sha, "position_dims": len(position), "extra_channels": extras,
            }
            path = raw_dir / "imported" / f"{_safe(file.stem)}-{_safe(demo_id)}.parquet"
            write_tabular_recording(path, out, meta)
            result.imported.append({"file": str(file), "demo_id": demo_id, "skill": skill, "path": str(path), "samples": len(out)})
    return result


def write_tabular_recording(path: Path, table: pd.DataFrame, meta: dict) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    arrow = arrow.replace_schema_metadata({**(arrow.schema.metadata or {}), b"skillbank": json.dumps(meta).encode()})
    buffer = io.BytesIO()
    pq.write_table(arrow, buffer)
    return atomic_write_bytes(path, buffer.getvalue())


def tabular_meta(path: Path) -> dict:
    import pyarrow.parquet as pq

    raw = (pq.read_schema(path).metadata or {}).get(b"skillbank")
    return json.loads(raw) if raw else {}


def check_tabular_recording(path: Path) -> str | None:
    """Why an imported recording cannot be used, or None."""
    import pyarrow.parquet as pq

    try:
        meta = tabular_meta(path)
        columns = set(pq.read_schema(path).names)
    except Exception as exc:
        return f"not a readable Parquet file ({type(exc).__name__}: {exc})"
    if meta.get("schema") != SCHEMA:
        return "Parquet without skillbank metadata: import it with `skillbank import` first"
    missing = [c for c in ("t", "x", "y", "z") if c not in columns]
    if missing:
        return f"missing one of the columns t, x, y, z ({', '.join(missing)})"
    return None
