"""Novelty: is a demonstration in no skill of the library? Local Outlier Factor
(novelty=True, Euclidean) on the classifier's kept, standardised features.

The score is the local outlier factor itself: about 1 inside a skill's cloud, larger the
further a demonstration is from every cloud. A demonstration is new when its score is
above the threshold. The threshold is calibrated from the library itself, not typed in:
each template in turn is left out of the LOF (its augmentations with it), its series are
scored against the rest, and the threshold is the (1 - ``false_alarm_rate``) quantile of
those scores, so a new demonstration of a known skill is flagged at about that rate. The
series scored are ``unseen`` ones when given: the templates replayed with more variability
than the training set has (augment.validation_table), because a new person's
demonstration differs from the library more than another augmentation of it does (with
the training augmentations, an expert's second recording sets a threshold that flags
every non-expert). A skill with one template has no other of its own to be scored
against: its augmentations are split in two halves instead, each scored against the other
(optimistic: halves of one template are closer than two templates). Each skill in turn is
then left out whole, and the fraction of its series flagged is kept (``calibration_``) as the figure the threshold
was chosen with. A number given as ``threshold`` is used as it is (a stored model).
``n_neighbors`` defaults to half the series of the smallest template (its augmentations),
so a neighbourhood stays inside one template's cloud: with as many neighbours as a skill
has series, the farthest one lies in another skill's cloud, every density inside the
library is measured across skills, and a skill left out scores like a known one.
``columns`` (a mask over the features it is given) lets LOF see fewer features than the
classifier: density estimates need few dimensions, recognising a skill in a segment cut
from a flowing task is helped by more (see RecognitionConfig.novelty_trade_off).
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.neighbors import LocalOutlierFactor
from sklearn.utils.validation import check_is_fitted

from skillbank.learning.template_distance import TemplateDistance, separation_auc

MIN_NEIGHBORS = 5  # fewer makes the density of a point depend on one or two others
BLOCK_DISTANCES = 2**24  # distances computed at a time when looking for neighbours (128 MB)


def distinct_rows(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the first copy of each distinct row, in order; for every row, which of
    those is its copy). LOF assumes no duplicates
    (Breunig et al., 2000): a point with k copies has reach distance 0 and density 1/1e-10,
    every score near it is then as large as the rounding of its distances makes it (augmented
    sensor series can repeat exactly), so neighbourhoods are of distinct points (their
    "k-distinct-distance")."""
    _, first, inverse = np.unique(features, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    position = np.empty_like(order)
    position[order] = np.arange(len(order))
    return first[order], position[np.ravel(inverse)]


def _lof(features: np.ndarray, n_neighbors: int) -> LocalOutlierFactor:
    distinct = features[distinct_rows(features)[0]]
    return LocalOutlierFactor(
        n_neighbors=max(1, min(n_neighbors, len(distinct) - 1)), novelty=True, metric="euclidean"
    ).fit(distinct)


def _nearest(
    queries: np.ndarray, rows: np.ndarray, k: int, exclude_self: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(indices, distances) of the ``k`` rows nearest to each query, nearest first; with
    ``exclude_self`` the queries are ``rows`` and a row is not its own neighbour."""
    squared = np.einsum("ij,ij->i", rows, rows)
    index, distance = np.empty((len(queries), k), dtype=np.intp), np.empty((len(queries), k))
    block = max(1, BLOCK_DISTANCES // max(1, len(rows)))
    for start in range(0, len(queries), block):
        q = queries[start : start + block]
        d = np.einsum("ij,ij->i", q, q)[:, None] - 2.0 * (q @ rows.T) + squared[None, :]
        np.maximum(d, 0.0, out=d)
        if exclude_self:
            d[np.arange(len(q)), np.arange(start, start + len(q))] = np.inf
        near = (
            np.argpartition(d, k - 1, axis=1)[:, :k] if k < d.shape[1] else np.tile(np.arange(d.shape[1]), (len(q), 1))
        )
        near_d = np.take_along_axis(d, near, axis=1)
        order = np.argsort(near_d, axis=1, kind="stable")
        index[start : start + len(q)] = np.take_along_axis(near, order, axis=1)
        distance[start : start + len(q)] = np.sqrt(np.take_along_axis(near_d, order, axis=1))
    return index, distance


class LeaveOutLOF:
    """The local outlier factor of queries against the distinct training rows with some of
    them left out, for many left-out parts in turn, from one pass over the training rows'
    distances: each row's ``depth`` nearest others, so that leaving out at most
    ``depth - k`` rows still leaves every row its k nearest. The same scores as fitting
    scikit-learn's LocalOutlierFactor on the rows kept each time (tested), without its
    pass over all the distances again for every left-out template and skill."""

    def __init__(self, rows: np.ndarray, n_neighbors: int, depth: int):
        self.rows, self.n_neighbors = rows, n_neighbors
        self.index, self.distance = _nearest(rows, rows, max(1, min(depth, len(rows) - 1)), exclude_self=True)

    def scores(self, kept: np.ndarray, queries: np.ndarray) -> np.ndarray:
        """LOF of ``queries`` against the rows where ``kept`` is True."""
        k = max(1, min(self.n_neighbors, int(kept.sum()) - 1))
        first = np.argsort(~kept[self.index], axis=1, kind="stable")[:, :k]  # the k nearest kept, in order
        index, distance = (
            np.take_along_axis(self.index, first, axis=1),
            np.take_along_axis(self.distance, first, axis=1),
        )
        k_distance = distance[:, -1]
        density = 1.0 / (np.maximum(distance, k_distance[index]).mean(axis=1) + 1e-10)  # sklearn's 1e-10
        rows = np.flatnonzero(kept)
        near, near_distance = _nearest(queries, self.rows[rows], k)
        near = rows[near]
        query_density = 1.0 / (np.maximum(near_distance, k_distance[near]).mean(axis=1) + 1e-10)
        return density[near].mean(axis=1) / query_density


def _held_out_units(y: np.ndarray, groups: np.ndarray) -> list[np.ndarray]:
    """Masks of what is left out in turn to score a known skill as unseen: a template (all
    its series), or for a skill of one template each half of its series."""
    units = []
    for skill in np.unique(y):
        templates = np.unique(groups[y == skill])
        if len(templates) > 1:
            units += [groups == g for g in templates]
        else:
            index = np.flatnonzero(y == skill)
            for half in (index[::2], index[1::2]):
                mask = np.zeros(len(y), dtype=bool)
                mask[half] = True
                units.append(mask)
    return units


class NoveltyDetector(BaseEstimator):
    method = "lof"
    # fit_novelty's "auto" choice: every method's detector, on the one chosen
    candidates_: dict[str, NoveltyDetector | TemplateDistance]

    def __init__(self, n_neighbors=None, threshold=None, columns=None, false_alarm_rate=0.05):
        self.n_neighbors = n_neighbors
        self.threshold = threshold
        self.columns = columns
        self.false_alarm_rate = false_alarm_rate

    def _seen(self, features) -> np.ndarray:
        features = np.asarray(features, dtype=np.float64)
        return features if self.columns is None else features[:, np.asarray(self.columns, dtype=bool)]

    def fit(self, features, y, groups=None, unseen=None):
        """``groups``: the template of each row (the calibration leaves templates out); needed
        only when the threshold is calibrated (``threshold`` None). ``unseen``: (features,
        groups) of series to score as new demonstrations of the templates they name."""
        self.training_features_ = np.asarray(features, dtype=np.float64)
        seen, y = self._seen(features), np.asarray(y)
        groups = np.asarray(groups if groups is not None else y)
        _, per_template = np.unique(groups, return_counts=True)
        self.n_neighbors_ = int(self.n_neighbors or max(MIN_NEIGHBORS, per_template.min() // 2))
        self.n_neighbors_ = max(1, min(self.n_neighbors_, len(seen) - 1))
        self.lof_ = _lof(seen, self.n_neighbors_)
        if self.threshold is not None:
            self.threshold_ = float(self.threshold)
            self.calibration_: dict = {}  # nothing calibrated: the threshold was given
        else:
            if unseen is not None:
                unseen = (self._seen(unseen[0]), np.asarray(unseen[1]))
            self.threshold_, self.calibration_ = self._calibrate(seen, y, groups, unseen)
        return self

    def _calibrate(self, seen: np.ndarray, y: np.ndarray, groups: np.ndarray, unseen=None) -> tuple[float, dict]:
        def scored(out):  # the series of a left-out unit to score: its unseen ones if any
            if unseen is None or len(np.unique(groups[out])) != 1 or not np.any(unseen[1] == groups[out][0]):
                return seen[out]
            return unseen[0][unseen[1] == groups[out][0]]

        distinct, copy = distinct_rows(seen)
        units = _held_out_units(y, groups)
        skills = [y == skill for skill in np.unique(y)]
        lof = LeaveOutLOF(
            seen[distinct], self.n_neighbors_, self.n_neighbors_ + max(int(m.sum()) for m in units + skills)
        )

        def kept(out):  # the distinct rows with a copy outside ``out``
            return np.bincount(copy, weights=~out, minlength=len(distinct)) > 0

        known = np.concatenate([lof.scores(kept(out), scored(out)) for out in units])
        threshold = float(np.quantile(known, 1.0 - self.false_alarm_rate))
        detected, left_out = {}, []
        for skill, out in zip(np.unique(y), skills):
            if (~out).sum() > 1:
                series = seen[out] if unseen is None else unseen[0][np.isin(unseen[1], np.unique(groups[out]))]
                scores = lof.scores(kept(out), series)
                detected[str(skill)] = float((scores > threshold).mean())
                left_out.append(scores)
        return threshold, {
            "false_alarm_rate": float(self.false_alarm_rate),
            "threshold": threshold,
            "known_scores": len(known),
            "known_score_median": float(np.median(known)),
            "known_scored": "training augmentations" if unseen is None else "stronger augmentations",
            "left_out_skill_flagged": detected,
            "auc": separation_auc(known, np.concatenate(left_out) if left_out else []),
        }

    def score(self, features) -> np.ndarray:
        """Local outlier factor of each row (~1: like the library; larger: unlike it)."""
        check_is_fitted(self, "lof_")
        return -self.lof_.score_samples(self._seen(features))

    def score_demonstrations(self, panel, kept_features) -> np.ndarray:
        """The Recognizer's call (as TemplateDistance's): LOF needs only the features."""
        return self.score(kept_features)

    def is_novel(self, features) -> np.ndarray:
        return self.score(features) > self.threshold_
