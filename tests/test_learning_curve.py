"""The learning curve of the review loop (issue 18, part 6), on the small session: the
ground-truth operator answers a recording exactly as its ground truth says, through the
checks a person's answer goes through; the current models read held-out single skills; and
a tiny curve (one answer, one `skillbank run`, per ordering) is the documented table."""

import math
import shutil
import sys
from pathlib import Path

import pandas as pd
import pytest

from skillbank.evaluation.learning_curve import CURVE_COLUMNS, answers_to_reach, heldout_reading, scores
from skillbank.home import Home
from skillbank.io import read_table
from skillbank.lake import RAW_RECORDINGS, table_path
from skillbank.review import operator
from skillbank.review.queue import Review
from skillbank.review.store import intake
from skillbank.review.tables import check_decision

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import bench_learning_curve  # noqa: E402

TASK = "small-novice-flow-01"  # line_px, updown_z (both unknown to the library), circle_ccw


def copied(ran_home: Home, tmp_path: Path) -> Home:
    home = Home(tmp_path / "home")
    shutil.copytree(ran_home.root, home.root, symlinks=True)
    return home


def test_scores_count_a_skill_the_model_lacks_as_wrong_and_as_what_should_be_flagged():
    got = scores(
        ["a", "a", "b", "new"], ["a", "b", "b", "a"], [False, False, True, True], known={"a", "b"}
    )  # one known read wrong, the new one flagged, one known falsely flagged
    assert got["heldout_items"] == 4 and got["heldout_new"] == 1
    assert got["accuracy"] == 0.5 and got["known_accuracy"] == pytest.approx(2 / 3)
    assert got["novelty_f1"] == pytest.approx(2 / 3)  # precision 1/2, recall 1
    assert math.isnan(scores(["a"], ["a"], [False], {"a"})["novelty_f1"])  # nothing new: no F1


def test_answers_to_reach_is_the_first_round_at_the_target():
    curve = pd.DataFrame(
        {
            "ordering": ["useful"] * 3 + ["oldest"] * 3,
            "answers": [0, 2, 4] * 2,
            "accuracy": [0.2, 0.8, 0.8, 0.2, 0.4, 0.8],
        }
    )
    assert answers_to_reach(curve, "useful", 0.8) == 2
    assert answers_to_reach(curve, "oldest", 0.8) == 4
    assert answers_to_reach(curve, "oldest", 0.9) is None


@pytest.mark.slow
def test_the_operator_answers_a_task_as_its_ground_truth_and_it_is_taken_in(ran_home, tmp_path):
    home = copied(ran_home, tmp_path)
    review = Review(home)
    rows = operator.answerable(review)
    assert [r["recording_id"] for r in rows] == [r["recording_id"] for r in review.queue()]  # every one has truth
    assert operator.ordered(rows, "oldest") == sorted(rows, key=lambda r: r["recorded"])
    truth = next(r["truth"] for r in rows if r["recording_id"] == TASK)
    decision = operator.true_decision(review, TASK, truth, "ground truth")
    assert decision.change_points_s == [s["start_s"] for s in truth[1:]]
    resolved, _ = check_decision(decision, home.lake)
    assert [s["skill"] for s in resolved] == [s["skill"] for s in truth] == ["line_px", "updown_z", "circle_ccw"]
    # the library lacks the first two: declared new under their true names; the expert's circle is named, not declared
    assert [s.decision for s in decision.segments][:2] == ["new", "new"]
    assert decision.segments[2].decision in ("accept", "relabel") and resolved[2]["decision"] != "new"
    answered = operator.answer_round(review, "useful", 1, "ground truth")
    assert [a["recording_id"] for a in answered] == [rows[0]["recording_id"]]
    kept, refused = intake(review.folders, home.lake)
    assert len(kept) == 1 and not refused  # the checks a person's decision goes through


@pytest.mark.slow
def test_the_current_models_read_the_held_out_single_skills(ran_home, tmp_path):
    home = copied(ran_home, tmp_path)
    assert heldout_reading(home)["heldout_items"] == 0  # the small session has no held-out plan
    # its novice circle as if a held-out plan's: the catalogue is the only place the split lives
    path = table_path(home.lake, RAW_RECORDINGS)
    catalogue = read_table(path)
    single = (catalogue["kind"] == "skill") & (catalogue["role"] == "demo")
    catalogue.loc[single, "split"] = "heldout"
    catalogue.to_parquet(path)
    reading = heldout_reading(home)
    assert reading["heldout_items"] == 1 and reading["heldout_new"] == 0 and reading["skills"] == 3
    assert reading["accuracy"] in (0.0, 1.0) and reading["model_version"]
    assert operator.answerable(Review(home)) and all(
        r["recording_id"] not in set(catalogue[single]["recording_id"]) for r in operator.answerable(Review(home))
    )  # a held-out recording is never answered: it is the test set


@pytest.mark.slow
def test_a_tiny_curve_has_the_documented_columns_and_both_orderings(ran_home, tmp_path):
    curve = bench_learning_curve.learning_curve(ran_home, tmp_path, k=1, rounds=1, say=lambda line: None)
    assert list(curve.columns) == list(CURVE_COLUMNS)
    assert sorted(curve["ordering"].unique()) == sorted(operator.ORDERINGS)
    for ordering, mine in curve.groupby("ordering"):
        assert list(mine["round"]) == [0, 1] and list(mine["answers"]) == [0, 1], ordering
        assert mine["model_version"].all() and mine["run_s"].iloc[1] > 0
    first = curve[curve["round"] == 1].set_index("ordering")["answered"]
    assert list(first["useful"]) == [TASK]  # flagged new: the queue's first
    assert list(first["oldest"]) == ["small-novice-circle_ccw-01"]  # recorded before the task
    said = bench_learning_curve.summary(curve)
    assert said[0].startswith("oldest-first final accuracy")
