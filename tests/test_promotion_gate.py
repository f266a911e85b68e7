"""The promotion gate through `skillbank run`, on the small session: a template that pulls a
known skill's demonstration to itself is refused, the models in use stay, nothing that
follows them runs again, `skillbank review` says why; a person promotes it anyway, and the
next run makes it current, recorded.

How the refusal is made, for certain: the novice's circle is recorded twice (the same
motion, a lab's second take, no ground truth); a person confirms the second take as
circle_ccw (a known skill: it joins the evaluation set) and declares the first a new skill.
The candidate learns the new skill from exactly the motion of the confirmed take, so it
reads that take as the new skill: known-skill accuracy 100 % -> 0 %.
"""

import json
import shutil

import dagster as dg
import pandas as pd
import pytest
from dagster_dev import cli

from skillbank.home import Home
from skillbank.learning.model_store import current_version
from skillbank.recordings.bag import read_recording, write_recording
from skillbank.review.promotions import promotion_of


def runs_of(summary: dict) -> dict[str, int]:
    made: dict[str, int] = {}
    for run in summary["runs"]:
        for asset in run["assets"]:
            made[asset] = made.get(asset, 0) + 1
    return made


def run(home: Home) -> dict:
    done = cli(home, "run", "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["ok"], summary
    # the gate's refusal is said in the summary, not printed as the check's stack trace
    assert "Traceback" not in done.stderr and "DagsterAssetCheckFailedError" not in done.stderr, done.stderr
    return summary


def second_take(home: Home, small_session) -> str:
    """A second take of the novice's circle dropped into the inbox; the circle's recording id."""
    _, specs, results = small_session
    first = next(s.recording_id for s in specs if s.kind == "skill" and s.role != "library")
    rec = read_recording(next(r.path for r in results if r.path.stem == first))
    home.inbox.mkdir(parents=True, exist_ok=True)
    write_recording(home.inbox / "second take.mcap", rec.state, int(rec.stamp_ns[0]) + 3600 * 10**9)
    return first


@pytest.mark.slow
def test_a_template_that_makes_known_skills_worse_is_refused_and_can_be_promoted_anyway(
    small_session, ran_home, tmp_path
):
    # long: three runs and what each must and must not have made, read as one story
    home = Home(tmp_path / "home")
    shutil.copytree(ran_home.root, home.root, symlinks=True)
    first = second_take(home, small_session)
    take = next(r["range"][0] for r in run(home)["runs"] if r["range"])
    listed = {r["recording_id"]: r for r in json.loads(cli(home, "review", "list", "--json").stdout)}
    assert listed[take]["skills"] == ["circle_ccw"], "the current model reads the take as the known skill"
    current = current_version(home.models, "skill_classifier")

    assert cli(home, "review", "confirm", take, "--reviewer", "tester").returncode == 0
    models_before = sorted(p.name for p in home.models.rglob("*.npz"))
    # a confirm adds no template: its annotations, the library rebuilt the same, the segmentation
    # settings learnt again (a single skill teaches no cut: the same, so no proposal follows).
    # The task program's run may execute it (one multi-asset): a single skill is never executed.
    confirmed = runs_of(run(home))
    assert set(confirmed) == {
        "annotation_decisions",
        "confirmed_segments",
        "task_programs",
        "program_executions",
        "skill_library",
        "segmentation_settings",
    }
    assert sorted(p.name for p in home.models.rglob("*.npz")) == models_before, "no model fitted"
    assert not (home.raw / "executions").exists() and not (home.lake / "program_executions").exists()

    assert cli(home, "review", "new-skill", first, "0", "my_circle", "--reviewer", "tester").returncode == 0
    refused = run(home)
    made = runs_of(refused)
    assert made["skill_classifier"] == 1 and made["current_models"] == 1
    (note,) = [r["not_made_current"] for r in refused["runs"] if r["not_made_current"]]
    assert "from 100 % to 0 %" in note["reason"] and "my_circle" in note["reason"]
    assert current_version(home.models, "skill_classifier") == current, "the models in use stay"
    assert not {"segment_proposals", "reports/segmentation_accuracy"} & set(made), "nothing follows a refusal"
    said = cli(home, "review", "list").stdout
    assert f"re-trained model {note['candidate']} NOT made current (still {current})" in said
    assert "teach one more demonstration of my_circle or relabel" in said
    assert f"skillbank review promote {note['candidate']}" in said

    instance = dg.DagsterInstance.from_config(str(home.root / "dagster"))
    check = instance.event_log_storage.get_latest_asset_check_execution_by_key(
        [dg.AssetCheckKey(dg.AssetKey("current_models"), "promotion_gate")]
    )[dg.AssetCheckKey(dg.AssetKey("current_models"), "promotion_gate")]
    evaluation = check.event.dagster_event.event_specific_data
    assert not evaluation.passed and evaluation.metadata["verdict"].value == note["reason"]  # what the UI shows
    assert run(home)["runs"] == [], "a refusal is not tried again and again"

    promoted = cli(home, "review", "promote", note["candidate"], "--reviewer", "tester", "--reason", "it is new")
    assert promoted.returncode == 0, promoted.stderr
    after = run(home)
    assert runs_of(after)["current_models"] == 1 and runs_of(after)["segment_proposals"] == 1
    assert current_version(home.models, "skill_classifier") == note["candidate"]
    decision = promotion_of(home.annotations, note["candidate"])
    assert decision is not None and decision.reviewer == "tester" and decision.verdict == note["reason"]
    latest = instance.get_latest_materialization_event(dg.AssetKey("current_models")).asset_materialization
    assert latest.metadata["promoted_anyway_by"].value.startswith("tester (")
    assert "NOT made current" not in cli(home, "review", "list").stdout
    proposals = pd.read_parquet(home.lake / "segment_proposals" / f"{take}.parquet")
    assert set(proposals["model_version"]) == {note["candidate"]}


def test_promoting_what_the_gate_did_not_refuse_is_refused(home):
    from skillbank.review.decisions import DecisionError
    from skillbank.review.promotions import promote_anyway, write_verdict

    with pytest.raises(DecisionError, match="no verdict"):
        promote_anyway(home.models, home.annotations, "abc", "tester")
    with pytest.raises(DecisionError, match="no verdict"):
        promote_anyway(home.models, home.annotations, "../x", "tester")
    write_verdict(home.models, {"candidate": "abc", "passed": True, "reason": "fine"})
    with pytest.raises(DecisionError, match="nothing to override"):
        promote_anyway(home.models, home.annotations, "abc", "tester")
    write_verdict(home.models, {"candidate": "abc", "passed": False, "reason": "worse"})
    with pytest.raises(DecisionError, match="reviewer"):
        promote_anyway(home.models, home.annotations, "abc", "  ")
    assert promotion_of(home.annotations, "abc") is None
    promote_anyway(home.models, home.annotations, "abc", "tester", "<b>why</b>")
    assert promotion_of(home.annotations, "abc").reason == "<b>why</b>"  # kept as text
