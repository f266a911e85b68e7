"""The queue for people: the most useful question first, filters, confidence in plain words,
"confirm every unflagged single skill" as one action, and the reviewer's name that is never
the login name; on a small lake the tests write (proposals as the segmentation asset writes
them, a novelty detector's manifest as the model store writes it)."""

import json

import numpy as np
import pandas as pd
import pytest

from skillbank.home import Home
from skillbank.learning.model_store import save_model
from skillbank.learning.recognition import Classification, RecognizedSegment, RecognizedSegmentation
from skillbank.review.confidence import UNSURE_FRACTION, UNSURE_MARGIN, segment_confidence, unsure_margin
from skillbank.review.decisions import DecisionError, parse_decision
from skillbank.review.queue import Review, filter_queue, named_reviewer
from skillbank.review.store import intake
from skillbank.segmentation.change_points import SegmentConfig
from skillbank.segmentation.proposals import proposal_tables

MODEL = "model-1"
THRESHOLD, MEDIAN_MARGIN = 1.2, 0.8  # the detector's manifest: unsure below 0.5 x 0.8 = 0.4


def write_recording(lake, rec, segments, model=MODEL):
    """A recording of 10 s at 100 Hz cut into equal ``segments``: (scores by skill, novel) each."""
    t = np.round(np.arange(0, 1000) / 100.0 + 100.0, 6)
    edges = np.linspace(0, len(t), len(segments) + 1).astype(int)
    found = RecognizedSegmentation(
        change_points=tuple(int(e) for e in edges[1:-1]),
        change_points_s=tuple(float(t[e]) for e in edges[1:-1]),
        method="pelt",
        rate_hz=100.0,
        min_size=200,
        segments=tuple(
            RecognizedSegment(
                start_s=float(t[a]),
                end_s=float(t[min(b, len(t) - 1)]),
                start_sample=int(a),
                end_sample=int(b),
                classification=Classification(
                    skill=max(scores, key=scores.get),
                    scores=scores,
                    novelty_score=1.84 if novel else 0.5,
                    novel=novel,
                ),
            )
            for (a, b), (scores, novel) in zip(zip(edges[:-1], edges[1:]), segments)
        ),
    )
    proposal, predictions = proposal_tables(rec, t, found, SegmentConfig(), model)
    for name, table in (("segment_proposals", proposal), ("segment_predictions", predictions)):
        (lake / name).mkdir(parents=True, exist_ok=True)
        table.to_parquet(lake / name / f"{rec}.parquet")


SURE = {"line_px": 1.0, "line_py": -0.5, "circle_cw": -0.9}  # margin 1.5
CLOSE = {"line_px": 0.52, "line_py": 0.48, "circle_cw": -0.9}  # margin 0.04
MIDDLE = {"line_px": 0.3, "line_py": 0.0, "circle_cw": -0.9}  # margin 0.30
OTHER = {"line_py": 1.0, "line_px": -0.5, "circle_cw": -0.9}  # another skill, surely

# (id, kind, recorded, segments): recorded oldest first in the order of this list
RECORDINGS = [
    ("old-sure-01", "skill", [(SURE, False)]),
    ("task-close-01", "task", [(SURE, False), (CLOSE, False)]),
    ("single-middle-01", "skill", [(MIDDLE, False)]),
    ("single-new-01", "skill", [(SURE, True)]),
    ("late-sure-01", "skill", [(SURE, False)]),
    ("single-cut-01", "skill", [(SURE, False), (SURE, False)]),  # a single skill cut in two: a person looks
]


def queue_home(root) -> Home:
    """A lake of RECORDINGS (recorded a minute apart, in that order), their model's detector manifest."""
    home = Home(root)
    home.lake.mkdir(parents=True)
    pd.DataFrame({"skill": ["line_px", "line_py", "circle_cw"], "source": ["simulated:p/expert"] * 3}).to_parquet(
        home.lake / "skill_library.parquet"
    )
    pd.DataFrame(
        {
            "recording_id": [r for r, _, _ in RECORDINGS],
            "role": "demo",
            "kind": [k for _, k, _ in RECORDINGS],
            "label": "",
            "start_time": [f"2026-01-05T09:0{i}:00Z" for i in range(len(RECORDINGS))],
        }
    ).to_parquet(home.lake / "raw_recordings.parquet")
    for rec, _, segments in RECORDINGS:
        write_recording(home.lake, rec, segments)
    params = {"threshold": THRESHOLD, "segmentation": {"median_margin": MEDIAN_MARGIN}}
    save_model(home.models, "novelty_detector", MODEL, {"none": np.zeros(1)}, params, current=False)
    return home


