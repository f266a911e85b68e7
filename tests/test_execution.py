"""Executing a confirmed task program (issue 19): `skillbank execute` plans it, runs it on
the simulated FR3 and records it; the pipeline ingests the recording like any other and
recognises the program's skills in it; a program that cannot run writes nothing."""

from __future__ import annotations

import json
import shutil

import dagster as dg
import numpy as np
import pandas as pd
import pytest
from conftest import serving
from dagster_dev import cli

from skillbank.evaluation.execution import execution_quality, quality_summary
from skillbank.execution.controller import ControllerConfig, execute
from skillbank.execution.planner import plan_program
from skillbank.execution.primitives import library_primitives
from skillbank.execution.programs import DTW_POINTS, EXECUTIONS_FOLDER, path_distance
from skillbank.home import Home
from skillbank.io import sha256_of
from skillbank.recordings.bag import read_ground_truth
from skillbank.robot import fr3

PROGRAM = "taught-program"
TASK, ONE_SKILL = "taught-task", "taught-one-skill"  # demonstrations confirmed for the asset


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


def _demonstrate(home: Home, key: str, skills) -> None:
    """A demonstration of ``skills`` one after the other (the library's recordings of them,
    each moved to start where the last ended) in the lake with its confirmed segments, as a
    person's confirmation leaves them for the task program."""
    catalogue = pd.read_parquet(home.lake / "raw_recordings.parquet")
    pieces, segments, at, start_s = [], [], None, 0.0
    for i, skill in enumerate(skills):
        rid = catalogue[(catalogue["role"] == "library") & (catalogue["label"] == skill)]["recording_id"].iloc[0]
        table = pd.read_parquet(home.lake / "preprocessed" / f"{rid}.parquet")
        xyz = table[["x", "y", "z"]].to_numpy()
        xyz = xyz if at is None else xyz - xyz[0] + at
        t = table["t"].to_numpy() - table["t"].iloc[0] + start_s
        pieces.append(pd.DataFrame({"recording_id": key, "t": t, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}))
        segments.append(
            {"recording_id": key, "decision_sha256": "b" * 64, "proposal_id": "p", "reviewer": "ana"}
            | {"decided_at": pd.Timestamp("2026-12-16", tz="UTC"), "segment": i, "start_s": t[0], "end_s": t[-1]}
            | {"skill": skill, "decision": "accept", "template": False, "predicted": skill}
            | {"predicted_now": skill, "proposal_current": True, "review_again": False}
        )
        at, start_s = xyz[-1], t[-1] + (t[1] - t[0])
    for name, table in (("preprocessed", pd.concat(pieces, ignore_index=True)), ("confirmed_segments", segments)):
        (home.lake / name).mkdir(exist_ok=True)
        pd.DataFrame(table).to_parquet(home.lake / name / f"{key}.parquet")


def _materialise_programs(home: Home, key: str) -> dg.DagsterInstance:
    from assets.resources import SkillbankHome
    from pipelines.definitions import defs
    from pipelines.io_managers import LakeIOManager

    instance = dg.DagsterInstance.from_config(str(home.dagster_home))
    instance.add_dynamic_partitions("recordings", [key])
    result = dg.materialize(
        list(defs.assets or []),
        selection=dg.AssetSelection.assets("task_programs", "program_executions"),
        partition_key=key,
        instance=instance,
        resources={"home": SkillbankHome(root=str(home.root)), "io_manager": LakeIOManager(base_path=str(home.lake))},
    )
    assert result.success
    return instance


def _executions_of(instance: dg.DagsterInstance, key: str) -> list:
    records = instance.fetch_materializations(
        dg.AssetRecordsFilter(asset_key=dg.AssetKey("program_executions"), asset_partitions=[key]), limit=5
    ).records
    return [r.asset_materialization for r in records]


