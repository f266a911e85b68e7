"""The skill library: labelled templates at one length, with the library's invariance.

Which invariance a library uses is a property of the library, not a constant:
``"centre"`` (the default) subtracts the mean and divides by the RMS distance from it, so
where on the table a skill is drawn and how big do not matter but its direction does
(turning a key); ``"svd"`` is also rotation invariant (stirring); ``"none"`` keeps
absolute positions. (A person draws the same skill bigger or smaller; the task program
keeps the size as a parameter of the step.) Every template is resampled, cubic, to the
library's length (never padded); by default the length of its longest template.

A library's channels are positions x, y, z by default; a library of sensor channels
(``channels``, e.g. accelerometer and gyroscope of an import that said its channels are
not positions) uses ``SENSOR_ALIGNMENT``. The table records its channels (column
``channels``), so the training set and the classifier read the table's own.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from skillbank.columns import Column, Columns
from skillbank.learning.preprocess import align_svd, resample
from skillbank.names import skill_name_problem
from skillbank.parameters import setting

CHANNELS = ("x", "y", "z")  # the default: TCP position, m, base frame
ALIGNMENTS = ("none", "centre", "svd")
# Sensor channels are kept as recorded. Centring and unit size are position invariances
# (where on the table, how big); a sensor's offset and amplitude are its signal: gravity's
# direction tells the wrist's posture, the amplitude tells standing from running. And one
# RMS factor across channels of other units (m/s^2, rad/s) would mix them.
SENSOR_ALIGNMENT = "none"
# A template is one skill, seconds long; every series of the library is resampled to the
# longest template, so one template minutes long (a recording in ms read as s, a whole
# session labelled as a skill) would make every series of the training set that long.
MAX_TEMPLATE_S = 120.0
LIBRARY_COLUMNS: Columns = {
    "template_id": "the recording (or confirmed segment) the template comes from",
    "skill": "its skill",
    "source": "simulated:<plan>/<demonstrator>, imported:<file>, or review:<reviewer> for a confirmed segment",
    "version": "hash of the source's SHA-256 and the library settings",
    "length": "the library's series length, samples",
    "alignment": "the library's invariance: none, centre or svd",
    "channels": "the channels the series are made of, comma-separated (x,y,z by default)",
    "duration_s": Column("the preprocessed demonstration's duration", "s"),
    **{axis: "list of length floats: the series of the channel, cubic-resampled, never padded" for axis in CHANNELS},
}


@dataclass(frozen=True)
class LibraryConfig:
    series_length: int = setting(0, "samples per series; 0: the longest template's length")
    alignment: str = setting(
        "centre",
        f"one of {ALIGNMENTS}: 'none' as recorded; 'centre': where it is drawn and "
        "its size do not matter; 'svd': nor its rotation",
    )
    channels: tuple[str, ...] = setting(CHANNELS, "the preprocessed tables' columns a series is made of")

    def __post_init__(self):
        if self.alignment not in ALIGNMENTS:
            raise ValueError(f"alignment must be one of {ALIGNMENTS}, not {self.alignment!r}")
        if self.series_length < 0:
            raise ValueError("series_length must be >= 0")
        object.__setattr__(
            self, "channels", tuple(self.channels)
        )  # a list given: still hashable, still a tuple in asdict
        if (
            not self.channels
            or len(set(self.channels)) < len(self.channels)
            or any("," in c or not c for c in self.channels)
        ):
            raise ValueError(f"channels must be distinct non-empty names without commas, not {self.channels!r}")


# Part of every template's version: a change of what a library series is makes new models.
SERIES_FORMAT = 2  # 2: "centre" and "svd" are size invariant too


def unit_size(series: np.ndarray) -> np.ndarray:
    """A centred series divided by its RMS distance from the centre (one factor for every
    channel, so the shape's proportions stay)."""
    radius = float(np.sqrt(np.mean(np.sum(series**2, axis=1))))
    return series / radius if radius > 0 else series


def to_library_series(table: pd.DataFrame, length: int, alignment: str, channels=CHANNELS) -> np.ndarray:
    """A preprocessed demonstration (its ``channels`` columns) as a library series (length, channels)."""
    return aligned(resample(table[list(channels)].to_numpy(dtype=float), length), alignment)


def aligned(series: np.ndarray, alignment: str) -> np.ndarray:
    """A series at the library's length in the library's invariance."""
    if alignment == "svd":
        return unit_size(align_svd(series))
    return unit_size(series - series.mean(axis=0)) if alignment == "centre" else series


def pieces_as_library_series(series: np.ndarray, spans, length: int, alignment: str) -> list[np.ndarray]:
    """``to_library_series`` of every piece series[a:b] of one demonstration (its channels'
    columns): pieces of one length share their spline's knots, so each length is one cubic
    spline over all its pieces (the same values; segmentation asks for hundreds of pieces)."""
    from scipy.interpolate import CubicSpline

    series = np.asarray(series, dtype=float)
    out: dict[int, np.ndarray] = {}
    by_length: dict[int, list[int]] = {}
    for i, (a, b) in enumerate(spans):
        by_length.setdefault(int(b - a), []).append(i)
    grid = np.linspace(0.0, 1.0, length)
    for n, which in by_length.items():
        pieces = np.stack([series[spans[i][0] : spans[i][1]] for i in which], axis=1)  # (n, pieces, channels)
        resampled = CubicSpline(np.linspace(0.0, 1.0, n), pieces, axis=0)(grid)
        for j, i in enumerate(which):
            out[i] = aligned(resampled[:, j], alignment)
    return [out[i] for i in range(len(spans))]


def template_piece(table: pd.DataFrame, template: dict) -> pd.DataFrame:
    """The part of a preprocessed table a template is: all of it, or [start_s, end_s] of a
    segment a person declared a skill."""
    if template.get("start_s") is None:
        return table
    return table[(table["t"] >= template["start_s"]) & (table["t"] <= template["end_s"])]


def refused_templates(templates: list[dict], preprocessed: dict[str, pd.DataFrame]) -> dict[str, str]:
    """{template id: why it cannot enter the library} of the templates whose name is no skill
    name or that are longer than a skill (a template without data is left out, not refused:
    the preprocessed asset says why)."""
    refused = {}
    for t in templates:
        template_id = t.get("template_id", t["recording_id"])
        problem = skill_name_problem(t["label"])
        if problem is None and t["recording_id"] in preprocessed:
            piece = template_piece(preprocessed[t["recording_id"]], t)
            duration = float(piece["t"].iloc[-1] - piece["t"].iloc[0]) if len(piece) >= 2 else 0.0
            if duration > MAX_TEMPLATE_S:
                problem = f"{duration:.6g} s long: a template is one skill, at most {MAX_TEMPLATE_S:g} s"
        if problem:
            refused[template_id] = problem
    return refused


def build_library(templates: list[dict], preprocessed: dict[str, pd.DataFrame], config: LibraryConfig) -> pd.DataFrame:
    """One row per template. ``templates``: catalogue rows (recording_id, label, source,
    sha256) of the recordings that are templates, or of segments (with template_id,
    start_s, end_s); ``preprocessed``: their tables. Refused templates (refused_templates)
    are left out."""
    refused = refused_templates(templates, preprocessed)
    templates = [t for t in templates if t.get("template_id", t["recording_id"]) not in refused]
    pieces = {
        t.get("template_id", t["recording_id"]): template_piece(preprocessed[t["recording_id"]], t)
        for t in templates
        if t["recording_id"] in preprocessed
    }
    usable = [t for t in templates if len(pieces.get(t.get("template_id", t["recording_id"]), ())) >= 2]
    if not usable:
        return pd.DataFrame(
            columns=[
                "template_id",
                "skill",
                "source",
                "version",
                "length",
                "alignment",
                "channels",
                "duration_s",
                *config.channels,
            ]
        )
    length = config.series_length or max(len(pieces[t.get("template_id", t["recording_id"])]) for t in usable)
    rows = []
    for t in sorted(usable, key=lambda r: (r["label"], r.get("template_id", r["recording_id"]))):
        template_id = t.get("template_id", t["recording_id"])
        table = pieces[template_id]
        series = to_library_series(table, length, config.alignment, config.channels)
        version = hashlib.sha256(json.dumps([t["sha256"], asdict(config), length, SERIES_FORMAT]).encode()).hexdigest()[
            :12
        ]
        rows.append(
            {
                "template_id": template_id,
                "skill": t["label"],
                "source": t["source"],
                "version": version,
                "length": length,
                "alignment": config.alignment,
                "channels": ",".join(config.channels),
                "duration_s": float(table["t"].iloc[-1] - table["t"].iloc[0]),
                **{c: series[:, i] for i, c in enumerate(config.channels)},
            }
        )
    return pd.DataFrame(rows)


def channels_of(table: pd.DataFrame) -> tuple[str, ...]:
    """The channels of a library or training-set table: its ``channels`` column, or x, y, z
    for a table made before libraries recorded them."""
    if "channels" in table.columns and len(table):
        return tuple(str(table["channels"].iloc[0]).split(","))
    return CHANNELS


def series_of(table: pd.DataFrame) -> np.ndarray:
    """(n_rows, length, channels) array of the series of a library or training-set table."""
    channels = channels_of(table)
    return np.stack([np.column_stack([row[c] for c in channels]) for _, row in table.iterrows()])
