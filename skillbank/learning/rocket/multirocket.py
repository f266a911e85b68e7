"""MULTIROCKET features from sktime's fitted parameters, with our own C kernel.

sktime's ``MultiRocketMultivariate`` transform is the reference: MINIROCKET's kernels on the
series (standardised if asked) and on its first difference, four features per bias (ppv, longest
stretch below it, mean of the values above it, mean of their indices). ``multirocket.c``
does the same arithmetic in the same order and dtypes (see the C file for what numba's
fastmath made of it), so the features are bit for bit the same (a test checks it, and
``compiled.verified`` once per machine), with one branch-free pass over 16 kernels side
by side (8 without AVX-512), a block of the series at a time, instead of a branchy pass
per kernel and bias, ~5x faster (``benchmarks/bench_recognition.py``); with ``wanted`` only the biases
(and kernels and dilations) that own a kept feature are computed. Without a compiler or
where the check fails, sktime's kernel is used (same features).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np

from skillbank.learning.rocket import compiled

SOURCE = Path(__file__).with_name("multirocket.c")
WHAT = "MULTIROCKET features"


# multirocket_transform(X, X1, first, last, n_channels, length, n_channels_per_combination,
# channel_indices, dilations, n_dilations, n_features_per_dilation, biases, dilations1,
# n_dilations1, n_features_per_dilation1, biases1, n_features, width, wanted, out)
FUNCTION, SIGNATURE = "multirocket_transform", "pp ll ii pppipp pipp ll pp"


@cache
def _kernel():
    """The compiled kernel, or None (with a warning) where nothing can compile it or it
    does not give sktime's features on this machine."""
    return compiled.checked_kernel(
        SOURCE, WHAT, "multirocket", FUNCTION, SIGNATURE, lambda kernel: _same_as_sktime(kernel)
    )  # looked up late: tests replace it


def _same_as_sktime(kernel) -> bool:
    from sktime.transformations.panel.rocket import MultiRocketMultivariate

    rng = np.random.default_rng(0)
    same = True
    for channels, length, normalise in ((1, 40, False), (3, 61, True), (2, 23, False)):
        X = rng.normal(size=(3, channels, length)).cumsum(axis=2)
        fitted = MultiRocketMultivariate(num_kernels=168, normalise=normalise, random_state=1).fit(X)
        X0, X1 = prepared(X, fitted.normalise)
        ours = _run(kernel, X0, X1, parameters(fitted), None, 1)
        same &= np.array_equal(ours, np.asarray(fitted.transform(X), dtype=np.float64))
    return same


def parameters(fitted) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """(parameters of the series, of its difference) of a fitted MultiRocketMultivariate."""
    return tuple(fitted.parameter), tuple(fitted.parameter1)


def prepared(panel: np.ndarray, normalise: bool) -> tuple[np.ndarray, np.ndarray]:
    """The series as sktime's transform sees them (float64, standardised per series and
    channel if ``normalise``) and their first difference."""
    X = np.asarray(panel, dtype=np.float64)
    if normalise:
        X = (X - X.mean(axis=-1, keepdims=True)) / (X.std(axis=-1, keepdims=True) + 1e-8)
    X = np.ascontiguousarray(X)
    return X, np.ascontiguousarray(np.diff(X, 1))


def n_features(params) -> int:
    (_, _, _, per_dilation, _), (_, _, _, per_dilation1, _) = params
    return 4 * 84 * (int(np.sum(per_dilation)) + int(np.sum(per_dilation1)))


def transform(panel: np.ndarray, fitted, wanted: np.ndarray | None = None, n_jobs: int = 1) -> np.ndarray:
    """Features (n_series, n_features) of ``panel`` (n_series, channels, samples) for a fitted
    sktime ``MultiRocketMultivariate``: sktime's float32 values as float64; with ``wanted``
    (bool per feature) only those are computed, the others are 0."""
    params = parameters(fitted)
    length = np.shape(panel)[-1]
    kernel = _kernel() if fitted.n_features_per_kernel == 4 and _handles(params, length) else None
    if kernel is None:
        out = reference_transform(panel, fitted, n_jobs)
        return out if wanted is None else np.where(np.asarray(wanted, dtype=bool), out, 0.0)
    X, X1 = prepared(panel, fitted.normalise)
    return _run(kernel, X, X1, params, wanted, n_jobs)


def _handles(params, length: int) -> bool:
    """Whether the C kernel does what sktime does for these parameters and series length:
    series long enough for the dilations fitted (sktime pads short ones for the fit only)."""
    (_, _, dilations, _, _), (_, _, dilations1, _, _) = params
    return 10 <= length <= 65536 and 8 * int(dilations.max()) < length and 8 * int(dilations1.max()) < length - 1


def _run(kernel, X: np.ndarray, X1: np.ndarray, params, wanted, n_jobs: int) -> np.ndarray:
    (per_combination, channels, dilations, per_dilation, biases), (_, _, dilations1, per_dilation1, biases1) = (
        tuple(np.ascontiguousarray(a, dtype=np.float32 if i == 4 else np.int32) for i, a in enumerate(p))
        for p in params
    )
    n_series, n_channels, length = X.shape
    width = n_features(params)
    wanted = np.ones(width, dtype=np.uint8) if wanted is None else np.ascontiguousarray(wanted, dtype=np.uint8)
    out = np.zeros((n_series, width), dtype=np.float64)

    def run(first: int, last: int) -> int:
        return kernel(
            X, X1, first, last, n_channels, length,
            per_combination, channels, dilations, len(dilations), per_dilation, biases,
            dilations1, len(dilations1), per_dilation1, biases1,
            len(biases), width, wanted, out,
        )  # fmt: skip

    compiled.run_on_threads(run, n_series, n_jobs, "MULTIROCKET")
    return out


def reference_transform(panel: np.ndarray, fitted, n_jobs: int = 1) -> np.ndarray:
    """The same features from sktime's own kernel (numba, ``n_jobs`` threads), float64."""
    from numba import get_num_threads, set_num_threads
    from sktime.transformations.rocket._multirocket_multi_numba import _transform

    X, X1 = prepared(panel, fitted.normalise)  # as MultiRocketMultivariate._transform
    previous = get_num_threads()
    set_num_threads(max(1, min(n_jobs, previous)))
    try:
        out = _transform(X, X1, tuple(fitted.parameter), tuple(fitted.parameter1), fitted.n_features_per_kernel)
    finally:
        set_num_threads(previous)
    return np.nan_to_num(out).astype(np.float64)
