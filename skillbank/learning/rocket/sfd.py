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
         only indexed afterwards, and no array of features is copied at a step: the
         features are held a feature per row (the products read whole rows, detaching
         drops rows), detached rows get a zero coefficient until they are a third of the
         array, then the live rows are moved up in place (no fresh 10,000 x 1,100 array
         and its page faults). Each step is still a fresh Cholesky solve, so nothing
         drifts. The validation split is scored on a second thread while the next step
         is solved; the features detached are found by a partition, not a full sort.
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


def _importance(coef_t: np.ndarray) -> np.ndarray:
    """|coef| summed over classes, relative to the largest and rounded: equal up to
    round-off counts as equal."""
    importance = np.abs(coef_t).sum(axis=1)
    return np.round(importance / max(importance.max(), 1e-300), 10)


def _ranking(coef_t: np.ndarray) -> np.ndarray:
    """Active features from least to most important; of equal ones the earlier goes first."""
    return np.argsort(_importance(coef_t), kind="stable")


def _least_important(coef_t: np.ndarray, n: int) -> np.ndarray:
    """The first ``n`` of ``_ranking`` (in feature order) without sorting them all: those
    less important than the n-th, then the earliest of those as important as it."""
    importance = _importance(coef_t)
    nth = np.partition(importance, n - 1)[n - 1]
    below = np.flatnonzero(importance < nth)
    return np.sort(np.concatenate([below, np.flatnonzero(importance == nth)[: n - len(below)]]))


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
    overwrite: bool = False,
) -> SFDResult:
    """Run SFD; y and y_val are class indices 0..K-1; ``gram``: ``centred_gram(X)``, and
    ``covariance``: ``centred_covariance(X)``, if the caller has them already (the fast
    method then does not compute them again); the step chosen keeps at least
    ``min_active`` features. ``overwrite``: the fast method may reuse X and X_val (in
    Fortran order, a feature's values side by side) as its work space, instead of copies."""
    n_classes = int(max(y.max(), y_val.max())) + 1
    targets = ridge_targets(y, n_classes)
    if method == "fast":
        drop_step, n_active, accuracy = _steps_fast(
            X, targets, X_val, y_val, alpha, drop_fraction, gram, covariance, overwrite
        )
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


def _downdate(G: np.ndarray, DT: np.ndarray) -> None:
    """G -= D D^T in place, D = DT^T (the detached features' rows), in the triangle
    ``_solve_spd`` reads (BLAS syrk: half the products of D @ D.T and no n x n temporary)."""
    from scipy.linalg import blas

    if not G.flags.c_contiguous:  # G.T would be copied, and the copy updated instead
        raise ValueError("the Gram matrix to downdate must be C-contiguous")
    # DT.T and G.T: the same memory in Fortran order, as BLAS reads it (so neither is copied)
    blas.dsyrk(-1.0, DT.T, beta=1.0, c=G.T, overwrite_c=1, lower=1)


def _by_feature(X: np.ndarray, overwrite: bool) -> np.ndarray:
    """X (n, p) as a C-contiguous (p, n) array, a feature per row, that SFD may overwrite:
    X.T itself when X is laid out that way (Fortran order, as the estimator's features
    are) and ``overwrite``, else a copy."""
    return X.T if overwrite and X.T.flags.c_contiguous else np.array(X.T, order="C")


def _compact(A: np.ndarray, live: np.ndarray) -> np.ndarray:
    """The rows of A where ``live``, moved to its front in place (no new array: a fresh
    one of 10,000 x 1,100 costs its page faults), as a view of the first rows."""
    edges = np.flatnonzero(np.diff(np.concatenate(([False], live, [False])).astype(np.int8)))
    to = 0
    for start, stop in zip(edges[::2], edges[1::2]):  # runs of live rows, moved forward
        if start != to:
            A[to : to + stop - start] = A[start:stop]
        to += stop - start
    return A[:to]


class _Scorer:
    """The validation accuracy of each step on a second thread, in the order submitted;
    the validation features (a feature per row) compacted there too, between the steps
    that read them, so no step sees them half moved."""

    def __init__(self, VT: np.ndarray, y_val: np.ndarray, pool) -> None:
        self.VT, self.y_val, self.pool = VT, y_val, pool

    def score(self, coef_t: np.ndarray, intercept: np.ndarray):
        # (coef^T VT)^T, not VT^T coef: the same products (the same bits), BLAS reading VT row by row, 2.5x faster
        return self.pool.submit(lambda: float(np.mean(_predict((coef_t.T @ self.VT).T + intercept) == self.y_val)))

    def compact(self, live: np.ndarray) -> None:
        live = live.copy()

        def move() -> None:
            self.VT = _compact(self.VT, live)

        self.pool.submit(move)


