"""Evaluation of segmentation on the simulated task demonstrations, the thesis' tables and
more: the simulation knows where each skill starts, so every method is scored exactly.

consistency   change points of every task demonstration, per method and parameter (the
              thesis' tables: PELT penalty 100 and 140 at 100 Hz, i.e. 1.0 s and 1.4 s;
              binary segmentation with 2 and 3 change points), also as a fraction of the
              demonstration's timeline, so the demonstrations of one task line up
downsampling  the same as the rate falls: x10, x50, x100 from 1 kHz
accuracy      against the true boundaries: count right, precision / recall / F1 of the
              boundaries within a tolerance, the mean absolute error of those found (s and
              samples), for each method, the automatic count, skillbank's default (PELT
              with same-skill neighbours merged, which needs a classifier) and the online
              baseline
segment classification  every segment of every method (and of the true boundaries)
              recognised by the classifier, against the skill that covers most of it
Inputs: the catalogue, preprocessed (100 Hz) or full-rate trajectory tables by recording,
the true boundaries from the recordings' ground truth, and a ``Recognizer`` where the
classifier takes part.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pandas as pd

from skillbank.columns import Column, Columns, frame
from skillbank.learning.library import CHANNELS
from skillbank.learning.preprocess import PreprocessConfig, PreprocessError, preprocess
from skillbank.segmentation.change_points import (
    KernelSegmenter,
    Segmentation,
    SegmentConfig,
    SegmentError,
    min_size_samples,
    online_segment,
    score_boundaries,
)

THESIS_METHODS = {  # the kernel cost alone, as the thesis ran it
    ("pelt", "penalty 1.0 s"): SegmentConfig(penalty_s=1.0, merge_same_skill=False),
    ("pelt", "penalty 1.4 s"): SegmentConfig(penalty_s=1.4, merge_same_skill=False),
    ("binseg", "2 changes"): SegmentConfig(method="binseg", n_changes=2, merge_same_skill=False),
    ("binseg", "3 changes"): SegmentConfig(method="binseg", n_changes=3, merge_same_skill=False),
}
AUTOMATIC = {
    ("binseg", "elbow"): SegmentConfig(method="binseg", n_changes=None, merge_same_skill=False),
    ("pelt", f"penalty {SegmentConfig().penalty_s} s"): replace(SegmentConfig(), merge_same_skill=False),
}
DEFAULT = ("score", "calibrated from the library, same skill merged (default)")  # the recognizer's own segmentation
TOLERANCE_S = 1.0


_TASK_ROW: Columns = {
    "recording_id": "the task demonstration",
    "split": "dev or heldout",
    "task": "its task",
    "demonstrator": "who demonstrated",
    "method": "the segmentation method",
    "parameter": "its setting (the thesis' PELT 1.0 s / 1.4 s, binary segmentation with 2 / 3 changes, "
    "the kernel cost alone)",
}
CONSISTENCY_COLUMNS: Columns = {
    **_TASK_ROW,
    "n_changes": "change points found",
    "change_point": "0, 1, ... in time order",
    "t_s": Column("where, on the recording's clock", "s"),
    "fraction": "where, as a fraction of the timeline",
}
SEGMENTATION_DOWNSAMPLING_COLUMNS: Columns = {
    **CONSISTENCY_COLUMNS,
    "factor": "the demonstration downsampled by this factor",
    "rate_hz": Column("its rate", "Hz"),
    "samples": "its samples",
}
ACCURACY_COLUMNS: Columns = {
    "recording_id": "the demonstration",
    "split": "dev or heldout",
    "kind": "skill (one skill: should stay uncut) or task",
    "label": "skill or task name",
    "demonstrator": "who demonstrated",
    "method": "the segmentation method (the default, the elbow count and the online baseline included)",
    "parameter": "its setting",
    "change_points_s": Column("list: the change points found", "s"),
    "true_change_points_s": Column("list: the true boundaries (the simulator's)", "s"),
    "n_predicted": "change points found",
    "n_true": "true boundaries",
    "matched": "pairs matched one to one within tolerance_s",
    "precision": "matched / n_predicted (1 when both are none)",
    "recall": "matched / n_true (1 when both are none)",
    "f1": "F1 of the boundaries",
    "mean_abs_error_s": Column("mean distance of the matched pairs (NaN without one)", "s"),
    "count_right": "n_predicted == n_true",
    "mean_abs_error_samples": "the same in samples of the preprocessed series",
    "tolerance_s": Column("a found and a true boundary match within this", "s"),
}
SEGMENT_CLASSIFICATION_COLUMNS: Columns = {
    "recording_id": "the demonstration",
    "split": "dev or heldout",
    "kind": "skill or task",
    "label": "skill or task name",
    "demonstrator": "who demonstrated",
    "method": "the segmentation method, or the true boundaries",
    "parameter": "its setting",
    "segment": "0, 1, ... in time order",
    "start_s": Column("segment start, on the recording's clock", "s"),
    "end_s": Column("segment end", "s"),
    "true_skill": "the skill demonstrated most of the segment's time (ground truth)",
    "predicted_skill": "the skill recognised",
    "correct": "predicted_skill == true_skill",
    "novelty_score": "the novelty detector's score",
    "flagged_new": "flagged as a possible new skill",
}


def task_recordings(catalogue: pd.DataFrame) -> pd.DataFrame:
    return catalogue[catalogue["kind"] == "task"].sort_values("recording_id")


def true_boundaries(catalogue: pd.DataFrame, root: Path) -> dict[str, list[float]]:
    """Where each skill after the first starts (s, recording clock), from the ground truth
    the simulator wrote into each recording (the catalogue's paths are relative to the home
    ``root``); recordings without one are left out."""
    from skillbank.recordings.bag import read_ground_truth

    out = {}
    for row in catalogue.itertuples():
        if str(row.path).endswith(".mcap"):
            skills = read_ground_truth(root / str(row.path)).get("skills") or []
            if skills:
                out[row.recording_id] = [float(s["start_s"]) for s in skills[1:]]
    return out


def _fitted(config: SegmentConfig, t: np.ndarray) -> SegmentConfig:
    """A fixed number of change points capped at what fits (a short single skill has room
    for one cut of 2 s segments, not three): scored as what the method can answer."""
    if config.n_changes is None:
        return config
    rate = 1.0 / float(np.median(np.diff(t)))
    return replace(
        config, n_changes=min(config.n_changes, max(0, len(t) // min_size_samples(config.min_size_s, rate) - 1))
    )


class KernelSegmentations:
    """``segment(t, xyz, config)``, each demonstration and config answered once: the tables
    ask the same of the same series (consistency and accuracy both run the thesis' methods
    on the preprocessed task demonstrations, and x10 of the 1 kHz recording is the
    preprocessed series itself), and the configs of one demonstration share its work
    (``KernelSegmenter``, kept for the latest demonstration only: it holds an n x n matrix)."""

    def __init__(self):
        self._found: dict[tuple[str, SegmentConfig], Segmentation] = {}
        self._latest: tuple[str, KernelSegmenter] | None = None

    def __call__(self, t: np.ndarray, xyz: np.ndarray, config: SegmentConfig) -> Segmentation:
        t, xyz = np.asarray(t, dtype=np.float64), np.asarray(xyz, dtype=np.float64)
        key = hashlib.sha1(
            repr(xyz.shape).encode() + t.tobytes() + xyz.tobytes()
        ).hexdigest()  # the series itself, not its name
        if (key, config) not in self._found:
            if self._latest is None or self._latest[0] != key:
                self._latest = (key, KernelSegmenter(t, xyz))
            self._found[key, config] = self._latest[1].segment(config)
        return self._found[key, config]


def _rows(recording, t, config_name, found) -> list[dict]:
    span = float(t[-1] - t[0]) or 1.0
    method, parameter = config_name
    return [
        {
            "recording_id": recording.recording_id,
            "split": getattr(recording, "split", "dev"),
            "task": recording.label,
            "demonstrator": recording.demonstrator,
            "method": method,
            "parameter": parameter,
            "n_changes": len(found),
            "change_point": i,
            "t_s": c,
            "fraction": (c - float(t[0])) / span,
        }
        for i, c in enumerate(found)
    ]


def segmentation_consistency(
    catalogue: pd.DataFrame, preprocessed: dict[str, pd.DataFrame], segmenter: KernelSegmentations | None = None
) -> pd.DataFrame:
    """One row per change point: recording, task, demonstrator, method, parameter, its time
    and its fraction of the timeline. ``segmenter``: shared with the other tables."""
    segment = segmenter or KernelSegmentations()
    rows = []
    for recording in task_recordings(catalogue).itertuples():
        table = preprocessed.get(recording.recording_id)
        if table is None or len(table) < 2:
            continue
        t, xyz = table["t"].to_numpy(), table[list(CHANNELS)].to_numpy()
        for name, config in THESIS_METHODS.items():
            rows += _rows(recording, t, name, segment(t, xyz, _fitted(config, t)).change_points_s)
    return frame(rows, CONSISTENCY_COLUMNS)


def segmentation_downsampling(
    catalogue: pd.DataFrame,
    trajectories: dict[str, pd.DataFrame],
    factors=(10, 50, 100),
    segmenter: KernelSegmentations | None = None,
) -> pd.DataFrame:
    """The same rows for each downsampling factor of the 1 kHz recording (with ``factor``,
    ``rate_hz`` and ``samples``)."""
    segment = segmenter or KernelSegmentations()
    rows = []
    for recording in task_recordings(catalogue).itertuples():
        table = trajectories.get(recording.recording_id)
        if table is None or len(table) < 4:
            continue
        for factor in factors:
            rate = 1000.0 / factor
            try:
                t, xyz = preprocess(
                    table["t"].to_numpy(),
                    table[list(CHANNELS)].to_numpy(),
                    PreprocessConfig(target_rate_hz=rate, min_samples=4),
                )
            except PreprocessError:
                continue
            for name, config in THESIS_METHODS.items():
                try:
                    found = segment(t, xyz, _fitted(config, t)).change_points_s
                except SegmentError:
                    continue
                rows += [
                    {**r, "factor": factor, "rate_hz": rate, "samples": len(t)}
                    for r in _rows(recording, t, name, found)
                ]
    return frame(rows, SEGMENTATION_DOWNSAMPLING_COLUMNS)


def segmentations(
    catalogue: pd.DataFrame,
    preprocessed: dict[str, pd.DataFrame],
    truth: dict[str, list[float]],
    recognizer=None,
    segmenter: KernelSegmentations | None = None,
) -> list[dict]:
    """For every demonstration with a known truth (tasks, and single skills, which should not
    be cut): the change points (samples) of every method; with a ``recognizer`` also
    skillbank's default and the online baseline."""
    segment = segmenter or KernelSegmentations()
    methods = {**THESIS_METHODS, **AUTOMATIC}
    out = []
    for recording in catalogue.sort_values("recording_id").itertuples():
        table = preprocessed.get(recording.recording_id)
        if recording.recording_id not in truth or table is None or len(table) < 2:
            continue
        t, xyz = table["t"].to_numpy(), table[list(CHANNELS)].to_numpy()
        found: dict[tuple[str, str], Sequence[int]] = {
            name: segment(t, xyz, _fitted(config, t)).change_points for name, config in methods.items()
        }
        if recognizer is not None:
            found[DEFAULT] = recognizer.segment_preprocessed(t, xyz).change_points
            found["online", "growing window"] = online_segment(t, xyz, lambda piece: _skill_and_flag(recognizer, piece))
        out.append(
            {
                "recording": recording,
                "t": t,
                "xyz": xyz,
                "found": found,
                "truth_s": truth[recording.recording_id],
                "truth": np.searchsorted(t, truth[recording.recording_id]).tolist(),
            }
        )
    return out


