"""Segmentation settings re-calibrated from the cuts people confirmed or moved.

The library's calibration (``calibration.py``) is chosen from the templates alone. People's
decisions on task demonstrations say where the cuts really are, so ``learn_from_cuts``
re-chooses, on those decided recordings only, two settings around the library's:

segment_penalty  the library's x each of PENALTY_SCALES (how much a segment must be worth:
                 too high misses a short skill, too low cuts a long one in two)
refine_s         the library's x each of REFINE_SCALES (how far a cut may move to where
                 the classifier is surest: too far and it walks into the next skill)

Every pair is scored by ``cut_error`` (the mean distance of the segmenter's cuts from the
people's, a missed or extra cut costing TOLERANCE_S) on the confirmed recordings, and the
lowest wins; equal errors go to the pair nearest the library's own, so the same decisions
give the same settings. min_size_s, max_size_s and the skill durations stay the library's:
they bound which segments exist, not where a cut goes.

The learnt pair is used only if learning carries over to recordings it did not see: each
confirmed recording in turn is left out, the pair is chosen on the others and scored on
it; the learnt settings replace the library's only when that left-out error is below the
library's on the same recordings. Fitting a few demonstrations' cuts is easy (measured:
the error on the confirmed recordings always fell, while the held-out plan's cuts got
worse: benchmarks.md, "Segmentation learnt from confirmed cuts"); so one confirmation,
which cannot be left out, keeps the library's settings, and so does learning that does not
carry over. What was learnt from (confirmations, the error on them of the library's pair
and of the best pair, that pair's scales, the left-out errors, whether it was adopted) is
kept in the calibration's ``learnt_from`` either way, so it is stored and shown with the
settings; when not adopted, the best pair is what was tried, not what is used.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from skillbank.errors import SkillbankError
from skillbank.learning.calibration import SegmentCalibration
from skillbank.segmentation.change_points import SegmentConfig, score_boundaries

PENALTY_SCALES = (0.25, 0.5, 1.0, 2.0, 4.0)
REFINE_SCALES = (0.5, 1.0, 1.5)
# one confirmed task is learnt from and its learnt_from kept (what it would teach, shown), but it
# cannot be left out of its own choice, so it is never adopted: two are the least that can be
MIN_CONFIRMATIONS = 1
TOLERANCE_S = 0.5  # a cut this near the person's counts as found (the "within 0.5 s")

# (t s, positions (n, 3), settings) -> the change points found (s)
SegmentCuts = Callable[[np.ndarray, np.ndarray, SegmentConfig], Sequence[float]]


class CutError(SkillbankError):
    """A decided recording's cuts cannot be learnt from (the message says why)."""


@dataclass(frozen=True)
class ConfirmedCuts:
    """One decided task demonstration: its preprocessed series and the person's cuts."""

    recording_id: str
    t: np.ndarray  # s, the recording's clock
    xyz: np.ndarray  # (n, 3) preprocessed positions
    cuts_s: tuple[float, ...]  # where each segment after the first starts, ascending


def confirmed_cuts(recording_id: str, t, xyz, segment_starts_s: Sequence[float]) -> ConfirmedCuts:
    """A decided recording as ConfirmedCuts: ``segment_starts_s`` are the decided segments'
    starts in time order (the first starts the recording). Raises CutError for a cut that
    is not a finite time inside the series, or cuts out of order."""
    if t is None or xyz is None:
        raise CutError(f"{recording_id}: no preprocessed table")
    t, xyz = np.asarray(t, dtype=float), np.asarray(xyz, dtype=float)
    cuts = np.asarray(list(segment_starts_s)[1:], dtype=float)
    if len(t) < 2 or len(xyz) != len(t) or not np.all(np.isfinite(xyz)):
        raise CutError(f"{recording_id}: no usable preprocessed series")
    if not np.all(np.isfinite(cuts)):
        raise CutError(f"{recording_id}: a decided cut is not a time ({list(cuts)})")
    if np.any(cuts <= t[0]) or np.any(cuts >= t[-1]):
        raise CutError(f"{recording_id}: a decided cut lies outside the recording ({t[0]:.2f}-{t[-1]:.2f} s)")
    if np.any(np.diff(cuts) <= 0):
        raise CutError(f"{recording_id}: the decided cuts are not in time order")
    return ConfirmedCuts(recording_id, t, xyz, tuple(float(c) for c in cuts))


def usable_confirmations(decided) -> tuple[list[ConfirmedCuts], dict[str, str]]:
    """ConfirmedCuts of each (recording_id, t, xyz, segment starts) of ``decided`` that can be
    learnt from, and for each other recording why not: a bad decision fails only itself."""
    usable, problems = [], {}
    for recording_id, t, xyz, starts in decided:
        try:
            usable.append(confirmed_cuts(recording_id, t, xyz, starts))
        except (CutError, TypeError, ValueError) as exc:
            problems[str(recording_id)] = str(exc)
    return usable, problems


