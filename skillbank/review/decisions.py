"""A person's decision on a proposal: the format and its checks.

The format (``skillbank.decision/1``, JSON; the JSON Schema is ``decision.schema.json``
beside this file and ``decision_schema()``)::

    {"format": "skillbank.decision/1",
     "recording_id": "thesis-operator_1-task_a-01",    the recording (partition key)
     "proposal_id": "3f2c...",                         the proposal it answers
     "reviewer": "anna",                               who decided
     "decided_at": "2026-12-13T09:00:00Z",
     "change_points_s": [12.4, 19.0],                  confirmed or moved, s on the recording's clock
     "segments": [{"decision": "accept"},              the proposal's skill for this segment
                  {"decision": "relabel", "skill": "updown_z"},   another library skill
                  {"decision": "new", "skill": "wipe"}],          a new skill: this segment is its template
     "note": ""}

One segment more than change points; a single-skill demonstration has no change point and
one segment. "accept" needs the proposal's number of segments (it names the proposal's
skill of the same segment). "new" names a skill the library lacks, or one an earlier review
created (the segment becomes one more template of it); an expert's skill is relabelled to,
not re-declared.

Where decision files live is ``skillbank.review.store``; the checks against the lake are
``skillbank.review.tables``.
"""

from __future__ import annotations

import hashlib
import json
from datetime import datetime
from pathlib import Path
from typing import Final, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from skillbank.errors import SkillbankError
from skillbank.names import KEY_PATTERN, skill_name_problem

FORMAT: Final = "skillbank.decision/1"
REVIEWER = r"^[\w.@-][\w .@-]{0,63}$"  # a name, not blank
SCHEMA_FILE = Path(__file__).with_name("decision.schema.json")


class DecisionError(SkillbankError):
    """A decision that cannot be right: the message says why."""


class UnknownRecording(DecisionError):
    """A decision or a lookup names a recording that has no proposal."""


class SegmentDecision(BaseModel):
    model_config = ConfigDict(extra="forbid")
    decision: Literal["accept", "relabel", "new"]
    skill: str | None = Field(
        default=None,
        description="relabel: a library skill; new: the new skill's name (either way a "
        "letter, then lower-case letters, digits or _, at most 64 characters)",
    )


class Decision(BaseModel):
    model_config = ConfigDict(extra="forbid")
    format: Literal["skillbank.decision/1"] = FORMAT
    recording_id: str = Field(
        pattern=KEY_PATTERN.pattern, description="a partition key: it names files, so no path in it"
    )
    proposal_id: str = Field(min_length=1, max_length=64)
    reviewer: str = Field(pattern=REVIEWER)
    decided_at: datetime
    change_points_s: list[float]
    segments: list[SegmentDecision] = Field(min_length=1)
    note: str = Field(default="", max_length=2000)


def decision_schema() -> dict:
    return Decision.model_json_schema()


def parse_decision(data: bytes, name: str = "decision") -> Decision:
    """A decision from the bytes of a file; a clear DecisionError if it is not one."""
    try:
        raw = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DecisionError(f"{name}: not JSON: {exc}") from None
    if isinstance(raw, dict) and raw.get("format") not in (None, FORMAT):
        raise DecisionError(f"{name}: format {raw.get('format')!r} is not {FORMAT!r}")
    try:
        return Decision.model_validate(raw)
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(map(str, e['loc'])) or 'file'}: {e['msg']}" for e in exc.errors())
        raise DecisionError(f"{name}: {problems}") from None


def resolve(decision: Decision, proposal: dict, predicted_skills: list[str], library: dict[str, str]) -> list[dict]:
    """The decided segments of a decision checked against the current proposal of its
    recording (a row of segment_proposals as a dict), the skills the proposal predicted
    per segment, and the library (skill -> where its templates come from: "review" for
    skills people declared). Raises DecisionError naming what cannot be right."""
    _check_answers(decision, proposal)
    start, end = float(proposal["start_s"]), float(proposal["end_s"])
    cps = _checked_change_points(decision, start, end)
    bounds = [start, *cps.tolist(), end]
    out = []
    for i, s in enumerate(decision.segments):
        out.append(
            {
                "segment": i,
                "start_s": bounds[i],
                "end_s": bounds[i + 1],
                "skill": _decided_skill(decision, i, s, predicted_skills, library),
                "decision": s.decision,
                "template": s.decision == "new",
                "predicted": predicted_over(proposal, predicted_skills, bounds[i], bounds[i + 1]),
            }
        )
    return out


