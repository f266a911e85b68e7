"""`skillbank run` over a home: every recording registered and catalogued, re-runs stable."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import dagster as dg
import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import write_plan

from skillbank.learning.model_store import load_model
from skillbank.recordings.catalog import CATALOGUE_COLUMNS


@pytest.mark.slow
def test_run_registers_and_catalogues_every_recording(small_session, home):
    # long: one home taken through skillbank run, killed and run again: each step on the last
    from pipelines.app.runner import run_all

    src, specs, results = small_session
    shutil.copytree(src.raw, home.raw)
    with dg.instance_for_test() as instance:
        summary = run_all(home, progress=False, instance=instance)
        assert summary["ok"] and summary["new"] == len(specs)
        assert sorted(instance.get_dynamic_partitions("recordings")) == sorted(s.recording_id for s in specs)
        table = pd.read_parquet(home.lake / "raw_recordings.parquet")
        assert list(table.columns) == list(CATALOGUE_COLUMNS)
        assert sorted(table["recording_id"]) == sorted(s.recording_id for s in specs)
        for asset in ("raw_recording", "trajectories", "preprocessed"):
            assert sorted(p.stem for p in (home.lake / asset).glob("*.parquet")) == sorted(
                s.recording_id for s in specs
            )
        library = pd.read_parquet(home.lake / "skill_library.parquet")
        assert sorted(library["skill"]) == ["circle_ccw", "line_py", "z_mirrored"]  # the expert's, role library
        training = pd.read_parquet(home.lake / "training_set.parquet")
        assert len(training) == 100 * len(library) and (home.lake / "training_set.png").exists()
        assert {len(v) for v in training["x"]} == {int(library["length"].iloc[0])}
        evaluations = [
            e
            for r in summary["runs"]
            for e in instance.get_records_for_run(r["run_id"]).records
            if e.event_log_entry.dagster_event
            and e.event_log_entry.dagster_event.event_type_value == "ASSET_CHECK_EVALUATION"
        ]
        assert evaluations and all(e.event_log_entry.dagster_event.event_specific_data.passed for e in evaluations)

        # the models are fitted and stored; the stored model recognises a recording
        from skillbank.learning.recognition import load_recognizer
        from skillbank.recordings.trajectory import read_demonstrations

        recognizer = load_recognizer(home.models)
        assert set(recognizer.classifier.classes_) == {"circle_ccw", "line_py", "z_mirrored"}
        answers = {}
        for spec, result in zip(specs, results):
            ((demo_id, t, xyz),), _ = read_demonstrations(result.path)
            answers[spec.recording_id] = recognizer.classify(t, xyz)
        for spec in specs:
            if spec.role == "library":
                assert answers[spec.recording_id].skill == spec.label and not answers[spec.recording_id].novel

        # the reports are there for analysts
        for report in (
            "classification",
            "downsampling_sweep",
            "novelty",
            "rocket_variants",
            "segmentation_consistency",
            "segmentation_downsampling",
            "segmentation_accuracy",
        ):
            assert (home.reports / f"{report}.parquet").exists(), report
        variants = pd.read_parquet(home.reports / "rocket_variants.parquet")
        assert list(variants["transform"]) == ["minirocket", "rocket", "multirocket"]
        assert (variants["kept_features"] <= variants["features"]).all() and variants["non_expert_accuracy"].between(
            0, 1
        ).all()
        assert variants.set_index("transform")["features"].to_dict() == {
            "minirocket": 9996,
            "rocket": 20000,
            "multirocket": 49728,
        }
        novelty = pd.read_parquet(home.reports / "novelty.parquet")
        # one expert recording per skill here: no expert test set, only the one with the non-experts
        assert set(novelty["test_set"]) == {"expert + non-expert"}
        assert set(zip(novelty["method"], novelty["alignment"])) == {
            ("dtw", "centre"),
            ("dtw", "svd"),
            ("lof", "centre"),
        }
        centred = novelty[novelty["alignment"] == "centre"]
        assert (
            centred.groupby(["held_out", "split", "test_set"])["chosen"].sum().eq(1).all()
        )  # "auto" keeps one of the two
        accuracy = pd.read_parquet(home.reports / "segmentation_accuracy.parquet")
        assert set(accuracy["method"]) == {"pelt", "binseg", "online", "score"} and len(accuracy) == 8 * len(specs)
        segments = pd.read_parquet(home.reports / "segment_classification.parquet")
        assert (
            set(segments["method"]) == {"truth", "pelt", "binseg", "online", "score"}
            and segments["correct"].dtype == bool
        )

        # every recording has a proposal, its segments and its figure; no single skill is cut
        proposals = {
            s.recording_id: pd.read_parquet(home.lake / "segment_proposals" / f"{s.recording_id}.parquet")
            for s in specs
        }
        predictions = {
            s.recording_id: pd.read_parquet(home.lake / "segment_predictions" / f"{s.recording_id}.parquet")
            for s in specs
        }
        for spec in specs:
            (proposal,) = proposals[spec.recording_id].itertuples()
            assert proposal.proposal_id and proposal.model_version == recognizer.version and proposal.error == ""
            assert len(predictions[spec.recording_id]) == len(proposal.change_points) + 1
            assert (home.lake / "segment_predictions" / f"{spec.recording_id}.png").stat().st_size > 0
            if spec.kind == "skill":
                assert len(proposal.change_points) == 0, (spec.recording_id, proposal.change_points_s)
                if spec.label in recognizer.classifier.classes_:
                    assert predictions[spec.recording_id]["skill"].item() == spec.label
        classified = pd.read_parquet(home.reports / "classification.parquet")
        assert set(classified.columns) >= {
            "recording_id",
            "group",
            "true_skill",
            "predicted_skill",
            "correct",
            "novelty_score",
            "flagged_new",
        }

        # analysts read the lake with plain pandas and DuckDB
        import duckdb

        counts = duckdb.sql(
            f"select recording_id, count(*) n from read_parquet('{home.lake}/preprocessed/*.parquet') group by 1"
        ).df()
        assert len(counts) == len(specs) and (counts["n"] > 100).all()

        again = run_all(home, progress=False, instance=instance)
        assert again["ok"] and again["new"] == 0
        pd.testing.assert_frame_equal(pd.read_parquet(home.lake / "raw_recordings.parquet"), table)


@pytest.mark.slow
def test_make_run_path_from_the_command_line(home, tmp_path):
    # long: the make run path as a user takes it, command after command
    plan = write_plan(
        tmp_path,
        name="cli.yaml",
        text="""\
