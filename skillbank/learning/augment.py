"""Augmentation of skill templates, as in the thesis: smooth drift and random time warps.

drift      an additive smooth random curve per channel (cubic through a few random knots),
           its size a fraction of the series' spread (the RMS of its channels' standard
           deviations), so units and scale do not matter (the thesis says "proportional
           to the variance"; the standard deviation keeps the drift in the series' unit).
           One spread for all channels: a person's hand wobbles across a line as well as
           along it, and a channel a template hardly moves in would otherwise never drift
           (non-experts' lines were read as S shapes and up-downs)
time warp  the template replayed at a varying speed: ``n_speed_changes`` changes, the
           speeds within [1, max_speed_ratio] of each other, smoothly joined
jitter     white noise on every sample, each augmentation at its own level, drawn uniformly
           up to ``jitter_sd``: the library's largest template jitter (``template_jitter``:
           a template less its own 9-sample moving average, RMS) x ``jitter_scale``. A
           person's tremor is jitter; with only experts' steady templates beside one
           non-expert's, jitter alone told that template's skill from every other, and
           other non-experts' demonstrations of known skills were read as it (the
           walkthrough of docs/review.md). Augmenting every template with the jitter its
           library already holds makes jitter say nothing of the skill. Calibrated per
           library: a library of steady templates gets little.
Every sample is regenerated exactly from its template and its row of parameters.
"""

from __future__ import annotations

import functools
import zlib
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from skillbank.columns import Columns
from skillbank.learning.library import CHANNELS
from skillbank.parameters import setting


@dataclass(frozen=True)
class AugmentConfig:
    per_template: int = setting(100, "augmented series per template")
    drift_scale: float = setting(
        0.1,
        "s.d. of the additive smooth drift as a fraction of each channel's s.d. (the thesis: proportional to "
        "the channel's variance; the s.d. keeps the unit)",
    )
    drift_knots: int = setting(4, "random drift values at this many points, cubic in between")
    min_speed_changes: int = setting(1, "fewest speed changes of a time warp (uniform up to max_speed_changes)")
    max_speed_changes: int = setting(4, "most speed changes of a time warp")
    max_speed_ratio: float = setting(2.0, "fastest / slowest speed within one warp")
    jitter_scale: float = setting(
        1.0, "white jitter up to this x the library's largest template jitter (template_jitter); 0: none"
    )
    seed: int = setting(0, "seed of every augmentation")


JITTER_WINDOW = 9  # samples of the moving average a template's jitter is measured against


def template_jitter(series: np.ndarray) -> float:
    """How much a template shakes: the RMS of the series (n, c) less its own moving average
    over JITTER_WINDOW samples (a steady path's curvature adds a little; a tremor a lot)."""
    from scipy.ndimage import uniform_filter1d

    smooth = uniform_filter1d(np.asarray(series, dtype=float), JITTER_WINDOW, axis=0, mode="nearest")
    return float(np.sqrt(np.mean((series - smooth) ** 2)))


def sample_seed(seed: int, template_id: str, index: int) -> int:
    return int(np.random.SeedSequence([seed, zlib.crc32(template_id.encode()), index]).generate_state(1)[0])


def sample_parameters(config: AugmentConfig, template_id: str, index: int, jitter_sd: float = 0.0) -> dict:
    """The parameters of augmentation ``index`` of a template (deterministic); ``jitter_sd``
    the library's jitter level (``training_table``)."""
    seed = sample_seed(config.seed, template_id, index)
    rng = np.random.default_rng(seed)
    return {
        "seed": seed,
        "drift_scale": config.drift_scale,
        "drift_knots": config.drift_knots,
        "n_speed_changes": int(rng.integers(config.min_speed_changes, config.max_speed_changes + 1)),
        "max_speed_ratio": config.max_speed_ratio,
        "jitter_sd": float(jitter_sd),
    }


def time_warp(length: int, n_speed_changes: int, max_speed_ratio: float, rng: np.random.Generator) -> np.ndarray:
    """Monotonic positions in [0, 1] (length,) at which to read the template."""
    pieces = n_speed_changes + 1
    log_speed = rng.uniform(0.0, np.log(max_speed_ratio), pieces)
    if pieces > 1:  # the fastest and slowest pieces span the whole ratio
        log_speed -= log_speed.min()
        log_speed *= np.log(max_speed_ratio) / max(log_speed.max(), 1e-12)
    centres = (np.arange(pieces) + 0.5) / pieces
    u = np.linspace(0.0, 1.0, length)
    # monotone between the pieces' centres, constant beyond them: the ratio is never exceeded
    inside = np.clip(u, centres[0], centres[-1])
    speed = np.exp(PchipInterpolator(centres, log_speed)(inside)) if pieces > 1 else np.ones(length)
    position = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2)])
    return position / position[-1]


