"""Novelty as the distance to the nearest template: is a demonstration unlike every
template of the library, once its speed and size are set aside?

The distance is dynamic time warping (DTW) between library series (centred, unit size,
so only the shape and its direction count) resampled to ``LENGTH`` samples, within a
Sakoe-Chiba band of ``WINDOW`` of the length, as the root mean squared distance along the
warping path: a person who draws a known skill slower in one part, or pauses, is as close
to its template as the expert's second recording; a new shape is far from all of them.

The threshold is calibrated from the library, not typed in. Known: each template in turn
is scored against the others (a new demonstration of a skill the library holds); novel:
each skill in turn is left out and its templates scored against the rest (a skill the
library lacks). The threshold lies halfway between the (1 - ``false_alarm_rate``) quantile
of the known distances and the ``false_alarm_rate`` quantile of the novel ones: above
almost every known one, below almost every novel one, with room on both sides for people
who differ from the library more than its own templates do. (A library of one skill has
no skill to leave out: the known quantile alone.) A skill of one template has
no other to be scored against: its augmentations (``unseen``, when given) stand in for it.
(Why not the LOF of the features: README, "Novelty".)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba
import numpy as np
from scipy.stats import rankdata

from skillbank.learning.preprocess import resample

if TYPE_CHECKING:
    from skillbank.learning.novelty import NoveltyDetector

LENGTH = 100  # samples a series is compared at: DTW is quadratic in it, shapes need no more
WINDOW = 0.2  # the warping band, a fraction of the length: a part drawn up to ~2x slower or faster


@numba.njit(cache=True)
def _dtw(a: np.ndarray, b: np.ndarray, band: int) -> float:
    n, m = a.shape[0], b.shape[0]
    cost = np.full((n + 1, m + 1), np.inf)
    cost[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(max(1, i - band), min(m, i + band) + 1):
            d = 0.0
            for k in range(a.shape[1]):
                d += (a[i - 1, k] - b[j - 1, k]) ** 2
            cost[i, j] = d + min(cost[i - 1, j], cost[i, j - 1], cost[i - 1, j - 1])
    return np.sqrt(cost[n, m] / (n + m))


@numba.njit(parallel=True, cache=True)
def _distances(A: np.ndarray, B: np.ndarray, band: int) -> np.ndarray:
    out = np.empty((A.shape[0], B.shape[0]))
    for p in numba.prange(A.shape[0] * B.shape[0]):
        i, j = p // B.shape[0], p % B.shape[0]
        out[i, j] = _dtw(A[i], B[j], band)
    return out


def shapes(series: np.ndarray) -> np.ndarray:
    """Library series (n, length, channels) at LENGTH samples, C-contiguous floats."""
    return np.ascontiguousarray(np.stack([resample(np.asarray(s, dtype=float), LENGTH) for s in series]))


def distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """DTW distance of every shape of ``a`` to every shape of ``b`` (both from ``shapes``)."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    return _distances(a, b, max(1, int(round(WINDOW * LENGTH))))


def separation_auc(known, novel) -> float:
    """The probability that a left-out skill's score is above a known one's (ties half): how
    well scores tell the two apart, whatever the threshold; nan without both."""
    known, novel = np.asarray(known, dtype=float), np.asarray(novel, dtype=float)
    if not len(known) or not len(novel):
        return float("nan")
    ranks = rankdata(np.concatenate([known, novel]))
    return float((ranks[len(known) :].sum() - len(novel) * (len(novel) + 1) / 2) / (len(known) * len(novel)))


