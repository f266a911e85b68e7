"""Recognition speed: the Detach-ROCKET fit with the naive SFD beside the fast one, on the
same data in one run, and the latency of classifying one new demonstration.

Data: the default plan's training set (11 skills x 2 expert templates x 100 augmentations)
from a home where `make run` has run (SKILLBANK_HOME, default datasets/).

    python benchmarks/bench_recognition.py [--repeats 3]
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skillbank.home import Home  # noqa: E402
from skillbank.recognition import RecognitionConfig, fit_novelty, load_recognizer, panel, save_classifier, save_novelty  # noqa: E402
from skillbank.rocket.detach import DetachRocketClassifier  # noqa: E402

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    home = Home.from_env()
    training = pd.read_parquet(home.lake / "training_set.parquet")
    library = pd.read_parquet(home.lake / "skill_library.parquet")
    print(f"training set: {len(training)} series x 3 channels x {len(training['x'].iloc[0])} samples, "
          f"{training['skill'].nunique()} skills")

    from skillbank.rocket.transforms import make_transform, minirocket_features

    warm = make_transform("minirocket", 840, 0, 2).fit(panel(training)[:20])  # numba compiled (or loaded) before timing
    minirocket_features(panel(training)[:20], warm.parameters, 2)
    fits = {}
    for method in ("naive", "fast"):
        config = RecognitionConfig()
        walls, model = [], None
        for _ in range(args.repeats if method == "fast" else 1):  # the naive fit is slow: once
            t0 = time.perf_counter()
            model = DetachRocketClassifier(config.transform, config.num_kernels, config.drop_fraction, config.trade_off,
                                           sfd_method=method, random_state=config.random_state, n_jobs=config.n_jobs)

            model.fit(panel(training), training["skill"].to_numpy(), groups=training["template_id"].to_numpy())
            walls.append(time.perf_counter() - t0)
        fits[method] = model
        t = model.timings_
        print(f"  fit, {method:5s} SFD: {statistics.median(walls):6.2f} s  (transform {t['transform_s']:.2f} s, "
              f"SFD {t['sfd_s']:.2f} s, refit {t['refit_s']:.2f} s; kept {model.n_kept_} of {model.sfd_.n_active[0]})")
    naive, fast = fits["naive"], fits["fast"]
    same = np.array_equal(naive.feature_mask_, fast.feature_mask_) and np.array_equal(naive.sfd_.accuracy, fast.sfd_.accuracy)
    print(f"  same kept features and SFD curve: {same}; SFD speed-up {naive.timings_['sfd_s'] / fast.timings_['sfd_s']:.1f}x, "
          f"whole fit {naive.timings_['fit_s'] / fast.timings_['fit_s']:.1f}x")
    if not same:
        raise SystemExit("the fast SFD did not give the naive SFD's features: a bug")

    with tempfile.TemporaryDirectory() as tmp:
        config = RecognitionConfig()
        save_classifier(Path(tmp), "bench", fast, config, {"length": int(library["length"].iloc[0]), "alignment": str(library["alignment"].iloc[0])})
        save_novelty(Path(tmp), "bench", fit_novelty(fast, training, config))
        t0 = time.perf_counter()
        recognizer = load_recognizer(Path(tmp))
        load_s = time.perf_counter() - t0
        demo = pd.read_parquet(home.lake / "trajectories" / f"{training['template_id'].iloc[0]}.parquet")
        t, xyz = demo["t"].to_numpy(), demo[["x", "y", "z"]].to_numpy()
        recognizer.classify(t, xyz)  # warm
        walls = []
        for _ in range(20):
            t0 = time.perf_counter()
            recognizer.classify(t, xyz)
            walls.append(time.perf_counter() - t0)
    print(f"  classify one demonstration ({len(t)} samples at 1 kHz, preprocessing included): "
          f"median {1e3 * statistics.median(walls):.1f} ms after a {load_s:.2f} s model load")

if __name__ == "__main__":
    main()
