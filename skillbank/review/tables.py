"""Decisions and the lake: the current proposal and library a decision is checked against,
and decisions as tables (the rows of the annotation assets)."""

from __future__ import annotations

from datetime import UTC
from typing import TYPE_CHECKING

from skillbank.columns import Column, Columns
from skillbank.io import read_table
from skillbank.lake import RAW_RECORDINGS, SEGMENT_PREDICTIONS, SEGMENT_PROPOSALS, SKILL_LIBRARY, table_path
from skillbank.recordings.catalog import EXECUTION_ROLE
from skillbank.review.decisions import Decision, DecisionError, UnknownRecording, resolve

if TYPE_CHECKING:
    import pandas as pd
    from upath import UPath

    from skillbank.review.store import AnnotationFolders


def current_proposal(lake: UPath, recording_id: str) -> tuple[dict, list[str]]:
    """The proposal row of a recording and its predicted skill per segment, from the lake."""
    from upath import UPath

    path = table_path(UPath(lake), SEGMENT_PROPOSALS, recording_id)
    if not path.exists():
        # no path in the message: it is shown on the review page
        raise UnknownRecording(f"{recording_id}: unknown recording (no proposal for recording {recording_id})")
    proposal = read_table(path).iloc[0].to_dict()
    predictions = read_table(table_path(UPath(lake), SEGMENT_PREDICTIONS, recording_id)).sort_values("segment")
    return proposal, [str(s) for s in predictions["skill"]]


def library_skills(lake: UPath) -> dict[str, str]:
    """Skill -> "review" if every template of it comes from a person's decision, else "library"."""
    from upath import UPath

    path = table_path(UPath(lake), SKILL_LIBRARY)
    if not path.exists():
        return {}
    table = read_table(path, columns=["skill", "source"])
    reviewed = table["source"].str.startswith("review:").groupby(table["skill"]).all()
    return {str(skill): "review" if by_review else "library" for skill, by_review in reviewed.items()}


HELD_OUT = "heldout"  # raw_recordings.split of the recordings results are reported on


def _catalogue_row(lake: UPath, recording_id: str) -> dict:
    """The recording's catalogue row ({} when there is no catalogue or no such row)."""
    from upath import UPath

    path = table_path(UPath(lake), RAW_RECORDINGS)
    if not path.exists():
        return {}
    catalogue = read_table(path)
    rows = catalogue[catalogue["recording_id"] == recording_id]
    return rows.iloc[0].to_dict() if len(rows) else {}


def held_out(lake: UPath, recording_id: str) -> bool:
    """Whether a recording belongs to the held-out split: the data no choice looks at."""
    return _catalogue_row(lake, recording_id).get("split") == HELD_OUT  # no split (no plans): nothing is held out


def check_decision(decision: Decision, lake: UPath) -> tuple[list[dict], list[str]]:
    """``resolve`` against what the lake holds now: (the resolved segments, the skills the
    proposal predicted per segment). A held-out recording takes no decision: its segments
    would become templates and evaluation items of the models measured on it; nor does the
    robot's execution of a program (its segments would teach the library the robot's motion)."""
    proposal, predicted = current_proposal(lake, decision.recording_id)
    row = _catalogue_row(lake, decision.recording_id)
    if row.get("split") == HELD_OUT:
        raise DecisionError(
            f"{decision.recording_id}: held out for evaluation (split {HELD_OUT}): the models are measured on it, "
            "so it takes no decision (one would train them on their own test)"
        )
    if row.get("role") == EXECUTION_ROLE:
        raise DecisionError(
            f"{decision.recording_id}: the robot's execution of a task program: it is checked against its program "
            "(report execution_quality), not reviewed (its segments would teach the library the robot's own motion)"
        )
    return resolve(decision, proposal, predicted, library_skills(lake)), predicted


DECISION_COLUMNS: Columns = {
    "recording_id": "the recording",
    "decision_sha256": "hash of the decision file (kept under annotations/decisions/<recording>/)",
    "proposal_id": "the proposal the decision answers",
    "reviewer": "who decided",
    "decided_at": "when (UTC)",
    "segment": "0, 1, ... in time order",
    "start_s": Column("segment start, on the recording's clock", "s"),
    "end_s": Column("segment end, on the recording's clock", "s"),
    "skill": "the decided skill",
    "decision": "accept (the proposal's skill), relabel (another library skill) or new (a skill the library lacked)",
    "template": "the segment is a template of its skill in the library (declared new)",
    "predicted": "what the proposal predicted there when the decision was made (by time overlap)",
}


def decision_table(decision: Decision, resolved: dict) -> pd.DataFrame:
    """One row per decided segment of a kept decision and its resolved record."""
    import pandas as pd

    rows = [
        {
            "recording_id": decision.recording_id,
            "decision_sha256": resolved["sha256"],
            "proposal_id": decision.proposal_id,
            "reviewer": decision.reviewer,
            "decided_at": decision.decided_at.astimezone(UTC).isoformat(),
            **{k: s[k] for k in ("segment", "start_s", "end_s", "skill", "decision", "template")},
            "predicted": s.get("predicted", ""),
        }
        for s in resolved["segments"]
    ]
    return pd.DataFrame(rows, columns=list(DECISION_COLUMNS))


def decided_segments(folders: AnnotationFolders) -> list[pd.DataFrame]:
    """The newest kept decision of every recording, as ``decision_table``s."""
    tables = []
    for folder in sorted(p for p in folders.decisions.glob("*") if p.is_dir()):
        latest = folders.latest(folder.name)
        if latest is not None:
            tables.append(decision_table(*latest))
    return tables


def confirmed_table(decisions: pd.DataFrame, proposal: dict, predictions: pd.DataFrame) -> pd.DataFrame:
    """The decided segments with what the current proposal predicts over each (most overlap),
    whether the decision answers the current proposal, and whether to review it again: the
    proposal changed since (a re-trained model) and now disagrees with what was decided."""
    out = decisions.copy()
    out["predicted_now"] = [_most_overlap(predictions, a, b) for a, b in zip(out["start_s"], out["end_s"])]
    out["proposal_current"] = out["proposal_id"] == proposal.get("proposal_id")
    out["review_again"] = (
        bool(len(out)) and not out["proposal_current"].all() and bool((out["predicted_now"] != out["skill"]).any())
    )
    return out


def _most_overlap(predictions: pd.DataFrame, a: float, b: float) -> str:
    if len(predictions) == 0:
        return ""
    overlap = (predictions["end_s"].clip(upper=b) - predictions["start_s"].clip(lower=a)).clip(lower=0)
    return str(predictions["skill"].iloc[int(overlap.to_numpy().argmax())])
