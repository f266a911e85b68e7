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

from skillbank.template_distance import separation_auc


MIN_NEIGHBORS = 5  # fewer makes the density of a point depend on one or two others


def _lof(features: np.ndarray, n_neighbors: int) -> LocalOutlierFactor:
    return LocalOutlierFactor(n_neighbors=max(1, min(n_neighbors, len(features) - 1)), novelty=True, metric="euclidean").fit(features)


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
            self.threshold_, self.calibration_ = float(self.threshold), {}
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

        known = np.concatenate([-_lof(seen[~out], self.n_neighbors_).score_samples(scored(out)) for out in _held_out_units(y, groups)])
        threshold = float(np.quantile(known, 1.0 - self.false_alarm_rate))
        detected, left_out = {}, []
        for skill in np.unique(y):
            out = y == skill
            if (~out).sum() > 1:
                series = seen[out] if unseen is None else unseen[0][np.isin(unseen[1], np.unique(groups[out]))]
                scores = -_lof(seen[~out], self.n_neighbors_).score_samples(series)
                detected[str(skill)] = float((scores > threshold).mean())
                left_out.append(scores)
        return threshold, {"false_alarm_rate": float(self.false_alarm_rate), "threshold": threshold,
                           "known_scores": len(known), "known_score_median": float(np.median(known)),
                           "known_scored": "training augmentations" if unseen is None else "stronger augmentations",
                           "left_out_skill_flagged": detected,
                           "auc": separation_auc(known, np.concatenate(left_out) if left_out else [])}

    def score(self, features) -> np.ndarray:
        """Local outlier factor of each row (~1: like the library; larger: unlike it)."""
        check_is_fitted(self, "lof_")
        return -self.lof_.score_samples(self._seen(features))

    def score_demonstrations(self, panel, kept_features) -> np.ndarray:
        """The Recognizer's call (as TemplateDistance's): LOF needs only the features."""
        return self.score(kept_features)

    def is_novel(self, features) -> np.ndarray:
        return self.score(features) > self.threshold_
