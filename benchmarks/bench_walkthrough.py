"""The new_motion walkthrough of docs/review.md, measured (issue 18): a non-expert teaches a
figure eight, the promotion gate judges each re-trained model, and the figure-eight
templates are read beside the library's known skills with and without the jitter of the
augmentation (``AugmentConfig.jitter_scale`` 1, the default, against 0).

In one run, on a copy of a home where `make run` has run (SKILLBANK_HOME, default
datasets/; the home itself is not touched): plan new_motion simulated into it and taken in;
the operator answers from the simulator's ground truth, as `skillbank review` commands:
  answer 1  the task line_then_eight: the cut where the eight begins, line_px, then the
            eight declared the new skill figure_eight
  answer 2  the first lone figure eight: one segment, declared figure_eight
After each, `skillbank run` and the gate's verdict; then where the task is cut now. For the library after answer 2,
classifiers fitted with and without jitter read the non-expert single skills of the
default plan (dev: where jitter_scale was chosen) and of the held-out plan, and the two
lone figure eights (the first is a template, the second unseen).

    python benchmarks/bench_walkthrough.py
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from skillbank.home import Home  # noqa: E402

SKILLBANK = str(Path(sys.executable).parent / "skillbank")
TASK = "new_motion-operator_1-line_then_eight-01"
LONE = ("new_motion-operator_1-figure_eight-01", "new_motion-operator_1-figure_eight-02")


def cli(home: Home, *args: str) -> str:
    env = {k: v for k, v in os.environ.items() if k != "DAGSTER_HOME"} | {"SKILLBANK_HOME": str(home.root)}
    done = subprocess.run([SKILLBANK, *args], capture_output=True, text=True, env=env)
    if done.returncode != 0:
        raise SystemExit(f"skillbank {' '.join(args)} failed ({done.returncode}): {done.stderr[-2000:]}")
    return done.stdout


def answer(home: Home, recording: str, cuts: list[float], labels: list[tuple[str, str]]) -> None:
    """The operator's decision: the cuts, then each segment (label or new-skill, skill)."""
    shown = json.loads(cli(home, "review", "show", recording, "--json"))
    cli(home, "review", "move", recording, "--change-points", *map(str, cuts), "--proposal", shown["proposal_id"],
        "--reviewer", "operator")  # fmt: skip
    for segment, (how, skill) in enumerate(labels):
        cli(home, "review", how, recording, str(segment), skill, "--reviewer", "operator")


def verdict_after(home: Home, label: str) -> None:
    started = time.perf_counter()
    summary = json.loads(cli(home, "run", "--json"))
    newest = max((home.models / "promotion_gate").glob("*.json"), key=lambda p: p.stat().st_mtime)
    verdict = json.loads(newest.read_text())
    from skillbank.learning.model_store import current_version

    current = current_version(home.models, "skill_classifier")
    print(f"{label}: `skillbank run` {time.perf_counter() - started:.0f} s, {len(summary['runs'])} runs")
    print(f"  gate on {verdict['candidate']}: {'passed' if verdict['passed'] else 'REFUSED'}: {verdict['reason']}")
    print(f"  current model: {current} ({'the candidate' if current == verdict['candidate'] else 'unchanged'})")


def readings_by_jitter(home: Home) -> None:
    """Known non-expert single skills and the lone eights, read by classifiers of the final
    library fitted with and without jitter (the same library, training seeds and fit)."""
    from skillbank.evaluation.gate import classifier_reader, readings
    from skillbank.learning.augment import AugmentConfig, training_table
    from skillbank.learning.recognition import RecognitionConfig, fit_classifier

    library = pd.read_parquet(home.lake / "skill_library.parquet")
    catalogue = pd.read_parquet(home.lake / "evaluation_recordings.parquet")
    singles = catalogue[(catalogue["kind"] == "skill") & (catalogue["role"] == "demo")]
    sets = {
        "dev non-expert single skills": singles[singles["plan"] == "thesis"],
        "held-out non-expert single skills": singles[singles["split"] == "heldout"],
        "lone figure eights": singles[singles["recording_id"].isin(LONE)],
    }
    tables = {
        r: pd.read_parquet(home.lake / "preprocessed" / f"{r}.parquet") for s in sets.values() for r in s.recording_id
    }
    print(f"templates: {library.groupby('skill').size().to_dict()}")
    for scale in (0.0, AugmentConfig().jitter_scale):
        training = training_table(library, AugmentConfig(jitter_scale=scale))
        clf = fit_classifier(training, RecognitionConfig(), library)
        read = classifier_reader(clf, int(library["length"].iloc[0]), str(library["alignment"].iloc[0]))
        level = float(training["jitter_sd"].iloc[0])  # the library series' unit: of a template's RMS radius
        line = [f"jitter_scale {scale:g} (level {100 * level:.2f} % of a template's size)"]
        for name, rows in sets.items():
            items = pd.DataFrame({"item_id": rows.recording_id, "recording_id": rows.recording_id, "skill": rows.label})
            items = items.assign(source="heldout", start_s=-np.inf, end_s=np.inf).reset_index(drop=True)
            got = np.array(readings(read, items, tables))
            right = got == items["skill"].to_numpy()
            pulled = int(((got == "figure_eight") & ~right).sum())
            line.append(
                f"{name} {right.sum()}/{len(right)} ({100 * right.mean():.0f} %, {pulled} misread as figure_eight)"
            )
        print("\n  ".join(line), flush=True)


def main() -> None:
    from skillbank.recordings.bag import read_ground_truth

    source = Home.from_env()
    with tempfile.TemporaryDirectory(prefix="skillbank-walkthrough-") as tmp:
        home = Home(Path(tmp) / "home")
        shutil.copytree(source.root, home.root, symlinks=True)
        cli(home, "simulate", "--plan", "new_motion")
        started = time.perf_counter()
        cli(home, "run", "--json")
        print(f"new_motion taken in: `skillbank run` {time.perf_counter() - started:.0f} s")
        truth = read_ground_truth(home.raw / "new_motion" / f"{TASK}.mcap")["skills"]
        answer(home, TASK, [truth[1]["start_s"]], [("label", "line_px"), ("new-skill", "figure_eight")])
        verdict_after(home, "answer 1 (the task's eight)")
        answer(home, LONE[0], [], [("new-skill", "figure_eight")])
        verdict_after(home, "answer 2 (a lone eight)")
        task_cut(home, truth[1]["start_s"])
        readings_by_jitter(home)


def task_cut(home: Home, boundary_s: float) -> None:
    """Where the current model's proposal cuts the task whose cut the operator confirmed."""
    proposal = pd.read_parquet(home.lake / "segment_proposals" / f"{TASK}.parquet").iloc[0]
    predicted = pd.read_parquet(home.lake / "segment_predictions" / f"{TASK}.parquet").sort_values("segment")
    cuts = [float(c) for c in proposal["change_points_s"]]
    off = min((abs(c - boundary_s) for c in cuts), default=float("nan"))
    print(
        f"the task re-proposed by model {proposal['model_version']}: cuts {[round(c, 2) for c in cuts]} s, "
        f"the truth {boundary_s:.2f} s ({off:.2f} s off); skills {list(predicted['skill'])}"
    )


if __name__ == "__main__":
    main()
