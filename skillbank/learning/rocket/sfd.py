"""Sequential Feature Detachment (Uribarri et al., Detach-ROCKET).

Starting from all features, fit a ridge classifier (fixed alpha), score it on a
validation split, and detach the fraction ``drop_fraction`` of active features with the
smallest |coefficient| (summed over classes); repeat until one feature is left. The step
kept is the argmax of accuracy(q) + trade_off * q, q the fraction of features detached.

Two exact implementations of the same steps:
  naive  a scikit-learn Ridge refitted on the active features at every step;
  fast   the same two solvers scikit-learn picks (the dual, (X X^T + alpha I) c = Y, while
         there are more active features than samples, the primal below), but the n x n Gram
         matrix X X^T is computed once and downdated by the detached columns, G - D D^T
         (O(n^2 d) a step for d detached features, instead of O(n^2 p) for the p active;
         only the triangle the Cholesky factorisation reads),
         the p x p matrix X^T X of the primal is computed once when the primal starts and
         only indexed afterwards, and no array of features is copied at a step: detached
         columns get a zero coefficient until they are a third of the array, then it is
         compacted. Each step is still a fresh Cholesky solve, so nothing drifts. The
         validation split is scored on a second thread while the next step is solved.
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

    def step_for(self, trade_off: float, min_active: int = 1) -> int:
        """The step another trade-off (and floor) would have chosen on the same curve."""
        return _select(self.accuracy, self.n_active, trade_off, min_active)


def ridge_targets(y: np.ndarray, n_classes: int) -> np.ndarray:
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


def _select(accuracy: np.ndarray, n_active: np.ndarray, trade_off: float, min_active: int = 1) -> int:
    """The step of most accuracy + trade_off * fraction detached, among those that keep at
    least ``min_active`` features (the first step if none does)."""
    q = 1.0 - n_active / n_active[0]
    score = np.where(n_active >= min_active, accuracy + trade_off * q, -np.inf)
    return int(np.argmax(score)) if np.isfinite(score).any() else 0


def sfd(
    X: np.ndarray,
    y: np.ndarray,
    X_val: np.ndarray,
    y_val: np.ndarray,
    alpha: float,
    drop_fraction: float = 0.05,
    trade_off: float = 0.1,
    method: str = "fast",
    gram: np.ndarray | None = None,
    min_active: int = 1,
    covariance: np.ndarray | None = None,
) -> SFDResult:
    """Run SFD; y and y_val are class indices 0..K-1; ``gram``: ``centred_gram(X)``, and
    ``covariance``: ``centred_covariance(X)``, if the caller has them already (the fast
    method then does not compute them again); the step chosen keeps at least
    ``min_active`` features."""
    n_classes = int(max(y.max(), y_val.max())) + 1
    targets = ridge_targets(y, n_classes)
    if method == "fast":
        drop_step, n_active, accuracy = _steps_fast(X, targets, X_val, y_val, alpha, drop_fraction, gram, covariance)
    elif method == "naive":
        drop_step, n_active, accuracy = _steps_naive(X, targets, X_val, y_val, alpha, drop_fraction)
    else:
        raise ValueError(f"method must be 'fast' or 'naive', not {method!r}")
    return SFDResult(drop_step, n_active, accuracy, _select(accuracy, n_active, trade_off, min_active))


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


def _centred(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(X with its column means subtracted, the means); X itself when it is centred already
    (standardised on these rows, as the estimator passes it): a copy of X costs more than
    the solves of several steps. Centred means zero up to the rounding of standardisation,
    which grows with the rows: ~1e-13 for 1,100 series, ~4e-12 for 12,000 (a bound of
    1e-12 copied 3 GB twice for 40,000); a mean of 1e-9 changes X X^T by ~1e-18 relatively."""
    mean = X.mean(axis=0)
    return (X, mean) if np.abs(mean).max() <= 1e-9 else (X - mean, mean)


def centred_gram(X: np.ndarray) -> np.ndarray:
    """X_c X_c^T of the column-centred X: the Gram matrix of the dual ridge problem."""
    Xc, _ = _centred(X)
    return Xc @ Xc.T


def centred_covariance(X: np.ndarray) -> np.ndarray:
    """X_c^T X_c of the column-centred X: the matrix of the primal ridge problem."""
    Xc, _ = _centred(X)
    return Xc.T @ Xc