class TemplateDistance:
    method = "dtw"
    calibration_: dict
    # fit_novelty's "auto" choice: every method's detector, on the one chosen
    candidates_: dict[str, NoveltyDetector | TemplateDistance]

    def __init__(self, threshold: float | None = None, false_alarm_rate: float = 0.05):
        self.threshold = threshold
        self.false_alarm_rate = false_alarm_rate

    def fit(self, templates: np.ndarray, skills, template_ids, unseen=None) -> TemplateDistance:
        """``templates``: the library's series (n, length, channels) with their skills and
        ids; ``unseen``: (series, template ids) of augmentations, for skills of one template."""
        self.templates_ = shapes(templates)
        self.skills_ = np.asarray(skills).astype(str)
        self.template_ids_ = np.asarray(template_ids).astype(str)
        if self.threshold is not None:
            self.threshold_, self.calibration_ = float(self.threshold), {}
        else:
            self.threshold_, self.calibration_ = self._calibrate(unseen)
        return self

    def _calibrate(self, unseen) -> tuple[float, dict]:
        among = distances(self.templates_, self.templates_)
        np.fill_diagonal(among, np.inf)
        known, novel = [], []
        for skill in np.unique(self.skills_):
            mine = self.skills_ == skill
            if mine.sum() > 1:  # each template against the others, its own skill's included
                known += list(among[mine].min(axis=1))
            elif unseen is not None:  # one template: its augmentations against it
                copies = shapes(np.asarray(unseen[0])[np.asarray(unseen[1]).astype(str) == self.template_ids_[mine][0]])
                known += list(distances(copies, self.templates_[mine]).min(axis=1))
            if (~mine).any():
                novel += list(among[np.ix_(mine, ~mine)].min(axis=1))
        if not known and not novel:  # one template of one skill, no augmentations: nothing to measure
            raise ValueError("the novelty threshold needs two templates, or augmentations of one")
        low = float(np.quantile(known, 1 - self.false_alarm_rate)) if known else float("nan")
        high = float(np.quantile(novel, self.false_alarm_rate)) if novel else float("nan")
        # a library of one skill has nothing to leave out: the known quantile alone (and the reverse)
        threshold = (low + high) / 2 if known and novel else low if known else high
        return threshold, {
            "method": self.method,
            "false_alarm_rate": float(self.false_alarm_rate),
            "threshold": threshold,
            "known_quantile": low,
            "novel_quantile": high,
            "known_distances": len(known),
            "novel_distances": len(novel),
            "known_flagged": float(np.mean(np.asarray(known) > threshold)) if known else float("nan"),
            "left_out_flagged": float(np.mean(np.asarray(novel) > threshold)) if novel else float("nan"),
            "auc": separation_auc(known, novel),
        }

    def score(self, series: np.ndarray) -> np.ndarray:
        """The distance of each library series (n, length, channels) to its nearest template."""
        return distances(shapes(series), self.templates_).min(axis=1)

    def read(self, series: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """Per library series (n, length, channels): the distance to its nearest template
        (``score``), and the skill the templates name without doubt ('' where they do not):
        one skill's template is within the threshold (a known demonstration of it, by the
        library's own calibration) and every other skill's is beyond it (new to each of them)."""
        d = distances(shapes(series), self.templates_)
        skills = np.unique(self.skills_)
        nearest = np.column_stack([d[:, self.skills_ == k].min(axis=1) for k in skills])  # (n, skills)
        within = nearest <= self.threshold_
        named = [str(skills[row.argmax()]) if row.sum() == 1 else "" for row in within]
        return d.min(axis=1), named

    def score_demonstrations(self, panel: np.ndarray, kept_features: np.ndarray) -> np.ndarray:
        """The Recognizer's call: ``panel`` (n, channels, length) as the classifier sees it."""
        return self.score(np.transpose(panel, (0, 2, 1)))

    def without(self, prefix: str) -> TemplateDistance:
        """The same detector (its threshold too) without the templates whose id starts with
        ``prefix`` (``<recording>#``: a recording's); itself when that would leave none."""
        keep = ~np.char.startswith(self.template_ids_.astype(str), prefix)
        if not keep.any() or keep.all():
            return self
        arrays = {k: v[keep] for k, v in self.to_arrays().items()}
        return TemplateDistance.from_arrays(arrays, self.threshold_, self.calibration_)

    def is_novel(self, series: np.ndarray) -> np.ndarray:
        return self.score(series) > self.threshold_

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"templates": self.templates_, "skills": self.skills_, "template_ids": self.template_ids_}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], threshold: float, calibration: dict) -> TemplateDistance:
        model = cls(threshold)
        model.templates_, model.skills_ = np.ascontiguousarray(arrays["templates"]), arrays["skills"].astype(str)
        model.template_ids_ = arrays["template_ids"].astype(str)
        model.threshold_, model.calibration_ = float(threshold), calibration
        return model