def _steps_fast(X, targets, X_val, y_val, alpha, drop_fraction, gram=None, covariance=None, overwrite=False):
    """Both cores, one BLAS thread each: this thread solves, ranks and detaches, a second
    one scores every step on the validation split as soon as its coefficients exist (two
    BLAS threads per product were measured slower here: the products are too small).
    Features are read a feature per row (detaching one drops a row, and the products
    read whole rows), compacted in place: copies of X and X_val, or with ``overwrite``
    (and Fortran order) X and X_val themselves."""
    from concurrent.futures import ThreadPoolExecutor

    from threadpoolctl import threadpool_limits

    XT, VT = _by_feature(X, overwrite), _by_feature(X_val, overwrite)
    with threadpool_limits(1, user_api="blas"), ThreadPoolExecutor(1) as pool:
        return _detach(XT, targets, _Scorer(VT, y_val, pool), alpha, drop_fraction, gram, covariance)


def _coefficients(XT, Yc, alpha, live, idx, G, A, primal) -> tuple[np.ndarray, np.ndarray]:
    """(coefficients of every row of XT, 0 where detached; of the active rows ``idx``):
    from the Gram matrix G (the dual, A its work space) or the primal's matrices."""
    if primal is None:
        np.copyto(A, G)
        A[np.diag_indices(len(A))] += alpha
        coef_t = (_solve_spd(A, Yc).T @ XT.T).T  # coef = X^T c, as (c^T X)^T: the same bits, 1.5x faster
        coef_t[~live] = 0.0
        return coef_t, coef_t[idx]
    B = primal[0][np.ix_(idx, idx)]
    B[np.diag_indices(len(idx))] += alpha
    active_coef = _solve_spd(B, primal[1][idx])
    coef_t = np.zeros((len(live), Yc.shape[1]))
    coef_t[idx] = active_coef
    return coef_t, active_coef


def _detach(XT, targets, scorer, alpha, drop_fraction, gram, covariance):
    """SFD's steps on XT (n_features, n), centred, a feature per row (compacted in place)."""
    n_features, n = XT.shape
    x_mean = XT.mean(axis=1)  # ~0: the caller's rows are standardised on these series
    if np.abs(x_mean).max() > 1e-9:
        XT = XT - x_mean[:, None]
    y_mean = targets.mean(axis=0)
    Yc = targets - y_mean
    columns = np.arange(n_features)  # the feature of each row of XT
    live = np.ones(n_features, dtype=bool)  # per row: still active
    # the n x n Gram matrix only while features outnumber samples (the dual): with more
    # samples than features the primal starts at once (and 40,000 series would need 13 GB)
    G = None if n_features <= n else XT.T @ XT if gram is None else gram.copy()
    A = None if G is None else np.empty_like(G)  # G + alpha I, factorised in place at every step
    primal = None  # (X^T X, X^T Y) over the rows of XT once there are no more features than samples
    drop_step = np.full(n_features, -1)
    n_active, accuracy = [], []
    step = 0
    while True:
        idx = np.flatnonzero(live)  # active rows, in feature order
        if primal is None and len(idx) <= n:
            if not live.all():  # compacted (nothing to move when nothing is detached yet)
                XT, columns = _compact(XT, live), columns[live]
                scorer.compact(live)
                live, covariance = live[live], None
            idx = np.arange(len(columns))
            primal = (XT @ XT.T if covariance is None else covariance, XT @ Yc)
        coef_t, active_coef = _coefficients(XT, Yc, alpha, live, idx, G, A, primal)
        accuracy.append(scorer.score(coef_t, y_mean - x_mean[columns] @ coef_t))
        n_active.append(len(idx))
        if len(idx) == 1:
            break
        gone = idx[_least_important(active_coef, _n_drop(len(idx), drop_fraction))]
        if primal is None:
            assert G is not None
            _downdate(G, XT[gone])
        drop_step[columns[gone]] = step
        live[gone] = False
        if live.sum() < 2 * len(live) / 3:  # the scorer's rows too, or it lags behind the primal's small solves
            if primal is None:
                XT = _compact(XT, live)
            else:
                keep = np.flatnonzero(live)
                primal = (primal[0][np.ix_(keep, keep)], primal[1][keep])
            columns = columns[live]
            scorer.compact(live)
            live = live[live]
        step += 1
    drop_step[drop_step < 0] = step + 1
    return drop_step, np.array(n_active), np.array([a.result() for a in accuracy])