@pytest.fixture
def home(tmp_path):
    return queue_home(tmp_path / "home")


def test_the_queue_asks_what_an_answer_teaches_most_first(home):
    review = Review(home)
    review.confirm("late-sure-01", "anna")
    intake(review.folders, home.lake)
    # a re-trained model now proposes another skill for it: the decision is disagreed with
    write_recording(home.lake, "late-sure-01", [(OTHER, False)])
    queue = review.queue()
    assert [r["recording_id"] for r in queue] == [
        "late-sure-01",  # review again
        "single-new-01",  # flagged new
        "task-close-01",  # margin 0.04
        "single-middle-01",  # margin 0.30
        "old-sure-01",  # margin 1.5
        "single-cut-01",  # margin 1.5, recorded later
    ]
    reasons = {r["recording_id"]: r["reason"] for r in queue}
    assert reasons["task-close-01"] == "margin 0.04 between line_px and line_py (segment #1)"
    assert reasons["single-new-01"] == "segment #0 looks new: score 1.84, threshold 1.20"
    assert reasons["late-sure-01"].startswith("review again")
    close = queue[2]
    assert close["margin"] == pytest.approx(0.04) and close["margin_between"] == ["line_px", "line_py"]
    assert [s["confidence"] for s in close["segment_confidence"]] == ["sure", "unsure"]


def test_ties_go_oldest_first_and_an_answered_one_waits_at_the_end(home):
    review = Review(home)
    review.confirm("task-close-01", "anna")  # in the inbox: answered, not yet taken in
    queue = review.queue()
    assert [r["recording_id"] for r in queue][-4:] == ["old-sure-01", "late-sure-01", "single-cut-01", "task-close-01"]
    assert queue[-1]["status"] == "pending" and queue[-1]["reason"].startswith("answered")


def test_filters_narrow_the_queue_and_keep_its_order(home):
    queue = Review(home).queue()
    ids = lambda rows: [r["recording_id"] for r in rows]  # noqa: E731
    assert ids(filter_queue(queue, flagged=True)) == ["single-new-01"]
    assert ids(filter_queue(queue, uncertain=True)) == ["task-close-01", "single-middle-01"]
    assert ids(filter_queue(queue, kind="task")) == ["task-close-01"]
    assert ids(filter_queue(queue, uncertain=True, kind="skill")) == ["single-middle-01"]
    with pytest.raises(DecisionError, match="a task or a skill"):
        filter_queue(queue, kind="tasks")


def test_confidence_in_words_comes_from_the_model_or_says_it_is_the_default(home):
    model = {"stored": True, "threshold": THRESHOLD, "segmentation": {"median_margin": MEDIAN_MARGIN}}
    cut = unsure_margin(model)
    assert cut.value == pytest.approx(UNSURE_FRACTION * MEDIAN_MARGIN) and "median margin" in cut.source
    assert unsure_margin({"stored": False}).value == UNSURE_MARGIN
    said = segment_confidence(["line_px", "line_py"], [0.52, 0.48], 0.5, False, model, cut)
    assert said["confidence"] == "unsure" and said["confidence_text"] == (
        "unsure: line_px or line_py (margin 0.04, unsure below 0.40)"
    )
    said = segment_confidence(["line_px", "line_py"], [1.0, -0.5], 0.5, False, model, cut)
    assert said["confidence_text"] == "sure: line_px (margin 1.50 over line_py)"
    said = segment_confidence(["line_px", "line_py"], [1.0, -0.5], 1.84, True, model, cut)
    assert said["confidence_text"] == "looks new: score 1.84, threshold 1.20"
    shown = Review(home).show("single-middle-01")
    assert shown["confidence"] == "unsure" and shown["segments"][0]["margin"] == pytest.approx(0.3)
    assert shown["unsure_below"]["value"] == pytest.approx(0.4)


