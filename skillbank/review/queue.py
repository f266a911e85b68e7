"""Reviewing proposals: the queue, one recording's proposal, and decisions built from it.
The command line (``skillbank review``) and the review page both use these, so a decision
is checked the same way wherever it is made, and the annotation sensor checks it again.

Status of a recording with a proposal (recordings of the library's role are not reviewed):
waiting       no decision yet
pending       a decision is in the inbox, not yet taken in by the sensor
review again  decided, but a re-trained model now proposes something that disagrees
reviewed      decided, and the current proposal agrees or is the one decided on
"""

from __future__ import annotations

import getpass
import os
import statistics
from datetime import UTC, datetime
from pathlib import Path

import pandas as pd

from skillbank.home import Home
from skillbank.io import read_table
from skillbank.lake import (
    RAW_RECORDINGS,
    SEGMENT_PREDICTIONS,
    SEGMENT_PROPOSALS,
    figure_path,
    recording_tables,
    table_path,
)
from skillbank.learning.model_store import ModelError, read_manifest
from skillbank.review.decisions import Decision, DecisionError, SegmentDecision, parse_decision, predicted_over
from skillbank.review.store import AnnotationFolders
from skillbank.review.tables import check_decision, confirmed_table, current_proposal, decision_table, library_skills

DETECTOR = (
    "novelty_detector"  # skillbank.learning.recognition.DETECTOR (not imported here: it loads the classifier's code)
)


def default_reviewer() -> str:
    return os.environ.get("SKILLBANK_REVIEWER") or getpass.getuser()


