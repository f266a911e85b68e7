"""Decisions as files: the format, the checks that refuse what cannot be right, the intake
that keeps or rejects (never deletes), the review commands, and task programs, on a small
lake the tests write."""

import json
from datetime import UTC, datetime

import numpy as np
import pandas as pd
import pytest

from skillbank.home import Home
from skillbank.learning.recognition import Classification, RecognizedSegment, RecognizedSegmentation
from skillbank.review.decisions import (
    SCHEMA_FILE,
    Decision,
    DecisionError,
    SegmentDecision,
    decision_schema,
    parse_decision,
)
from skillbank.review.programs import task_program
from skillbank.review.queue import Review
from skillbank.review.store import AnnotationFolders, intake
from skillbank.review.tables import confirmed_table, decision_table
from skillbank.segmentation.change_points import SegmentConfig
from skillbank.segmentation.proposals import proposal_tables

REC = "demo-task-01"


def write_proposal(lake, rec=REC, skills=("line_px", "circle_cw"), novel=(False, True), change_s=5.0):
    """A recording of 10 s at 100 Hz cut at ``change_s``, as the segmentation asset writes it."""
    t = np.round(np.arange(0, 1000) / 100.0 + 100.0, 6)  # on the recording's clock
    c = int(np.searchsorted(t, 100.0 + change_s))
    segments = tuple(
        RecognizedSegment(
            start_s=float(t[a]),
            end_s=float(t[min(b, len(t) - 1)]),
            start_sample=a,
            end_sample=b,
            classification=Classification(
                skill=s,
                scores={"line_px": -0.3, "circle_cw": -0.2, "updown_z": -0.8, s: 1.0},
                novelty_score=1.5 if n else 1.0,
                novel=n,
            ),
        )
        for (a, b), s, n in zip([(0, c), (c, len(t))], skills, novel)
    )
    found = RecognizedSegmentation(
        change_points=(c,),
        change_points_s=(float(t[c]),),
        method="pelt",
        rate_hz=100.0,
        min_size=200,
        segments=segments,
    )
    proposal, predictions = proposal_tables(rec, t, found, SegmentConfig(), "model-1")
    for name, table in (("segment_proposals", proposal), ("segment_predictions", predictions)):
        (lake / name).mkdir(parents=True, exist_ok=True)
        table.to_parquet(lake / name / f"{rec}.parquet")
    return proposal.iloc[0].to_dict()


@pytest.fixture
def lake(tmp_path):
    home = Home(tmp_path / "home")
    home.lake.mkdir(parents=True)
    pd.DataFrame(
        {"skill": ["line_px", "circle_cw", "updown_z", "wipe"], "source": ["simulated:p/expert"] * 3 + ["review:anna"]}
    ).to_parquet(home.lake / "skill_library.parquet")
    pd.DataFrame(
        {
            "recording_id": [REC],
            "role": ["demo"],
            "kind": ["task"],
            "label": ["t"],
            "start_time": ["2026-01-05T09:00:00Z"],
        }
    ).to_parquet(home.lake / "raw_recordings.parquet")
    write_proposal(home.lake)
    return home


def decision(proposal, **changes) -> Decision:
    base = dict(
        recording_id=REC,
        proposal_id=proposal["proposal_id"],
        reviewer="anna",
        decided_at=datetime(2026, 12, 13, 9, tzinfo=UTC),
        change_points_s=list(proposal["change_points_s"]),
        segments=[SegmentDecision(decision="accept"), SegmentDecision(decision="new", skill="stir")],
    )
    return Decision(**{**base, **changes})


def test_the_documented_schema_is_the_one_checked():
    assert json.loads(SCHEMA_FILE.read_text()) == decision_schema()


@pytest.mark.parametrize(
    "text, problem",
    [
        (b"{not json", "not JSON"),
        (json.dumps({"format": "skillbank.decision/9"}).encode(), "format 'skillbank.decision/9'"),
        (json.dumps({"format": "skillbank.decision/1", "recording_id": REC}).encode(), "proposal_id: Field required"),
        (
            json.dumps(
                {
                    "format": "skillbank.decision/1",
                    "recording_id": "../../etc",
                    "proposal_id": "p",
                    "reviewer": "a",
                    "decided_at": "2026-12-13T09:00:00Z",
                    "change_points_s": [],
                    "segments": [{"decision": "accept"}],
                }
            ).encode(),
            "recording_id: String should match pattern",
        ),
        (
            json.dumps(
                {
                    "format": "skillbank.decision/1",
                    "recording_id": REC,
                    "proposal_id": "p",
                    "reviewer": "a",
                    "extra": 1,
                    "decided_at": "2026-12-13T09:00:00Z",
                    "change_points_s": [],
                    "segments": [{"decision": "accept"}],
                }
            ).encode(),
            "extra: Extra inputs are not permitted",
        ),
    ],
)
def test_malformed_files_are_refused_naming_the_file_and_the_problem(text, problem):
    with pytest.raises(DecisionError, match="bad.json") as caught:
        parse_decision(text, "bad.json")
    assert problem in str(caught.value)


