"""Segmentation settings calibrated from the library itself, not typed in.

A lab's library is not ours: its skills may last 2 s or 10 s. What segmentation must know
of it is how short the shortest skill is (so it never swallows one) and how surely the
classifier tells one skill from another (so a segment's worth is on the classifier's own
scale). Both are measured on the library's templates:

min_size_s       MIN_SIZE_FRACTION x the shortest template's duration: a person may do the
                 shortest skill faster than its template, so the segmenter keeps segments a
                 little shorter than it.
max_size_s       MAX_SIZE_FACTOR x the longest template's duration: people are slower too
                 (the whole demonstration may always stay one segment).
segment_penalty  PENALTY_FRACTION x the shortest template's duration x the median margin
                 (best decision score less the second best) of the templates themselves:
                 a segment must be worth about a short skill recognised as surely as the
                 library's own templates (method "score", ``segment.segment_by_scores``).
refine_s         REFINE_FRACTION x the shortest template's duration: how far refine_by_score
                 may move a cut (less than half the shortest skill).
skill_duration_s the mean duration of each skill's templates, in the classifier's class
                 order: a segment named skill k must last from 1 / SKILL_FASTER to
                 SKILL_SLOWER x it (``segment.duration_plausible``). The classifier sees every
                 segment squeezed to the library's length, so a whole task, or a skill with a
                 neighbour, can look surely like one long skill, and a fragment like a long
                 skill; the durations of the library's own skills say it cannot be.

The four fractions and the two factors SKILL_FASTER and SKILL_SLOWER were chosen once on
the default plan's dev split (the segmentation experiments of issue 15); the held-out split
never took part.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np
import pandas as pd

from skillbank.learning.library import series_of
from skillbank.segmentation.change_points import SegmentConfig

MIN_SIZE_FRACTION = 0.8
MAX_SIZE_FACTOR = 2.0
PENALTY_FRACTION = 0.5
REFINE_FRACTION = 0.4  # change points move up to this fraction of the shortest template (refine_by_score)
SKILL_FASTER = 2.0  # a segment named skill k lasts at least k's template duration / this
SKILL_SLOWER = 1.5  # and at most this x it


@dataclass(frozen=True)
class SegmentCalibration:
    """What segmentation took from the library, and the settings that follow."""

    shortest_template_s: float
    longest_template_s: float
    median_margin: float  # of the library's templates, by the recognizer
    n_templates: int
    min_size_s: float
    max_size_s: float
    segment_penalty: float
    refine_s: float
    skill_duration_s: tuple[float, ...] | None = None  # per skill, classifier's class order (None: a model from before)
    skill_duration_factor: tuple[float, float] = (SKILL_FASTER, SKILL_SLOWER)
    # re-chosen from people's confirmed cuts (skillbank.learning.confirmed_cuts): on what, and
    # the cut error before and after; None: the library's calibration as it is
    learnt_from: dict | None = None

    def config(self, base: SegmentConfig = SegmentConfig(method="score")) -> SegmentConfig:
        durations = None if self.skill_duration_s is None else tuple(float(d) for d in self.skill_duration_s)
        faster, slower = self.skill_duration_factor
        return replace(
            base,
            method="score",
            min_size_s=self.min_size_s,
            max_size_s=self.max_size_s,
            segment_penalty=self.segment_penalty,
            refine_s=self.refine_s,
            skill_duration_s=durations,
            skill_duration_factor=(float(faster), float(slower)),
        )

    def to_dict(self) -> dict:
        return asdict(self)


def template_margins(library: pd.DataFrame, recognizer) -> np.ndarray:
    """Best decision score less the second best, for each template of the library."""
    X = series_of(library).transpose(0, 2, 1)
    scores = np.sort(recognizer.classifier.decision_from_kept(recognizer.classifier.kept_features(X)), axis=1)
    return scores[:, -1] - (scores[:, -2] if scores.shape[1] > 1 else 0.0)


def segmentation_calibration(library: pd.DataFrame, recognizer) -> SegmentCalibration:
    durations = library["duration_s"].to_numpy(dtype=float)
    if len(durations) == 0 or not np.all(np.isfinite(durations)) or durations.min() <= 0:
        raise ValueError("the library's templates need positive durations (duration_s) to calibrate segmentation")
    shortest, longest = float(durations.min()), float(durations.max())
    margin = float(np.median(template_margins(library, recognizer)))
    return SegmentCalibration(
        shortest_template_s=shortest,
        longest_template_s=longest,
        median_margin=margin,
        n_templates=len(durations),
        min_size_s=round(MIN_SIZE_FRACTION * shortest, 3),
        max_size_s=round(MAX_SIZE_FACTOR * longest, 3),
        segment_penalty=round(PENALTY_FRACTION * shortest * margin, 4),
        refine_s=round(REFINE_FRACTION * shortest, 3),
        skill_duration_s=skill_durations(library, recognizer.classifier.classes_),
    )


def skill_durations(library: pd.DataFrame, classes) -> tuple[float, ...]:
    """The mean duration (s) of each skill's templates, in the order of ``classes``."""
    mean = library.groupby(library["skill"].astype(str))["duration_s"].mean()
    missing = [str(c) for c in classes if str(c) not in mean.index]
    if missing:
        raise ValueError(f"the classifier knows skills the library has no template of: {', '.join(missing)}")
    return tuple(round(float(mean[str(c)]), 3) for c in classes)


def calibrate_segmentation(library: pd.DataFrame, recognizer) -> SegmentConfig:
    """The segmentation settings of this library and its recognizer (method "score")."""
    return segmentation_calibration(library, recognizer).config()