class Review:
    def __init__(self, home: Home):
        self.home, self.lake = home, home.lake
        self.folders = AnnotationFolders(home.annotations)

    def _catalogue(self) -> pd.DataFrame:
        path = table_path(self.lake, RAW_RECORDINGS)
        return (
            read_table(path)
            if path.exists()
            else pd.DataFrame(columns=["recording_id", "role", "start_time", "kind", "label"])
        )

    def _pending(self) -> dict[str, list[tuple[Path, Decision]]]:
        out: dict[str, list] = {}
        for path in self.folders.waiting():
            try:
                decision = parse_decision(path.read_bytes(), path.name)
            except DecisionError:
                continue  # the sensor refuses it with a reason
            out.setdefault(decision.recording_id, []).append((path, decision))
        return out

    def status(self, recording_id: str, pending=None) -> str:
        pending = self._pending() if pending is None else pending
        if recording_id in pending:
            return "pending"
        latest = self.folders.latest(recording_id)
        if latest is None:
            return "waiting"
        decision, resolved = latest
        proposal, _ = current_proposal(self.lake, recording_id)
        predictions = self.predictions(recording_id)
        table = confirmed_table(decision_table(decision, resolved), proposal, predictions)
        return "review again" if table["review_again"].iloc[0] else "reviewed"

    def queue(self, everything: bool = False) -> list[dict]:
        """Recordings to review, oldest recording first: waiting, pending and review again
        (with ``everything``: the reviewed too)."""
        catalogue = self._catalogue().set_index("recording_id")
        pending = self._pending()
        rows = []
        for path in recording_tables(self.lake, SEGMENT_PROPOSALS):
            rid = path.stem
            info = catalogue.loc[rid] if rid in catalogue.index else None
            if info is not None and info["role"] == "library":
                continue
            proposal = read_table(path).iloc[0]
            if proposal["error"]:
                continue
            status = self.status(rid, pending)
            if status == "reviewed" and not everything:
                continue
            predictions = self.predictions(rid)
            rows.append(
                {
                    "recording_id": rid,
                    "status": status,
                    "kind": "" if info is None else info["kind"],
                    "recorded": "" if info is None else str(info["start_time"]),
                    "segments": len(predictions),
                    "skills": list(predictions["skill"]),
                    "flagged_new": int(predictions["novel"].sum()),
                    "proposal_id": proposal["proposal_id"],
                }
            )
        return sorted(rows, key=lambda r: (r["recorded"], r["recording_id"]))

    def predictions(self, recording_id: str) -> pd.DataFrame:
        return read_table(table_path(self.lake, SEGMENT_PREDICTIONS, recording_id)).sort_values("segment")

    def show(self, recording_id: str) -> dict:
        """The proposal of a recording as a reviewer sees it."""
        proposal, _ = current_proposal(self.lake, recording_id)
        predictions = self.predictions(recording_id)
        segments = [
            {
                "segment": int(s.segment),
                "start_s": float(s.start_s),
                "end_s": float(s.end_s),
                "skill": s.skill,
                "runners_up": [
                    {"skill": k, "score": float(v)}
                    for k, v in zip(list(s.ranked_skills)[1:3], list(s.ranked_scores)[1:3])
                ],
                "decision_score": float(s.decision_score),
                "novelty_score": float(s.novelty_score),
                "novel": bool(s.novel),
            }
            for s in predictions.itertuples()
        ]
        figure = figure_path(self.lake, SEGMENT_PREDICTIONS, recording_id)
        return {
            "recording_id": recording_id,
            "proposal_id": proposal["proposal_id"],
            "status": self.status(recording_id),
            "start_s": float(proposal["start_s"]),
            "end_s": float(proposal["end_s"]),
            "change_points_s": [float(c) for c in proposal["change_points_s"]],
            "segments": segments,
            "model_version": proposal["model_version"],
            "model": model_calibration(self.home.models, proposal["model_version"]),
            "figure": str(figure) if figure.exists() else "",
            "library": sorted(library_skills(self.lake)),
        }

    def draft(self, recording_id: str, reviewer: str, shown: str | None = None) -> Decision:
        """What a new decision starts from: the newest one in the inbox or kept that answers
        the current proposal, else the proposal accepted as it is. ``shown``: the proposal
        id the reviewer saw; a proposal recomputed since is refused."""
        proposal, predicted = current_proposal(self.lake, recording_id)
        if shown and shown != proposal["proposal_id"]:
            raise DecisionError(
                f"{recording_id}: stale: you were shown proposal {shown}, it is now {proposal['proposal_id']} "
                f"(recomputed since): look at it again (`skillbank review show {recording_id}`)"
            )
        earlier = [d for _, d in self._pending().get(recording_id, [])] + [
            d for _, d in self.folders.decisions_of(recording_id)
        ]
        current = [d for d in earlier if d.proposal_id == proposal["proposal_id"]]
        if current:
            base = max(current, key=lambda d: d.decided_at)
            return base.model_copy(update={"reviewer": reviewer, "decided_at": _now()})
        return Decision(
            recording_id=recording_id,
            proposal_id=proposal["proposal_id"],
            reviewer=reviewer,
            decided_at=_now(),
            change_points_s=[float(c) for c in proposal["change_points_s"]],
            segments=[SegmentDecision(decision="accept") for _ in predicted],
        )

    def submit(self, decision: Decision) -> Path:
        """Check a decision as the sensor will, then write it into the inbox (atomically)."""
        check_decision(decision, self.lake)
        return self.folders.submit(decision)

    # the operator's commands: each writes one whole decision, built on the draft

    def confirm(self, recording_id: str, reviewer: str, shown: str | None = None) -> Path:
        return self.submit(self.draft(recording_id, reviewer, shown))

    def move(self, recording_id: str, change_points_s: list[float], reviewer: str, shown: str | None = None) -> Path:
        """New change points; with as many segments as before each keeps its decision, else
        each new segment is named as the proposal's skill it overlaps most (relabel later)."""
        draft = self.draft(recording_id, reviewer, shown)
        if len(change_points_s) == len(draft.change_points_s):
            segments = draft.segments
        else:
            proposal, predicted = current_proposal(self.lake, recording_id)
            edges = [float(proposal["start_s"]), *sorted(change_points_s), float(proposal["end_s"])]
            segments = [
                SegmentDecision(decision="relabel", skill=predicted_over(proposal, predicted, a, b))
                for a, b in zip(edges[:-1], edges[1:])
            ]
        return self.submit(draft.model_copy(update={"change_points_s": list(change_points_s), "segments": segments}))

    def label(self, recording_id: str, segment: int, skill: str, reviewer: str, shown: str | None = None) -> Path:
        return self._set(recording_id, segment, SegmentDecision(decision="relabel", skill=skill), reviewer, shown)

    def new_skill(self, recording_id: str, segment: int, name: str, reviewer: str, shown: str | None = None) -> Path:
        return self._set(recording_id, segment, SegmentDecision(decision="new", skill=name), reviewer, shown)

    def _set(self, recording_id: str, segment: int, choice: SegmentDecision, reviewer: str, shown: str | None) -> Path:
        draft = self.draft(recording_id, reviewer, shown)
        if not 0 <= segment < len(draft.segments):
            raise DecisionError(f"{recording_id}: no segment {segment} (segments 0 .. {len(draft.segments) - 1})")
        segments = list(draft.segments)
        segments[segment] = choice
        return self.submit(draft.model_copy(update={"segments": segments}))


