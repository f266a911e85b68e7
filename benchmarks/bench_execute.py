"""Executing a task program: plan + simulate + record on one core, beside plain mj_step.

A confirmed task program of the default plan (its steps measured from the ground truth's
cuts, as `task_programs` measures a person's), the one nearest 20 s, executed as
`skillbank execute` does it, median of repeated runs, in three parts:
  plan      the primitives rolled out, blended and checked (inverse kinematics at the check points)
  execute   the controller in the model, the whole program in one mujoco.rollout call
  record    the execution written as a ROS 2 MCAP
beside a bare Python loop of mj_step over the same number of steps on the same model (no
controller, nothing recorded): the least a Python-driven simulation of it costs.
Goal (issue #19): <= 2 s per 20 s of task on one core.
Needs `make run` first (SKILLBANK_HOME, default datasets/).

    python benchmarks/bench_execute.py [--repeats 5]
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: numpy's BLAS too

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import pandas as pd  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from timing import median_time  # noqa: E402  (benchmarks/timing.py, beside this script)

from skillbank.execution.controller import execute, execution_model  # noqa: E402
from skillbank.execution.planner import plan_program  # noqa: E402
from skillbank.execution.primitives import library_primitives  # noqa: E402
from skillbank.execution.programs import ExecutedProgram, write_execution  # noqa: E402
from skillbank.home import Home  # noqa: E402
from skillbank.lake import PREPROCESSED, RAW_RECORDINGS, SKILL_LIBRARY, table_path  # noqa: E402
from skillbank.review.operator import true_skills  # noqa: E402
from skillbank.review.programs import task_program  # noqa: E402
from skillbank.sim.teaching import SETTLE_S  # noqa: E402

GOAL_S_PER_20_S = 2.0


def ground_truth_program(home: Home, row: dict) -> pd.DataFrame:
    """The program a person confirming the ground truth's cuts would have made."""
    table = pd.read_parquet(table_path(home.lake, PREPROCESSED, row["recording_id"]))
    truth = true_skills(home.root, row["path"])
    segments = pd.DataFrame(
        {
            "recording_id": row["recording_id"],
            "segment": range(len(truth)),
            "start_s": [s["start_s"] for s in truth],
            "end_s": [s["end_s"] for s in truth],
            "skill": [s["skill"] for s in truth],
            "template": False,
            "reviewer": "ground truth",
            "decision_sha256": "",
        }
    )
    return task_program(segments, table["t"].to_numpy(), table[["x", "y", "z"]].to_numpy())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    home = Home.from_env()
    catalogue = pd.read_parquet(table_path(home.lake, RAW_RECORDINGS))
    primitives = library_primitives(pd.read_parquet(table_path(home.lake, SKILL_LIBRARY)))
    tasks = catalogue[(catalogue["kind"] == "task") & (catalogue["split"] == "dev") & (catalogue["role"] == "demo")]
    programs = [(ground_truth_program(home, row), row) for row in tasks.to_dict("records")]
    program, row = min(programs, key=lambda p: abs(p[0]["duration_s"].sum() - 20.0))
    key = row["recording_id"]

    plan_s, plan = median_time(lambda: plan_program(program, primitives), args.repeats)
    execute(plan)  # the model compiled once per process, as in a run of many programs
    execute_s, execution = median_time(lambda: execute(plan), args.repeats)
    executed = ExecutedProgram(key, program, plan, execution)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "executed.mcap"
        record_s, _ = median_time(lambda: write_execution(out, executed, row), args.repeats)
        size_mb = out.stat().st_size / 1e6
    steps = len(execution.log)
    model, data = execution_model()  # the settle before the log is simulated too: counted in both
    settle_and_steps = steps + int(round(SETTLE_S / model.opt.timestep))

    def bare_loop():
        mujoco.mj_resetData(model, data)
        for _ in range(settle_and_steps):
            mujoco.mj_step(model, data)

    bare_s, _ = median_time(bare_loop, args.repeats)
    whole = plan_s + execute_s + record_s
    per_20 = whole * 20.0 / plan.duration_s
    summary = execution.tracking_error
    print(
        f"{key}: [{', '.join(program['skill'])}], {plan.duration_s:.1f} s planned, {steps} steps at 1 kHz "
        f"(median of {args.repeats}, one core)"
    )
    print(f"  plan {plan_s:.3f} s, execute {execute_s:.3f} s, record {record_s:.3f} s ({size_mb:.1f} MB)")
    print(
        f"  plan + execute + record {whole:.2f} s: {per_20:.2f} s per 20 s of task "
        f"(goal <= {GOAL_S_PER_20_S:g} s: {'met' if per_20 <= GOAL_S_PER_20_S else 'NOT met'})"
    )
    print(
        f"  bare Python mj_step loop over {settle_and_steps} steps (no controller, nothing recorded) "
        f"{bare_s:.3f} s: ratio {whole / bare_s:.2f} for the whole, {execute_s / bare_s:.2f} for the execution alone"
    )
    print(f"  tracking RMS {1000 * (summary**2).mean() ** 0.5:.2f} mm, max {1000 * summary.max():.2f} mm")
    if per_20 > GOAL_S_PER_20_S:
        raise SystemExit("execution slower than the goal")


if __name__ == "__main__":
    main()
