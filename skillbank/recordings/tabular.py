"""Demonstrations that never were MCAP: the tabular format, validated and imported.

Input: Parquet or CSV, one row per sample, columns ``demo_id`` (string), ``skill``
(string, empty when unknown), ``t`` (s), ``x``, ``y`` and optionally ``z`` (m, base
frame); other numeric columns are extra channels. Sampled at 10 Hz to 10 kHz. Time in another unit
is converted by ``time_unit`` (ms, us, ns, or ``timestamp`` for date-times and durations),
millimetres by ``position_unit="mm"``; without them, time or positions that no
demonstration of an FR3 can have are refused with the likely unit.

Sensor channels. An import may say that its channels are not positions
(``sensor_channels``: accelerations, angular rates, forces, ...): then the named columns
are the demonstration's channels, x and y are not required, positions' units are not
checked (time is), and the recording says so in its metadata (``channels``,
``channel_kind: sensor``, and ``preprocess``: the settings it is preprocessed with,
``SENSOR_PREPROCESS``). ``recording_channels`` and
``recorded_preprocess`` read them back; a recording without them holds positions.

Each valid demonstration becomes a recording of its own in ``raw/imported/``, written
atomically (columns t, x, y, z and the extras; what is known of it in the Parquet metadata
under ``skillbank``). A bad demonstration gets one error naming the file, the
demonstration and the problem; the others are imported. Any failure is one
demonstration's refusal: it leaves no file behind and never stops the others.

Names. A recording is ``<file stem>-<demo_id>.parquet`` when that is already a safe
registry key (letters, digits, ``_ . -``, no ``..``, at most 64 characters, so the registry
keeps it as the partition key). Otherwise, or when a file of that name holds other
content, it is the cleaned name cut to 48 characters plus ``-`` and the first 10 hex
digits of the SHA-256 of the recording's content (metadata and values). So names never
clash and nothing is ever replaced: the same demonstration imported again has the same
name and content and is reported as already imported; anything else gets another name.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from skillbank.io import atomic_write_bytes, sha256_of
from skillbank.learning.preprocess import PreprocessConfig
from skillbank.names import KEY_PATTERN, as_text, skill_name_problem

SCHEMA = "skillbank.tabular/1"
COMMON = ("demo_id", "skill", "t")  # every demonstration's columns
REQUIRED = (*COMMON, "x", "y")
POSITIONS = ("x", "y", "z")
SENSOR = "sensor"  # the channel_kind of an import whose channels are not positions
# How sensor channels are preprocessed: kept whole (rest is found by path speed, which only
# positions have) and never interpolated above their own rate.
SENSOR_PREPROCESS = {"trim_by_speed": False, "upsample": False}
MIN_SAMPLES = 10
ROLES = ("library", "demo")

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}  # seconds per unit
TIME_UNIT_NAMES = {"s": "seconds", "ms": "milliseconds", "us": "microseconds", "ns": "nanoseconds"}
TIMESTAMP = "timestamp"  # date-times or durations, counted in seconds from the file's first
POSITION_UNITS = {"m": 1.0, "mm": 1e-3}  # metres per unit

# A human demonstration is sampled between 10 Hz (a human arm moves at up to about 5 Hz:
# slower sampling loses the motion's shape) and 10 kHz (no arm or motion capture streams
# poses faster: the FR3's loop runs at 1 kHz). Milliseconds read as seconds fall below it
# even at 1 kHz. A guessed unit is the one whose rate lies nearest the usual 100 Hz to 1 kHz.
MIN_RATE_HZ, MAX_RATE_HZ = 10.0, 1e4
USUAL_RATE_HZ = 300.0
# Preprocessing refuses a demonstration longer than this (it sizes its grids by duration):
# refused here already, with the likely cause (a gap of months, or ns read as s).
MAX_DURATION_S = PreprocessConfig.max_duration_s
# The FR3 reaches 0.855 m: a path of it spans at most twice that and stays within reach of
# the base. 3 m leaves room for a tool and a base offset; millimetres give hundreds.
FR3_REACH_M = 0.855
MAX_EXTENT_M = 3.0

NAME_CHARS, HASH_CHARS = 48, 10  # 48 + "-" + 10 fits the registry's 64-character keys


@dataclass
class ImportResult:
    imported: list[dict] = field(default_factory=list)  # {file, demo_id, skill, path, samples}
    already: list[dict] = field(default_factory=list)  # {file, demo_id, path}: the same recording was there
    rejected: list[dict] = field(default_factory=list)  # {file, demo_id, reason}


def read_tabular_file(path: Path) -> pd.DataFrame:
    """A tabular demonstration file (CSV or Parquet) as it is, nothing checked yet."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        try:
            return pd.read_csv(path, dtype={"demo_id": str, "skill": str}, keep_default_na=False, na_values=[""])
        except UnicodeDecodeError as exc:
            raise ValueError(
                f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); save the CSV as UTF-8"
            ) from None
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
            return (
                f"column {name!r} has {int(bad.sum())} missing or non-finite values "
                f"(first at row {int(np.argmax(bad))})"
            )
    t = demo["t"].to_numpy(dtype=float)
    dt = np.diff(t)
    if (dt == 0).any():
        return f"duplicate time stamps (first at t = {t[1:][dt == 0][0]:g} s)"
    if (dt < 0).any():
        return f"time stamps not sorted (first decrease at t = {t[1:][dt < 0][0]:g} s)"
    return None


