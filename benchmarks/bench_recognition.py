"""Recognition speed: the straightforward Detach-ROCKET fit (sktime's MINIROCKET kernel,
RidgeClassifierCV, a Ridge refitted at every SFD step) beside ours, on the same data in one
run, with the same kept features required; then the latency of classifying one new
demonstration. Goals: the whole fit in <= 0.10 of the naive fit's time (issue #17; >= 4x
faster in issue #4), classification <= 50 ms. Then ROCKET's and MULTIROCKET's features of
the whole training set (the rocket_variants report's sizes) from sktime's kernels and from
ours, runs alternating, the same features required (np.array_equal); goal >= 4x faster.

Data: the default plan's training set (11 skills x 2 expert templates x 100 augmentations)
from a home where `make run` has run (SKILLBANK_HOME, default datasets/).

    python benchmarks/bench_recognition.py [--repeats 3] [--transforms-only]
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
from skillbank.lake import SKILL_LIBRARY, TRAINING_SET, TRAJECTORIES, table_path  # noqa: E402
from skillbank.learning.model_store import ModelError, read_manifest  # noqa: E402
from skillbank.learning.preprocess import PreprocessConfig  # noqa: E402
from skillbank.learning.recognition import (  # noqa: E402
    CLASSIFIER,
    RecognitionConfig,
    fit_novelty,
    load_recognizer,
    panel,
    save_classifier,
    save_novelty,
)
from skillbank.learning.rocket.detach import DetachRocketClassifier  # noqa: E402


def templates_preprocessing(home: Home) -> PreprocessConfig:
    """How the pipeline preprocessed the lake's templates, as its current classifier recorded
    it (the defaults without one, or for a model stored before it was recorded)."""
    try:
        return PreprocessConfig(**read_manifest(home.models, CLASSIFIER)["params"].get("preprocess", {}))
    except ModelError:
        return PreprocessConfig()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--transforms-only", action="store_true", help="only ROCKET and MULTIROCKET beside sktime")
    args = parser.parse_args()
    home = Home.from_env()
    training = pd.read_parquet(table_path(home.lake, TRAINING_SET))
    library = pd.read_parquet(table_path(home.lake, SKILL_LIBRARY))
    print(
        f"training set: {len(training)} series x 3 channels x {len(training['x'].iloc[0])} samples, "
        f"{training['skill'].nunique()} skills"
    )
    if args.transforms_only:
        transforms_beside_sktime(panel(training), args.repeats, RecognitionConfig().n_jobs)
        return

    from skillbank.learning.rocket import minirocket
    from skillbank.learning.rocket.transforms import make_transform

    X = panel(training)
    warm = make_transform("minirocket", 840, 0, 2).fit(
        X[:20]
    )  # numba compiled (or loaded), C kernel built, before timing
    minirocket.reference_transform(X[:20], warm.parameters, 2), minirocket.transform(X[:20], warm.parameters)
    fast = fits_beside_naive(X, training, args.repeats)
    classification_latency(home, fast, training, library)
    transforms_beside_sktime(X, args.repeats, RecognitionConfig().n_jobs)


def fits_beside_naive(X: np.ndarray, training: pd.DataFrame, repeats: int) -> DetachRocketClassifier:
    """The naive and the fast fit, ``repeats`` times each, timed step by step; the fast
    model, once it is the naive one's (SystemExit if not)."""
    config = RecognitionConfig()
    fits, walls = {}, {}
    for implementation in ("naive", "fast"):
        walls[implementation] = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            model = DetachRocketClassifier(
                config.transform,
                config.num_kernels,
                config.drop_fraction,
                config.trade_off,
                implementation=implementation,
                random_state=config.random_state,
                n_jobs=config.n_jobs,
                min_kept_fraction=config.min_kept_fraction,  # as the production model is fitted
            )
            model.fit(X, training["skill"].to_numpy(), groups=training["template_id"].to_numpy())
            walls[implementation].append(time.perf_counter() - t0)
            fits.setdefault(implementation, []).append(model.timings_)
        timings = {k: statistics.median(t[k] for t in fits[implementation]) for k in model.timings_}
        print(
            f"  fit, {implementation:5s}: median {statistics.median(walls[implementation]):6.2f} s of {repeats} "
            f"(transform {timings['transform_s']:.2f} s, scaling + alpha {timings['alpha_s']:.2f} s, "
            f"SFD {timings['sfd_s']:.2f} s, "
            f"refit {timings['refit_s']:.2f} s; "
            f"kept {model.n_kept_} of {model.sfd_.n_active[0]})"
        )
        fits[implementation + "_model"] = model
    naive, fast = fits["naive_model"], fits["fast_model"]
    same = (
        np.array_equal(naive.feature_mask_, fast.feature_mask_)
        and np.array_equal(naive.sfd_.accuracy, fast.sfd_.accuracy)
        and naive.full_alpha_ == fast.full_alpha_
        and np.array_equal(naive.predict(X[::50]), fast.predict(X[::50]))
    )
    ratio = {
        k: statistics.median(n[k] for n in fits["naive"]) / statistics.median(f[k] for f in fits["fast"])
        for k in ("transform_s", "alpha_s", "sfd_s")
    }
    whole = statistics.median(walls["fast"]) / statistics.median(walls["naive"])
    print(
        f"  same alpha, kept features, SFD curve and predictions: {same}; transform {ratio['transform_s']:.1f}x, "
        f"scaling + alpha {ratio['alpha_s']:.1f}x, SFD {ratio['sfd_s']:.1f}x, whole fit {1 / whole:.1f}x faster: "
        f"fast / naive = {whole:.2f} (goal <= 0.10)"
    )
    if not same:
        raise SystemExit("the fast fit did not give the naive fit's model: a bug")
    return fast