def model_calibration(models: Path, version: str) -> dict:
    """What the model ``version`` took from its library, as its novelty detector's manifest
    holds it: the novelty threshold, the LOF neighbours, the figures the threshold was
    calibrated on, and the calibrated segmentation (skillbank.learning.calibration). ``stored`` is
    False when that manifest cannot be read (the model was removed, or never finished)."""
    try:
        params = read_manifest(models, DETECTOR, version).get("params") if version else None
    except (ModelError, OSError):
        params = None
    if not isinstance(params, dict) or not _number(params.get("threshold")):
        return {"version": version, "stored": False}
    calibration, segmentation = params.get("calibration"), params.get("segmentation")
    return {
        "version": version,
        "stored": True,
        "threshold": params["threshold"],
        "n_neighbors": params.get("n_neighbors"),
        "calibration": calibration if isinstance(calibration, dict) else {},
        "segmentation": segmentation if isinstance(segmentation, dict) else {},
    }


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def calibration_line(model: dict) -> str:
    """``model_calibration`` in a line for an operator: when a segment is flagged new, and
    how long the segmenter lets a segment be."""
    if not model.get("stored"):
        return "its novelty threshold and segmentation are not stored"
    calibration, segmentation = model["calibration"], model["segmentation"]
    novelty = f"novelty threshold {model['threshold']:.2f}"
    if _number(calibration.get("known_flagged")) and _number(
        calibration.get("left_out_flagged")
    ):  # the template distance
        novelty += (
            " (distance to the nearest template; "
            f"in calibration it flags {100 * calibration['known_flagged']:.0f} % of the "
            f"library's own templates and {100 * calibration['left_out_flagged']:.0f} % of skills left out of it)"
        )
    elif _number(calibration.get("false_alarm_rate")):
        novelty += (
            f" (flags {100 * calibration['false_alarm_rate']:.0f} % of unseen demonstrations of known skills "
            "in calibration"
        )
        flagged = calibration.get("left_out_skill_flagged")
        caught = [v for v in flagged.values() if _number(v)] if isinstance(flagged, dict) else []
        if caught:  # each skill left out of the library in turn: the fraction of it flagged
            novelty += (
                f", and {100 * statistics.median(caught):.0f} % of a skill left out of the library, "
                f"median of {len(caught)} skills"
            )
        novelty += ")"
    else:
        novelty += " (set by hand, not calibrated)"
    if _number(segmentation.get("min_size_s")) and _number(segmentation.get("max_size_s")):
        segments = (
            f"segments at least {segmentation['min_size_s']:.2f} s, at most {segmentation['max_size_s']:.2f} s long"
        )
    else:
        segments = "segments: the default settings (not calibrated)"
    return f"{novelty}; {segments}"


def _now() -> datetime:
    return datetime.now(UTC)
