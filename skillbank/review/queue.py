"""Reviewing proposals: the queue, one recording's proposal, and decisions built from it.
The command line (``skillbank review``) and the review page both use these, so a decision
is checked the same way wherever it is made, and the annotation sensor checks it again.

Status of a recording with a proposal (recordings of the library's role are not reviewed):
waiting       no decision yet
pending       a decision is in the inbox, not yet taken in by the sensor
review again  decided, but a re-trained model now proposes something that disagrees
reviewed      decided, and the current proposal agrees or is the one decided on
unreadable    its tables cannot be read (listed with the reason, so the others still are)

Every decision carries a reviewer's name, given by the person (``--reviewer``,
$SKILLBANK_REVIEWER, the review page's name field): never the login name, which says who
runs the process, not who looked at the recording.
"""

from __future__ import annotations

import json
import math
import os
import re
import statistics
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from skillbank.home import Home
from skillbank.io import read_table
from skillbank.lake import (
    PREPROCESSED,
    RAW_RECORDINGS,
    SEGMENT_PREDICTIONS,
    SEGMENT_PROPOSALS,
    figure_path,
    recording_tables,
    table_path,
)
from skillbank.learning.model_store import ModelError, current_or_none, read_manifest
from skillbank.recordings.catalog import EXECUTION_ROLE
from skillbank.review.confidence import segment_confidence, unsure_margin, worst
from skillbank.review.decisions import (
    REVIEWER,
    Decision,
    DecisionError,
    SegmentDecision,
    checked_change_points,
    parse_decision,
    predicted_over,
)
from skillbank.review.store import AnnotationFolders
from skillbank.review.tables import (
    HELD_OUT,
    check_decision,
    confirmed_table,
    current_proposal,
    decision_table,
    library_skills,
)

# skillbank.learning.recognition's names (not imported here: it loads the classifier's code)
CLASSIFIER, DETECTOR, LEARNT_SEGMENTATION = "skill_classifier", "novelty_detector", "segmentation_settings"


REVIEWER_VARIABLE = "SKILLBANK_REVIEWER"
KINDS = ("task", "skill")  # raw_recordings.kind: a sequence of skills, or one skill
# what a table that cannot be read raises (pyarrow's errors are ValueErrors, a missing column a KeyError)
UNREADABLE = (OSError, ValueError, KeyError, IndexError)