def _skill_and_flag(recognizer, piece) -> tuple[str, bool]:
    answer = recognizer.classify_preprocessed(piece)
    return answer.skill, answer.novel


def _about(recording, method: str, parameter: str) -> dict:
    """The columns a row of the accuracy and segment tables opens with: which demonstration, which method."""
    return {
        "recording_id": recording.recording_id,
        "split": getattr(recording, "split", "dev"),
        "kind": recording.kind,
        "label": recording.label,
        "demonstrator": recording.demonstrator,
        "method": method,
        "parameter": parameter,
    }


def segmentation_accuracy(runs: list[dict], tolerance_s: float = TOLERANCE_S) -> pd.DataFrame:
    """One row per demonstration and method of ``segmentations``: counts, precision, recall,
    F1, errors against the true boundaries (s)."""
    rows = []
    for run in runs:
        recording, t = run["recording"], run["t"]
        rate = 1.0 / float(np.median(np.diff(t)))
        for (method, parameter), changes in run["found"].items():
            predicted = [float(t[c]) for c in changes]
            score = score_boundaries(predicted, run["truth_s"], tolerance_s)
            rows.append(
                {
                    **_about(recording, method, parameter),
                    "change_points_s": predicted,
                    "true_change_points_s": run["truth_s"],
                    **asdict(score),
                    "mean_abs_error_samples": score.mean_abs_error_s * rate,
                    "tolerance_s": tolerance_s,
                }
            )
    return frame(rows, ACCURACY_COLUMNS)


