"""What skillbank proposes to a reviewer for one recording: where it cuts, and what it
calls each segment. Two tidy tables, as the lake stores them:

proposal     one row per recording: its ``proposal_id``, the model, the method and
             parameters, the change points (samples of the preprocessed series and
             seconds on the recording's clock)
predictions  one row per segment: span (s and samples), the recognised skill, its decision
             score, every skill ranked by score, the novelty score and flag

The ``proposal_id`` is a hash of what a reviewer is shown: the recording's span, the change
points, each segment's skill and novelty flag. A decision names the proposal it answers;
a re-trained model that proposes the same keeps the id (the decision still holds), one
that proposes something else gives a new id (the decision is stale: review again).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from skillbank.columns import Column, Columns
from skillbank.segmentation.change_points import SegmentConfig

if TYPE_CHECKING:
    from skillbank.learning.recognition import RecognizedSegmentation

PROPOSAL_COLUMNS: Columns = {
    "recording_id": "the recording (partition key)",
    "proposal_id": "hash of what a reviewer is shown (span, change points, skills, novelty flags): a decision names it",
    "model_version": "the classifier and novelty detector that named the segments",
    "method": "pelt or binseg",
    "parameters": "JSON of the segmentation settings used (penalty_s, n_changes, min_size_s, merge_same_skill)",
    "rate_hz": Column("rate of the preprocessed series the change points index", "Hz"),
    "samples": "samples of the preprocessed series",
    "start_s": Column("first sample, on the recording's clock", "s"),
    "end_s": Column("last sample, on the recording's clock", "s"),
    "change_points": "list: sample index of each segment start after the first",
    "change_points_s": Column("list: the same on the recording's clock", "s"),
    "merged": "change points dropped because both neighbours were recognised as the same skill",
    "error": "why there is no proposal (empty otherwise)",
}
PREDICTION_COLUMNS: Columns = {
    "recording_id": "the recording",
    "proposal_id": "the proposal this segment belongs to",
    "segment": "0, 1, ... in time order",
    "start_s": Column("segment start, on the recording's clock", "s"),
    "end_s": Column("segment end, on the recording's clock", "s"),
    "start_sample": "first sample (preprocessed series)",
    "end_sample": "one past the last sample",
    "skill": "recognised skill",
    "decision_score": "the classifier's score of that skill (ridge decision value)",
    "ranked_skills": "list: every library skill, the classifier's best first",
    "ranked_scores": "list: their decision scores",
    "novelty_score": "the novelty detector's score (the distance to the nearest template, or LOF): above the "
    "threshold the segment looks like no library skill",
    "novel": "flagged as a possible new skill",
    "named_by": "classifier (the best decision score), or template: the templates named another skill "
    "without doubt (within the novelty threshold of its templates, beyond every other skill's)",
}


def proposal_tables(
    recording_id: str, grid: np.ndarray, found: RecognizedSegmentation, config: SegmentConfig, model_version: str
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The two tables of one recording from ``Recognizer.segment_preprocessed``'s answer."""
    parameters = json.dumps({k: v for k, v in asdict(config).items() if k != "method"}, sort_keys=True)
    segments = []
    for i, s in enumerate(found.segments):
        answer = s.classification
        ranked = answer.ranked
        segments.append(
            {
                "recording_id": recording_id,
                "segment": i,
                "start_s": s.start_s,
                "end_s": s.end_s,
                "start_sample": s.start_sample,
                "end_sample": s.end_sample,
                "skill": answer.skill,
                "decision_score": answer.decision_score,
                "ranked_skills": [k for k, _ in ranked],
                "ranked_scores": [float(v) for _, v in ranked],
                "novelty_score": answer.novelty_score,
                "novel": answer.novel,
                "named_by": answer.named_by,
            }
        )
    proposal: dict[str, Any] = {
        "recording_id": recording_id,
        "model_version": model_version,
        "method": config.method,
        "parameters": parameters,
        "rate_hz": float(found.rate_hz),
        "samples": len(grid),
        "start_s": float(grid[0]),
        "end_s": float(grid[-1]),
        # typed arrays, not lists: a proposal without a cut stores list<int64>, not list<null>
        "change_points": np.asarray(found.change_points, dtype=np.int64),
        "change_points_s": np.asarray(found.change_points_s, dtype=np.float64),
        "merged": int(found.merged),
        "error": "",
    }
    proposal_id = make_proposal_id(
        recording_id,
        proposal["start_s"],
        proposal["end_s"],
        proposal["change_points_s"],
        [s["skill"] for s in segments],
        [s["novel"] for s in segments],
    )
    proposal = pd.DataFrame([{**proposal, "proposal_id": proposal_id}])[list(PROPOSAL_COLUMNS)]
    predictions = pd.DataFrame([{**s, "proposal_id": proposal_id} for s in segments], columns=list(PREDICTION_COLUMNS))
    return proposal, predictions


def make_proposal_id(recording_id: str, start_s: float, end_s: float, change_points_s, skills, novel) -> str:
    shown = [
        recording_id,
        round(start_s, 3),
        round(end_s, 3),
        [round(float(c), 3) for c in change_points_s],
        [str(s) for s in skills],
        [bool(n) for n in novel],
    ]
    return hashlib.sha256(json.dumps(shown).encode()).hexdigest()[:16]


def no_proposal(recording_id: str, error: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The tables of a recording that cannot be segmented: one row saying why, no segments."""
    row = {
        "recording_id": recording_id,
        "proposal_id": "",
        "model_version": "",
        "method": "",
        "parameters": "",
        "rate_hz": float("nan"),
        "samples": 0,
        "start_s": float("nan"),
        "end_s": float("nan"),
        "change_points": np.zeros(0, dtype=np.int64),
        "change_points_s": np.zeros(0, dtype=np.float64),
        "merged": 0,
        "error": error,
    }
    empty = {
        "recording_id": "str",
        "proposal_id": "str",
        "segment": "int64",
        "start_s": "float64",
        "end_s": "float64",
        "start_sample": "int64",
        "end_sample": "int64",
        "skill": "str",
        "decision_score": "float64",
        "ranked_skills": "object",
        "ranked_scores": "object",
        "novelty_score": "float64",
        "novel": "bool",
        "named_by": "str",
    }
    return pd.DataFrame([row])[list(PROPOSAL_COLUMNS)], pd.DataFrame({c: pd.Series(dtype=t) for c, t in empty.items()})
