"""The person in the loop on a real `dagster dev` (webserver, daemon, sensors, automation):
a task demonstration with a motion the library lacks goes in, its proposal flags it, the
operator names it with `skillbank review`, the annotation sensor takes the decision in,
the library grows by one skill, the models re-train, and the re-trained classifier
recognises another demonstration of that motion as the new skill. Decision files that
cannot be right end in annotations/rejected/ with a reason, and change nothing."""

import json
import os
import subprocess
import sys
import urllib.request

import dagster as dg
import pandas as pd
import pytest
from conftest import write_plan
from dagster_dev import dagster_dev, wait

PLAN = """\
name: loop
seed: 5
demonstrators:
  expert: {profile: expert}
tasks:
  circle_then_lift: [circle_ccw, updown_z]
recordings:
  - {demonstrators: [expert], skills: [line_py, circle_ccw, z_mirrored], repeats: 1, role: library}
  - {demonstrators: [expert], tasks: [circle_then_lift], repeats: 1}
  - {demonstrators: [expert], skills: [updown_z], repeats: 1}
"""
TASK, SECOND = "loop-expert-circle_then_lift-01", "loop-expert-updown_z-01"


def skillbank(*args, home):
    env = {**os.environ, "SKILLBANK_HOME": str(home.root)}
    done = subprocess.run([sys.executable, "-m", "pipelines.app.cli", *args], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    return done.stdout


def current_model_version(home):
    from skillbank.learning.model_store import current_version

    return current_version(home.models, "skill_classifier")


def current_classes(home):
    from skillbank.learning.recognition import load_recognizer

    return set(load_recognizer(home.models).classifier.classes_)


@pytest.mark.slow
def test_a_new_skill_named_by_a_person_is_learnt(home, tmp_path):
    # long: the review loop as a person goes round it, decision after decision
    from skillbank.recordings.bag import read_ground_truth
    from skillbank.review.links import review_page_url
    from skillbank.sim.plan import expand, load_plan
    from skillbank.sim.session import simulate_plan

    simulate_plan(expand(load_plan(write_plan(tmp_path, PLAN, "loop.yaml"))), home.raw, workers=2)
    inbox, rejected = home.annotations / "inbox", home.annotations / "rejected"
    with dagster_dev(home, tmp_path / "dagster_dev.log") as (proc, port):
        # the sensor registers the recordings; automation builds library, models, proposals
        # a proposal and its predictions are two tables written one after the other: wait for both
        made = [
            home.lake / t / f"{key}.parquet"
            for t in ("segment_proposals", "segment_predictions")
            for key in (TASK, SECOND)
        ]
        wait(lambda: all(p.exists() for p in made), 420, "the proposals and their predictions", proc)
        assert current_classes(home) == {"line_py", "circle_ccw", "z_mirrored"}
        queue = json.loads(skillbank("review", "list", "--json", home=home))
        assert {r["recording_id"] for r in queue} == {TASK, SECOND}  # templates are not reviewed
        shown = json.loads(skillbank("review", "show", TASK, "--json", home=home))
        boundary = read_ground_truth(home.raw / "loop" / f"{TASK}.mcap")["skills"][1]["start_s"]
        # the motion the library lacks is flagged where it is
        assert any(s["novel"] for s in shown["segments"] if s["end_s"] > boundary + 1.0), shown["segments"]

        # decisions that cannot be right: refused with a reason, nothing else changes
        inbox.mkdir(parents=True, exist_ok=True)
        (inbox / "broken.json").write_text("{ not json")
        good = {
            "format": "skillbank.decision/1",
            "recording_id": TASK,
            "proposal_id": shown["proposal_id"],
            "reviewer": "t",
            "decided_at": "2026-12-13T09:00:00Z",
            "change_points_s": [boundary],
            "segments": [{"decision": "relabel", "skill": "circle_ccw"}, {"decision": "new", "skill": "lift"}],
        }
        (inbox / "unknown.json").write_text(json.dumps({**good, "recording_id": "nobody-01"}))
        (inbox / "stale.json").write_text(json.dumps({**good, "proposal_id": "0123456789abcdef"}))
        reasons = wait(
            lambda: (lambda r: r if len(r) == 3 else None)(sorted(rejected.glob("*.reason.txt"))),
            120,
            "the refused decisions",
            proc,
        )
        assert [r.name for r in reasons] == [
            "broken.json.reason.txt",
            "stale.json.reason.txt",
            "unknown.json.reason.txt",
        ]
        assert "not JSON" in reasons[0].read_text() and "stale" in reasons[1].read_text()
        assert "unknown recording" in reasons[2].read_text()
        assert not (home.annotations / "decisions").exists() and current_classes(home) == {
            "line_py",
            "circle_ccw",
            "z_mirrored",
        }

        # the operator puts the cut where the motion changes and names the new motion
        if len(shown["change_points_s"]) != 1 or abs(shown["change_points_s"][0] - boundary) > 1.0:
            skillbank("review", "move", TASK, "--change-points", str(boundary), "--reviewer", "tester", home=home)
        skillbank("review", "new-skill", TASK, "1", "lift", "--reviewer", "tester", home=home)
        wait(
            lambda: "lift" in set(pd.read_parquet(home.lake / "skill_library.parquet")["skill"]),
            300,
            "the library to grow",
            proc,
        )
        wait(lambda: "lift" in current_classes(home), 400, "the re-trained models", proc)

        (answer,) = json.loads(skillbank("classify", str(home.raw / "loop" / f"{SECOND}.mcap"), "--json", home=home))
        assert answer["skill"] == "lift", answer
        library = pd.read_parquet(home.lake / "skill_library.parquet")
        assert (library.loc[library["skill"] == "lift", "source"] == "review:tester").all()

        program_file = wait(
            lambda: (lambda p: p if p.exists() else None)(home.lake / "task_programs" / f"{TASK}.parquet"),
            60,
            "the task program",
            proc,
        )
        program = pd.read_parquet(program_file)
        assert list(program["skill"]) == ["circle_ccw", "lift"] and program["duration_s"].gt(1).all()
        # what the UI shows: the annotation assets with their lineage to the proposals and the library
        query = "{ assetNodes { assetKey { path } dependencyKeys { path } } }"
        request = urllib.request.Request(
            f"http://127.0.0.1:{port}/graphql",
            data=json.dumps({"query": query}).encode(),
            headers={"Content-Type": "application/json"},
        )
        nodes = json.loads(urllib.request.urlopen(request, timeout=30).read())["data"]["assetNodes"]
        parents = {"/".join(n["assetKey"]["path"]): {"/".join(d["path"]) for d in n["dependencyKeys"]} for n in nodes}
        assert parents["confirmed_segments"] == {"annotation_decisions", "segment_proposals", "segment_predictions"}
        assert "annotation_decisions" in parents["skill_library"] and "current_models" in parents["segment_proposals"]
        with dg.DagsterInstance.from_config(str(home.dagster_home)) as instance:
            runs = instance.get_runs(filters=dg.RunsFilter(tags={"dagster/sensor_name": "annotations_sensor"}))
            assert runs and all(r.tags["dagster/partition"] == TASK for r in runs)  # none for the refused files
            (decided,) = instance.fetch_materializations(
                dg.AssetRecordsFilter(asset_key=dg.AssetKey("annotation_decisions"), asset_partitions=[TASK]), limit=1
            ).records
            assert decided.asset_materialization.metadata["reviewer"].value == "tester"
            # the re-trained models became current through the promotion gate, run by the daemon
            gate = dg.AssetCheckKey(dg.AssetKey("current_models"), "promotion_gate")
            checked = instance.event_log_storage.get_latest_asset_check_execution_by_key([gate])[gate]
            assert checked.event.dagster_event.event_specific_data.passed
            assert checked.event.dagster_event.event_specific_data.metadata["candidate"].value == current_model_version(
                home
            )
            # the partition links to its review page (SKILLBANK_REVIEW_URL, else the default)
            (proposed,) = instance.fetch_materializations(
                dg.AssetRecordsFilter(asset_key=dg.AssetKey("segment_proposals"), asset_partitions=[TASK]), limit=1
            ).records
            link = proposed.asset_materialization.metadata["review_page"]
            assert isinstance(link, dg.UrlMetadataValue) and link.url == review_page_url(TASK)
