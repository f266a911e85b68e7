"""Evaluation of segmentation on the simulated task demonstrations, the thesis' tables and
more: the simulation knows where each skill starts, so every method is scored exactly.

consistency   change points of every task demonstration, per method and parameter (the
              thesis' tables: PELT penalty 100 and 140 at 100 Hz, i.e. 1.0 s and 1.4 s;
              binary segmentation with 2 and 3 change points), also as a fraction of the
              demonstration's timeline, so the demonstrations of one task line up
downsampling  the same as the rate falls: x10, x50, x100 from 1 kHz
accuracy      against the true boundaries: count right, precision / recall / F1 of the
              boundaries within a tolerance, the mean absolute error of those found (s and
              samples), for each method, the automatic count and the online baseline
Inputs: the catalogue, preprocessed (100 Hz) or full-rate trajectory tables by recording,
and the true boundaries from the recordings' ground truth.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from skillbank.library import CHANNELS
from skillbank.preprocess import PreprocessConfig, PreprocessError, preprocess
from skillbank.segment import SegmentConfig, SegmentError, min_size_samples, online_segment, score_boundaries, segment

THESIS_METHODS = {
    ("pelt", "penalty 1.0 s"): SegmentConfig(penalty_s=1.0),
    ("pelt", "penalty 1.4 s"): SegmentConfig(penalty_s=1.4),
    ("binseg", "2 changes"): SegmentConfig(method="binseg", n_changes=2),
    ("binseg", "3 changes"): SegmentConfig(method="binseg", n_changes=3),
}
AUTOMATIC = {("binseg", "elbow"): SegmentConfig(method="binseg", n_changes=None)}
TOLERANCE_S = 1.0


def task_recordings(catalogue: pd.DataFrame) -> pd.DataFrame:
    return catalogue[catalogue["kind"] == "task"].sort_values("recording_id")


def true_boundaries(catalogue: pd.DataFrame) -> dict[str, list[float]]:
    """Where each skill after the first starts (s, recording clock), from the ground truth
    the simulator wrote into each recording; recordings without one are left out."""
    from skillbank.recordings.mcap_io import read_ground_truth

    out = {}
    for row in catalogue.itertuples():
        if str(row.path).endswith(".mcap"):
            skills = read_ground_truth(row.path).get("skills") or []
            if skills:
                out[row.recording_id] = [float(s["start_s"]) for s in skills[1:]]
    return out


def _fitted(config: SegmentConfig, t: np.ndarray) -> SegmentConfig:
    """A fixed number of change points capped at what fits (a short single skill has room
    for one cut of 2 s segments, not three): scored as what the method can answer."""
    if config.n_changes is None:
        return config
    rate = 1.0 / float(np.median(np.diff(t)))
    return replace(config, n_changes=min(config.n_changes, max(0, len(t) // min_size_samples(config.min_size_s, rate) - 1)))


def _rows(recording, t, config_name, found) -> list[dict]:
    span = float(t[-1] - t[0]) or 1.0
    method, parameter = config_name
    return [{"recording_id": recording.recording_id, "task": recording.label, "demonstrator": recording.demonstrator,
             "method": method, "parameter": parameter, "n_changes": len(found), "change_point": i, "t_s": c,
             "fraction": (c - float(t[0])) / span} for i, c in enumerate(found)]


def segmentation_consistency(catalogue: pd.DataFrame, preprocessed: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """One row per change point: recording, task, demonstrator, method, parameter, its time
    and its fraction of the timeline."""
    rows = []
    for recording in task_recordings(catalogue).itertuples():
        table = preprocessed.get(recording.recording_id)
        if table is None or len(table) < 2:
            continue
        t, xyz = table["t"].to_numpy(), table[list(CHANNELS)].to_numpy()
        for name, config in THESIS_METHODS.items():
            rows += _rows(recording, t, name, segment(t, xyz, _fitted(config, t))["change_points_s"])
    return pd.DataFrame(rows, columns=["recording_id", "task", "demonstrator", "method", "parameter", "n_changes",
                                       "change_point", "t_s", "fraction"])


def segmentation_downsampling(catalogue: pd.DataFrame, trajectories: dict[str, pd.DataFrame],
                              factors=(10, 50, 100)) -> pd.DataFrame:
    """The same rows for each downsampling factor of the 1 kHz recording (with ``factor``,
    ``rate_hz`` and ``samples``)."""
    rows = []
    for recording in task_recordings(catalogue).itertuples():
        table = trajectories.get(recording.recording_id)
        if table is None or len(table) < 4:
            continue
        for factor in factors:
            rate = 1000.0 / factor
            try:
                t, xyz = preprocess(table["t"].to_numpy(), table[list(CHANNELS)].to_numpy(),
                                    PreprocessConfig(target_rate_hz=rate, min_samples=4))
            except PreprocessError:
                continue
            for name, config in THESIS_METHODS.items():
                try:
                    found = segment(t, xyz, _fitted(config, t))["change_points_s"]
                except SegmentError:
                    continue
                rows += [{**r, "factor": factor, "rate_hz": rate, "samples": len(t)} for r in _rows(recording, t, name, found)]
    return pd.DataFrame(rows, columns=["recording_id", "task", "demonstrator", "method", "parameter", "n_changes",
                                       "change_point", "t_s", "fraction", "factor", "rate_hz", "samples"])


def segmentation_accuracy(catalogue: pd.DataFrame, preprocessed: dict[str, pd.DataFrame], truth: dict[str, list[float]],
                          classify=None, tolerance_s: float = TOLERANCE_S) -> pd.DataFrame:
    """One row per demonstration with a known truth (tasks and single skills: a single skill
    should not be cut) and method: counts, precision, recall, F1, errors. ``classify``
    ((n, 3) piece -> (skill, novel)) adds the online baseline."""
    methods = {**THESIS_METHODS, **AUTOMATIC}
    rows = []
    for recording in catalogue.sort_values("recording_id").itertuples():
        table = preprocessed.get(recording.recording_id)
        if recording.recording_id not in truth or table is None or len(table) < 2:
            continue
        t, xyz = table["t"].to_numpy(), table[list(CHANNELS)].to_numpy()
        rate = 1.0 / float(np.median(np.diff(t)))
        found = {name: segment(t, xyz, _fitted(config, t))["change_points_s"] for name, config in methods.items()}
        if classify is not None:
            found["online", "growing window"] = [float(t[c]) for c in online_segment(t, xyz, classify)]
        for (method, parameter), predicted in found.items():
            score = score_boundaries(predicted, truth[recording.recording_id], tolerance_s)
            rows.append({"recording_id": recording.recording_id, "kind": recording.kind, "label": recording.label,
                         "demonstrator": recording.demonstrator, "method": method, "parameter": parameter,
                         "change_points_s": predicted, "true_change_points_s": truth[recording.recording_id],
                         **score, "mean_abs_error_samples": score["mean_abs_error_s"] * rate, "tolerance_s": tolerance_s})
    return pd.DataFrame(rows)
