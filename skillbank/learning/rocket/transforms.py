"""The ROCKET family from sktime, on numpy panels (n_series, n_channels, n_samples).

sktime compiles its kernels with numba on first use; keep NUMBA_CACHE_DIR on a writable,
persistent path (the Makefile and tests do) so that is paid once per machine.

MINIROCKET's fitted state is five arrays (channel combinations, dilations, features per
dilation, biases); ``minirocket.transform`` computes the features from them (bit for bit
sktime's), so a model saved as arrays gives the very features it was trained on. ROCKET's
and MULTIROCKET's come from sktime's fitted transforms through ``rocket.transform`` and
``multirocket.transform`` (also bit for bit sktime's); ``features`` is sktime's own path.
"""

from __future__ import annotations

import numpy as np

KINDS = ("minirocket", "rocket", "multirocket")
MINIROCKET_PARAMETERS = (
    "num_channels_per_combination",
    "channel_indices",
    "dilations",
    "num_features_per_dilation",
    "biases",
)


def make_transform(kind: str, num_kernels: int, random_state: int, n_jobs: int = 1):
    from sktime.transformations.panel.rocket import MiniRocketMultivariate, MultiRocketMultivariate, Rocket

    if kind == "minirocket":
        return MiniRocketMultivariate(num_kernels=num_kernels, random_state=random_state, n_jobs=n_jobs)
    if kind == "rocket":
        return Rocket(num_kernels=num_kernels, random_state=random_state, n_jobs=n_jobs)
    if kind == "multirocket":
        return MultiRocketMultivariate(num_kernels=num_kernels, random_state=random_state, n_jobs=n_jobs)
    raise ValueError(f"transform must be one of {KINDS}, not {kind!r}")


def features(transform, panel: np.ndarray) -> np.ndarray:
    """Features (n_series, n_features) float64 of a fitted sktime transform."""
    out = transform.transform(np.ascontiguousarray(panel, dtype=np.float64))
    return np.ascontiguousarray(np.asarray(out, dtype=np.float64))
