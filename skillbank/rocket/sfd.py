"""Sequential Feature Detachment (Uribarri et al., Detach-ROCKET).

Starting from all features, fit a ridge classifier (fixed alpha), score it on a
validation split, and detach the fraction ``drop_fraction`` of active features with the
smallest |coefficient| (summed over classes); repeat until one feature is left. The step
kept is the argmax of accuracy(q) + trade_off * q, q the fraction of features detached.

Two exact implementations of the same steps:
  naive  a scikit-learn RidgeClassifier refit on the active features at every step;
  fast   while there are more active features p than n/2 (n samples): the dual solution
         with M = (X X^T + alpha I)^-1 kept up to date by the Woodbury identity as columns
         leave, O(n^2 d) a step for d detached features instead of a new solve; below
         that: the primal, with X^T X computed once and each step a fresh p x p Cholesky
         solve on its rows and columns (exact: Woodbury updates drift once the system is
         ill-conditioned, the last steps would otherwise differ).
X is standardised (column means 0), y given as class indices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class SFDResult:
    drop_step: np.ndarray  # (n_features,) step after whose evaluation each feature was detached (n_steps: never)
    n_active: np.ndarray  # (n_steps,) active features at each step
    accuracy: np.ndarray  # (n_steps,) validation accuracy at each step
    selected: int  # the step chosen

    def mask(self, step: int | None = None) -> np.ndarray:
        """The features active when ``step`` (default: the selected one) was evaluated."""
        return self.drop_step >= (self.selected if step is None else step)


def _targets(y: np.ndarray, n_classes: int) -> np.ndarray:
    """RidgeClassifier's targets: +1 for the class, -1 otherwise (one column when binary)."""
    t = -np.ones((len(y), n_classes))
    t[np.arange(len(y)), y] = 1.0
    return t[:, 1:] if n_classes == 2 else t


def _predict(scores: np.ndarray) -> np.ndarray:
    # scores equal up to round-off (a series whose kept features all saturate) are ties,
    # broken the same way by both implementations: by the lower class index
    scores = np.round(scores, 9)
    return (scores[:, 0] > 0).astype(int) if scores.shape[1] == 1 else scores.argmax(axis=1)


def _ranking(coef_t: np.ndarray) -> np.ndarray:
    """Active features from least to most important (|coef| summed over classes); equal up
    to round-off counts as equal, then the earlier feature goes first."""
    importance = np.abs(coef_t).sum(axis=1)
    return np.argsort(np.round(importance / max(importance.max(), 1e-300), 10), kind="stable")


def _n_drop(n_active: int, fraction: float) -> int:
    return min(max(1, int(fraction * n_active)), n_active - 1)


def _select(accuracy: np.ndarray, n_active: np.ndarray, trade_off: float) -> int:
    q = 1.0 - n_active / n_active[0]
    return int(np.argmax(accuracy + trade_off * q))


def sfd(X: np.ndarray, y: np.ndarray, X_val: np.ndarray, y_val: np.ndarray, alpha: float,
        drop_fraction: float = 0.05, trade_off: float = 0.1, method: str = "fast") -> SFDResult:
    """Run SFD; y and y_val are class indices 0..K-1."""
    n_classes = int(max(y.max(), y_val.max())) + 1
    targets = _targets(y, n_classes)
    step_fn = {"fast": _steps_fast, "naive": _steps_naive}[method]
    drop_step, n_active, accuracy = step_fn(X, targets, X_val, y_val, alpha, drop_fraction)
    return SFDResult(drop_step, n_active, accuracy, _select(accuracy, n_active, trade_off))


def _steps_naive(X, targets, X_val, y_val, alpha, drop_fraction):
    from sklearn.linear_model import Ridge

    n_features = X.shape[1]
    active = np.arange(n_features)
    drop_step = np.full(n_features, -1)
    n_active, accuracy = [], []
    step = 0
    while True:
        ridge = Ridge(alpha=alpha, fit_intercept=True, solver="auto").fit(X[:, active], targets)
        coef = ridge.coef_.reshape(targets.shape[1], -1)
        accuracy.append(np.mean(_predict(X_val[:, active] @ coef.T + ridge.intercept_) == y_val))
        n_active.append(len(active))
        if len(active) == 1:
            break
        order = _ranking(coef.T)
        gone = order[: _n_drop(len(active), drop_fraction)]
        drop_step[active[gone]] = step
        active = np.delete(active, gone)
        step += 1
    drop_step[drop_step < 0] = step + 1
    return drop_step, np.array(n_active), np.array(accuracy)


def _steps_fast(X, targets, X_val, y_val, alpha, drop_fraction):
    from scipy.linalg import cho_factor, cho_solve

    n, n_features = X.shape
    x_mean = X.mean(axis=0)
    y_mean = targets.mean(axis=0)
    Yc = targets - y_mean
    # features as rows (contiguous reads); rows of detached features are only compacted
    # away once they are a third of the array, not at every step
    XT = np.ascontiguousarray((X - x_mean).T)
    VT = np.ascontiguousarray(X_val.T)
    rows = np.arange(n_features)  # feature of each row of XT / VT
    live = np.ones(n_features, dtype=bool)  # per row: still active
    gram = XT.T @ XT
    gram[np.diag_indices(n)] += alpha
    M = np.ascontiguousarray(cho_solve(cho_factor(gram), np.eye(n)))  # (X X^T + alpha I)^-1, C order for the in-place updates
    dual = M @ Yc  # (n, K); coef = X^T dual
    drop_step = np.full(n_features, -1)
    n_active, accuracy = [], []
    step = 0
    primal = None  # (X^T X, X^T Y) over the rows of XT once the primal is cheaper
    while True:
        idx = np.flatnonzero(live)  # active rows, in feature order
        if primal is None and len(idx) <= n // 2:
            XT, VT, rows, live = XT[live], VT[live], rows[live], live[live]
            idx = np.arange(len(XT))
            primal = (XT @ XT.T, XT @ Yc)
        if primal is not None:
            gram_p = primal[0][np.ix_(idx, idx)]
            gram_p[np.diag_indices(len(idx))] += alpha
            coef_t = cho_solve(cho_factor(gram_p), primal[1][idx])
        else:
            coef_t = XT[idx] @ dual if len(idx) < len(XT) else XT @ dual
        intercept = y_mean - x_mean[rows[idx]] @ coef_t
        val = VT[idx] if len(idx) < len(VT) else VT
        accuracy.append(np.mean(_predict(val.T @ coef_t + intercept) == y_val))
        n_active.append(len(idx))
        if len(idx) == 1:
            break
        order = _ranking(coef_t)
        gone = idx[order[: _n_drop(len(idx), drop_fraction)]]
        if primal is None:
            D = XT[gone].T  # the detached columns leave the Gram matrix: G - D D^T (Woodbury)
            MD = M @ D
            S = np.linalg.solve(np.eye(len(gone)) - D.T @ MD, MD.T)
            M += MD @ S
            dual += MD @ (S @ Yc)  # = M' Yc, without an n^2 K product
        drop_step[rows[gone]] = step
        live[gone] = False
        if primal is None and live.sum() < 2 * len(live) / 3:
            XT, VT, rows, live = XT[live], VT[live], rows[live], live[live]
        step += 1
    drop_step[drop_step < 0] = step + 1
    return drop_step, np.array(n_active), np.array(accuracy)