def test_decisions_that_cannot_be_right_are_refused(lake):
    from skillbank.review.tables import check_decision

    proposal = pd.read_parquet(lake.lake / "segment_proposals" / f"{REC}.parquet").iloc[0].to_dict()
    (cut,) = proposal["change_points_s"]
    resolved, predicted = check_decision(decision(proposal), lake.lake)
    assert predicted == ["line_px", "circle_cw"]
    assert [(s["skill"], s["decision"], s["template"]) for s in resolved] == [
        ("line_px", "accept", False),
        ("stir", "new", True),
    ]
    assert resolved[0]["start_s"] == 100.0 and resolved[0]["end_s"] == cut

    def refused(match, **changes):
        with pytest.raises(DecisionError, match=match):
            check_decision(decision(proposal, **changes), lake.lake)

    refused("stale: the decision answers proposal", proposal_id="0123456789abcdef")
    refused("outside the recording", change_points_s=[120.0])
    refused(
        "not in increasing order",
        change_points_s=[106.0, 103.0],
        segments=[SegmentDecision(decision="relabel", skill="line_px")] * 3,
    )
    refused("1 change points make 2 segments, the decision names 3", segments=[SegmentDecision(decision="accept")] * 3)
    refused(
        "unknown skill 'jump'",
        segments=[SegmentDecision(decision="accept"), SegmentDecision(decision="relabel", skill="jump")],
    )
    refused(
        "'accept' needs the proposal's 2 segments",
        change_points_s=[102.0, 106.0],
        segments=[SegmentDecision(decision="accept")] * 3,
    )
    refused(
        "lower-case letters, digits or _",
        segments=[SegmentDecision(decision="accept"), SegmentDecision(decision="new", skill="Stir It!")],
    )
    refused(
        "is a library skill already",
        segments=[SegmentDecision(decision="accept"), SegmentDecision(decision="new", skill="updown_z")],
    )
    # a skill a person declared earlier takes more templates through "new"
    resolved, _ = check_decision(
        decision(
            proposal, segments=[SegmentDecision(decision="accept"), SegmentDecision(decision="new", skill="wipe")]
        ),
        lake.lake,
    )
    assert resolved[1]["skill"] == "wipe" and resolved[1]["template"]
    with pytest.raises(DecisionError, match="unknown recording"):
        check_decision(decision(proposal, recording_id="nobody-01"), lake.lake)


@pytest.mark.parametrize("name", ["Wipe Table", "<b>x</b>", "", "a" * 65])
def test_a_skill_name_outside_the_one_rule_is_refused_quoting_it(lake, name):
    from skillbank.review.tables import check_decision

    proposal = pd.read_parquet(lake.lake / "segment_proposals" / f"{REC}.parquet").iloc[0].to_dict()
    for choice in ("new", "relabel"):
        segments = [SegmentDecision(decision="accept"), SegmentDecision(decision=choice, skill=name)]
        with pytest.raises(DecisionError) as caught:
            check_decision(decision(proposal, segments=segments), lake.lake)
        assert f"segment 1: {name!r} is not a skill name (a letter, then lower-case letters" in str(caught.value)


def test_refusals_show_plain_numbers_and_no_paths(lake):
    from skillbank.review.tables import check_decision

    proposal = pd.read_parquet(lake.lake / "segment_proposals" / f"{REC}.parquet").iloc[0].to_dict()
    with pytest.raises(DecisionError) as caught:
        check_decision(
            decision(proposal, change_points_s=[30.0, 31.5], segments=[SegmentDecision(decision="accept")] * 3),
            lake.lake,
        )
    assert "change points 30.0, 31.5 lie outside" in str(caught.value) and "np." not in str(caught.value)
    with pytest.raises(DecisionError) as caught:
        check_decision(
            decision(
                proposal,
                change_points_s=[106.0, 103.0],
                segments=[SegmentDecision(decision="relabel", skill="line_px")] * 3,
            ),
            lake.lake,
        )
    assert "change points 106.0, 103.0 are not in increasing order" in str(caught.value)
    with pytest.raises(DecisionError) as caught:
        check_decision(decision(proposal, recording_id="nobody-01"), lake.lake)
    assert str(caught.value) == "nobody-01: unknown recording (no proposal for recording nobody-01)"