def template_spline(series: np.ndarray) -> CubicSpline:
    """The template as a curve over [0, 1], read by every time warp of it."""
    return CubicSpline(np.linspace(0.0, 1.0, len(series)), series, axis=0)


def augment(series: np.ndarray, params: dict) -> np.ndarray:
    """One augmented copy of ``series`` (n, c) from its parameter row."""
    rng = np.random.default_rng(params["seed"])
    n, channels = series.shape
    warped = template_spline(series)(time_warp(n, params["n_speed_changes"], params["max_speed_ratio"], rng))
    spread = np.sqrt(np.mean(series.var(axis=0)))
    drifted = warped + drift(
        rng.standard_normal((max(2, params["drift_knots"]), channels)) * params["drift_scale"] * spread, n
    )
    return drifted + _jitter(rng, params.get("jitter_sd", 0.0), (n, channels))


def _jitter(rng: np.random.Generator, jitter_sd: float, shape: tuple[int, ...]) -> np.ndarray:
    """White noise at a level drawn uniformly up to ``jitter_sd`` (drawn after the drift)."""
    level = rng.uniform(0.0, 1.0) * jitter_sd
    return level * rng.standard_normal(shape)


def drift(knot_values: np.ndarray, length: int) -> np.ndarray:
    """The cubic spline (not-a-knot) through ``knot_values`` (knots, ...) at evenly spaced
    knots, at ``length`` points: the sum of each knot's value times its own spline (a cubic
    spline is linear in its values), so a drift is the same number whether it is computed
    alone or with others (a solve for many right-hand sides rounds otherwise than for one)."""
    basis = _drift_basis(len(knot_values), length)  # (length, knots)
    column = (length,) + (1,) * (knot_values.ndim - 1)
    out = np.zeros((length, *knot_values.shape[1:]))
    for k, value in enumerate(knot_values):
        out += basis[:, k].reshape(column) * value
    return out


@functools.lru_cache(maxsize=64)
def _drift_basis(knots: int, length: int) -> np.ndarray:
    basis = CubicSpline(np.linspace(0.0, 1.0, knots), np.eye(knots), axis=0)(np.linspace(0.0, 1.0, length))
    basis.flags.writeable = False
    return basis


def augment_template(
    series: np.ndarray, template_id: str, config: AugmentConfig, jitter_sd: float = 0.0
) -> list[tuple[dict, np.ndarray]]:
    """``config.per_template`` (parameters, series) pairs for one template: ``augment`` of
    each parameter row, bit for bit, with one interpolant per template for all its copies
    (warps with as many speed changes, every drift) instead of three per copy."""
    n, channels = series.shape
    rows = [
        {"sample": index, **sample_parameters(config, template_id, index, jitter_sd)}
        for index in range(config.per_template)
    ]
    if not rows:
        return []
    rngs = [np.random.default_rng(row["seed"]) for row in rows]
    # each copy's draws in ``augment``'s order: its warp's speeds, then its drift's knots
    log_speeds = [
        rng.uniform(0.0, np.log(row["max_speed_ratio"]), row["n_speed_changes"] + 1) for rng, row in zip(rngs, rows)
    ]
    knots = max(2, config.drift_knots)
    knot_values = np.stack(
        [rng.standard_normal((knots, channels)) * row["drift_scale"] for rng, row in zip(rngs, rows)], axis=1
    )
    positions = np.empty((n, len(rows)))
    for pieces in sorted({len(speeds) for speeds in log_speeds}):
        which = [i for i, speeds in enumerate(log_speeds) if len(speeds) == pieces]
        positions[:, which] = _warps(
            n, np.stack([log_speeds[i] for i in which], axis=1), rows[which[0]]["max_speed_ratio"]
        )
    spread = np.sqrt(np.mean(series.var(axis=0)))
    augmented = template_spline(series)(positions) + drift(knot_values * spread, n)  # (n, copies, channels)
    return [
        (row, augmented[:, i] + _jitter(rng, jitter_sd, (n, channels))) for i, (rng, row) in enumerate(zip(rngs, rows))
    ]