def _typed_times(column: pd.Series) -> pd.Series | None:
    """The column as date-times or durations when it holds them (a Parquet timestamp or
    duration, or ISO dates in a CSV), else None."""
    if pd.api.types.is_datetime64_any_dtype(column) or pd.api.types.is_timedelta64_dtype(column):
        return column
    if not (pd.api.types.is_object_dtype(column) or pd.api.types.is_string_dtype(column)):
        return None
    text = column.dropna()
    if text.empty or pd.to_numeric(text, errors="coerce").notna().any():
        return None  # numbers, or numbers among text: refused later as "not numbers"
    dates = pd.to_datetime(column, format="ISO8601", utc=True, errors="coerce")
    return dates if dates.notna().sum() == len(text) else None


def time_in_seconds(column: pd.Series, unit: str) -> tuple[pd.Series, str | None]:
    """The time column in seconds, or why the file's time cannot be taken. Date-times and
    durations are taken only when asked for (``timestamp``): they count from the file's
    first one; numbers are multiplied by their unit."""
    typed = _typed_times(column)
    if typed is not None:
        if unit != TIMESTAMP:
            kind = "ISO dates" if typed is not column else str(column.dtype)
            return (
                column,
                f"column t holds timestamps ({kind}), not seconds: give seconds, or pass --time-unit timestamp",
            )
        return (typed - typed.min()) / pd.Timedelta(seconds=1), None
    if unit == TIMESTAMP:
        return column, "column t holds numbers, not timestamps: pass --time-unit s, ms, us or ns"
    numbers = pd.to_numeric(column, errors="coerce")
    if unit == "s" or numbers.isna().sum() > column.isna().sum():
        return column, None  # as it is; text in it is refused per demonstration
    return numbers * TIME_UNITS[unit], None


def _hz(rate: float) -> str:
    for scale, name in ((1e6, "MHz"), (1e3, "kHz")):
        if rate >= scale:
            return f"{rate / scale:.3g} {name}"
    return f"{rate:.3g} Hz"


