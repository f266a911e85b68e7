"""MINIROCKET features from sktime's fitted parameters, with our own C kernel.

sktime's ``_transform_multi`` (numba) is the reference: ``minirocket.c`` does the same
float32 arithmetic in the same order, so the features are bit for bit the same (a test
checks it), but without a temporary array per kernel and bias, and vectorised by the C
compiler, which makes it ~3x faster (``benchmarks/bench_recognition.py``). It can also
compute only some features: a fitted Detach-ROCKET keeps ~1 % of them, so at prediction
time only the kernels and dilations that own a kept feature are run.

The arithmetic, per series X (channels x samples) and dilation d: A = -X, G = 3X, shifted
copies G_j(t) = G(t + (j - 4) d) for j = 0..8 (0 outside the series), C_alpha the sum of
the nine shifted A. Each of the 84 kernels (3 of the 9 taps weighted 3, the others -1) is
C = C_alpha + G_i0 + G_i1 + G_i2 summed over its channel combination, and each of its
biases b gives the proportion of positive values, mean(C > b), over the whole series or,
for every other kernel, without the padding at both ends.

The kernel is built and run on threads by ``compiled.py``; without a compiler sktime's
kernel is used instead (same features, slower) and a warning says so.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Literal

import numpy as np

from skillbank.learning.rocket import compiled

SOURCE = Path(__file__).with_name("minirocket.c")


# minirocket_transform(X, first, last, n_channels, length, n_channels_per_combination, channel_indices,
# dilations, n_dilations, n_features_per_dilation, biases, wanted, n_features, series_stride,
# feature_stride, out)
FUNCTION, SIGNATURE = "minirocket_transform", "p ll ii pppipp p lll p"


@cache
def _kernel():
    """The compiled kernel, or None (with a warning) where nothing can compile it."""
    lib = compiled.library(SOURCE, "MINIROCKET features")
    return None if lib is None else compiled.bind(lib, FUNCTION, SIGNATURE)


def transform(
    panel: np.ndarray,
    parameters: tuple[np.ndarray, ...],
    wanted: np.ndarray | None = None,
    n_jobs: int = 1,
    order: Literal["C", "F"] = "C",
) -> np.ndarray:
    """Features (n_series, n_features) of ``panel`` (n_series, channels, samples) for sktime's
    fitted MINIROCKET ``parameters``: sktime's float32 values, as float64 (what the ridge
    maths needs, without a copy); with ``wanted`` (bool per feature) only those are
    computed, the others are 0. ``n_jobs`` threads share the series. ``order`` "F" lays
    each feature's values side by side (what the fit's ridge maths reads: a Gram matrix,
    features detached by rows, without a transposed copy)."""
    counts, channels, dilations, per_dilation, biases = (np.ascontiguousarray(p) for p in parameters)
    X = np.ascontiguousarray(panel, dtype=np.float32)
    n_series, n_channels, length = X.shape
    if 8 * int(dilations.max()) >= length:
        raise ValueError(
            f"series of {length} samples are too short for dilation {int(dilations.max())}: "
            "transform series of the length the model was fitted on"
        )
    kernel = _kernel()
    if kernel is None:
        out = reference_transform(X, parameters, n_jobs).astype(np.float64)
        out = out if wanted is None else np.where(np.asarray(wanted, dtype=bool), out, 0.0)
        return np.asarray(out, order=order)
    wanted = np.ones(len(biases), dtype=np.uint8) if wanted is None else np.ascontiguousarray(wanted, dtype=np.uint8)
    counts, channels, dilations, per_dilation = (
        a.astype(np.int32) for a in (counts, channels, dilations, per_dilation)
    )
    biases = biases.astype(np.float32)
    out = np.zeros((n_series, len(biases)), dtype=np.float64, order=order)
    series_stride, feature_stride = (len(biases), 1) if order == "C" else (1, n_series)

    def run(first: int, last: int) -> int:
        return kernel(
            X, first, last, n_channels, length, counts, channels, dilations, len(dilations),
            per_dilation, biases, wanted, len(biases), series_stride, feature_stride, out,
        )  # fmt: skip

    compiled.run_on_threads(run, n_series, n_jobs, "MINIROCKET")
    return out


def reference_transform(panel: np.ndarray, parameters: tuple[np.ndarray, ...], n_jobs: int = 1) -> np.ndarray:
    """The same features from sktime's own kernel (numba, ``n_jobs`` threads)."""
    from numba import get_num_threads, set_num_threads
    from sktime.transformations.rocket._minirocket_multi_numba import _transform_multi

    previous = get_num_threads()
    set_num_threads(max(1, min(n_jobs, previous)))
    try:
        return _transform_multi(np.ascontiguousarray(panel, dtype=np.float32), tuple(parameters))
    finally:
        set_num_threads(previous)