@pytest.mark.slow
def test_the_asset_executes_a_confirmed_task_program_and_the_run_reports_it(home):
    # long: the multi-asset, `skillbank run` that ingests the execution and reports it, the review page
    _demonstrate(home, TASK, ["line_py", "circle_ccw"])
    instance = _materialise_programs(home, TASK)
    assert list(pd.read_parquet(home.lake / "task_programs" / f"{TASK}.parquet")["skill"]) == ["line_py", "circle_ccw"]
    (row,) = pd.read_parquet(home.lake / "program_executions" / f"{TASK}.parquet").to_dict("records")
    assert row["executed"] and row["skills"] == "line_py,circle_ccw" and row["problem"] == ""
    assert row["read_back"] == "line_py,circle_ccw" and row["same_sequence"]
    assert row["tracking_rms_mm"] < 5.0 and row["joint_limit_samples"] == 0 and row["torque_limit_samples"] == 0
    assert row["min_joint_margin_rad"] > 0 and 0 < row["min_torque_margin"] < 1
    assert 0 < row["path_distance_mm"] <= row["path_distance_max_mm"] < 100  # it went where the person went
    recording = home.root / row["recording"]
    assert recording == home.raw / EXECUTIONS_FOLDER / f"{TASK}-executed.mcap"
    assert read_ground_truth(recording)["program_of"] == TASK
    (made,) = _executions_of(instance, TASK)
    assert made.metadata["same_sequence"].value and "data:image/png;base64," in made.metadata["plot"].value
    assert (home.lake / "program_executions" / f"{TASK}.png").read_bytes()[:4] == b"\x89PNG"
    # the same program, library and models again (a refreshed proposal): the row kept, nothing run again
    written = recording.stat().st_mtime_ns
    _materialise_programs(home, TASK).dispose()
    again = _executions_of(instance, TASK)[0]
    assert again.metadata["reused"].value and recording.stat().st_mtime_ns == written
    assert pd.read_parquet(home.lake / "program_executions" / f"{TASK}.parquet").to_dict("records") == [row]

    # a confirmed single skill is no task program: its run makes the program and no execution
    _demonstrate(home, ONE_SKILL, ["line_py"])
    _materialise_programs(home, ONE_SKILL)
    assert (home.lake / "task_programs" / f"{ONE_SKILL}.parquet").exists()
    assert _executions_of(instance, ONE_SKILL) == [] and not (home.lake / "program_executions" / ONE_SKILL).exists()
    assert not (home.raw / EXECUTIONS_FOLDER / f"{ONE_SKILL}-executed.mcap").exists()
    instance.dispose()

    ran = cli(home, "run", "--json")
    assert ran.returncode == 0, ran.stderr
    report = pd.read_parquet(home.lake / "reports" / "execution_quality.parquet")
    assert list(report["recording_id"]) == [TASK] and report["same_sequence"].all()
    catalogue = pd.read_parquet(home.lake / "raw_recordings.parquet")
    executed_id = catalogue[catalogue["path"] == row["recording"]]["recording_id"].iloc[0]
    predictions = pd.read_parquet(home.lake / "segment_predictions" / f"{executed_id}.parquet")
    assert list(predictions.sort_values("segment")["skill"]) == ["line_py", "circle_ccw"]

    from pipelines.app.review_app import create_app

    with serving(create_app(home)) as url:
        import urllib.request

        page = urllib.request.urlopen(f"{url}/recording/{TASK}", timeout=30).read().decode()
        assert (
            "executed on the simulated FR3" in page and "read back as [line_py, circle_ccw] (the skills taught)" in page
        )
        assert urllib.request.urlopen(f"{url}/execution/{TASK}.png", timeout=30).read()[:4] == b"\x89PNG"
        one = urllib.request.urlopen(f"{url}/recording/{ONE_SKILL}", timeout=30).read().decode()
        assert "executed on the simulated FR3" not in one


def test_the_report_counts_what_was_executed_and_read_back_as_taught():
    done = {"executed": True, "problem": "", "recording": "raw/executions/a-executed.mcap", "duration_s": 10.0}
    done |= {"tracking_rms_mm": 0.4, "tracking_max_mm": 1.5, "path_distance_mm": 8.0, "path_distance_max_mm": 30.0}
    done |= {"joint_limit_samples": 0, "min_joint_margin_rad": 0.3, "min_torque_margin": 0.4}
    done |= {"torque_limit_samples": 0, "model_version": "m", "decision_sha256": "c" * 64}
    rows = {
        "a": pd.DataFrame([done | {"recording_id": "a", "skills": "x,y", "read_back": "x,y", "same_sequence": True}]),
        "b": pd.DataFrame(
            [
                done
                | {
                    "recording_id": "b",
                    "skills": "x,y",
                    "read_back": "x",
                    "same_sequence": False,
                    "path_distance_mm": 20.0,
                }
            ]
        ),
        "c": pd.DataFrame(
            [
                done
                | {"recording_id": "c", "skills": "x,z", "executed": False, "problem": "step 1 (z): reach"}
                | {"read_back": "", "same_sequence": False}
            ]
        ),
        "one-skill": pd.DataFrame(columns=["recording_id"]),  # a single skill's empty table adds nothing
    }
    quality = execution_quality(rows)
    assert list(quality["recording_id"]) == ["a", "b", "c"] and "model_version" not in quality
    summary = quality_summary(quality)
    assert summary["programs"] == 3 and summary["executed"] == 2 and summary["refused"] == 1
    assert summary["same_sequence"] == 1 and summary["same_sequence_fraction"] == 0.5
    assert summary["median_path_distance_mm"] == 14.0


def test_the_distance_to_the_demonstration_ignores_timing_not_place():
    t = np.linspace(0, 1, 500)[:, None]
    path = np.hstack([t, np.sin(3 * t), 0 * t])
    slower = np.hstack([t**2, np.sin(3 * t**2), 0 * t])  # the same place, other timing
    # the same place whatever the timing: within the spacing of the points it compares
    spacing = np.linalg.norm(np.diff(path, axis=0), axis=1).sum() / (DTW_POINTS - 1)
    assert path_distance(slower, path)[0] < spacing
    shifted = path + [0.0, 0.0, 0.01]
    mean, worst = path_distance(shifted, path)
    assert mean == pytest.approx(0.01, rel=1e-6) and worst == pytest.approx(0.01, rel=1e-6)
