"""Segmentation speed: our PELT (ruptures' KernelCPD, C) beside ruptures' Pelt(model="rbf")
(Python) on a task demonstration of the default plan at x10 downsampling (100 Hz), same
change points required; our binary segmentation beside ruptures' Binseg; then how our PELT
grows with length (20, 60, 300 s at 100 Hz, task demonstrations one after the other).
Goal (issue #5): >= 15x faster than ruptures' Pelt with the same change points.

Needs `make run` first (SKILLBANK_HOME, default datasets/).

    python benchmarks/bench_segment.py [--repeats 5]
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import ruptures as rpt

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from timing import median_time  # noqa: E402  (benchmarks/timing.py, beside this script)

from skillbank.home import Home  # noqa: E402
from skillbank.lake import RAW_RECORDINGS, TRAJECTORIES, table_path  # noqa: E402
from skillbank.learning.preprocess import preprocess  # noqa: E402
from skillbank.segmentation.change_points import (
    SegmentConfig,
    binseg,
    min_size_samples,
    pelt,
    pelt_reference,
    rbf_gamma,
    standardise,
)  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    home = Home.from_env()
    catalogue = pd.read_parquet(table_path(home.lake, RAW_RECORDINGS))
    tasks = []
    for recording_id in catalogue.loc[catalogue["kind"] == "task", "recording_id"]:
        table = pd.read_parquet(table_path(home.lake, TRAJECTORIES, recording_id))
        tasks.append((recording_id, preprocess(table["t"].to_numpy(), table[["x", "y", "z"]].to_numpy())[1]))
    recording_id, xyz = min(tasks, key=lambda task: len(task[1]))  # the shortest: ruptures' Pelt is slow
    config = SegmentConfig()
    signal, min_size = standardise(xyz), min_size_samples(config.min_size_s, 100.0)
    gamma, pen = rbf_gamma(signal), config.penalty_s * 100.0
    print(f"{recording_id}: {len(signal)} samples at 100 Hz, penalty {config.penalty_s} s, min_size {min_size}")

    ours_s, ours = median_time(lambda: pelt(signal, pen, min_size, gamma), args.repeats)
    theirs_s, theirs = median_time(lambda: pelt_reference(signal, pen, min_size, gamma), 1)  # minutes: once
    print(
        f"  PELT: ours {1e3 * ours_s:.1f} ms (median of {args.repeats}) vs ruptures' Pelt {theirs_s:.1f} s: "
        f"{theirs_s / ours_s:.0f}x faster (goal >= 15x); same change points: {ours == theirs} {ours}"
    )
    if ours != theirs:
        raise SystemExit("our PELT did not give ruptures' change points")

    ours_s, ours = median_time(lambda: binseg(signal, 2, min_size, gamma), args.repeats)
    theirs_s, theirs = median_time(
        lambda: (
            rpt.Binseg(model="rbf", min_size=min_size, jump=1, params={"gamma": gamma})
            .fit(signal)
            .predict(n_bkps=2)[:-1]
        ),
        1,
    )
    print(
        f"  binary segmentation, 2 changes: ours {1e3 * ours_s:.0f} ms vs ruptures' Binseg {theirs_s:.2f} s: "
        f"{theirs_s / ours_s:.0f}x; same change points: {ours == theirs}"
    )

    joined = np.vstack([x for _, x in tasks])
    for seconds in (20, 60, 300):
        part = standardise(joined[: seconds * 100])
        wall, changes = median_time(lambda part=part: pelt(part, pen, min_size, rbf_gamma(part)), args.repeats)
        print(f"  PELT on {seconds:3d} s ({len(part)} samples): {1e3 * wall:7.1f} ms, {len(changes)} change points")


if __name__ == "__main__":
    main()
