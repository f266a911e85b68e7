"""The Detach-ROCKET classifier, a scikit-learn estimator.

fit:  features of the ROCKET family; a stratified validation split; a ridge classifier on
      all standardised features with its alpha chosen by leave-one-out CV; Sequential
      Feature Detachment at that alpha; the step chosen by accuracy + trade_off * q; then
      the scaler and a ridge classifier (LOOCV alpha, RidgeClassifierCV's rule) refitted on
      every training series with only the kept features.
predict / decision_function: the same features, kept columns only (only those are
      computed).
implementation "naive" is the straightforward Detach-ROCKET, the reference: sktime's
kernels, scikit-learn's RidgeClassifierCV for the first alpha, a Ridge refitted at every
SFD step. "fast" (the default) gives the same features, alpha, masks and curve with our
kernels (``minirocket.py``, ``rocket.py``, ``multirocket.py``; MINIROCKET's written a
feature per row, the layout the ridge maths reads, and standardised in that layout a
block at a time), one Gram matrix for the alpha and the first SFD step, the fast SFD
(working in the standardised copies, not new ones) and a Cholesky solve for the refit
(``sfd.py``).
Series come as numpy panels (n_series, n_channels, n_samples).
"""

from __future__ import annotations

import time

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.linear_model import RidgeClassifierCV
from sklearn.model_selection import train_test_split
from sklearn.utils.validation import check_is_fitted

from skillbank.learning.rocket import minirocket, multirocket, rocket
from skillbank.learning.rocket.sfd import loocv_alpha_and_matrix, ridge_classifier_cv, ridge_targets, sfd
from skillbank.learning.rocket.transforms import MINIROCKET_PARAMETERS, features, make_transform

ALPHAS = np.logspace(-3, 3, 10)  # as in the ROCKET papers