def classification_latency(
    home: Home, fast: DetachRocketClassifier, training: pd.DataFrame, library: pd.DataFrame
) -> None:
    """The fast model stored and loaded as the pipeline does, then timed classifying one
    template's recording, preprocessing included."""
    with tempfile.TemporaryDirectory() as tmp:
        config = RecognitionConfig()
        save_classifier(
            Path(tmp),
            "bench",
            fast,
            config,
            {"length": int(library["length"].iloc[0]), "alignment": str(library["alignment"].iloc[0])},
            templates_preprocessing(home),
        )
        save_novelty(Path(tmp), "bench", fit_novelty(fast, training, config, library))
        t0 = time.perf_counter()
        recognizer = load_recognizer(Path(tmp))
        load_s = time.perf_counter() - t0
        demo = pd.read_parquet(table_path(home.lake, TRAJECTORIES, training["template_id"].iloc[0]))
        t, xyz = demo["t"].to_numpy(), demo[["x", "y", "z"]].to_numpy()
        recognizer.classify(t, xyz)  # warm
        latency = []
        for _ in range(20):
            t0 = time.perf_counter()
            recognizer.classify(t, xyz)
            latency.append(time.perf_counter() - t0)
    print(
        f"  classify one demonstration ({len(t)} samples at 1 kHz, preprocessing included, "
        f"{fast.n_kept_} kept features computed): median {1e3 * statistics.median(latency):.1f} ms "
        f"after a {load_s:.2f} s model load (goal <= 50 ms)"
    )


def transforms_beside_sktime(X: np.ndarray, repeats: int, n_jobs: int) -> None:
    """ROCKET and MULTIROCKET features of X from sktime's transform and from our kernels,
    as many runs of each, alternating (so a busy machine slows both alike); medians, the
    ratio, and the features required equal in every run."""
    from skillbank.evaluation.recognition import MULTIROCKET_KERNELS
    from skillbank.learning.rocket import multirocket, rocket
    from skillbank.learning.rocket.transforms import make_transform

    for kind, ours, kernels in (
        ("rocket", rocket, RecognitionConfig().num_kernels),
        ("multirocket", multirocket, MULTIROCKET_KERNELS),
    ):
        fitted = make_transform(kind, kernels, 0, n_jobs).fit(X)
        (
            fitted.transform(X[:4]),
            ours.transform(X[:4], fitted, n_jobs=n_jobs),
        )  # numba loaded, C kernel built and checked
        runs = {
            "sktime": lambda fitted=fitted: np.asarray(fitted.transform(X), dtype=np.float64),
            "ours": lambda fitted=fitted, ours=ours: ours.transform(X, fitted, n_jobs=n_jobs),
        }
        seconds, same = {name: [] for name in runs}, True
        for _ in range(repeats):
            out = {}
            for name, run in runs.items():
                t0 = time.perf_counter()
                out[name] = run()
                seconds[name].append(time.perf_counter() - t0)
            same &= np.array_equal(out["sktime"], out["ours"])
        sktime_s, ours_s = statistics.median(seconds["sktime"]), statistics.median(seconds["ours"])
        print(
            f"  {kind} features ({kernels} kernels, {out['ours'].shape[1]} features, {n_jobs} threads): sktime median "
            f"{sktime_s:.2f} s, ours {ours_s:.2f} s of {repeats}: {sktime_s / ours_s:.1f}x faster (goal >= 4x); "
            f"same features: {same}"
        )
        if not same:
            raise SystemExit(f"our {kind} kernel did not give sktime's features: a bug")


if __name__ == "__main__":
    main()
