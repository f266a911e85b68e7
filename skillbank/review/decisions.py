"""A person's decision on a proposal, as a file: the format, its checks, and where it lives.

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

Files: a review tool writes ``annotations/inbox/<recording>.<time>.json`` atomically; the
annotation sensor moves a valid one to ``annotations/decisions/<recording>/<sha>.json``
(kept for ever: the history of every decision) and a refused one to
``annotations/rejected/`` with ``<name>.reason.txt`` beside it.
"""

from __future__ import annotations

import hashlib
import json
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Literal, Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from skillbank.errors import SkillbankError
from skillbank.io import atomic_write_bytes, read_table
from skillbank.lake import SEGMENT_PREDICTIONS, SEGMENT_PROPOSALS, SKILL_LIBRARY, table_path
from skillbank.names import KEY_PATTERN, as_text, skill_name_problem

if TYPE_CHECKING:
    from upath import UPath

FORMAT = "skillbank.decision/1"
REVIEWER = r"^[\w.@-][\w .@-]{0,63}$"  # a name, not blank
SCHEMA_FILE = Path(__file__).with_name("decision.schema.json")


class DecisionError(SkillbankError):
    """A decision that cannot be right: the message says why."""


class UnknownRecording(DecisionError):
    """A decision or a lookup names a recording that has no proposal."""


class SegmentDecision(BaseModel):
    model_config = ConfigDict(extra="forbid")
    decision: Literal["accept", "relabel", "new"]
    skill: Optional[str] = Field(None, description="relabel: a library skill; new: the new skill's name (either way a "
                                                  "letter, then lower-case letters, digits or _, at most 64 characters)")


class Decision(BaseModel):
    model_config = ConfigDict(extra="forbid")
    format: Literal["skillbank.decision/1"] = FORMAT
    recording_id: str = Field(pattern=KEY_PATTERN.pattern, description="a partition key: it names files, so no path in it")
    proposal_id: str = Field(min_length=1, max_length=64)
    reviewer: str = Field(pattern=REVIEWER)
    decided_at: datetime
    change_points_s: list[float]
    segments: list[SegmentDecision] = Field(min_length=1)
    note: str = Field("", max_length=2000)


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
    if decision.recording_id != proposal["recording_id"]:
        raise DecisionError(f"the decision is for {decision.recording_id!r}, the proposal for {proposal['recording_id']!r}")
    if not proposal.get("proposal_id"):
        raise DecisionError(f"{decision.recording_id}: has no proposal to decide on ({proposal.get('error') or 'not segmented'})")
    if decision.proposal_id != proposal["proposal_id"]:
        raise DecisionError(f"{decision.recording_id}: stale: the decision answers proposal {decision.proposal_id}, "
                            f"but the proposal is now {proposal['proposal_id']} (recomputed since it was shown): review it again")
    cps = np.asarray(decision.change_points_s, dtype=float)
    start, end = float(proposal["start_s"]), float(proposal["end_s"])
    if not np.all(np.isfinite(cps)):
        raise DecisionError(f"{decision.recording_id}: a change point is not a number")
    outside = [c for c in cps if not start < c < end]
    if outside:
        raise DecisionError(f"{decision.recording_id}: change points {_numbers(outside)} lie outside the recording "
                            f"({start:.2f} .. {end:.2f} s)")
    if np.any(np.diff(cps) <= 0):
        raise DecisionError(f"{decision.recording_id}: change points {_numbers(cps)} are not in increasing order")
    if len(decision.segments) != len(cps) + 1:
        raise DecisionError(f"{decision.recording_id}: {len(cps)} change points make {len(cps) + 1} segments, "
                            f"the decision names {len(decision.segments)}")
    bounds = [start, *cps.tolist(), end]
    out = []
    for i, s in enumerate(decision.segments):
        problem = skill_name_problem(s.skill) if s.decision != "accept" else None
        if problem:  # checked before the library: a table written before names were checked may hold any label
            raise DecisionError(f"{decision.recording_id}: segment {i}: {problem}")
        if s.decision == "accept":
            if len(decision.segments) != len(predicted_skills):
                raise DecisionError(f"{decision.recording_id}: segment {i}: 'accept' needs the proposal's {len(predicted_skills)} "
                                    f"segments (there are {len(decision.segments)}): name the skill with 'relabel'")
            skill = predicted_skills[i]
        elif s.decision == "relabel":
            if s.skill not in library:
                raise DecisionError(f"{decision.recording_id}: segment {i}: unknown skill {s.skill!r} "
                                    f"(library: {', '.join(sorted(library))}); a new one is declared with 'new'")
            skill = s.skill
        else:
            if library.get(s.skill, "review") != "review":
                raise DecisionError(f"{decision.recording_id}: segment {i}: {s.skill!r} is a library skill already: relabel to it")
            skill = s.skill
        out.append({"segment": i, "start_s": bounds[i], "end_s": bounds[i + 1], "skill": skill, "decision": s.decision,
                    "template": s.decision == "new", "predicted": predicted_over(proposal, predicted_skills, bounds[i], bounds[i + 1])})
    return out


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


