"""Segmentation learnt from confirmed cuts (issue 18, part 3): how near the truth the held-out
plan's task demonstrations are cut with the library's calibration, and after a simulated
person confirmed the true cuts of N = 1, 3, 5 task demonstrations of the default plan (the
dev split: the settings are learnt there only, skillbank.learning.confirmed_cuts), and of
all of them. Which dev
tasks are confirmed is drawn DRAWS times per N (seeded); the held-out figures of each draw
are summarised by their median and range. A cut is found when a proposed one is matched to
it within 0.5 s, one to one, as the segmentation reports match them (score_boundaries).

Needs `make run` first (SKILLBANK_HOME, default datasets/: the default and held-out plans and
the models); reads the home, writes nothing.

    python benchmarks/bench_segment_learning.py [--draws 5]
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skillbank.home import Home  # noqa: E402
from skillbank.lake import PREPROCESSED, RAW_RECORDINGS, table_path  # noqa: E402
from skillbank.learning.confirmed_cuts import TOLERANCE_S, ConfirmedCuts, confirmed_cuts, learn_from_cuts  # noqa: E402
from skillbank.learning.recognition import library_calibration, load_recognizer, remembering  # noqa: E402
from skillbank.recordings.bag import read_ground_truth  # noqa: E402
from skillbank.segmentation.change_points import score_boundaries  # noqa: E402

CONFIRMED = (1, 3, 5)


def true_cuts(home: Home, catalogue: pd.DataFrame, split: str) -> list[ConfirmedCuts]:
    """The task demonstrations of a split, each with the simulator's true cuts: what a
    person who confirms the truth would have decided."""
    out = []
    tasks = catalogue[(catalogue["kind"] == "task") & (catalogue["split"] == split)].sort_values("recording_id")
    for row in tasks.itertuples():
        table = pd.read_parquet(table_path(home.lake, PREPROCESSED, row.recording_id))
        starts = [float(s["start_s"]) for s in read_ground_truth(home.root / str(row.path))["skills"]]
        out.append(confirmed_cuts(row.recording_id, table["t"].to_numpy(), table[["x", "y", "z"]].to_numpy(), starts))
    return out


def held_out_figures(recognizer, config, heldout: list[ConfirmedCuts]) -> dict:
    """Share of the true cuts found within the tolerance, the median distance of a true cut
    from the nearest proposed one, mean boundary F1 and share with the right count."""
    matched, distances, f1, right = 0, [], [], []
    for c in heldout:
        found = np.asarray(recognizer.cuts(c.t, c.xyz, config), dtype=float)
        score = score_boundaries(found, c.cuts_s, TOLERANCE_S)
        matched += score.matched
        distances += [float(np.abs(found - cut).min()) if len(found) else np.inf for cut in c.cuts_s]
        f1.append(score.f1)
        right.append(score.count_right)
    return {
        "within": matched / len(distances),
        "median_s": float(np.median(distances)),
        "f1": float(np.mean(f1)),
        "count_right": float(np.mean(right)),
    }


def learnt_settings(calibration, recognizer, dev: list[ConfirmedCuts], n: int, draws: int) -> list:
    """For each seeded draw of ``n`` dev tasks: the calibration learnt from their true cuts."""
    out = []
    for draw in range(draws):
        chosen = np.random.default_rng(draw).choice(len(dev), size=n, replace=False)
        out.append(learn_from_cuts(calibration, [dev[i] for i in sorted(chosen)], recognizer.cuts))
    return out


def spread(values) -> str:
    return f"{statistics.median(values):.3f} [{min(values):.3f}-{max(values):.3f}]"


def table_row(confirmed, figures: list[dict], learnt_from: list[dict]) -> str:
    """One row of the table: the held-out figures of every draw, the dev error before and after."""
    before = statistics.median(d["error_before_s"] for d in learnt_from)
    after = statistics.median(d["error_after_s"] for d in learnt_from)
    scales = sorted({f"{d['penalty_scale']:g}, {d['refine_scale']:g}" for d in learnt_from})
    cells = [spread([f[name] for f in figures]) for name in ("within", "median_s", "f1", "count_right")]
    left_out = [d for d in learnt_from if d["left_out_error_s"] is not None]
    checked = (
        f"{statistics.median(d['left_out_error_s'] for d in left_out):.3f} vs "
        f"{statistics.median(d['library_left_out_error_s'] for d in left_out):.3f}"
        if left_out
        else "- (one: none to leave out)"
    )
    adopted = sum(bool(d["adopted"]) for d in learnt_from)
    return (
        f"| {confirmed} | {' | '.join(cells)} | {before:.3f} -> {after:.3f} | {'; '.join(scales)} "
        f"| {checked} | {adopted}/{len(learnt_from)} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=5)
    args = parser.parse_args()
    started = time.perf_counter()
    home = Home.from_env()
    catalogue = pd.read_parquet(table_path(home.lake, RAW_RECORDINGS))
    recognizer = remembering(load_recognizer(home.models))  # each piece scored once across settings
    calibration = library_calibration(home.models, recognizer.version)
    if calibration is None:
        sys.exit("the current model has no calibrated segmentation: `make run` first")
    dev, heldout = true_cuts(home, catalogue, "dev"), true_cuts(home, catalogue, "heldout")
    n_cuts = sum(len(c.cuts_s) for c in heldout)
    print(
        f"model {recognizer.version}: held-out task demonstrations {len(heldout)} ({n_cuts} true cuts), "
        f"dev task demonstrations {len(dev)}; a cut is found within {TOLERANCE_S} s; {args.draws} draws per N"
    )
    print(
        "| confirmed (dev) | held-out cuts within 0.5 s | median cut error (s) | boundary F1 | count right "
        "| dev error before -> after (s) | penalty x, refine x | left out: learnt vs library (s) | adopted |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    base = held_out_figures(recognizer, calibration.config(), heldout)
    print(
        f"| 0 (library) | {base['within']:.3f} | {base['median_s']:.3f} | {base['f1']:.3f} "
        f"| {base['count_right']:.3f} | - | 1, 1 | - | - |"
    )
    for n in (*CONFIRMED, len(dev)):  # then every dev task: what the dev split can teach at most
        learnt = learnt_settings(calibration, recognizer, dev, n, args.draws if n < len(dev) else 1)
        figures = [held_out_figures(recognizer, c.config(), heldout) for c in learnt]
        print(table_row(n if n < len(dev) else f"all {n}", figures, [c.learnt_from for c in learnt]))
    print(f"medians over draws [min-max]; ran in {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
