"""The learning curve of the review loop (issue 18, part 6): report ``loop_learning_curve``.

On a fresh home of its own: a session whose expert taught only some of the skills that
non-experts then demonstrate (alone and in a task), and a held-out plan of other people
demonstrating every skill. Simulated, then `skillbank run` once: the starting home. Copied
once per ordering of the queue (``skillbank.review.operator.ORDERINGS``: most useful first,
oldest first); in each copy, round after round, the ground-truth operator answers ``k``
recordings of the queue, then `skillbank run` (a fresh process, as a person types it) takes
the decisions in and re-trains through the real assets and the promotion gate; after each
round the models in use read the held-out single skills
(``skillbank.evaluation.learning_curve``). It stops when nothing is left to answer or after
``--rounds``.

Written: ``<lake>/reports/loop_learning_curve.parquet`` and ``.png`` beside it, the lake of
SKILLBANK_HOME (default datasets/), and a materialisation of the external asset
``reports/loop_learning_curve`` in that home's Dagster instance with the figure in its
metadata. Printed: each round, then the answers each ordering needed to reach oldest-first's
final accuracy and their ratio.

    python benchmarks/bench_learning_curve.py [--size small|full] [-k 6] [--rounds 20]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pandas as pd  # noqa: E402

from skillbank.evaluation.learning_curve import answers_to_reach, curve_frame, heldout_reading  # noqa: E402
from skillbank.home import REPO_ROOT, Home  # noqa: E402
from skillbank.review.operator import ORDERINGS, answer_round  # noqa: E402
from skillbank.review.promotions import GATE_FOLDER, read_verdict  # noqa: E402
from skillbank.review.queue import Review  # noqa: E402

REVIEWER = "ground truth"
# (plan, held-out plan) per size: the expert teaches three (small) or six (full) of the skills the others show
KNOWN = {
    "small": "[line_py, circle_ccw, z_mirrored]",
    "full": "[line_py, line_px, circle_ccw, circle_cw, s_shape, updown_y]",
}
SHOWN = {"small": "[line_py, line_px, circle_ccw, updown_z, z_mirrored]", "full": "all"}
PEOPLE = {"small": (2, 1, 1), "full": (3, 2, 2)}  # operators, repeats of each skill, repeats of each task
LOOP_PLAN = """\
name: loop
description: Learning-curve session - an expert teaches a few skills, non-experts show more
seed: 20260201
start_time: "2026-02-01T09:00:00Z"
workspace_centre_m: [0.52, 0.0, 0.25]
demonstrators:
  expert: {{draw: expert}}
population:
  operator: {{draw: novice, count: {operators}}}
tasks:
  task_a: [line_px, updown_z, circle_ccw]
recordings:
  - {{demonstrators: [expert], skills: {known}, repeats: 1, role: library}}
  - {{demonstrators: {operator_list}, skills: {shown}, repeats: {skill_repeats}, role: demo}}
  - {{demonstrators: {operator_list}, tasks: [task_a], repeats: {task_repeats}, role: demo, size_scale: 0.8}}
"""
HELDOUT_PLAN = """\
name: loop_heldout
description: Learning-curve held-out plan - other people show every skill, only ever tested on
seed: 20260202
split: heldout
start_time: "2026-02-02T09:00:00Z"
workspace_centre_m: [0.52, 0.0, 0.25]
population:
  tester: {{draw: novice, count: {operators}}}
recordings:
  - {{demonstrators: {tester_list}, skills: {shown}, repeats: 1, role: demo, size_scale: 0.9}}