name: cli
seed: 1
demonstrators: {expert: {profile: expert}}
recordings:
  - {demonstrators: [expert], skills: [line_px, circle_cw], repeats: 1, role: library}
""",
    )
    sim = subprocess.run(
        [sys.executable, "-m", "pipelines.app.cli", "simulate", "--plan", str(plan), "--json"],
        capture_output=True,
        text=True,
    )
    assert sim.returncode == 0, sim.stderr
    summary = json.loads(sim.stdout)
    assert summary["recordings"] == 2 and summary["simulated"] == 2
    assert sorted(p.name for p in (home.raw / "cli").iterdir()) == [
        "cli-expert-circle_cw-01.mcap",
        "cli-expert-line_px-01.mcap",
    ]

    # a first `skillbank run` killed while the library-wide run writes: no table or model is
    # half-visible, and the next run completes and marks the killed runs canceled
    killed = subprocess.Popen(
        [sys.executable, "-m", "pipelines.app.cli", "run"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 300
    while not (home.lake / "training_set.parquet").exists() and killed.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    killed.send_signal(signal.SIGKILL)
    killed.wait()
    assert killed.returncode == -signal.SIGKILL  # killed, not finished
    for table in home.lake.rglob("*.parquet"):
        pq.read_table(table)  # each visible table whole (temporary files are hidden dot files)
    for manifest in home.models.glob("*/current.json") if home.models.exists() else []:
        load_model(home.models, manifest.parent.name)  # hash checked: whole, or not there

    run = subprocess.run([sys.executable, "-m", "pipelines.app.cli", "run", "--json"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["ok"] and out["recordings"] == 2
    assert out["abandoned_runs_canceled"]
    with dg.DagsterInstance.from_config(str(home.dagster_home)) as instance:
        statuses = {instance.get_run_by_id(r).status for r in out["abandoned_runs_canceled"]}
        assert statuses == {dg.DagsterRunStatus.CANCELED}
    assert (home.dagster_home / "dagster.yaml").exists()  # a persistent instance inside the home
    assert len(pd.read_parquet(out["tables"]["raw_recordings"])) == 2

    # the fitted models answer `skillbank classify`: a library skill is recognised, and a
    # skill the library does not hold (simulated into another home) is flagged as new
    known = home.raw / "cli" / "cli-expert-line_px-01.mcap"
    answer = subprocess.run(
        [sys.executable, "-m", "pipelines.app.cli", "classify", str(known), "--json"], capture_output=True, text=True
    )
    assert answer.returncode == 0, answer.stderr
    (line,) = json.loads(answer.stdout)
    assert line["skill"] == "line_px" and not line["novel"] and set(line["scores"]) == {"line_px", "circle_cw"}
    other = write_plan(
        tmp_path,
        name="other.yaml",
        text="""\
name: other
seed: 2
demonstrators: {expert: {profile: expert}}
tasks:
  two: [line_px, circle_cw]
recordings:
  - {demonstrators: [expert], skills: [updown_z], repeats: 1}
  - {demonstrators: [expert], tasks: [two], repeats: 1}
""",
    )
    elsewhere = {**os.environ, "SKILLBANK_HOME": str(tmp_path / "elsewhere")}
    assert (
        subprocess.run(
            [sys.executable, "-m", "pipelines.app.cli", "simulate", "--plan", str(other)],
            env=elsewhere,
            capture_output=True,
        ).returncode
        == 0
    )
    new = tmp_path / "elsewhere" / "raw" / "other" / "other-expert-updown_z-01.mcap"
    answer = subprocess.run(
        [sys.executable, "-m", "pipelines.app.cli", "classify", str(new), "--json"], capture_output=True, text=True
    )
    assert answer.returncode == 0, answer.stderr
    (updown,) = json.loads(answer.stdout)
    assert updown["novel"] and updown["novelty_score"] > line["novelty_score"], updown

    # and `skillbank segment` cuts a task of two library skills where the skills meet
    from skillbank.recordings.bag import read_ground_truth

    task = tmp_path / "elsewhere" / "raw" / "other" / "other-expert-two-01.mcap"
    boundary = read_ground_truth(task)["skills"][1]["start_s"]
    answer = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipelines.app.cli",
            "segment",
            str(task),
            "--method",
            "binseg",
            "--n-changes",
            "1",
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert answer.returncode == 0, answer.stderr
    (cut,) = json.loads(answer.stdout)
    assert cut["demo_id"] == "other-expert-two-01" and len(cut["change_points_s"]) == 1
    assert abs(cut["change_points_s"][0] - boundary) < 1.0, (cut["change_points_s"], boundary)
    assert [s["skill"] for s in cut["segments"]] == ["line_px", "circle_cw"]
    assert cut["segments"][0]["end_s"] == cut["segments"][1]["start_s"] == cut["change_points_s"][0]