def _standardise(train: np.ndarray, val: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both scaled by the training columns' mean and standard deviation (a constant column:
    1), in place (the arguments are the caller's fresh copies); numpy's std would make three
    more passes over 10,000 columns."""
    mean = train.mean(axis=0)
    train -= mean
    scale = np.sqrt(np.einsum("ij,ij->j", train, train) / len(train))
    scale[scale == 0] = 1.0
    train /= scale
    val -= mean
    val /= scale
    return train, val


def _standardise_by_feature(
    F: np.ndarray, n_train: int, F_val: np.ndarray | None = None, block: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """``_standardise(F[:n_train], F[n_train:] or F_val)`` for features laid out a feature
    per row (Fortran order, as the fast fit's transform gives them), the results laid out
    the same way: what the Gram matrix and SFD read, without a transposed copy. The
    training series come first, so each feature's training values are one run of memory.
    A block of features at a time, so each value is read from memory once (the rest is
    in cache); the means are summed in another order than ``_standardise``'s (the same
    values up to round-off)."""
    FT = F.T  # (features, series)
    VT_from = FT[:, n_train:] if F_val is None else F_val.T
    XT, VT = np.empty((F.shape[1], n_train)), np.empty(VT_from.shape)
    for first in range(0, len(FT), block):
        rows = slice(first, first + block)
        t, v = XT[rows], VT[rows]
        t[:] = FT[rows, :n_train]
        v[:] = VT_from[rows]
        mean = t.mean(axis=1)[:, None]
        t -= mean
        scale = np.sqrt(np.einsum("ij,ij->i", t, t) / t.shape[1])
        scale[scale == 0] = 1.0
        t /= scale[:, None]
        v -= mean
        v /= scale[:, None]
    return XT.T, VT.T


class DetachRocketClassifier(ClassifierMixin, BaseEstimator):
    def __init__(
        self,
        transform="minirocket",
        num_kernels=10000,
        drop_fraction=0.05,
        trade_off=0.1,
        validation_size=0.2,
        implementation="fast",
        random_state=0,
        n_jobs=1,
        min_kept_fraction=0.0,
    ):
        self.transform = transform
        self.num_kernels = num_kernels
        self.drop_fraction = drop_fraction
        self.trade_off = trade_off
        self.validation_size = validation_size
        self.implementation = implementation
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.min_kept_fraction = min_kept_fraction

    def fit(self, X, y, groups=None, validation=None):
        """``groups``: the template each series was augmented from. With groups, SFD is
        validated on whole held-out templates (one per skill that has two or more), which
        measures what matters, recognising a new demonstration, instead of recognising
        other augmentations of demonstrations it has seen. Where no template can be held
        out (one per skill, the thesis' protocol), the validation split is augmentations of
        seen templates: its accuracy stays at 100 % until almost every feature is gone, so
        any trade_off > 0 detaches to the edge of that cliff, where new demonstrations are
        already misread (measured: S read as mirrored Z at 20 features, none at 24 or more).
        SFD then keeps the first step of best accuracy (trade_off 0, ``trade_off_``).
        Held-out templates saturate too when validated through augmentations like the
        training set's: an expert's second recording is recognised with almost no
        features, a non-expert's is not. ``validation(held_out_templates) -> (X_val,
        y_val)`` gives the series to validate on instead, e.g. the held-out templates
        replayed with more variability than the training set has (recognition.py);
        ``min_kept_fraction`` is a floor under the features kept."""
        X = np.asarray(X, dtype=np.float64)
        y = np.asarray(y)
        self.classes_, codes = np.unique(y, return_inverse=True)
        started = time.perf_counter()
        train, val, self.held_out_templates_ = self._validation_split(codes, groups)
        # the features of the training series, then of the validation series: each split one run of rows
        order = np.concatenate([train, val])
        F = self._fit_transform(X, order)
        codes, groups = codes[order], None if groups is None else np.asarray(groups)[order]
        self.timings_ = {"transform_s": time.perf_counter() - started}

        t0 = time.perf_counter()
        Ft, Fv, codes_val = self._standardised_split(F, codes, len(train), groups, validation)
        gram, covariance = self._fit_full_alpha(Ft, codes[: len(train)])
        self.timings_["alpha_s"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        self.sfd_ = sfd(
            Ft,
            codes[: len(train)],
            Fv,
            codes_val,
            self.full_alpha_,
            self.drop_fraction,
            self.trade_off_,
            self.implementation,
            gram,
            min_active=int(np.ceil(self.min_kept_fraction * F.shape[1])),
            covariance=covariance,
            overwrite=True,  # Ft and Fv are this fit's copies, not read after SFD
        )
        self.feature_mask_ = self.sfd_.mask()
        self.timings_["sfd_s"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        self._refit(F, codes, np.argsort(order))
        self.timings_["refit_s"] = time.perf_counter() - t0
        self.timings_["fit_s"] = time.perf_counter() - started
        return self

    def _fit_transform(self, X: np.ndarray, order: np.ndarray) -> np.ndarray:
        """The transform fitted on ``X`` (``transform_``), and the features of ``X[order]``
        (the fit draws its random examples from ``X`` in the caller's order)."""
        transform = make_transform(self.transform, self.num_kernels, self.random_state, self.n_jobs)
        transform.fit(X)
        self.transform_ = transform.parameters if self.transform == "minirocket" else transform
        return self._features(X[order], order="F")

    def _standardised_split(
        self, F: np.ndarray, codes: np.ndarray, n_train: int, groups, validation
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(the training features, the first ``n_train`` rows of F, and the validation
        features, both standardised by the training rows, the validation codes); sets the
        ``trade_off_`` SFD uses (see ``fit``)."""
        self.trade_off_ = self.trade_off if self.held_out_templates_ or groups is None else 0.0
        Fval, codes_val = None, codes[n_train:]
        if validation is not None and self.held_out_templates_:
            X_val, y_val = validation(np.unique(groups[n_train:]))
            Fval, codes_val = (
                self._features(np.asarray(X_val, dtype=np.float64), order="F"),
                np.searchsorted(self.classes_, np.asarray(y_val)),
            )
        if self.implementation == "fast" and F.flags.f_contiguous:  # our MINIROCKET's layout for the fit
            Ft, Fv = _standardise_by_feature(F, n_train, Fval)
        else:
            Ft, Fv = _standardise(F[:n_train].copy(), F[n_train:].copy() if Fval is None else Fval)  # in place
        return Ft, Fv, codes_val

    def _fit_full_alpha(self, Ft: np.ndarray, codes: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``full_alpha_``, the ridge alpha on all standardised features ``Ft`` by leave-one-out
        CV; with the fast implementation also the Gram and covariance matrices SFD reuses."""
        gram = covariance = None
        if self.implementation == "fast":
            targets = ridge_targets(codes, len(self.classes_))
            self.full_alpha_, gram, covariance = loocv_alpha_and_matrix(Ft, targets, ALPHAS)
        else:
            self.full_alpha_ = float(RidgeClassifierCV(alphas=ALPHAS).fit(Ft, codes).alpha_)
        return gram, covariance

    def _refit(self, F: np.ndarray, codes: np.ndarray, rows: np.ndarray) -> None:
        """The scaler and the ridge classifier (LOOCV alpha) refitted on every series with
        only the kept features; ``rows`` puts F's rows back in the order the series came in."""
        codes = codes[rows]
        kept = np.ascontiguousarray(F[:, self.feature_mask_][rows])  # rows of series, whatever the layout of F
        self.mean_, self.scale_ = kept.mean(axis=0), kept.std(axis=0)
        self.scale_[self.scale_ == 0] = 1.0
        kept = (kept - self.mean_) / self.scale_
        self.training_kept_ = kept  # kept_features of the series fitted on (a novelty detector fitted next needs them)
        if self.implementation == "fast":
            self.alpha_, self.coef_, self.intercept_ = ridge_classifier_cv(kept, codes, len(self.classes_), ALPHAS)
        else:
            ridge = RidgeClassifierCV(alphas=ALPHAS).fit(kept, codes)
            self.alpha_, self.coef_, self.intercept_ = ridge.alpha_, ridge.coef_, ridge.intercept_
        self.alpha_ = float(self.alpha_)
        self.coef_, self.intercept_ = np.atleast_2d(self.coef_), np.atleast_1d(self.intercept_)

    def _validation_split(self, codes: np.ndarray, groups) -> tuple[np.ndarray, np.ndarray, bool]:
        """(training rows, validation rows, whether the validation rows are held-out templates)"""
        index = np.arange(len(codes))
        if groups is not None:
            groups = np.asarray(groups)
            rng = np.random.default_rng(self.random_state)
            held = []
            for c in np.unique(codes):
                mine = np.unique(groups[codes == c])
                if len(mine) >= 2:
                    held.append(rng.choice(mine))
            if held:
                val = np.isin(groups, held)
                if len(np.unique(codes[~val])) == len(np.unique(codes)):
                    return index[~val], index[val], True
        train, val = train_test_split(
            index, test_size=self.validation_size, stratify=codes, random_state=self.random_state
        )
        return train, val, False

    def _features(self, X, wanted=None, order="C") -> np.ndarray:
        """Features (n_series, n_features); the fast MINIROCKET in ``order`` (the fit reads
        them a feature at a time: "F")."""
        if isinstance(self.transform_, tuple):
            if self.implementation == "naive":
                return minirocket.reference_transform(X, self.transform_, self.n_jobs).astype(np.float64)
            return minirocket.transform(X, self.transform_, wanted, self.n_jobs, order)
        if self.implementation == "naive":
            return features(self.transform_, np.asarray(X, dtype=np.float64))
        ours = rocket if self.transform == "rocket" else multirocket
        return ours.transform(X, self.transform_, wanted, self.n_jobs)

    def kept_features(self, X) -> np.ndarray:
        """The standardised kept features (n_series, n_kept) of series X."""
        check_is_fitted(self, "coef_")
        return (self._features(X, self.feature_mask_)[:, self.feature_mask_] - self.mean_) / self.scale_

    def decision_function(self, X) -> np.ndarray:
        """Ridge scores (n_series, n_classes), columns in ``classes_`` order."""
        return self.decision_from_kept(self.kept_features(X))

    def decision_from_kept(self, kept: np.ndarray) -> np.ndarray:
        scores = kept @ self.coef_.T + self.intercept_
        return np.column_stack([-scores[:, 0], scores[:, 0]]) if scores.shape[1] == 1 else scores

    # -- saving as plain arrays (no pickle): only MINIROCKET's state is arrays ------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        check_is_fitted(self, "coef_")
        if not isinstance(self.transform_, tuple):
            raise ValueError(f"only a MINIROCKET classifier can be saved, not {self.transform}")
        arrays = {f"transform_{name}": a for name, a in zip(MINIROCKET_PARAMETERS, self.transform_)}
        arrays.update(
            classes=np.asarray(self.classes_).astype(str),
            feature_mask=self.feature_mask_,
            mean=self.mean_,
            scale=self.scale_,
            coef=self.coef_,
            intercept=self.intercept_,
            sfd_n_active=self.sfd_.n_active,
            sfd_accuracy=self.sfd_.accuracy,
            sfd_drop_step=self.sfd_.drop_step,
            sfd_selected=np.array(self.sfd_.selected),
            sfd_trade_off=np.array(self.trade_off_),
        )
        return arrays

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], **params) -> DetachRocketClassifier:
        from skillbank.learning.rocket.sfd import SFDResult

        model = cls(**params)
        model.transform_ = tuple(arrays[f"transform_{name}"] for name in MINIROCKET_PARAMETERS)
        model.classes_ = arrays["classes"]
        model.feature_mask_ = arrays["feature_mask"].astype(bool)
        model.mean_, model.scale_ = arrays["mean"], arrays["scale"]
        model.coef_, model.intercept_ = arrays["coef"], arrays["intercept"]
        model.sfd_ = SFDResult(
            arrays["sfd_drop_step"], arrays["sfd_n_active"], arrays["sfd_accuracy"], int(arrays["sfd_selected"])
        )
        model.trade_off_ = float(arrays["sfd_trade_off"]) if "sfd_trade_off" in arrays else model.trade_off
        return model

    def predict(self, X) -> np.ndarray:
        return self.classes_[self.decision_function(X).argmax(axis=1)]

    @property
    def n_kept_(self) -> int:
        return int(self.feature_mask_.sum())