def test_confirm_every_unflagged_single_skill_refuses_one_and_confirms_the_rest(home):
    review = Review(home)
    listed = review.queue()  # what the operator saw
    write_recording(home.lake, "late-sure-01", [(OTHER, False)])  # recomputed since: stale
    (home.lake / "segment_predictions" / "single-middle-01.parquet").write_bytes(b"not parquet")  # damaged
    answer = review.confirm_unflagged("bob", listed)
    assert [c["recording_id"] for c in answer["confirmed"]] == ["old-sure-01"]
    refused = {r["recording_id"]: r["reason"] for r in answer["refused"]}
    assert set(refused) == {"late-sure-01", "single-middle-01"} and "stale" in refused["late-sure-01"]
    assert str(home.root) not in " ".join(refused.values())
    (written,) = (home.annotations / "inbox").glob("*.json")
    decision = parse_decision(written.read_bytes())
    assert decision.recording_id == "old-sure-01" and decision.reviewer == "bob"
    # listed again: the damaged one is named as unreadable, and refused by the batch again
    again = review.confirm_unflagged("bob")
    assert again["confirmed"] == [{"recording_id": "late-sure-01", "written": again["confirmed"][0]["written"]}]
    assert [r["recording_id"] for r in again["refused"]] == ["single-middle-01"]
    assert "cannot be read" in again["refused"][0]["reason"]


def test_the_reviewer_is_named_never_the_login_name(monkeypatch):
    monkeypatch.delenv("SKILLBANK_REVIEWER", raising=False)
    with pytest.raises(DecisionError, match="--reviewer NAME or set SKILLBANK_REVIEWER"):
        named_reviewer(None)
    with pytest.raises(DecisionError, match="not a reviewer's name"):
        named_reviewer("<b>x</b>")
    monkeypatch.setenv("SKILLBANK_REVIEWER", "carla")
    assert named_reviewer(None) == "carla" and named_reviewer("dora") == "dora"


@pytest.fixture
def cli(home, monkeypatch, capsys):
    """``skillbank ...`` in process on this home: (exit status, stdout, stderr)."""
    from pipelines.app.cli import main

    monkeypatch.setenv("SKILLBANK_HOME", str(home.root))
    monkeypatch.delenv("SKILLBANK_LAKE", raising=False)
    monkeypatch.delenv("SKILLBANK_REVIEWER", raising=False)

    def run(*args):
        code = main(list(args))
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


def test_the_commands_need_a_reviewers_name(cli, monkeypatch):
    for args in (("confirm", "old-sure-01"), ("confirm-unflagged",), ("label", "old-sure-01", "0", "line_py")):
        code, out, err = cli("review", *args)
        assert code == 2 and "--reviewer NAME or set SKILLBANK_REVIEWER" in err, (args, err)
    monkeypatch.setenv("SKILLBANK_REVIEWER", "carla")
    assert cli("review", "confirm", "old-sure-01")[0] == 0


def test_review_list_says_why_in_words_and_filters(cli):
    code, out, _ = cli("review", "list", "--uncertain", "--kind", "task")
    assert code == 0 and "task-close-01" in out and "single-middle-01" not in out
    assert "margin 0.04 between line_px and line_py" in out and "unsure" in out
    code, out, _ = cli("review", "list", "--json", "--flagged")
    (row,) = json.loads(out)
    assert (
        row["recording_id"] == "single-new-01" and row["reason"] == "segment #0 looks new: score 1.84, threshold 1.20"
    )
    code, out, _ = cli("review", "show", "task-close-01")
    assert "unsure: line_px or line_py (margin 0.04, unsure below 0.40)" in out
    assert "0.5 x the model's median margin on its own templates (0.80)" in out and "then" not in out


def test_review_confirm_unflagged_says_how_many_and_which_were_refused(cli, home):
    (home.lake / "segment_predictions" / "late-sure-01.parquet").write_bytes(b"damaged")
    code, out, _ = cli("review", "confirm-unflagged", "--reviewer", "bob", "--json")
    answer = json.loads(out)
    assert code == 1 and [c["recording_id"] for c in answer["confirmed"]] == ["single-middle-01", "old-sure-01"]
    assert [r["recording_id"] for r in answer["refused"]] == ["late-sure-01"]
    code, out, _ = cli("review", "confirm-unflagged", "--reviewer", "bob")
    assert code == 1 and "confirmed 0 single-skill recording(s) as bob" in out
    assert "refused late-sure-01: its tables cannot be read" in out


