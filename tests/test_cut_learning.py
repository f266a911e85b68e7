"""Segmentation settings learnt from people's confirmed cuts (skillbank.learning.confirmed_cuts):
on series whose skills a toy classifier sees exactly, a penalty that swallowed the people's
cuts is lowered until they are found; with no confirmation the library's calibration stays;
the same decisions give the same settings; a hostile decision fails only itself."""

import numpy as np
import pytest

from skillbank.learning.calibration import SegmentCalibration
from skillbank.learning.confirmed_cuts import (
    CutError,
    confirmed_cuts,
    cut_error,
    learn_from_cuts,
    usable_confirmations,
)
from skillbank.segmentation.change_points import segment_by_scores

RATE = 100.0
# too dear a segment: 4 s + 9 s of two skills read as one (see toy_cuts); half of it cuts them
LIBRARY = SegmentCalibration(
    shortest_template_s=3.0,
    longest_template_s=10.0,
    median_margin=2.0,
    n_templates=4,
    min_size_s=2.0,
    max_size_s=30.0,
    segment_penalty=20.0,
    refine_s=1.0,
)


def recording(durations_s, skills):
    """A series whose first channel is the true skill of each sample, and its true cuts (s)."""
    labels = np.concatenate([np.full(int(round(d * RATE)), s, dtype=float) for d, s in zip(durations_s, skills)])
    t = np.arange(len(labels)) / RATE
    xyz = np.stack([labels, np.zeros_like(labels), np.zeros_like(labels)], axis=1)
    return t, xyz, [0.0, *np.cumsum(durations_s)[:-1]]


def toy_cuts(t, xyz, config):
    """segment_by_scores with a classifier that scores each skill by its share of a span."""
    labels = xyz[:, 0].astype(int)

    def scores_of(spans):
        return np.array([[2 * np.mean(labels[a:b] == k) - 1 for k in range(3)] for a, b in spans])

    changes, _ = segment_by_scores(len(t), RATE, config, scores_of)
    return [float(t[c]) for c in changes]


def confirmations():
    return [
        confirmed_cuts("task-a", *recording((4.0, 9.0), (0, 1))),
        confirmed_cuts("task-b", *recording((9.0, 4.5), (2, 0))),
    ]


def test_the_library_penalty_misses_the_cuts_the_learnt_one_finds_them():
    t, xyz, starts = recording((4.5, 8.5), (1, 2))  # a recording no one decided on
    assert toy_cuts(t, xyz, LIBRARY.config()) == []
    learnt = learn_from_cuts(LIBRARY, confirmations(), toy_cuts)
    assert learnt.segment_penalty < LIBRARY.segment_penalty
    assert toy_cuts(t, xyz, learnt.config()) == pytest.approx(starts[1:])
    assert learnt.learnt_from["confirmations"] == 2 and learnt.learnt_from["adopted"]
    assert learnt.learnt_from["error_after_s"] == 0.0 < learnt.learnt_from["error_before_s"]
    assert learnt.learnt_from["left_out_error_s"] < learnt.learnt_from["library_left_out_error_s"]
    # what does not place a cut stays the library's
    assert (learnt.min_size_s, learnt.max_size_s) == (LIBRARY.min_size_s, LIBRARY.max_size_s)


def test_learning_that_does_not_carry_over_to_a_left_out_recording_keeps_the_library_settings():
    # each recording's cuts are found by a setting of its own that misses the other's
    a, b = confirmations()
    own = {len(a.t): 0.25, len(b.t): 4.0}  # penalty scale that finds each recording's cut exactly

    def one_each(t, xyz, config):
        truth = a.cuts_s[0] if len(t) == len(a.t) else b.cuts_s[0]
        scale = config.segment_penalty / LIBRARY.segment_penalty
        if scale == own[len(t)]:
            return [truth]
        return [] if scale in own.values() else [truth + 0.3]  # the other's setting misses it

    learnt = learn_from_cuts(LIBRARY, [a, b], one_each)
    said = learnt.learnt_from
    assert said["error_after_s"] < said["error_before_s"]  # it fits the two it was chosen on
    assert said["left_out_error_s"] > said["library_left_out_error_s"] and not said["adopted"]
    assert (learnt.segment_penalty, learnt.refine_s) == (LIBRARY.segment_penalty, LIBRARY.refine_s)
    # one confirmation cannot be left out: learnt from, not adopted
    alone = learn_from_cuts(LIBRARY, [a], toy_cuts)
    assert alone.learnt_from["left_out_error_s"] is None and not alone.learnt_from["adopted"]
    assert alone.config() == LIBRARY.config()