def test_intake_keeps_the_valid_and_moves_the_refused_aside_with_a_reason(lake):
    proposal = pd.read_parquet(lake.lake / "segment_proposals" / f"{REC}.parquet").iloc[0].to_dict()
    folders = AnnotationFolders(lake.annotations)
    good = folders.submit(decision(proposal))
    folders.inbox.joinpath("broken.json").write_bytes(b"{")
    stale = folders.submit(
        decision(proposal, proposal_id="0123456789abcdef", decided_at=datetime(2026, 12, 13, 10, tzinfo=UTC))
    )
    unknown = folders.inbox / "unknown.json"
    unknown.write_text(decision(proposal, recording_id="nobody-01").model_dump_json())
    folders.inbox.joinpath(".x.json.123.tmp").write_bytes(b"half")  # a write in progress is not looked at

    kept, refused = intake(folders, lake.lake)
    assert [p.parent.name for p in kept] == [REC] and kept[0].read_bytes() == json.dumps(
        json.loads(kept[0].read_bytes()), indent=1
    ).encode()
    assert set(refused) == {"broken.json", stale.name, "unknown.json"}
    assert "stale" in refused[stale.name] and "unknown recording" in refused["unknown.json"]
    for name in refused:  # kept aside, with a readable reason, never deleted
        assert (folders.rejected / name).exists()
        assert refused[name] in (folders.rejected / f"{name}.reason.txt").read_text()
    assert [p.name for p in folders.inbox.iterdir()] == [".x.json.123.tmp"] and not good.exists()
    latest, resolved = folders.latest(REC)
    assert latest.reviewer == "anna" and [s["skill"] for s in resolved["segments"]] == ["line_px", "stir"]
    assert intake(folders, lake.lake) == ([], {})  # nothing left to take in


def test_review_commands_build_one_decision_and_the_queue_follows(lake):
    review = Review(lake)
    assert [(r["recording_id"], r["status"], r["flagged_new"]) for r in review.queue()] == [(REC, "waiting", 1)]
    shown = review.show(REC)
    assert [s["skill"] for s in shown["segments"]] == ["line_px", "circle_cw"] and shown["segments"][1]["novel"]
    assert shown["segments"][0]["runners_up"][0]["skill"] == "circle_cw"

    review.label(REC, 0, "updown_z", "bob")
    path = review.new_skill(REC, 1, "stir", "bob")  # built on the pending decision: the relabel stays
    assert review.status(REC) == "pending"
    written = parse_decision(path.read_bytes())
    assert [(s.decision, s.skill) for s in written.segments] == [("relabel", "updown_z"), ("new", "stir")]
    with pytest.raises(DecisionError, match="unknown skill"):
        review.label(REC, 0, "no_such_skill", "bob")
    with pytest.raises(DecisionError, match="no segment 5"):
        review.label(REC, 5, "line_px", "bob")
    with pytest.raises(DecisionError, match="outside the recording"):
        review.move(REC, [99.0], "bob")
    with pytest.raises(DecisionError, match="stale: you were shown proposal 0123456789abcdef"):
        review.confirm(REC, "bob", shown="0123456789abcdef")
    assert review.confirm(REC, "bob", shown=shown["proposal_id"]).exists()

    intake(review.folders, lake.lake)
    assert review.status(REC) == "reviewed" and review.queue() == []
    moved = parse_decision(
        review.move(REC, [102.0, 106.0], "bob").read_bytes()
    )  # three segments: each named by overlap
    assert [s.skill for s in moved.segments] == ["line_px", "line_px", "circle_cw"]
    intake(review.folders, lake.lake)

    # a re-trained model proposes something else, and disagrees with the decision: review again
    write_proposal(lake.lake, skills=("updown_z", "line_px"), novel=(False, False))
    assert review.status(REC) == "review again" and review.queue()[0]["status"] == "review again"