"""


def plans(size: str) -> dict[str, str]:
    """{file name: YAML} of the session and its held-out plan at ``size``."""
    operators, skill_repeats, task_repeats = PEOPLE[size]
    people = {p: "[" + ", ".join(f"{p}_{i}" for i in range(1, operators + 1)) + "]" for p in ("operator", "tester")}
    return {
        "loop.yaml": LOOP_PLAN.format(
            operators=operators,
            known=KNOWN[size],
            shown=SHOWN[size],
            operator_list=people["operator"],
            skill_repeats=skill_repeats,
            task_repeats=task_repeats,
        ),
        "loop_heldout.yaml": HELDOUT_PLAN.format(operators=operators, tester_list=people["tester"], shown=SHOWN[size]),
    }


def skillbank(home: Home, *argv: str) -> float:
    """`skillbank ARGV` on ``home`` in a fresh process; its wall time, s. Exits on failure."""
    env = {k: v for k, v in os.environ.items() if k != "DAGSTER_HOME"} | {"SKILLBANK_HOME": str(home.root)}
    started = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "pipelines.app.cli", *argv], capture_output=True, text=True, env=env, cwd=REPO_ROOT
    )
    if done.returncode != 0:
        raise SystemExit(f"skillbank {' '.join(argv)} failed ({done.returncode}): {done.stderr[-2000:]}")
    return time.perf_counter() - started


def starting_home(root: Path, size: str, workers: int) -> Home:
    """The plans of ``size`` simulated into a new home at ``root``, then `skillbank run` once."""
    home = Home(root)
    for name, text in plans(size).items():
        (home.plans / name).parent.mkdir(parents=True, exist_ok=True)
        (home.plans / name).write_text(text)
        skillbank(home, "simulate", "--plan", str(home.plans / name), "--workers", str(workers))
    skillbank(home, "run")
    return home


def gate_reason(home: Home, since: float) -> str:
    """The promotion gate's verdict on the newest candidate judged after ``since`` (a time), or ''."""
    verdicts = [p for p in (home.models / GATE_FOLDER).glob("*.json") if p.stat().st_mtime >= since]
    newest = max(verdicts, key=lambda p: p.stat().st_mtime, default=None)
    verdict = read_verdict(home.models, newest.stem) if newest else None
    return str(verdict.get("reason", "")) if verdict else ""


def curve_of(
    start: Home, work: Path, ordering: str, k: int, rounds: int, say: Callable[[str], object] = print
) -> list[dict]:
    """The rounds of one ordering on a copy of ``start`` at ``work`` (rows of CURVE_COLUMNS)."""
    home = Home(work)
    shutil.copytree(start.root, home.root, symlinks=True)
    reading = heldout_reading(home)
    common = {"ordering": ordering, "promoted": False, "gate_reason": "", "run_s": 0.0}
    rows = [{**common, "round": 0, "answers": 0, "answered": [], **reading}]
    say(_line(rows[-1]))
    answers = 0
    for n in range(1, rounds + 1):
        answered = answer_round(Review(home), ordering, k, REVIEWER)
        if not answered:
            break
        answers += len(answered)
        before, started = reading["model_version"], time.time()
        seconds = skillbank(home, "run")
        reading = heldout_reading(home)
        rows.append(
            {
                **common,
                "round": n,
                "answers": answers,
                "answered": [a["recording_id"] for a in answered],
                **reading,
                "promoted": reading["model_version"] != before,
                "gate_reason": gate_reason(home, started),
                "run_s": seconds,
            }
        )
        say(_line(rows[-1]))
    return rows


def _line(row: dict) -> str:
    said = (
        f"  {row['ordering']:>6} round {row['round']}: {row['answers']:3d} answers, accuracy {row['accuracy']:.2f}, "
        f"known {row['known_accuracy']:.2f}, novelty F1 {row['novelty_f1']:.2f}, {row['skills']} skills, "
        f"model {row['model_version'][:12] or '-'}"
    )
    if row["round"]:
        said += f" ({'promoted' if row['promoted'] else 'kept'}; run {row['run_s']:.0f} s)"
        if row["gate_reason"] and not row["promoted"]:
            said += f"\n      gate: {row['gate_reason']}"
    return said


def learning_curve(start: Home, work: Path, k: int, rounds: int, say: Callable[[str], object] = print) -> pd.DataFrame:
    """Both orderings from the same starting home (each on its own copy under ``work``)."""
    rows = []
    for ordering in ORDERINGS:
        say(f"{ordering} first, {k} answers a round:")
        rows += curve_of(start, work / ordering, ordering, k, rounds, say)
    return curve_frame(rows)