def named_reviewer(given: str | None = None) -> str:
    """Who decides: ``given``, else $SKILLBANK_REVIEWER; DecisionError when neither names one."""
    name = (given or os.environ.get(REVIEWER_VARIABLE, "")).strip()
    if not name:
        raise DecisionError(
            f"who decides? give --reviewer NAME or set {REVIEWER_VARIABLE} "
            "(a decision records the person who made it; the login name is not taken for it)"
        )
    if not re.match(REVIEWER, name):
        raise DecisionError(f"{name!r} is not a reviewer's name (letters, digits, spaces, . @ _ -; at most 64)")
    return name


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
        """Recordings to review, the most useful answer first (``usefulness``): waiting,
        pending and review again (with ``everything``: the reviewed too). A recording whose
        tables cannot be read is listed as unreadable, with the reason, and the others still are."""
        catalogue = self._catalogue().set_index("recording_id")
        pending = self._pending()
        models: dict[str, dict] = {}  # model_calibration by version
        predictions: dict[str, pd.DataFrame] = {}  # by recording, read once for its row and its group
        rows = []
        for path in recording_tables(self.lake, SEGMENT_PROPOSALS):
            rid = path.stem
            info = catalogue.loc[rid] if rid in catalogue.index else None
            if info is not None and (info["role"] in ("library", EXECUTION_ROLE) or info.get("split") == HELD_OUT):
                continue  # templates and executions are not reviewed; held-out recordings take no decision
            try:
                row = self._row(rid, path, info, pending, models, predictions)
            except (DecisionError, *UNREADABLE) as exc:
                row = _unreadable_row(rid, info, _problem(exc, self.home.root))
            if row is not None and (everything or row["status"] != "reviewed"):
                rows.append(row)
        self._group_flagged(rows, predictions)
        return sorted(rows, key=usefulness)

    def _group_flagged(self, rows: list[dict], read: dict[str, pd.DataFrame]) -> None:
        """Give each waiting row with a segment flagged new by the current model ``alike``
        ({segment, group, turn, size}: skillbank.review.alike, by that model's template
        distance) and say it in its reason. Left None when the current model's novelty
        detector is not the template distance, for a row proposed by another model (its
        flags and spans are that model's), and for a row whose tables cannot be read."""
        version = current_or_none(self.home.models, DETECTOR)
        flagged = [r for r in rows if r["status"] == "waiting" and r["flagged_new"] and r["model_version"] == version]
        model = model_calibration(self.home.models, version) if flagged and version else {}
        if not model.get("stored") or model["method"] != "dtw":
            return
        try:
            params = read_manifest(self.home.models, CLASSIFIER, version)["params"]
        except (ModelError, OSError):
            return
        # numba's code: imported only when there is something to group
        from skillbank.review.alike import alike, apart, segment_shapes

        items, shapes = [], []
        for row in flagged:
            try:
                predictions = read[row["recording_id"]]
                novel = predictions[predictions["novel"].astype(bool)]
                table = read_table(table_path(self.lake, PREPROCESSED, row["recording_id"]))
                series = table[list(params.get("channels", ("x", "y", "z")))].to_numpy(dtype=float)
                spans = list(zip(novel["start_sample"].astype(int), novel["end_sample"].astype(int)))
                shapes.append(segment_shapes(series, spans, int(params["length"]), params["alignment"]))
            except UNREADABLE:
                continue
            items += [(row, int(s)) for s in novel["segment"]]
        if not items:
            return
        owners = [row["recording_id"] for row, _ in items]

        def first(said: dict) -> tuple:  # a row with several flagged segments stands where its first to ask does
            return said["turn"], -said["size"]

        for (row, segment), said in zip(items, alike(np.concatenate(shapes), apart(model), owners)):
            if row.get("alike") is None or first(said) < first(row["alike"]):
                row["alike"] = {"segment": segment, **said}
        for row in flagged:
            row["reason"] = reason_of(row)

    def _row(self, rid: str, path, info, pending: dict, models: dict, read: dict) -> dict | None:
        """One recording's line of the queue (None: its proposal failed, nothing to review)."""
        proposal = read_table(path).iloc[0]
        if proposal["error"]:
            return None
        status = self.status(rid, pending)
        predictions = read[rid] = self.predictions(rid)
        version = str(proposal["model_version"])
        if version not in models:  # one manifest read per model, not per recording
            models[version] = model_calibration(self.home.models, version)
        segments = segment_confidences(predictions, models[version])
        row = {
            "recording_id": rid,
            "status": status,
            "kind": "" if info is None else str(info["kind"]),
            "recorded": "" if info is None else str(info["start_time"]),
            "segments": len(predictions),
            "skills": list(predictions["skill"]),
            "flagged_new": int(predictions["novel"].sum()),
            "proposal_id": proposal["proposal_id"],
            "model_version": version,
            "confidence": worst([s["confidence"] for s in segments]),
            "unsure": any(s["confidence"] == "unsure" for s in segments),
            "segment_confidence": segments,
            **_least_margin(segments),
            "unsure_below": unsure_margin(models[version]).to_dict(),
            "alike": None,  # the flagged segments that look alike (Review._group_flagged)
        }
        return {**row, "reason": reason_of(row)}

    def predictions(self, recording_id: str) -> pd.DataFrame:
        return read_table(table_path(self.lake, SEGMENT_PREDICTIONS, recording_id)).sort_values("segment")

    def show(self, recording_id: str) -> dict:
        """The proposal of a recording as a reviewer sees it."""
        proposal, _ = current_proposal(self.lake, recording_id)
        predictions = self.predictions(recording_id)
        model = model_calibration(self.home.models, proposal["model_version"])
        words = segment_confidences(predictions, model)
        segments = [
            {
                "segment": int(s.segment),
                "start_s": float(s.start_s),
                "end_s": float(s.end_s),
                "skill": s.skill,
                "runners_up": [
                    {"skill": k, "score": float(v)}
                    for k, v in [(k, v) for k, v in zip(s.ranked_skills, s.ranked_scores) if k != s.skill][:2]
                ],
                "decision_score": float(s.decision_score),
                "novelty_score": float(s.novelty_score),
                "novel": bool(s.novel),
                **{k: said[k] for k in ("confidence", "confidence_text", "margin", "second_skill")},
            }
            for s, said in zip(predictions.itertuples(), words)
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
            "model": model,
            "confidence": worst([w["confidence"] for w in words]),
            "unsure_below": unsure_margin(model).to_dict(),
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

    def confirm_unflagged(self, reviewer: str, rows: list[dict] | None = None) -> dict:
        """Confirm every unflagged single skill (``batch_confirmable``) of ``rows`` (default:
        the queue now), each as its own decision through ``submit``, so each is checked as the
        sensor checks it. One refused (a stale proposal, a table that cannot be read) is named
        with the reason and the others go on: a batch never fails as a whole."""
        reviewer = named_reviewer(reviewer)
        confirmed, refused = [], []
        for row in self.queue() if rows is None else rows:
            rid = row["recording_id"]
            if row["status"] == "unreadable" and row["kind"] == "skill":
                refused.append({"recording_id": rid, "reason": row["reason"]})
                continue
            if not batch_confirmable(row):
                continue
            try:
                path = self.confirm(rid, reviewer, shown=row["proposal_id"])
            except (DecisionError, *UNREADABLE) as exc:
                refused.append({"recording_id": rid, "reason": _problem(exc, self.home.root)})
            else:
                confirmed.append({"recording_id": rid, "written": path.relative_to(self.home.root).as_posix()})
        return {"reviewer": reviewer, "confirmed": confirmed, "refused": refused}

    def move(self, recording_id: str, change_points_s: list[float], reviewer: str, shown: str | None = None) -> Path:
        """New change points; with as many segments as before each keeps its decision, else
        each new segment is named as the proposal's model reads it (``read``; relabel later)."""
        draft = self.draft(recording_id, reviewer, shown)
        if len(change_points_s) == len(draft.change_points_s):
            segments = draft.segments
        else:
            read = self.read(recording_id, change_points_s)
            segments = [SegmentDecision(decision="relabel", skill=r["skill"]) for r in read]
        return self.submit(draft.model_copy(update={"change_points_s": list(change_points_s), "segments": segments}))

    def read(self, recording_id: str, change_points_s: list[float]) -> list[dict]:
        """Each segment between other change points than the proposal's, as the proposal's
        model reads it: skill, runners-up, novelty and confidence in words. A segment the
        proposal never had gets its own reading, not the skill of the proposed segment it
        overlaps (a cut added beside a motion the library lacks would otherwise name the
        known motion after it). Where the model or the preprocessed table cannot be read:
        the proposal's skill over most of the segment, said so (``read_by`` "overlap")."""
        proposal, predicted = current_proposal(self.lake, recording_id)
        start, end = float(proposal["start_s"]), float(proposal["end_s"])
        edges = [start, *checked_change_points(recording_id, change_points_s, start, end).tolist(), end]
        model = model_calibration(self.home.models, proposal["model_version"])
        try:
            from skillbank.learning.recognition import load_recognizer

            recognizer = load_recognizer(self.home.models, proposal["model_version"])
            table = read_table(table_path(self.lake, PREPROCESSED, recording_id))
        except (ModelError, *UNREADABLE):
            return [
                {"start_s": a, "end_s": b, "skill": predicted_over(proposal, predicted, a, b), "read_by": "overlap"}
                for a, b in zip(edges[:-1], edges[1:])
            ]
        t = table["t"].to_numpy()
        cuts = [int(np.searchsorted(t, edge)) for edge in edges[1:-1]]
        bounds = [0, *cuts, len(t)]
        spans = list(zip(bounds[:-1], bounds[1:]))
        if any(b - a < 2 for a, b in spans):
            raise DecisionError(f"{recording_id}: two change points lie closer than two samples: a segment needs more")
        answers = recognizer.classify_pieces(table[list(recognizer.channels)].to_numpy(), spans)
        cut = unsure_margin(model)
        out = []
        for a, b, answer in zip(edges[:-1], edges[1:], answers):
            ranked = answer.ranked
            said = segment_confidence(
                [k for k, _ in ranked],
                [v for _, v in ranked],
                answer.novelty_score,
                answer.novel,
                model,
                cut,
                (answer.skill, answer.named_by),
            )
            out.append(
                {
                    "start_s": a,
                    "end_s": b,
                    "skill": answer.skill,
                    "runners_up": [{"skill": k, "score": float(v)} for k, v in ranked if k != answer.skill][:2],
                    "novelty_score": float(answer.novelty_score),
                    "novel": bool(answer.novel),
                    **{k: said[k] for k in ("confidence", "confidence_text", "margin", "second_skill")},
                    "read_by": "model",
                }
            )
        return out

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


def segment_confidences(predictions: pd.DataFrame, model: dict) -> list[dict]:
    """Each proposed segment's confidence in words (skillbank.review.confidence), with its numbers."""
    cut = unsure_margin(model)
    return [
        {
            "segment": int(s.segment),
            "skill": str(s.skill),
            "novelty_score": float(s.novelty_score),
            "novel": bool(s.novel),
            "named_by": str(getattr(s, "named_by", "classifier")),  # a table from before named_by: the classifier
            **segment_confidence(
                s.ranked_skills,
                s.ranked_scores,
                float(s.novelty_score),
                bool(s.novel),
                model,
                cut,
                (str(s.skill), str(getattr(s, "named_by", "classifier"))),
            ),
        }
        for s in predictions.itertuples()
    ]


def _least_margin(segments: list[dict]) -> dict:
    """The segment the classifier is least sure of: its margin and the two skills it lies between."""
    told = [s for s in segments if s["margin"] is not None]
    if not told:
        return {"margin": None, "margin_segment": None, "margin_between": []}
    least = min(told, key=lambda s: s["margin"])
    return {
        "margin": least["margin"],
        "margin_segment": least["segment"],
        "margin_between": [least["skill"], least["second_skill"]],
    }


def reason_of(row: dict) -> str:
    """Why the row stands where it stands in the queue, in a line a script can read too."""
    if row["status"] in ("review again", "pending", "reviewed"):
        return {
            "review again": "review again: a re-trained model now disagrees with the decision",
            "pending": "answered: the decision waits for the annotation sensor",
            "reviewed": "reviewed",
        }[row["status"]]
    flagged = [s for s in row["segment_confidence"] if s["novel"]]
    if flagged:
        most = max(flagged, key=lambda s: s["novelty_score"])
        said = f"segment #{most['segment']} {most['confidence_text']}"
        alike = row.get("alike")
        if alike and alike["size"] > 1:
            which = "the most typical" if alike["turn"] == 0 else f"{_ordinal(alike['turn'] + 1)} to ask"
            said += f"; segment #{alike['segment']} is one of {alike['size']} waiting segments alike ({which})"
        return said
    if row["margin"] is None:
        named = [s for s in row["segment_confidence"] if s.get("named_by") == "template"]
        if named:
            return f"segment #{named[0]['segment']} {named[0]['confidence_text']}"
        return "one skill in the library: nothing to tell apart"
    best, second = row["margin_between"]
    return f"margin {row['margin']:.2f} between {best} and {second} (segment #{row['margin_segment']})"


# the order of the queue, by what an answer teaches (``usefulness``)
TIERS = {"review again": 0, "looks new": 1, "waiting": 2, "pending": 3, "reviewed": 4, "unreadable": 5}


def usefulness(row: dict) -> tuple:
    """The queue's sort key: the answer that would teach the most comes first.

    1. review again: a person's answer and a re-trained model disagree; one of them is
       wrong, and the answer corrects the library (or the model) directly.
    2. flagged new: the segment may be a skill the library lacks; naming it grows the library.
       Segments that look alike (``skillbank.review.alike``) take turns: the most typical
       of each group first, larger groups first, then the second of each, and so on; one
       new motion shown by five people is one question, not five in a row.
    3. the rest by the lowest margin between the best and second-best skill of any segment:
       the classifier is least sure there, so an answer moves it most (a confident proposal
       would be confirmed as it is and teach little).
    Then the answered (pending, reviewed) and the unreadable. Ties: the oldest recording first.
    """
    tier = "looks new" if row["status"] == "waiting" and row["flagged_new"] else row["status"]
    margin = math.inf if row.get("margin") is None else row["margin"]
    alike = row.get("alike") or {"turn": 0, "size": 0}
    return TIERS[tier], alike["turn"], -alike["size"], margin, row["recorded"], row["recording_id"]


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"


def _unreadable_row(rid: str, info, problem: str) -> dict:
    return {
        "recording_id": rid,
        "status": "unreadable",
        "kind": "" if info is None else str(info["kind"]),
        "recorded": "" if info is None else str(info["start_time"]),
        "segments": 0,
        "skills": [],
        "flagged_new": 0,
        "proposal_id": "",
        "model_version": "",
        "confidence": "",
        "unsure": False,
        "segment_confidence": [],
        "margin": None,
        "margin_segment": None,
        "margin_between": [],
        "unsure_below": None,
        "alike": None,
        "reason": f"its tables cannot be read: {problem}",
    }


def _problem(exc: Exception, root: Path) -> str:
    """An error in a line, the home's path left out (the review page may be seen by others)."""
    text = (str(exc).splitlines() or [""])[0] or type(exc).__name__
    return text.replace(str(root), "$SKILLBANK_HOME")


def filter_queue(rows: list[dict], flagged: bool = False, uncertain: bool = False, kind: str = "") -> list[dict]:
    """The rows with a segment flagged new (``flagged``), with an unsure one (``uncertain``),
    of one kind ("task" or "skill"); each filter given narrows the others, the order stays."""
    if kind and kind not in KINDS:
        raise DecisionError(f"kind {kind!r}: a recording is a {' or a '.join(KINDS)}")
    return [
        r
        for r in rows
        if (not flagged or r["flagged_new"]) and (not uncertain or r["unsure"]) and (not kind or r["kind"] == kind)
    ]


def batch_confirmable(row: dict) -> bool:
    """What "confirm every unflagged single skill" confirms: a waiting single-skill recording
    proposed as one segment, nothing flagged new (a single skill cut in two is a wrong cut)."""
    return row["kind"] == "skill" and row["status"] == "waiting" and row["segments"] == 1 and not row["flagged_new"]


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
        "method": str(params.get("method", "lof")),  # "dtw": the template distance
        "threshold": params["threshold"],
        "n_neighbors": params.get("n_neighbors"),
        "calibration": calibration if isinstance(calibration, dict) else {},
        "segmentation": _learnt_segmentation(models, version)
        or (segmentation if isinstance(segmentation, dict) else {}),
    }


def _learnt_segmentation(models: Path, version: str) -> dict | None:
    """The segmentation learnt from people's cuts for model ``version``, if it was learnt and can be read."""
    try:
        learnt = json.loads((Path(models) / LEARNT_SEGMENTATION / f"{version}.json").read_text())
    except (OSError, ValueError):
        return None
    return learnt if isinstance(learnt, dict) else None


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
    learnt = segmentation.get("learnt_from")
    if isinstance(learnt, dict) and _number(learnt.get("confirmations")):
        n = f"{learnt['confirmations']} confirmed task demonstration(s)"
        if learnt.get("adopted", True):  # learnt before the left-out check was kept: adopted
            segments += f"; cuts learnt from {n}"
        elif learnt.get("left_out_error_s") is None:
            segments += f"; the library's cuts kept ({n}: too few to check by leaving one out)"
        else:
            segments += f"; the library's cuts kept (what {n} taught did not carry over to one left out)"
    return f"{novelty}; {segments}"


def _now() -> datetime:
    return datetime.now(UTC)
