"""Segmentation scored against the simulator's truth on the small session the tests make."""

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from skillbank.evaluation.segmentation import (
    DEFAULT,
    KernelSegmentations,
    segment_classification,
    segmentation_accuracy,
    segmentation_consistency,
    segmentation_downsampling,
    segmentations,
    true_boundaries,
)
from skillbank.learning.preprocess import preprocess
from skillbank.learning.recognition import Classification
from skillbank.recordings.trajectory import read_demonstrations


@pytest.fixture(scope="module")
def session(small_session):
    home, specs, results = small_session
    catalogue = pd.DataFrame(
        [
            {
                "recording_id": s.recording_id,
                "kind": s.kind,
                "label": s.label,
                "role": s.role,
                "demonstrator": s.demonstrator,
                "path": home.relative(r.path),  # as the catalogue has it: relative to the home
                "skill_sequence": [name for name, _ in s.sequence],
            }
            for s, r in zip(specs, results)
        ]
    )
    trajectories, preprocessed = {}, {}
    for s, r in zip(specs, results):
        ((_, t, xyz),), _ = read_demonstrations(r.path)
        trajectories[s.recording_id] = pd.DataFrame({"t": t, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]})
        grid, series = preprocess(t, xyz)
        preprocessed[s.recording_id] = pd.DataFrame(
            {"t": grid, "x": series[:, 0], "y": series[:, 1], "z": series[:, 2]}
        )
    return catalogue, trajectories, preprocessed


def test_truth_and_the_thesis_tables(session, small_session):
    home = small_session[0]
    catalogue, trajectories, preprocessed = session
    truth = true_boundaries(catalogue, home.root)
    task = catalogue.loc[catalogue["kind"] == "task", "recording_id"].item()
    assert len(truth[task]) == 2 and all(truth[r] == [] for r in catalogue["recording_id"] if r != task)

    consistency = segmentation_consistency(catalogue, preprocessed)
    assert set(consistency["recording_id"]) == {task}
    counts = consistency.groupby(["method", "parameter"])["n_changes"].first().to_dict()
    assert counts["binseg", "2 changes"] == 2 and counts["binseg", "3 changes"] == 3
    assert consistency["fraction"].between(0, 1).all()

    downsampled = segmentation_downsampling(catalogue, trajectories)
    assert set(downsampled["factor"]) == {10, 50, 100}
    by_factor = downsampled[(downsampled["method"] == "binseg") & (downsampled["parameter"] == "2 changes")]
    fractions = by_factor.pivot_table(index="change_point", columns="factor", values="fraction")
    assert (fractions.max(axis=1) - fractions.min(axis=1)).max() < 0.1  # the cuts stay where they were


def test_the_tables_share_their_segmentations(session, small_session, monkeypatch):
    home = small_session[0]
    from skillbank.segmentation.change_points import KernelSegmenter

    catalogue, trajectories, preprocessed = session
    alone = segmentation_consistency(catalogue, preprocessed), segmentation_downsampling(catalogue, trajectories)
    calls = []
    segment = KernelSegmenter.segment
    monkeypatch.setattr(KernelSegmenter, "segment", lambda self, config: calls.append(config) or segment(self, config))
    segmenter = KernelSegmentations()
    segmentations(catalogue, preprocessed, true_boundaries(catalogue, home.root), segmenter=segmenter)
    asked = len(calls)
    consistency = segmentation_consistency(catalogue, preprocessed, segmenter)
    assert len(calls) == asked  # the accuracy table's segmentations already
    downsampled = segmentation_downsampling(catalogue, trajectories, segmenter=segmenter)
    assert len(calls) - asked == 2 * 4  # x10 of the 1 kHz recording is the preprocessed series: x50 and x100 are new
    pd.testing.assert_frame_equal(consistency, alone[0])
    pd.testing.assert_frame_equal(downsampled, alone[1])


class OneSkill:
    """A stand-in recogniser that calls everything "one": the methods that ask it run."""

    def __init__(self):
        self.calls = 0

    def classify_preprocessed(self, piece):
        self.calls += 1
        return Classification(skill="one", scores={"one": 1.0}, novelty_score=1.0, novel=False)

    def classify_pieces(self, series, spans):
        return [self.classify_preprocessed(series[a:b]) for a, b in spans]

    def segment_preprocessed(self, t, xyz):
        return SimpleNamespace(change_points=())  # everything is one skill: never cut


def test_accuracy_scores_every_method_against_the_truth(session, small_session):
    home = small_session[0]
    catalogue, _, preprocessed = session
    truth = true_boundaries(catalogue, home.root)
    recognizer = OneSkill()
    runs = segmentations(catalogue, preprocessed, truth, recognizer)
    table = segmentation_accuracy(runs)
    assert len(table) == len(catalogue) * 8 and recognizer.calls
    task = table[(table["kind"] == "task") & (table["method"] == "binseg") & (table["parameter"] == "2 changes")].iloc[
        0
    ]
    assert task["count_right"] and task["matched"] >= 1 and task["mean_abs_error_s"] < 1.0
    assert np.isclose(task["mean_abs_error_samples"], 100 * task["mean_abs_error_s"])
    for method in (("online", "growing window"), DEFAULT):  # a classifier that always says "one" never cuts
        assert (table.loc[(table["method"] == method[0]) & (table["parameter"] == method[1]), "n_predicted"] == 0).all()

    segments = segment_classification(runs, recognizer)
    truth_rows = segments[segments["method"] == "truth"]
    assert list(truth_rows.loc[truth_rows["kind"] == "task", "true_skill"]) == ["line_px", "updown_z", "circle_ccw"]
    assert not segments.loc[segments["true_skill"] != "one", "correct"].any()
    binseg = segments[(segments["kind"] == "task") & (segments["parameter"] == "2 changes")]
    assert list(binseg["true_skill"]) == [
        "line_px",
        "updown_z",
        "circle_ccw",
    ]  # each cut near a true boundary: its skill
