"""Segmentation scored against the simulator's truth on the small session the tests make."""

import numpy as np
import pandas as pd
import pytest

from skillbank.evaluate_segmentation import (
    segmentation_accuracy, segmentation_consistency, segmentation_downsampling, true_boundaries,
)
from skillbank.preprocess import preprocess
from skillbank.recordings.ingest import read_demonstrations


@pytest.fixture(scope="module")
def session(small_session):
    _, specs, results = small_session
    catalogue = pd.DataFrame([{"recording_id": s.recording_id, "kind": s.kind, "label": s.label, "role": s.role,
                               "demonstrator": s.demonstrator, "path": str(r.path)} for s, r in zip(specs, results)])
    trajectories, preprocessed = {}, {}
    for s, r in zip(specs, results):
        ((_, t, xyz),), _ = read_demonstrations(r.path)
        trajectories[s.recording_id] = pd.DataFrame({"t": t, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]})
        grid, series = preprocess(t, xyz)
        preprocessed[s.recording_id] = pd.DataFrame({"t": grid, "x": series[:, 0], "y": series[:, 1], "z": series[:, 2]})
    return catalogue, trajectories, preprocessed


def test_truth_and_the_thesis_tables(session):
    catalogue, trajectories, preprocessed = session
    truth = true_boundaries(catalogue)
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


def test_accuracy_scores_every_method_against_the_truth(session):
    catalogue, _, preprocessed = session
    truth = true_boundaries(catalogue)
    calls = []

    def classify(window):  # a stand-in classifier: the online baseline runs and asks it
        calls.append(len(window))
        return "one", False

    table = segmentation_accuracy(catalogue, preprocessed, truth, classify)
    assert len(table) == len(catalogue) * 6 and calls
    task = table[(table["kind"] == "task") & (table["method"] == "binseg") & (table["parameter"] == "2 changes")].iloc[0]
    assert task["count_right"] and task["matched"] >= 1 and task["mean_abs_error_s"] < 1.0
    assert np.isclose(task["mean_abs_error_samples"], 100 * task["mean_abs_error_s"])
    online = table[table["method"] == "online"]
    assert (online["predicted"] == 0).all()  # a classifier that always says "one" never cuts