def test_no_confirmation_keeps_the_library_calibration():
    assert learn_from_cuts(LIBRARY, [], toy_cuts) == LIBRARY
    assert learn_from_cuts(LIBRARY, confirmations(), toy_cuts, min_confirmations=3) == LIBRARY


def test_settings_that_already_fit_are_kept():
    fitting = SegmentCalibration(**{**LIBRARY.to_dict(), "segment_penalty": 4.0})
    learnt = learn_from_cuts(fitting, confirmations(), toy_cuts)
    # every scale that finds the cuts ties: the library's own wins
    assert (learnt.segment_penalty, learnt.refine_s) == (4.0, 1.0)
    assert learnt.learnt_from["error_before_s"] == learnt.learnt_from["error_after_s"] == 0.0


def test_the_same_decisions_give_the_same_settings():
    assert learn_from_cuts(LIBRARY, confirmations(), toy_cuts) == learn_from_cuts(LIBRARY, confirmations(), toy_cuts)


def test_cut_error_counts_distance_and_missed_or_extra_cuts():
    assert cut_error([4.0], [4.0]) == 0.0
    assert cut_error([4.2], [4.0]) == pytest.approx(0.2)
    assert cut_error([], [4.0]) == pytest.approx(0.5)  # missed: the tolerance
    assert cut_error([4.0, 8.0], [4.0]) == pytest.approx(0.5)  # one extra
    assert cut_error([5.0], [4.0]) == pytest.approx(1.0)  # too far: one missed and one extra


@pytest.mark.parametrize(
    "starts, problem",
    [([0.0, float("nan")], "not a time"), ([0.0, 40.0], "outside"), ([0.0, 8.0, 5.0], "time order")],
)
def test_a_hostile_decision_fails_only_itself(starts, problem):
    t, xyz, good = recording((4.0, 9.0), (0, 1))
    with pytest.raises(CutError, match=problem):
        confirmed_cuts("bad", t, xyz, starts)
    usable, problems = usable_confirmations(
        [("good", t, xyz, good), ("bad", t, xyz, starts), ("text", t, xyz, [0.0, "soon"])]
    )
    assert [c.recording_id for c in usable] == ["good"]
    assert problem in problems["bad"] and set(problems) == {"bad", "text"}
    assert learn_from_cuts(LIBRARY, usable, toy_cuts).learnt_from["recordings"] == ["good"]


def test_learnt_settings_are_kept_beside_the_model_and_read_back(tmp_path):
    from skillbank.learning.recognition import save_learnt_segmentation, segment_calibration

    learnt = learn_from_cuts(LIBRARY, confirmations(), toy_cuts)
    save_learnt_segmentation(tmp_path, "v1", learnt)
    read = segment_calibration(tmp_path, "v1")
    assert read.config() == learnt.config() and read.learnt_from == learnt.learnt_from


def test_decided_tasks_are_read_with_their_tables_and_single_skills_teach_no_cut():
    import pandas as pd

    from skillbank.learning.confirmed_cuts import decided_recordings

    t, xyz, starts = recording((4.0, 9.0), (0, 1))
    table = pd.DataFrame({"t": t, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]})

    def decided(recording_id, segment_starts):  # rows in another order than time: sorted by segment
        n = len(segment_starts)
        return pd.DataFrame({"recording_id": recording_id, "segment": range(n), "start_s": segment_starts})[::-1]

    decisions = [decided("task", starts), decided("single", [0.0]), decided("no-table", starts)]
    usable, problems = usable_confirmations(decided_recordings(decisions, {"task": table, "single": table}))
    assert [(c.recording_id, c.cuts_s) for c in usable] == [("task", (4.0,))]
    assert problems == {"no-table": "no-table: no preprocessed table"}
