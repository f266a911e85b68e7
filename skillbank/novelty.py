"""Novelty: is a demonstration in no skill of the library? Local Outlier Factor
(novelty=True, Euclidean) on the classifier's kept, standardised features.

The score is the local outlier factor itself: about 1 inside a skill's cloud, larger the
further a demonstration is from every cloud. A demonstration is new when its score is
above ``threshold``. The default, 1.2, is below scikit-learn's 1.5 (its offset for
contamination="auto"): measured on the default plan (README, "Recognition"), 1.5 misses
most expert demonstrations of a skill left out of the library (LOF ~1.2-1.6 where known
skills score ~1.00-1.03), while 1.2 flags 2 of 44 non-expert demonstrations of known
skills.
``n_neighbors`` defaults to the number of samples of the smallest skill, so a skill's own
cloud is the neighbourhood against which density is compared.
``columns`` (a mask over the features it is given) lets LOF see fewer features than the
classifier: density estimates need few dimensions, recognising a skill in a segment cut
from a flowing task is helped by more (see RecognitionConfig.novelty_trade_off).
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.neighbors import LocalOutlierFactor
from sklearn.utils.validation import check_is_fitted


class NoveltyDetector(BaseEstimator):
    def __init__(self, n_neighbors=None, threshold=1.2, columns=None):
        self.n_neighbors = n_neighbors
        self.threshold = threshold
        self.columns = columns

    def _seen(self, features) -> np.ndarray:
        features = np.asarray(features, dtype=np.float64)
        return features if self.columns is None else features[:, np.asarray(self.columns, dtype=bool)]

    def fit(self, features, y):
        self.training_features_ = np.asarray(features, dtype=np.float64)
        features = self._seen(features)
        _, counts = np.unique(np.asarray(y), return_counts=True)
        self.n_neighbors_ = int(self.n_neighbors or counts.min())
        self.n_neighbors_ = max(1, min(self.n_neighbors_, len(features) - 1))
        self.lof_ = LocalOutlierFactor(n_neighbors=self.n_neighbors_, novelty=True, metric="euclidean").fit(features)
        return self

    def score(self, features) -> np.ndarray:
        """Local outlier factor of each row (~1: like the library; larger: unlike it)."""
        check_is_fitted(self, "lof_")
        return -self.lof_.score_samples(self._seen(features))

    def is_novel(self, features) -> np.ndarray:
        return self.score(features) > self.threshold