def units_problem(t: np.ndarray, xyz: np.ndarray | None, time_unit: str = "s", position_unit: str = "m") -> str | None:
    """Why time (s) or positions (m) cannot be those of an FR3 demonstration, with the
    likely unit, or None. Positions are judged without the outer 1 % of samples: a few
    glitches are dropped on their own by ingest. ``xyz`` None: no positions (sensor
    channels), time alone is judged."""
    step = float(np.median(np.diff(t)))
    if not MIN_RATE_HZ <= 1 / step <= MAX_RATE_HZ:
        given = "s" if time_unit == TIMESTAMP else time_unit
        raw = step / TIME_UNITS[given]  # the step as written in the file
        fits = (
            []
            if time_unit == TIMESTAMP
            else [  # date-times carry their unit: nothing to guess
                u for u in TIME_UNITS if MIN_RATE_HZ <= 1 / (raw * TIME_UNITS[u]) <= MAX_RATE_HZ
            ]
        )
        if not fits:
            return (
                f"t is sampled at {_hz(1 / step)} (median step {step:g} s), "
                f"outside {_hz(MIN_RATE_HZ)} to {_hz(MAX_RATE_HZ)}: give t in seconds"
            )
        best = min(fits, key=lambda u: abs(np.log(1 / (raw * TIME_UNITS[u]) / USUAL_RATE_HZ)))
        return (
            f"t looks like {TIME_UNIT_NAMES[best]} "
            f"(median step {raw:g} = {_hz(1 / (raw * TIME_UNITS[best]))} if {best}, "
            f"{_hz(1 / step)} if {given}): pass --time-unit {best}"
        )
    if t[-1] - t[0] > MAX_DURATION_S:
        return (
            f"t spans {t[-1] - t[0]:.3g} s, longer than a demonstration lasts (at most {MAX_DURATION_S:g} s): "
            "a gap in the time stamps, or time in another unit?"
        )
    if xyz is None:
        return None
    low, high = np.percentile(xyz, [1, 99], axis=0)
    span = float((high - low).max())
    farthest = float(np.percentile(np.linalg.norm(xyz, axis=1), 99))
    if max(span, farthest) > MAX_EXTENT_M:
        fix = (
            "positions in millimetres? pass --position-unit mm"
            if position_unit == "m" and max(span, farthest) / 1000 <= MAX_EXTENT_M
            else "check the unit, and that positions are in the base frame"
        )
        return (
            f"x, y, z span {span:.3g} m and lie up to {farthest:.3g} m from the base, far beyond the FR3's reach "
            f"({FR3_REACH_M:g} m): {fix}"
        )
    return None


def _clean(text: str) -> str:
    """Only the registry key's characters (letters, digits, _ . -), no '..'."""
    return re.sub(r"\.{2,}", "_", re.sub(r"[^A-Za-z0-9_.-]+", "_", text)).strip("_.-")


def _fingerprint(table: pd.DataFrame, meta: dict) -> str:
    """What a recording holds (metadata, columns, values), whatever bytes Parquet writes."""
    h = hashlib.sha256(json.dumps([meta, list(table.columns)], sort_keys=True).encode())
    h.update(np.ascontiguousarray(table.to_numpy(dtype=float)).tobytes())
    return h.hexdigest()


def _fingerprint_of(path: Path) -> str | None:
    try:
        return _fingerprint(pd.read_parquet(path), tabular_meta(path))
    except Exception:  # not a recording of ours: other content
        return None


def _place(folder: Path, file_stem: str, demo_id: str, table: pd.DataFrame, meta: dict) -> tuple[Path, bool]:
    """(path, written): the recording written under the first free name (see the module's
    docstring), or (path, False) where the same recording already is."""
    exact = f"{file_stem}-{demo_id}"
    readable = f"{_clean(file_stem) or 'table'}-{_clean(demo_id) or 'demo'}"
    fingerprint = _fingerprint(table, meta)
    names = [exact] if readable == exact and KEY_PATTERN.match(exact) else []
    names.append(f"{readable[:NAME_CHARS].rstrip('_.-')}-{fingerprint[:HASH_CHARS]}")
    for name in names:
        path = folder / f"{name}.parquet"
        try:
            return write_tabular_recording(path, table, meta, exclusive=True), True
        except FileExistsError:  # there already, or written by another import this moment
            pass
        if _fingerprint_of(path) == fingerprint:
            return path, False
    raise FileExistsError(f"{path.name} exists in {folder.name}/ with other content")


def _refusal(file: str, demo_id: str, reason: str) -> dict:
    return {"file": file, "demo_id": demo_id, "reason": as_text(reason)}  # a reason may quote a name that is not UTF-8