def _check_answers(decision: Decision, proposal: dict) -> None:
    """DecisionError unless the decision answers ``proposal``: its recording, and the
    proposal as it is now."""
    if decision.recording_id != proposal["recording_id"]:
        raise DecisionError(
            f"the decision is for {decision.recording_id!r}, the proposal for {proposal['recording_id']!r}"
        )
    if not proposal.get("proposal_id"):
        raise DecisionError(
            f"{decision.recording_id}: has no proposal to decide on ({proposal.get('error') or 'not segmented'})"
        )
    if decision.proposal_id != proposal["proposal_id"]:
        raise DecisionError(
            f"{decision.recording_id}: stale: the decision answers proposal {decision.proposal_id}, "
            f"but the proposal is now {proposal['proposal_id']} (recomputed since it was shown): review it again"
        )


def checked_change_points(recording_id: str, change_points_s, start: float, end: float) -> np.ndarray:
    """``change_points_s`` once they are numbers inside the recording (``start`` .. ``end``
    s) in increasing order; DecisionError else."""
    try:
        cps = np.asarray(change_points_s, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise DecisionError(f"{recording_id}: a change point is not a number") from None
    if not np.all(np.isfinite(cps)):
        raise DecisionError(f"{recording_id}: a change point is not a number")
    outside = [c for c in cps if not start < c < end]
    if outside:
        raise DecisionError(
            f"{recording_id}: change points {_numbers(outside)} lie outside the recording ({start:.2f} .. {end:.2f} s)"
        )
    if np.any(np.diff(cps) <= 0):
        raise DecisionError(f"{recording_id}: change points {_numbers(cps)} are not in increasing order")
    return cps


def _checked_change_points(decision: Decision, start: float, end: float) -> np.ndarray:
    """The decision's change points (``checked_change_points``), one fewer than its segments."""
    cps = checked_change_points(decision.recording_id, decision.change_points_s, start, end)
    if len(decision.segments) != len(cps) + 1:
        raise DecisionError(
            f"{decision.recording_id}: {len(cps)} change points make {len(cps) + 1} segments, "
            f"the decision names {len(decision.segments)}"
        )
    return cps


def _decided_skill(
    decision: Decision, i: int, s: SegmentDecision, predicted_skills: list[str], library: dict[str, str]
) -> str:
    """The skill segment ``i`` (``s``) is decided to be: the proposal's (accept), a library
    skill (relabel) or a new one (new); DecisionError when it cannot be."""
    problem = skill_name_problem(s.skill) if s.decision != "accept" else None
    if problem:  # checked before the library: a table written before names were checked may hold any label
        raise DecisionError(f"{decision.recording_id}: segment {i}: {problem}")
    if s.decision == "accept":
        if len(decision.segments) != len(predicted_skills):
            raise DecisionError(
                f"{decision.recording_id}: segment {i}: 'accept' needs the proposal's {len(predicted_skills)} "
                f"segments (there are {len(decision.segments)}): name the skill with 'relabel'"
            )
        return predicted_skills[i]
    assert s.skill is not None  # skill_name_problem refused a missing name above
    if s.decision == "relabel":
        if s.skill not in library:
            raise DecisionError(
                f"{decision.recording_id}: segment {i}: unknown skill {s.skill!r} "
                f"(library: {', '.join(sorted(library))}); a new one is declared with 'new'"
            )
    elif library.get(s.skill, "review") != "review":
        raise DecisionError(
            f"{decision.recording_id}: segment {i}: {s.skill!r} is a library skill already: relabel to it"
        )
    return s.skill


def _numbers(values) -> str:
    """Numbers as a person writes them ("30.0, 31.5"), not numpy's reprs."""
    return ", ".join(str(float(v)) for v in values)


def predicted_over(proposal: dict, predicted_skills: list[str], a: float, b: float) -> str:
    """The proposal's skill over most of [a, b]."""
    edges = [float(proposal["start_s"]), *map(float, proposal["change_points_s"]), float(proposal["end_s"])]
    overlap = [max(0.0, min(b, e1) - max(a, e0)) for e0, e1 in zip(edges[:-1], edges[1:])]
    return predicted_skills[int(np.argmax(overlap))] if predicted_skills else ""


def sha_of(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()