def segment_classification(runs: list[dict], recognizer) -> pd.DataFrame:
    """One row per segment of every method of ``segmentations`` and of the true boundaries:
    its span, the true skill (of the catalogue's ``skill_sequence``, the one that covers most
    of the segment), the recognised skill and its novelty score."""
    rows = []
    for run in runs:
        recording, t, xyz = run["recording"], run["t"], run["xyz"]
        true_bounds = [0, *run["truth"], len(t)]
        spans_of = {}
        for name, changes in {("truth", "true boundaries"): run["truth"], **run["found"]}.items():
            bounds = [0, *changes, len(t)]
            spans_of[name] = [
                (a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b - a >= 2
            ]  # a true skill may be trimmed away
        # the methods share many segments (a single skill left whole by most): each classified once, in one batch
        unique = sorted({span for spans in spans_of.values() for span in spans})
        answer_of = dict(zip(unique, recognizer.classify_pieces(xyz, unique)))
        for (method, parameter), spans in spans_of.items():
            for i, (a, b) in enumerate(spans):
                answer = answer_of[a, b]
                overlap = [max(0, min(b, tb) - max(a, ta)) for ta, tb in zip(true_bounds[:-1], true_bounds[1:])]
                skill = str(list(recording.skill_sequence)[int(np.argmax(overlap))])
                rows.append(
                    {
                        **_about(recording, method, parameter),
                        "segment": i,
                        "start_s": float(t[a]),
                        "end_s": float(t[b - 1]),
                        "true_skill": skill,
                        "predicted_skill": answer.skill,
                        "correct": answer.skill == skill,
                        "novelty_score": answer.novelty_score,
                        "flagged_new": answer.novel,
                    }
                )
    return frame(rows, SEGMENT_CLASSIFICATION_COLUMNS)