def cut_error(found_s: Sequence[float], cuts_s: Sequence[float], tolerance_s: float = TOLERANCE_S) -> float:
    """How far the found cuts are from a person's (s per person's cut): the cuts are matched
    one to one within ``tolerance_s`` as the segmentation reports match them
    (``score_boundaries``); a matched pair costs its distance, a missed or extra cut the
    tolerance. 0: every cut exactly where the person put it."""
    score = score_boundaries(found_s, cuts_s, tolerance_s)
    matched_error = score.matched * score.mean_abs_error_s if score.matched else 0.0
    unmatched = score.n_predicted + score.n_true - 2 * score.matched
    return float((matched_error + tolerance_s * unmatched) / max(1, score.n_true))


def candidate_scales() -> list[tuple[float, float]]:
    """Every (penalty scale, refine scale) pair, the library's own (1, 1) first and then the
    nearest to it (in log scale): the order that breaks ties between equal errors."""
    pairs = [(p, r) for p in PENALTY_SCALES for r in REFINE_SCALES]
    return sorted(pairs, key=lambda pair: abs(np.log(pair[0])) + abs(np.log(pair[1])))


def scaled(calibration: SegmentCalibration, penalty_scale: float, refine_scale: float) -> SegmentCalibration:
    return replace(
        calibration,
        segment_penalty=round(calibration.segment_penalty * penalty_scale, 4),
        refine_s=round(calibration.refine_s * refine_scale, 3),
    )


def cut_errors(config: SegmentConfig, confirmations: Sequence[ConfirmedCuts], segment_cuts: SegmentCuts) -> np.ndarray:
    """``cut_error`` of ``config``'s cuts on each confirmed recording; a recording it cannot
    segment counts as every cut missed."""
    errors = []
    for c in confirmations:
        try:
            found = segment_cuts(c.t, c.xyz, config)
        except SkillbankError:
            found = []
        errors.append(cut_error(found, c.cuts_s))
    return np.asarray(errors, dtype=float)


def mean_cut_error(config: SegmentConfig, confirmations: Sequence[ConfirmedCuts], segment_cuts: SegmentCuts) -> float:
    """``cut_errors`` averaged over the confirmed recordings."""
    return float(np.mean(cut_errors(config, confirmations, segment_cuts)))


def _best(errors: dict[tuple[float, float], np.ndarray], rows: np.ndarray) -> tuple[float, float]:
    """The pair of the lowest mean error over ``rows`` (the first of equals: the nearest the library's)."""
    return min(errors, key=lambda pair: float(errors[pair][rows].mean()))


def left_out_errors(errors: dict[tuple[float, float], np.ndarray]) -> tuple[float, float] | None:
    """(the learnt pair's error on each recording left out of its choice, the library's on
    the same recordings), means; None with fewer than two recordings (none to leave out)."""
    n = len(errors[1.0, 1.0])
    if n < 2:
        return None
    everyone = np.arange(n)
    learnt = [errors[_best(errors, everyone[everyone != i])][i] for i in range(n)]
    return float(np.mean(learnt)), float(np.mean(errors[1.0, 1.0]))


def learn_from_cuts(
    calibration: SegmentCalibration,
    confirmations: Sequence[ConfirmedCuts],
    segment_cuts: SegmentCuts,
    min_confirmations: int = MIN_CONFIRMATIONS,
) -> SegmentCalibration:
    """The library's ``calibration`` with segment_penalty and refine_s re-chosen on the
    ``confirmations`` when that carries over to a confirmation left out (see the module's
    docstring); ``segment_cuts`` segments a series with given settings (the recognizer's
    ``segment_preprocessed``). With fewer than ``min_confirmations``, the library's
    calibration as it is."""
    library = replace(calibration, learnt_from=None)
    if len(confirmations) < min_confirmations:
        return library
    errors = {
        pair: cut_errors(scaled(library, *pair).config(), confirmations, segment_cuts) for pair in candidate_scales()
    }
    best = _best(errors, np.arange(len(confirmations)))
    checked = left_out_errors(errors)
    adopted = checked is not None and checked[0] < checked[1]
    learnt_from = {
        "confirmations": len(confirmations),
        "recordings": [c.recording_id for c in confirmations],
        "tolerance_s": TOLERANCE_S,
        "error_before_s": round(float(errors[1.0, 1.0].mean()), 4),
        "error_after_s": round(float(errors[best].mean()), 4),
        "penalty_scale": best[0],
        "refine_scale": best[1],
        "left_out_error_s": None if checked is None else round(checked[0], 4),
        "library_left_out_error_s": None if checked is None else round(checked[1], 4),
        "adopted": adopted,
        "library_segment_penalty": library.segment_penalty,
        "library_refine_s": library.refine_s,
    }
    return replace(scaled(library, *best) if adopted else library, learnt_from=learnt_from)


def decided_recordings(decisions, tables: dict) -> list[tuple]:
    """(recording_id, t, xyz, segment starts) of each decided recording with at least one cut
    (a task: a single skill's one segment teaches no cut), for ``usable_confirmations``:
    ``decisions`` the decision tables (skillbank.review.tables.decided_segments), ``tables``
    the preprocessed table of each recording (one without a table comes with none)."""
    out = []
    for decided in decisions:
        if len(decided) < 2:
            continue
        recording_id = str(decided["recording_id"].iloc[0])
        table = tables.get(recording_id)
        t, xyz = (None, None) if table is None else (table["t"].to_numpy(), table[["x", "y", "z"]].to_numpy())
        out.append((recording_id, t, xyz, list(decided.sort_values("segment")["start_s"])))
    return out