def loocv_alpha(gram: np.ndarray, targets: np.ndarray, alphas: np.ndarray) -> float:
    """The alpha of ``alphas`` with the smallest leave-one-out squared error of a ridge
    fit with intercept, from one eigendecomposition of ``centred_gram``: scikit-learn's
    RidgeClassifierCV rule (ties to the first), without building the Gram matrix again."""
    eigenvalues, Q = np.linalg.eigh(gram)
    Yc = targets - targets.mean(axis=0)
    QY, Q1, Q2 = Q.T @ Yc, Q.sum(axis=0), Q**2
    best: float | None = None
    best_score = None
    for alpha in map(float, alphas):
        D = 1.0 / (eigenvalues + alpha)
        residual = Q @ (D[:, None] * QY)  # (G + alpha)^-1 Y
        diagonal = Q2 @ D - (Q @ (D * Q1)) / len(gram)  # of the hat matrix's complement, intercept unpenalised
        score = -np.mean((residual / diagonal[:, None]) ** 2)
        if best_score is None or score > best_score:
            best, best_score = alpha, score
    if best is None:
        raise ValueError("no alphas to choose from")
    return best


def loocv_alpha_primal(
    X: np.ndarray, covariance: np.ndarray, targets: np.ndarray, alphas: np.ndarray, block: int = 4096
) -> float:
    """``loocv_alpha``'s choice for more samples than features, from the p x p
    ``centred_covariance(X)`` instead of the n x n Gram matrix (which for 40,000 samples
    would be 13 GB, and its eigendecomposition as much again): the leave-one-out residuals
    (y_i - yhat_i) / (1 - h_ii), h_ii = 1/n + x_i^T (X^T X + alpha)^-1 x_i, from one
    eigendecomposition X^T X = V diag(l) V^T, a block of rows at a time."""
    Xc, _ = _centred(X)
    n = len(Xc)
    eigenvalues, V = np.linalg.eigh(covariance)
    Yc = targets - targets.mean(axis=0)
    VB = V.T @ (Xc.T @ Yc)
    D = 1.0 / (eigenvalues[None, :] + np.asarray(alphas, dtype=float)[:, None])  # (n_alphas, p)
    squared = np.zeros(len(D))
    for start in range(0, n, block):
        P = Xc[start : start + block] @ V  # the rows in the eigenbasis
        complement = 1.0 - 1.0 / n - (P**2) @ D.T  # 1 - h_ii, (rows, n_alphas)
        for a, d in enumerate(D):
            residual = Yc[start : start + block] - P @ (d[:, None] * VB)
            squared[a] += np.sum((residual / complement[:, a : a + 1]) ** 2)
    return float(alphas[int(np.argmin(squared))])  # the first of equal scores, as scikit-learn


def loocv_alpha_and_matrix(
    X: np.ndarray, targets: np.ndarray, alphas: np.ndarray
) -> tuple[float, np.ndarray | None, np.ndarray | None]:
    """(alpha, gram, covariance): ``loocv_alpha`` from ``centred_gram`` while features
    outnumber samples (covariance None), else ``loocv_alpha_primal`` from
    ``centred_covariance`` (gram None; 40,000 series: 0.8 GB, not 13 GB), as scikit-learn
    chooses; the matrix is kept for the solves that follow."""
    if X.shape[1] > X.shape[0]:
        gram = centred_gram(X)
        return loocv_alpha(gram, targets, alphas), gram, None
    covariance = centred_covariance(X)
    return loocv_alpha_primal(X, covariance, targets, alphas), None, covariance