def test_links_escape_the_recording_id_and_follow_their_variables(monkeypatch):
    from skillbank.review.links import dagster_partition_url, review_page_url

    monkeypatch.delenv("SKILLBANK_REVIEW_URL", raising=False)
    monkeypatch.delenv("SKILLBANK_DAGSTER_URL", raising=False)
    assert review_page_url("a#b&c/d") == "http://127.0.0.1:8080/recording/a%23b%26c%2Fd"
    assert dagster_partition_url("lab.1-x") == (
        "http://127.0.0.1:3000/assets/segment_proposals?view=partitions&partition=lab.1-x"
    )
    monkeypatch.setenv("SKILLBANK_DAGSTER_URL", "https://dagster.lab/")
    assert dagster_partition_url("a&b=c").startswith("https://dagster.lab/assets/segment_proposals?")
    assert dagster_partition_url("a&b=c").endswith("&partition=a%26b%3Dc")


def test_skillbank_ui_links_its_two_pages_where_it_serves_them():
    from pipelines.app.cli import ui_links

    assert ui_links("127.0.0.1", 3000, 8080) == {
        "SKILLBANK_DAGSTER_URL": "http://127.0.0.1:3000",
        "SKILLBANK_REVIEW_URL": "http://127.0.0.1:8080",
    }
    assert ui_links("0.0.0.0", 3001, 8081)["SKILLBANK_REVIEW_URL"] == "http://127.0.0.1:8081"  # bound to all
    assert ui_links("::1", 3000, 8080)["SKILLBANK_DAGSTER_URL"] == "http://[::1]:3000"
    assert ui_links("lab-pc.local", 3000, 8080)["SKILLBANK_REVIEW_URL"] == "http://lab-pc.local:8080"


def test_a_moved_cut_is_read_by_the_model_not_named_after_its_neighbour(small_session, ran_home, tmp_path):
    # a real model of the small session: the novice's task cut where the truth changes skill
    import shutil

    from skillbank.learning.recognition import load_recognizer
    from skillbank.recordings.bag import read_ground_truth

    _, specs, _ = small_session
    home = Home(tmp_path / "home")
    shutil.copytree(ran_home.root, home.root, symlinks=True)
    task = next(s for s in specs if s.kind == "task")
    truth = read_ground_truth(home.raw / task.plan / f"{task.recording_id}.mcap")["skills"]
    cuts = [s["start_s"] for s in truth[1:]]
    review = Review(home)
    read = review.read(task.recording_id, cuts)

    # what the model says of each span, asked directly
    proposal = pd.read_parquet(home.lake / "segment_proposals" / f"{task.recording_id}.parquet").iloc[0]
    recognizer = load_recognizer(home.models, proposal["model_version"])
    table = pd.read_parquet(home.lake / "preprocessed" / f"{task.recording_id}.parquet")
    t = table["t"].to_numpy()
    bounds = [0, *(int(np.searchsorted(t, c)) for c in cuts), len(t)]
    direct = recognizer.classify_pieces(table[["x", "y", "z"]].to_numpy(), list(zip(bounds[:-1], bounds[1:])))
    assert [r["skill"] for r in read] == [d.skill for d in direct]
    assert [r["read_by"] for r in read] == ["model"] * len(truth)
    assert [r["start_s"] for r in read[1:]] == cuts and all(r["confidence_text"] for r in read)
    assert read[-1]["skill"] == truth[-1]["skill"] == "circle_ccw"  # the one skill of the task the library has

    written = parse_decision(review.move(task.recording_id, cuts, "bob").read_bytes())
    assert [(s.decision, s.skill) for s in written.segments] == [("relabel", r["skill"]) for r in read]
    assert written.change_points_s == cuts

    for bad, problem in (([cuts[0], cuts[0] + 1e-4], "closer than two samples"), ([1e9], "outside the recording")):
        with pytest.raises(DecisionError, match=problem):
            review.read(task.recording_id, bad)


def test_a_skill_named_by_its_templates_is_sure_and_says_why():
    from skillbank.review.confidence import UnsureMargin, segment_confidence

    model = {"stored": True, "threshold": 0.18}
    said = segment_confidence(
        ["line_py", "line_ny"], [0.06, -0.34], 0.13, False, model, UnsureMargin(0.4, "x"), ("line_ny", "template")
    )
    assert said["confidence"] == "sure" and said["second_skill"] == "line_py"
    assert said["confidence_text"] == (
        "sure: line_ny (its template 0.13 away, every other skill's beyond the threshold 0.18; "
        "the classifier said line_py)"
    )
    # read by the classifier, the same numbers are unsure
    assert (
        segment_confidence(["line_py", "line_ny"], [0.06, 0.0], 0.13, False, model, UnsureMargin(0.4, "x"))[
            "confidence"
        ]
        == "unsure"
    )
