"""ROCKET features from sktime's fitted kernels, with our own C kernel.

sktime's ``Rocket`` transform is the reference: per series (standardised, float32) and
kernel, the sums of a dilated, padded convolution give two features, the proportion of
positive sums (ppv) and their maximum. ``rocket.c`` does the same float32 arithmetic in
the order numba compiled sktime's loop to (FMA, its taps summed in vector lanes: see the
C file), so the features are bit for bit the same (a test checks it, and ``compiled.verified``
once per machine), but for 8 (AVX2) or 16 (AVX-512) positions at a time instead of one,
which makes it ~30x faster (``benchmarks/bench_recognition.py``). With ``wanted`` only the
kernels that own a kept feature are run, as for MINIROCKET.

Without a compiler, with kernels on 8 or more channels (sktime then vectorises its loop
over channels instead) or where the check fails, sktime's kernel is used (same features).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np

from skillbank.learning.rocket import compiled

SOURCE = Path(__file__).with_name("rocket.c")
WHAT = "ROCKET features"
MAX_CHANNELS = 7  # a kernel on 8 or more channels sums them in vector lanes in sktime: left to sktime
MAX_TAPS = 15  # sktime's kernels have 7, 9 or 11; from 16 its vector lanes would take two rounds


# rocket_transform(X, first, last, n_channels, length, weights, lengths, biases, dilations,
# paddings, n_channel_indices, channel_indices, n_kernels, wanted, out)
FUNCTION, SIGNATURE = "rocket_transform", "p ll ii ppppppp l pp"


@cache
def _kernel():
    """The compiled kernel, or None (with a warning) where nothing can compile it or it
    does not give sktime's features on this machine."""
    return compiled.checked_kernel(
        SOURCE, WHAT, "rocket", FUNCTION, SIGNATURE, lambda kernel: _same_as_sktime(kernel)
    )  # looked up late: tests replace it


def _same_as_sktime(kernel) -> bool:
    from sktime.transformations.panel.rocket import Rocket

    rng = np.random.default_rng(0)
    same = True
    for channels, length in ((1, 40), (3, 61), (5, 23)):
        X = rng.normal(size=(3, channels, length)).cumsum(axis=2)
        fitted = Rocket(num_kernels=300, random_state=1).fit(X)
        ours = _run(kernel, prepared(X, True), fitted.kernels, None, 1)
        same &= np.array_equal(ours, np.asarray(fitted.transform(X), dtype=np.float64))
    return same


def prepared(panel: np.ndarray, normalise: bool) -> np.ndarray:
    """The series as sktime's kernel sees them: standardised per series and channel in
    float64 if ``normalise``, then float32."""
    X = np.asarray(panel, dtype=np.float64)
    if normalise:
        X = (X - X.mean(axis=-1, keepdims=True)) / (X.std(axis=-1, keepdims=True) + 1e-8)
    return np.ascontiguousarray(X, dtype=np.float32)


def transform(panel: np.ndarray, fitted, wanted: np.ndarray | None = None, n_jobs: int = 1) -> np.ndarray:
    """Features (n_series, 2 n_kernels: ppv, max of each kernel) of ``panel`` (n_series,
    channels, samples) for a fitted sktime ``Rocket``: sktime's float32 values as float64;
    with ``wanted`` (bool per feature) only those are computed, the others are 0."""
    ours = int(fitted.kernels[5].max()) <= MAX_CHANNELS and int(fitted.kernels[1].max()) <= MAX_TAPS
    kernel = _kernel() if ours else None
    if kernel is None:
        out = reference_transform(panel, fitted, n_jobs)
        return out if wanted is None else np.where(np.asarray(wanted, dtype=bool), out, 0.0)
    return _run(kernel, prepared(panel, fitted.normalise), fitted.kernels, wanted, n_jobs)


def _run(kernel, X: np.ndarray, kernels: tuple[np.ndarray, ...], wanted, n_jobs: int) -> np.ndarray:
    weights, lengths, biases, dilations, paddings, n_channel_indices, channel_indices = (
        np.ascontiguousarray(a, dtype=np.float32 if i in (0, 2) else np.int32) for i, a in enumerate(kernels)
    )
    n_series, n_channels, length = X.shape
    n_features = 2 * len(lengths)
    wanted = np.ones(n_features, dtype=np.uint8) if wanted is None else np.ascontiguousarray(wanted, dtype=np.uint8)
    out = np.zeros((n_series, n_features), dtype=np.float64)

    def run(first: int, last: int) -> int:
        return kernel(
            X, first, last, n_channels, length, weights, lengths, biases, dilations, paddings,
            n_channel_indices, channel_indices, len(lengths), wanted, out,
        )  # fmt: skip

    compiled.run_on_threads(run, n_series, n_jobs, "ROCKET")
    return out


def reference_transform(panel: np.ndarray, fitted, n_jobs: int = 1) -> np.ndarray:
    """The same features from sktime's own kernel (numba, ``n_jobs`` threads), float64."""
    from numba import get_num_threads, set_num_threads
    from sktime.transformations.rocket._rocket_numba import _apply_kernels

    X = prepared(panel, fitted.normalise)  # as Rocket._transform
    previous = get_num_threads()
    set_num_threads(max(1, min(n_jobs, previous)))
    try:
        return _apply_kernels(X, fitted.kernels).astype(np.float64)
    finally:
        set_num_threads(previous)