def ridge_classifier_cv(
    X: np.ndarray, y: np.ndarray, n_classes: int, alphas: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """scikit-learn's RidgeClassifierCV fit, (alpha, coef (n_targets, p), intercept): the
    leave-one-out alpha (``loocv_alpha_and_matrix``) and the ridge at it by one Cholesky
    solve, instead of scikit-learn's products with the eigenbasis at every alpha."""
    targets = ridge_targets(y, n_classes)
    Xc, mean = _centred(X)
    Yc = targets - targets.mean(axis=0)
    alpha, gram, covariance = loocv_alpha_and_matrix(X, targets, alphas)
    if gram is not None:
        gram[np.diag_indices_from(gram)] += alpha
        coef = (Xc.T @ _solve_spd(gram, Yc)).T
    else:
        assert covariance is not None  # loocv_alpha_and_matrix gives the gram or the covariance
        covariance[np.diag_indices_from(covariance)] += alpha
        coef = _solve_spd(covariance, Xc.T @ Yc).T
    return alpha, coef, targets.mean(axis=0) - mean @ coef.T


def _solve_spd(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A^-1 B for a symmetric positive definite A (C order, overwritten) by LAPACK's
    Cholesky on A's transpose: the same matrix, already in Fortran order, so not copied."""
    from scipy.linalg import LinAlgError, lapack

    factor, info = lapack.dpotrf(A.T, lower=True, overwrite_a=True, clean=False)
    if info == 0:
        solution, info = lapack.dpotrs(factor, B, lower=True)
    if info != 0:
        raise LinAlgError(f"ridge system not positive definite (LAPACK info {info})")
    return solution


def _downdate(G: np.ndarray, D: np.ndarray) -> None:
    """G -= D D^T in place, in the triangle ``_solve_spd`` reads (BLAS syrk: half the
    products of D @ D.T and no n x n temporary)."""
    from scipy.linalg import blas

    if not G.flags.c_contiguous:  # G.T would be copied, and the copy updated instead
        raise ValueError("the Gram matrix to downdate must be C-contiguous")
    blas.dsyrk(-1.0, D, beta=1.0, c=G.T, overwrite_c=1, lower=1)  # G.T: the same memory, in Fortran order


def _accuracy(V: np.ndarray, coef_t: np.ndarray, intercept: np.ndarray, y_val: np.ndarray) -> float:
    return float(np.mean(_predict(V @ coef_t + intercept) == y_val))


def _steps_fast(X, targets, X_val, y_val, alpha, drop_fraction, gram=None, covariance=None):
    """Both cores, one BLAS thread each: this thread solves, ranks and detaches, a second
    one scores every step on the validation split as soon as its coefficients exist (two
    BLAS threads per product were measured slower here: the products are too small)."""
    from concurrent.futures import ThreadPoolExecutor

    from threadpoolctl import threadpool_limits

    with threadpool_limits(1, user_api="blas"), ThreadPoolExecutor(1) as scorer:
        return _detach(X, targets, X_val, y_val, alpha, drop_fraction, gram, covariance, scorer)


def _detach(X, targets, X_val, y_val, alpha, drop_fraction, gram, covariance, scorer):
    n, n_features = X.shape
    Xc, x_mean = _centred(X)
    V = X_val
    y_mean = targets.mean(axis=0)
    Yc = targets - y_mean
    columns = np.arange(n_features)  # the feature of each column of Xc / V
    live = np.ones(n_features, dtype=bool)  # per column: still active
    # the n x n Gram matrix only while features outnumber samples (the dual): with more
    # samples than features the primal starts at once (and 40,000 series would need 13 GB)
    G = None if n_features <= n else Xc @ Xc.T if gram is None else gram.copy()
    primal = None  # (X^T X, X^T Y) over the columns of Xc once there are no more features than samples
    drop_step = np.full(n_features, -1)
    n_active, accuracy = [], []
    step = 0
    while True:
        idx = np.flatnonzero(live)  # active columns, in feature order
        if primal is None and len(idx) <= n:
            if not live.all():  # compacted (not copied when nothing is detached yet: the primal from the start)
                Xc, V, columns, live = Xc[:, live], V[:, live], columns[live], live[live]
                covariance = None
            idx = np.arange(len(columns))
            primal = (Xc.T @ Xc if covariance is None else covariance, Xc.T @ Yc)
        if primal is None:
            assert G is not None  # the dual path (fewer samples than features) keeps its Gram matrix
            A = G.copy()
            A[np.diag_indices(n)] += alpha
            coef_t = Xc.T @ _solve_spd(A, Yc)  # coef = X^T c
            coef_t[~live] = 0.0
            active_coef = coef_t[idx]
        else:
            A = primal[0][np.ix_(idx, idx)]
            A[np.diag_indices(len(idx))] += alpha
            active_coef = _solve_spd(A, primal[1][idx])
            coef_t = np.zeros((len(columns), Yc.shape[1]))
            coef_t[idx] = active_coef
        intercept = y_mean - x_mean[columns] @ coef_t
        accuracy.append(scorer.submit(_accuracy, V, coef_t, intercept, y_val))
        n_active.append(len(idx))
        if len(idx) == 1:
            break
        gone = idx[_ranking(active_coef)[: _n_drop(len(idx), drop_fraction)]]
        if primal is None:
            assert G is not None
            _downdate(G, Xc[:, gone])
        drop_step[columns[gone]] = step
        live[gone] = False
        if primal is None and live.sum() < 2 * len(live) / 3:
            Xc, V, columns, live = Xc[:, live], V[:, live], columns[live], live[live]
        step += 1
    drop_step[drop_step < 0] = step + 1
    return drop_step, np.array(n_active), np.array([a.result() for a in accuracy])