def _rows(file: Path, time_unit: str, required=REQUIRED) -> tuple[pd.DataFrame | None, str | None]:
    """The rows of a file that can be demonstrations (t in seconds, a demo_id each), or None
    when none can; and why rows were left out."""
    table = read_tabular_file(file)
    missing = [c for c in required if c not in table.columns]
    if missing:
        return None, f"missing columns: {', '.join(missing)}"
    if table.empty:
        return None, "no rows: no demonstration to import"
    t, problem = time_in_seconds(table["t"], time_unit)
    if problem:
        return None, problem
    table["t"] = t
    no_id = (table["demo_id"].fillna("").astype(str) == "").to_numpy()
    if no_id.any():
        return table[~no_id], f"{int(no_id.sum())} rows without a demo_id (first at row {int(np.argmax(no_id))})"
    return table, None


def sensor_channels_problem(names) -> str | None:
    """Why ``names`` cannot be the sensor channels of an import, or None."""
    names = list(names)
    if not names or any(not n for n in names):
        return "give one or more channel names, separated by commas"
    if len(set(names)) < len(names):
        return f"a channel named twice: {names}"
    if clash := [n for n in names if n in COMMON or "," in n]:
        return f"{clash[0]!r} cannot be a channel name ({', '.join(COMMON)} are every demonstration's columns)"
    return None


def import_tabular(
    files: list[Path],
    raw_dir: Path,
    role: str = "demo",
    time_unit: str = "s",
    position_unit: str = "m",
    sensor_channels: list[str] | None = None,
) -> ImportResult:
    """Import every valid demonstration of ``files`` into ``raw_dir/imported/``. With
    ``sensor_channels``, those columns are its channels and they are not positions (see the
    module's docstring)."""
    sensor = _checked_options(role, time_unit, position_unit, sensor_channels)
    result = ImportResult()
    for file in map(Path, files):
        _import_file(file, raw_dir / "imported", role, time_unit, position_unit, sensor, result)
    return result


def _checked_options(role: str, time_unit: str, position_unit: str, sensor_channels: list[str] | None) -> list[str]:
    """The sensor channels of an import (none: positions), once the options can go together;
    ValueError saying why when they cannot."""
    sensor = list(sensor_channels or [])
    if sensor_channels is not None and (problem := sensor_channels_problem(sensor)):
        raise ValueError(f"sensor channels: {problem}")
    if sensor and position_unit != "m":
        raise ValueError("position_unit is the unit of positions: sensor channels are imported as they are")
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}, not {role!r}")
    if time_unit not in (*TIME_UNITS, TIMESTAMP):
        raise ValueError(f"time_unit must be one of {(*TIME_UNITS, TIMESTAMP)}, not {time_unit!r}")
    if position_unit not in POSITION_UNITS:
        raise ValueError(f"position_unit must be one of {tuple(POSITION_UNITS)}, not {position_unit!r}")
    return sensor


def _import_file(
    file: Path,
    folder: Path,
    role: str,
    time_unit: str,
    position_unit: str,
    sensor: list[str],
    result: ImportResult,
) -> None:
    """Each demonstration of one file into ``folder``, what became of it added to ``result``:
    whatever goes wrong is the refusal of the file or of that demonstration only."""
    name = as_text(str(file))  # a name that is not UTF-8 still has to be printed and stored
    try:
        table, problem = _rows(file, time_unit, (*COMMON, *sensor) if sensor else REQUIRED)
        source_sha = sha256_of(file)
    except Exception as exc:
        table, problem = None, f"cannot be read: {exc}"
    if problem:
        result.rejected.append(_refusal(name, "", problem))
    if table is None:
        return
    position = [] if sensor else ["x", "y", "z"] if "z" in table.columns else ["x", "y"]
    extras = [c for c in table.columns if c not in (*COMMON, *sensor, *position)]
    for demo_id, demo in table.groupby(table["demo_id"].astype(str), sort=False):
        try:
            problem, done = _import_one(
                file, demo_id, demo, position, extras, role, position_unit, time_unit, source_sha, folder, sensor
            )
        except Exception as exc:  # whatever went wrong, it is this demonstration's refusal
            problem = f"could not be imported ({type(exc).__name__}: {exc})"
        if problem:
            result.rejected.append(_refusal(name, demo_id, problem))
        elif done["written"]:
            result.imported.append(
                {
                    "file": name,
                    "demo_id": demo_id,
                    "skill": done["skill"],
                    "path": done["path"],
                    "samples": done["samples"],
                }
            )
        else:
            result.already.append({"file": name, "demo_id": demo_id, "path": done["path"]})