def summary(curve: pd.DataFrame) -> list[str]:
    """How many answers each ordering needed to reach oldest-first's final accuracy, and the ratio."""
    oldest = curve[curve["ordering"] == "oldest"].sort_values("round")
    target = float(oldest["accuracy"].iloc[-1])
    needed = {o: answers_to_reach(curve, o, target) for o in ORDERINGS}
    lines = [f"oldest-first final accuracy {target:.3f} after {int(oldest['answers'].iloc[-1])} answers"]
    lines += [
        f"  {o}: reached it after {n} answers" if n is not None else f"  {o}: never reached it"
        for o, n in needed.items()
    ]
    if needed["useful"] is not None and needed["oldest"]:
        ratio = needed["useful"] / needed["oldest"]
        lines.append(f"useful / oldest answers: {ratio:.2f} (goal <= 0.5: {ratio <= 0.5})")
    return lines


def publish(curve: pd.DataFrame, home: Home, said: list[str]) -> tuple[Path, Path]:
    """The table and its figure into ``home``'s lake, and a materialisation of the external
    asset in its Dagster instance (the figure and the summary in its metadata)."""
    import dagster as dg

    from pipelines.environment import prepare_dagster_home
    from skillbank.columns import parquet_bytes
    from skillbank.evaluation.learning_curve import CURVE_COLUMNS
    from skillbank.io import write_lake_bytes
    from skillbank.lake import LOOP_LEARNING_CURVE, figure_path, table_path
    from skillbank.plots import learning_curve_figure, markdown_image

    table, figure = table_path(home.lake, LOOP_LEARNING_CURVE), figure_path(home.lake, LOOP_LEARNING_CURVE)
    write_lake_bytes(table, parquet_bytes(curve, CURVE_COLUMNS, table=LOOP_LEARNING_CURVE))
    png = learning_curve_figure(curve)
    write_lake_bytes(figure, png)
    prepare_dagster_home(home)
    with dg.DagsterInstance.get() as instance:
        instance.report_runless_asset_event(
            dg.AssetMaterialization(
                asset_key=dg.AssetKey.from_user_string(LOOP_LEARNING_CURVE),
                metadata={
                    "dagster/row_count": len(curve),
                    "path": str(table),
                    "summary": dg.MetadataValue.md("\n".join(f"- {line.strip()}" for line in said)),
                    "figure": dg.MetadataValue.md(markdown_image(png, "held-out accuracy against answers")),
                },
            )
        )
    return table, figure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=sorted(KNOWN), default="full")
    parser.add_argument("-k", type=int, default=6, help="answers a round")
    # a cap: each ordering answers until nothing is left (the full plan: 72 recordings, 12 rounds of 6)
    parser.add_argument("--rounds", type=int, default=20, help="rounds at most per ordering")
    parser.add_argument("--workers", type=int, default=1, help="simulation worker processes")
    parser.add_argument(
        "--keep", type=Path, help="make the homes in this new folder and keep them (default: a temporary one)"
    )
    args = parser.parse_args()
    out = Home.from_env()
    if args.size == "small":  # the foreign_library report at a few recordings, as the tests make it
        os.environ.setdefault("SKILLBANK_FOREIGN_PER_CLASS", "2")
        os.environ.setdefault("SKILLBANK_FOREIGN_CLASSES", "4")
    with contextlib.ExitStack() as stack:
        work = args.keep or Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="bench_learning_curve_")))
        started = time.perf_counter()
        start = starting_home(work / "start", args.size, args.workers)
        print(f"starting home ({args.size}) simulated and run in {time.perf_counter() - started:.0f} s", flush=True)
        curve = learning_curve(start, work, args.k, args.rounds, lambda line: print(line, flush=True))
    said = summary(curve)
    print("\n".join(said))
    table, figure = publish(curve, out, said)
    print(f"report: {table}\nfigure: {figure}")


if __name__ == "__main__":
    main()
