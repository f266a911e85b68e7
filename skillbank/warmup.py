"""What the first run would otherwise stop to compile, done once by `make install`: our C
kernels of the ROCKET family built with cc and checked against sktime's on this machine,
and the numba functions the pipeline calls (sktime's kernels, our template distance)
compiled into their cache (NUMBA_CACHE_DIR). Each is a small fit on random series; with the
caches warm it takes seconds.

    python -m skillbank.warmup
"""

from __future__ import annotations

import time

import numpy as np


def main() -> None:
    from skillbank.learning.rocket.detach import DetachRocketClassifier
    from skillbank.learning.rocket.transforms import KINDS
    from skillbank.learning.template_distance import distances, shapes

    started = time.perf_counter()
    rng = np.random.default_rng(0)
    X, y = rng.normal(size=(24, 3, 120)), np.repeat([0, 1, 2], 8)
    for kind in KINDS:
        for implementation in ("fast", "naive"):
            DetachRocketClassifier(transform=kind, num_kernels=420, implementation=implementation).fit(X, y).predict(X)
    series = shapes(rng.normal(size=(4, 60, 3)))
    distances(series, series)
    print(f"kernels built and checked, numba functions compiled: {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
