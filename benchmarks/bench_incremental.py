"""Incremental `skillbank run`: only what changed, beside a run that makes everything.

Issue #17. In one run, on a temporary home made from the recordings of a home where
`make run` has run (SKILLBANK_HOME, default datasets/; the home itself is not touched):
  scratch    `skillbank run` on the recordings alone: every asset made (the baseline, what
             every `skillbank run` did before it made only what changed)
  unchanged  `skillbank run` again, nothing new (goal <= 15 s)
  one new    a lab's new recording dropped into the inbox (the motion of a simulated one,
             re-stamped, no ground truth), then `skillbank run` (goal <= 60 s): its own
             tables and proposal, the catalogue and the library; no model, no report
Each is the `skillbank` command in a fresh process, as a person types it (start-up
included); medians of --repeats for the last two, and their ratio to the first.

    python benchmarks/bench_incremental.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skillbank.home import Home  # noqa: E402
from skillbank.recordings.bag import read_recording, write_recording  # noqa: E402

SKILLBANK = str(Path(sys.executable).parent / "skillbank")
GOALS_S = {"unchanged": 15.0, "one new": 60.0}


def timed_run(home: Home) -> tuple[float, dict]:
    env = {k: v for k, v in os.environ.items() if k != "DAGSTER_HOME"} | {"SKILLBANK_HOME": str(home.root)}
    started = time.perf_counter()
    done = subprocess.run([SKILLBANK, "run", "--json"], capture_output=True, text=True, env=env)
    seconds = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"skillbank run failed ({done.returncode}): {done.stderr[-2000:]}")
    return seconds, json.loads(done.stdout)


def made(summary: dict) -> str:
    assets = sorted({a for run in summary["runs"] for a in run["assets"]})
    return f"{len(summary['runs'])} runs" + (f": {', '.join(assets)}" if assets else "")


def drop_lab_recording(source: Path, inbox: Path, n: int) -> None:
    """A new file in the inbox: ``source``'s motion, ``n`` hours later, no ground truth."""
    rec = read_recording(source)
    inbox.mkdir(parents=True, exist_ok=True)
    write_recording(inbox / f"lab session {n}.mcap", rec.state, int(rec.stamp_ns[0]) + n * 3600 * 10**9)
    time.sleep(6)  # settled (skillbank run waits for files changed in the last 5 s)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    source = Home.from_env()
    recordings = sorted(source.raw.rglob("*.mcap"))
    if not recordings:
        raise SystemExit(f"no recordings under {source.raw}: run `make run` first")
    with tempfile.TemporaryDirectory(prefix="bench_incremental_") as tmp:
        home = Home(Path(tmp) / "home")
        shutil.copytree(source.raw, home.raw)  # copy2 keeps the times: settled
        print(f"{len(recordings)} recordings of {source.raw}, in a home of their own", flush=True)
        scratch, summary = timed_run(home)
        print(f"  scratch  : {scratch:7.1f} s, {len(summary['runs'])} runs (every asset)", flush=True)
        times: dict[str, list[float]] = {"unchanged": [], "one new": []}
        for n in range(1, args.repeats + 1):
            seconds, summary = timed_run(home)
            times["unchanged"].append(seconds)
            print(f"  unchanged: {seconds:7.1f} s, {made(summary)}", flush=True)
            drop_lab_recording(recordings[-n], home.inbox, n)
            seconds, summary = timed_run(home)
            times["one new"].append(seconds)
            print(f"  one new  : {seconds:7.1f} s, {made(summary)}", flush=True)
        for what, seconds in times.items():
            median = statistics.median(seconds)
            print(
                f"{what}: median {median:.1f} s of {len(seconds)}, {median / scratch:.3f} of the run from scratch "
                f"({scratch / median:.0f}x faster; goal <= {GOALS_S[what]:g} s: {median <= GOALS_S[what]})"
            )


if __name__ == "__main__":
    main()