def _import_one(
    file: Path,
    demo_id: str,
    demo: pd.DataFrame,
    position: list[str],
    extras: list[str],
    role: str,
    position_unit: str,
    time_unit: str,
    source_sha: str,
    folder: Path,
    sensor: list[str],
) -> tuple[str | None, dict]:
    """(why the demonstration is refused, or None; what was done with it). ``sensor``: the
    channels when they are not positions (``position`` is then empty)."""
    problem = demonstration_problem(demo, position + sensor + extras)
    if problem:
        return problem, {}
    labels = set(demo["skill"].fillna("").astype(str))
    if len(labels) > 1:
        return f"more than one skill label: {sorted(labels)}", {}
    skill = labels.pop()
    if skill and (problem := skill_name_problem(skill)):  # empty: the skill is unknown
        return f"skill {problem}", {}
    out = pd.DataFrame({c: demo[c].to_numpy(dtype=float) for c in ["t", *position, *sensor, *extras]})
    if not sensor:
        out[position] *= POSITION_UNITS[position_unit]
        if "z" not in out:
            out.insert(3, "z", 0.0)  # a planar demonstration lies in z = 0
    problem = units_problem(
        out["t"].to_numpy(), None if sensor else out[list(POSITIONS)].to_numpy(), time_unit, position_unit
    )
    if problem:
        return problem, {}
    out["t"] -= out["t"].iloc[0]
    meta = {
        "schema": SCHEMA,
        "demo_id": demo_id,
        "skill": skill,
        "role": role,
        "source_file": as_text(file.name),
        "source_sha256": source_sha,
        "position_dims": len(position),
        "extra_channels": extras,
    }
    if sensor:  # only then: a position recording's metadata (and so its name) is as it always was
        meta.update(channel_kind=SENSOR, channels=sensor, preprocess=SENSOR_PREPROCESS)
    path, written = _place(folder, file.stem, demo_id, out, meta)
    return None, {"written": written, "skill": skill, "path": as_text(str(path)), "samples": len(out)}


def write_tabular_recording(path: Path, table: pd.DataFrame, meta: dict, exclusive: bool = False) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    arrow = arrow.replace_schema_metadata({**(arrow.schema.metadata or {}), b"skillbank": json.dumps(meta).encode()})
    buffer = io.BytesIO()
    pq.write_table(arrow, buffer)
    return atomic_write_bytes(path, buffer.getvalue(), exclusive=exclusive)


def tabular_meta(path: Path) -> dict:
    import pyarrow.parquet as pq

    raw = (pq.read_schema(path).metadata or {}).get(b"skillbank")
    return json.loads(raw) if raw else {}


def recording_channels(meta: dict) -> tuple[str, ...]:
    """The channels of an imported recording (its metadata): x, y, z unless it said otherwise."""
    return tuple(meta.get("channels", POSITIONS))


def holds_positions(meta: dict) -> bool:
    return meta.get("channel_kind") != SENSOR


def recorded_preprocess(meta: dict, base: PreprocessConfig = PreprocessConfig()) -> PreprocessConfig:
    """``base`` with the settings an imported recording asked for (none for positions)."""
    return replace(base, **meta.get("preprocess", {}))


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
    wanted = ("t", *recording_channels(meta))
    missing = [c for c in wanted if c not in columns]
    if missing:
        return f"missing one of the columns {', '.join(wanted)} ({', '.join(missing)})"
    return None
