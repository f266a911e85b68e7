"""Executing a confirmed task program (issue 19): `skillbank execute` plans it, runs it on
the simulated FR3 and records it; the pipeline ingests the recording like any other and
recognises the program's skills in it; a program that cannot run writes nothing."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from dagster_dev import cli

from skillbank.execution.controller import ControllerConfig, execute
from skillbank.execution.planner import plan_program
from skillbank.execution.primitives import library_primitives
from skillbank.execution.programs import EXECUTIONS_FOLDER
from skillbank.home import Home
from skillbank.io import sha256_of
from skillbank.recordings.bag import read_ground_truth
from skillbank.robot import fr3

PROGRAM = "taught-program"


def _step(home: Home, skill: str, start: np.ndarray, index: int) -> dict:
    """A step drawing the library's recording of ``skill`` from ``start``: its size, its
    duration and its displacement, as task_programs measures a confirmed segment."""
    catalogue = pd.read_parquet(home.lake / "raw_recordings.parquet")
    rid = catalogue[(catalogue["role"] == "library") & (catalogue["label"] == skill)]["recording_id"].iloc[0]
    table = pd.read_parquet(home.lake / "preprocessed" / f"{rid}.parquet")
    xyz = table[["x", "y", "z"]].to_numpy()
    end = start + xyz[-1] - xyz[0]
    return {
        "recording_id": PROGRAM,
        "step": index,
        "skill": skill,
        "duration_s": float(table["t"].iloc[-1] - table["t"].iloc[0]),
        "size_m": float(np.linalg.norm(xyz.max(axis=0) - xyz.min(axis=0))),
        **{f"start_{c}": float(v) for c, v in zip("xyz", start)},
        **{f"end_{c}": float(v) for c, v in zip("xyz", end)},
        "decision_sha256": "a" * 64,
    }


def _program(home: Home, skills, start=(0.5, -0.05, 0.3)) -> pd.DataFrame:
    rows, at = [], np.array(start)
    for i, skill in enumerate(skills):
        rows.append(_step(home, skill, at, i))
        at = np.array([rows[-1][f"end_{c}"] for c in "xyz"])
    return pd.DataFrame(rows)


def _confirm(home: Home, key: str, program: pd.DataFrame) -> None:
    """``program`` in the lake as the task_programs asset writes a confirmed one."""
    (home.lake / "task_programs").mkdir(exist_ok=True)
    program.to_parquet(home.lake / "task_programs" / f"{key}.parquet")


@pytest.fixture(scope="module")
def home(ran_home, tmp_path_factory) -> Home:
    home = Home(tmp_path_factory.mktemp("execution") / "home")
    shutil.copytree(ran_home.root, home.root, symlinks=True)
    return home


def test_a_plan_is_tracked_within_the_robots_limits(home):
    primitives = library_primitives(pd.read_parquet(home.lake / "skill_library.parquet"))
    plan = plan_program(_program(home, ["line_py", "circle_ccw"]), primitives)
    done = execute(plan)
    assert len(done.log) == len(plan.t) and done.log.q is not None
    assert np.sqrt(np.mean(done.tracking_error**2)) < 0.005  # the bound: 5 mm RMS
    assert fr3.within_limits(done.log.q).all() and done.samples_at_torque_limit == 0
    assert (done.torque_margin > 0).all()
    assert not np.any(done.log.wrench)  # nobody touches the arm
    # the tracking is the controller's doing, not a copy of the plan: a softer impedance follows less closely
    softer = execute(plan, ControllerConfig(stiffness=300.0))
    assert np.sqrt(np.mean(softer.tracking_error**2)) > np.sqrt(np.mean(done.tracking_error**2))


@pytest.mark.slow
def test_a_confirmed_program_is_executed_recorded_and_recognised(home):
    # long: one execution through the whole pipeline: execute, run, predictions
    _confirm(home, PROGRAM, _program(home, ["line_py", "circle_ccw"]))
    done = cli(home, "execute", PROGRAM, "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["skills"] == ["line_py", "circle_ccw"]
    assert summary["tracking_rms_mm"] < 5.0 and summary["joint_limit_violations"] == 0
    recording = home.root / summary["path"]
    assert recording.parent == home.raw / EXECUTIONS_FOLDER
    truth = read_ground_truth(recording)
    assert truth["role"] == "execution" and truth["program_of"] == PROGRAM and truth["decision_sha256"] == "a" * 64
    assert [s["skill"] for s in truth["skills"]] == ["line_py", "circle_ccw"]
    first = sha256_of(recording)
    again = cli(home, "execute", PROGRAM)  # the same program executed again: the same bytes
    assert again.returncode == 0 and "tracking RMS" in again.stdout, again.stderr
    assert sha256_of(recording) == first

    ran = cli(home, "run", "--json")
    assert ran.returncode == 0, ran.stderr
    catalogue = pd.read_parquet(home.lake / "raw_recordings.parquet")
    row = catalogue[catalogue["path"] == str(recording.relative_to(home.root))].iloc[0]
    assert row["role"] == "execution" and row["kind"] == "task" and row["plan"] == ""
    evaluated = pd.read_parquet(home.lake / "evaluation_recordings.parquet")
    assert row["recording_id"] not in set(evaluated["recording_id"])  # never scored as a demonstration
    predictions = pd.read_parquet(home.lake / "segment_predictions" / f"{row['recording_id']}.parquet")
    assert list(predictions.sort_values("segment")["skill"]) == ["line_py", "circle_ccw"]
    listed = cli(home, "review", "list")
    assert listed.returncode == 0 and row["recording_id"] not in listed.stdout  # not reviewed: checked
    confirmed = cli(home, "review", "confirm", row["recording_id"], "--reviewer", "ana")
    assert confirmed.returncode == 2 and "execution of a task program" in confirmed.stderr, confirmed.stderr
    assert not (home.annotations / "decisions" / row["recording_id"]).exists()


def test_a_program_that_cannot_run_is_one_error_and_writes_nothing(home):
    far = _program(home, ["line_py", "circle_ccw"])
    far.loc[1, ["end_x", "end_y", "end_z"]] = [1.4, 0.0, 0.3]  # beyond the arm's reach
    _confirm(home, "far", far)
    refused = cli(home, "execute", "far")
    assert refused.returncode == 2 and refused.stdout == ""
    assert refused.stderr.count("\n") == 1 and "step 1 (circle_ccw)" in refused.stderr, refused.stderr
    assert "reach" in refused.stderr

    _confirm(home, "broken", far.drop(columns=["size_m"]))
    broken = cli(home, "execute", "broken")
    assert broken.returncode == 2 and "lacks the columns size_m" in broken.stderr, broken.stderr
    for key, problem in [("never-confirmed", "no confirmed task program"), ("../far", "is no recording id")]:
        answer = cli(home, "execute", key)
        assert answer.returncode == 2 and problem in answer.stderr, answer.stderr
    written = home.raw / EXECUTIONS_FOLDER
    assert not written.exists() or not [p.name for p in written.iterdir() if not p.name.startswith(PROGRAM)]