def test_a_new_proposal_that_agrees_with_the_decision_needs_no_second_review(lake):
    folders = AnnotationFolders(lake.annotations)
    proposal = pd.read_parquet(lake.lake / "segment_proposals" / f"{REC}.parquet").iloc[0].to_dict()
    folders.submit(decision(proposal))
    intake(folders, lake.lake)
    retrained = write_proposal(lake.lake, skills=("line_px", "stir"), novel=(False, False))  # the model learnt "stir"
    latest, resolved = folders.latest(REC)
    table = confirmed_table(
        decision_table(latest, resolved),
        retrained,
        pd.read_parquet(lake.lake / "segment_predictions" / f"{REC}.parquet"),
    )
    assert not table["proposal_current"].any() and not table["review_again"].any()
    assert list(table["predicted_now"]) == ["line_px", "stir"]


def test_a_task_program_measures_each_step_from_the_demonstration():
    t = np.arange(0, 400) / 100.0
    xyz = np.zeros((400, 3))
    xyz[:200, 0] = np.linspace(0.4, 0.6, 200)  # 0.2 m along x
    xyz[200:, 0] = 0.6
    xyz[200:, 2] = 0.3 + 0.1 * np.sin(np.linspace(0, np.pi, 200))  # up 0.1 m and back
    segments = pd.DataFrame(
        {
            "recording_id": "r",
            "segment": [0, 1],
            "start_s": [0.0, t[200]],
            "end_s": [t[199], t[-1]],
            "skill": ["line_px", "updown_z"],
            "template": [False, True],
            "reviewer": "anna",
            "decision_sha256": "abc",
        }
    )
    program = task_program(segments, t, xyz)
    assert list(program["skill"]) == ["line_px", "updown_z"] and list(program["new_skill"]) == [False, True]
    first, second = program.iloc[0], program.iloc[1]
    assert first["start_x"] == pytest.approx(0.4) and first["end_x"] == pytest.approx(0.6)
    assert first["path_length_m"] == pytest.approx(0.2) and first["size_m"] == pytest.approx(0.2)
    assert second["size_m"] == pytest.approx(0.1, abs=1e-3) and second["path_length_m"] == pytest.approx(0.2, abs=1e-3)
    assert first["duration_s"] == pytest.approx(1.99)


def test_the_annotation_sensor_requests_one_run_per_decision_and_survives_restarts(lake, monkeypatch):
    import dagster as dg

    from assets.resources import SkillbankHome
    from pipelines.sensors import annotations_sensor

    proposal = pd.read_parquet(lake.lake / "segment_proposals" / f"{REC}.parquet").iloc[0].to_dict()
    folders = AnnotationFolders(lake.annotations)
    folders.submit(decision(proposal))
    folders.inbox.joinpath("broken.json").write_bytes(b"[]")
    resources = {"home": SkillbankHome(root=str(lake.root))}
    with dg.instance_for_test() as instance:
        first = annotations_sensor(dg.build_sensor_context(instance=instance, resources=resources))
        (request,) = first.run_requests
        (kept,) = folders.kept()
        assert request.partition_key == REC and request.run_key == f"decision:{REC}:{kept.name.split('.')[0]}"
        assert (folders.rejected / "broken.json.reason.txt").exists()
        again = annotations_sensor(dg.build_sensor_context(instance=instance, cursor=first.cursor, resources=resources))
        assert not again.run_requests  # the same decision is not requested twice
        # a tick that kept a decision but stopped before requesting it: the next one (no cursor) requests it
        fresh = annotations_sensor(dg.build_sensor_context(instance=instance, resources=resources))
        assert [r.run_key for r in fresh.run_requests] == [request.run_key]


def test_a_held_out_recording_is_not_in_the_queue_and_takes_no_decision(lake):
    # its segments would become templates and evaluation items of the models measured on it
    proposal = pd.read_parquet(lake.lake / "segment_proposals" / f"{REC}.parquet").iloc[0].to_dict()
    review = Review(lake)
    assert [r["recording_id"] for r in review.queue()] == [REC]
    catalogue = pd.read_parquet(lake.lake / "raw_recordings.parquet").assign(split=["heldout"])
    catalogue.to_parquet(lake.lake / "raw_recordings.parquet")
    assert review.queue() == []
    with pytest.raises(DecisionError, match="held out for evaluation"):
        review.confirm(REC, "anna")
    folders = AnnotationFolders(lake.annotations)
    dropped = folders.inbox / "dropped.json"
    folders.inbox.mkdir(parents=True, exist_ok=True)
    dropped.write_text(decision(proposal).model_dump_json())  # a file written by hand, past the command's check
    kept, refused = intake(folders, lake.lake)
    assert kept == [] and "held out for evaluation" in refused["dropped.json"]
    assert (folders.rejected / "dropped.json").exists()