class AnnotationFolders:
    """``annotations/`` of a home: inbox (waiting), decisions (kept), rejected (with reasons)."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.inbox, self.decisions, self.rejected = self.root / "inbox", self.root / "decisions", self.root / "rejected"

    def submit(self, decision: Decision) -> Path:
        """Write a decision into the inbox atomically (the sensor picks it up)."""
        stamp = decision.decided_at.astimezone(timezone.utc).strftime("%Y%m%dT%H%M%S%fZ")
        data = decision.model_dump_json(indent=1).encode()
        return atomic_write_bytes(self.inbox / f"{decision.recording_id}.{stamp}.json", data)

    def waiting(self) -> list[Path]:
        """Inbox files, oldest first (temporary files of writes in progress left out)."""
        dated = []
        for p in self.inbox.glob("*.json"):
            try:
                if p.is_file() and not p.name.startswith("."):
                    dated.append((p.stat().st_mtime, p.name, p))
            except OSError:  # taken away while listed
                continue
        return [p for _, _, p in sorted(dated)]

    def keep(self, path: Path, decision: Decision, sha: str, resolved: list[dict], predicted: list[str]) -> Path:
        """Move a valid inbox file to decisions/<recording>/<sha>.decision.json, its resolved
        segments (and what the proposal predicted) written beside it first."""
        target = self.decisions / decision.recording_id / f"{sha[:16]}.decision.json"
        record = {"sha256": sha, "segments": resolved, "predicted": predicted}
        atomic_write_bytes(target.with_name(f"{sha[:16]}.resolved.json"), json.dumps(record, indent=1).encode())
        path.replace(target)
        return target

    def reject(self, path: Path, reason: str) -> Path:
        """Move a refused inbox file aside with a readable reason beside it; never delete it."""
        self.rejected.mkdir(parents=True, exist_ok=True)
        target = self.rejected / path.name
        n = 1
        while target.exists():
            target, n = self.rejected / f"{path.stem}.{n}{path.suffix}", n + 1
        path.replace(target)
        note = f"{as_text(path.name)} was refused at {datetime.now(timezone.utc).isoformat()}:\n{reason}\n"
        atomic_write_bytes(target.with_name(target.name + ".reason.txt"), note.encode())
        return target

    def kept(self) -> list[Path]:
        """Every kept decision file of every recording."""
        return sorted(self.decisions.glob("*/*.decision.json"))

    def decisions_of(self, recording_id: str) -> list[tuple[Path, Decision]]:
        """Every kept decision of a recording, oldest first (by decided_at, then name)."""
        found = [(p, parse_decision(p.read_bytes(), str(p))) for p in (self.decisions / recording_id).glob("*.decision.json")]
        return sorted(found, key=lambda pd: (pd[1].decided_at, pd[0].name))

    def latest(self, recording_id: str) -> tuple[Decision, dict] | None:
        """The newest kept decision of a recording and its resolved record, or None."""
        found = self.decisions_of(recording_id)
        if not found:
            return None
        path, decision = found[-1]
        return decision, json.loads(path.with_name(path.name.replace(".decision.json", ".resolved.json")).read_text())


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


def check_decision(decision: Decision, lake: UPath) -> tuple[list[dict], list[str]]:
    """``resolve`` against what the lake holds now: (the resolved segments, the skills the
    proposal predicted per segment)."""
    proposal, predicted = current_proposal(lake, decision.recording_id)
    return resolve(decision, proposal, predicted, library_skills(lake)), predicted


DECISION_COLUMNS = {
    "recording_id": "the recording",
    "decision_sha256": "hash of the decision file (kept under annotations/decisions/<recording>/)",
    "proposal_id": "the proposal the decision answers",
    "reviewer": "who decided",
    "decided_at": "when (UTC)",
    "segment": "0, 1, ... in time order",
    "start_s": "segment start, s on the recording's clock",
    "end_s": "segment end, s",
    "skill": "the decided skill",
    "decision": "accept (the proposal's skill), relabel (another library skill) or new (a skill the library lacked)",
    "template": "the segment is a template of its skill in the library (declared new)",
    "predicted": "what the proposal predicted there when the decision was made (by time overlap)",
}


def decision_table(decision: Decision, resolved: dict) -> "pd.DataFrame":
    """One row per decided segment of a kept decision and its resolved record."""
    import pandas as pd

    rows = [{"recording_id": decision.recording_id, "decision_sha256": resolved["sha256"], "proposal_id": decision.proposal_id,
             "reviewer": decision.reviewer, "decided_at": decision.decided_at.astimezone(timezone.utc).isoformat(),
             **{k: s[k] for k in ("segment", "start_s", "end_s", "skill", "decision", "template")},
             "predicted": s.get("predicted", "")} for s in resolved["segments"]]
    return pd.DataFrame(rows, columns=list(DECISION_COLUMNS))


def decided_segments(folders: AnnotationFolders) -> list["pd.DataFrame"]:
    """The newest kept decision of every recording, as ``decision_table``s."""
    tables = []
    for folder in sorted(p for p in folders.decisions.glob("*") if p.is_dir()):
        latest = folders.latest(folder.name)
        if latest is not None:
            tables.append(decision_table(*latest))
    return tables


def confirmed_table(decisions: "pd.DataFrame", proposal: dict, predictions: "pd.DataFrame") -> "pd.DataFrame":
    """The decided segments with what the current proposal predicts over each (most overlap),
    whether the decision answers the current proposal, and whether to review it again: the
    proposal changed since (a re-trained model) and now disagrees with what was decided."""
    out = decisions.copy()
    out["predicted_now"] = [_most_overlap(predictions, a, b) for a, b in zip(out["start_s"], out["end_s"])]
    out["proposal_current"] = out["proposal_id"] == proposal.get("proposal_id")
    out["review_again"] = bool(len(out)) and not out["proposal_current"].all() and bool((out["predicted_now"] != out["skill"]).any())
    return out


def _most_overlap(predictions: "pd.DataFrame", a: float, b: float) -> str:
    if len(predictions) == 0:
        return ""
    overlap = (predictions["end_s"].clip(upper=b) - predictions["start_s"].clip(lower=a)).clip(lower=0)
    return str(predictions["skill"].iloc[int(overlap.to_numpy().argmax())])


def intake(folders: AnnotationFolders, lake: UPath) -> tuple[list[Path], dict[str, str]]:
    """Check every inbox file, oldest first, against the lake: a valid one is kept (with its
    resolved segments), a refused one moved to rejected/ with its reason. Returns the kept
    paths and {file name: reason} of the refused."""
    kept, refused = [], {}
    for path in folders.waiting():
        name = as_text(path.name)
        try:
            data = path.read_bytes()
            decision = parse_decision(data, name)
            resolved, predicted = check_decision(decision, lake)
            kept.append(folders.keep(path, decision, sha_of(data), resolved, predicted))
        except FileNotFoundError:  # taken by another intake (the sensor and `skillbank run` at once)
            continue
        except Exception as exc:  # one file fails only itself: a DecisionError, or whatever else it does to the checks
            refused[name] = str(exc) if isinstance(exc, DecisionError) else f"{name}: could not be checked ({type(exc).__name__}: {exc})"
            try:
                folders.reject(path, refused[name])
            except OSError as moved:  # cannot be moved: left in the inbox, said, and the others go on
                refused[name] += f"; could not be moved to {folders.rejected} ({moved})"
    return kept, refused