def _warps(length: int, log_speed: np.ndarray, max_speed_ratio: float) -> np.ndarray:
    """``time_warp`` of every column of drawn log speeds (pieces, copies) at once."""
    pieces = len(log_speed)
    if pieces > 1:
        log_speed = log_speed - log_speed.min(axis=0)
        log_speed *= np.log(max_speed_ratio) / np.maximum(log_speed.max(axis=0), 1e-12)
    centres = (np.arange(pieces) + 0.5) / pieces
    inside = np.clip(np.linspace(0.0, 1.0, length), centres[0], centres[-1])
    speed = (
        np.exp(PchipInterpolator(centres, log_speed, axis=0)(inside))
        if pieces > 1
        else np.ones((length, log_speed.shape[1]))
    )
    position = np.concatenate([np.zeros((1, speed.shape[1])), np.cumsum((speed[1:] + speed[:-1]) / 2, axis=0)])
    return position / position[-1]


TRAINING_COLUMNS: Columns = {
    "template_id": "the library template augmented",
    "skill": "its skill: the class the classifier learns",
    "template_version": "the template's version in the library",
    "sample": "0, 1, ... per template",
    "seed": "seed of this augmentation",
    "drift_scale": "s.d. of the smooth drift added, as a fraction of each channel's s.d.",
    "drift_knots": "points of the drift, cubic in between",
    "n_speed_changes": "speed changes of the time warp",
    "max_speed_ratio": "fastest / slowest speed within the warp",
    "jitter_sd": "the library's jitter level: this augmentation's white jitter has an s.d. drawn uniformly "
    "up to it (the library series' unit: a fraction of a template's RMS radius, m with alignment none)",
    "channels": "the channels of the series, comma-separated (the library's)",
    **{axis: "list of floats: the augmented series of the channel" for axis in CHANNELS},
}


def library_jitter(library, channels) -> float:
    """The largest ``template_jitter`` of the library's templates (0 for no template)."""
    return max((template_jitter(np.column_stack([t[c] for c in channels])) for _, t in library.iterrows()), default=0.0)


def training_table(library, config: AugmentConfig, jitter_sd: float | None = None):
    """The training set of a library table: ``per_template`` augmentations of every
    template, one row each with its parameters and its series (a list column per channel of
    the library: x, y, z by default; named in column ``channels``). ``jitter_sd``: the
    jitter level (default: ``config.jitter_scale`` x ``library_jitter``)."""
    import pandas as pd

    from skillbank.learning.library import channels_of

    channels = channels_of(library)
    if jitter_sd is None:
        jitter_sd = config.jitter_scale * library_jitter(library, channels)
    rows = []
    for _, template in library.iterrows():
        series = np.column_stack([template[c] for c in channels])
        for params, augmented in augment_template(series, template["template_id"], config, jitter_sd):
            rows.append(
                {
                    "template_id": template["template_id"],
                    "skill": template["skill"],
                    "template_version": template["version"],
                    **params,
                    "channels": ",".join(channels),
                    **{c: augmented[:, i] for i, c in enumerate(channels)},
                }
            )
    return pd.DataFrame(
        rows,
        columns=None if rows else ["template_id", "skill", "template_version", "sample", "seed", "channels", *channels],
    )


# Validation of the classifier's feature detachment (SFD): the held-out templates replayed
# with more variability than the training set has, because an expert's other recording,
# augmented like the training set, is recognised with almost no features and a
# non-expert's is not (chosen on the default plan, README "What was tuned on what").
VALIDATION_DRIFT = 3.0  # x the training set's drift scale
VALIDATION_SPEED = 1.5  # x its fastest / slowest speed ratio
VALIDATION_PER_TEMPLATE = 30
VALIDATION_SEED = 104729  # not a training seed: other samples than any training set's


def validation_table(library, training, template_ids):
    """Stronger augmentations of the templates ``template_ids`` of ``library``, their
    strength read from ``training``'s own rows (so any AugmentConfig is stressed alike)."""
    import pandas as pd

    first = training.drop_duplicates("template_id").set_index("template_id")
    tables = []
    for template_id in template_ids:
        row = first.loc[template_id]
        stress = AugmentConfig(
            per_template=VALIDATION_PER_TEMPLATE,
            drift_scale=float(row["drift_scale"]) * VALIDATION_DRIFT,
            drift_knots=int(row["drift_knots"]),
            max_speed_ratio=float(row["max_speed_ratio"]) * VALIDATION_SPEED,
            seed=VALIDATION_SEED,
        )
        # the training set's jitter level (the whole library's), not this one template's
        jitter_sd = float(row["jitter_sd"]) if "jitter_sd" in row else 0.0
        tables.append(training_table(library[library["template_id"] == template_id], stress, jitter_sd))
    return pd.concat(tables, ignore_index=True)
