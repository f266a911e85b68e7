"""An operator that answers the review queue from the simulator's ground truth.

What a careful person would answer, for measuring what answers teach (the benchmark
``loop_learning_curve``): the true change points of a recording and the true skill of each
segment, a skill the library lacks declared new under its true name. Every answer goes
through ``Review.submit``, so it is checked as a person's is, and the annotation intake
takes it in the same way. A real bag has no ground truth: it is never answered.

Orderings of the queue (``ORDERINGS``): ``useful``, the queue's own order (the most useful
answer first, ``skillbank.review.queue.usefulness``), and ``oldest``, the oldest recording
first (the order a queue without a notion of use would give).
"""

from __future__ import annotations

from pathlib import Path

from skillbank.io import read_table
from skillbank.lake import RAW_RECORDINGS, table_path
from skillbank.recordings.bag import read_ground_truth
from skillbank.review.decisions import Decision, DecisionError, SegmentDecision
from skillbank.review.queue import Review
from skillbank.review.tables import current_proposal, library_skills

ORDERINGS = ("useful", "oldest")
ANSWERABLE = ("waiting", "review again")  # pending: answered already; reviewed / unreadable: nothing to answer


def true_skills(home_root: Path, catalogue_path: str) -> list[dict]:
    """The simulator's skills of a recording ({skill, start_s, end_s, ...} each, in time
    order, s on the recording's clock); [] for a recording without ground truth."""
    path = home_root / catalogue_path
    return list(read_ground_truth(path).get("skills") or []) if path.suffix == ".mcap" else []


def true_decision(review: Review, recording_id: str, truth: list[dict], reviewer: str) -> Decision:
    """The decision the ground truth ``truth`` gives for the current proposal of
    ``recording_id``: cuts where the true skills meet, each segment its true skill
    (accepted when the proposal already says it, relabelled to an expert's skill, declared
    new otherwise: a skill the library lacks, or one people taught, which takes one more template)."""
    if not truth:
        raise DecisionError(f"{recording_id}: no ground truth to answer from")
    proposal, predicted = current_proposal(review.lake, recording_id)
    start, end = float(proposal["start_s"]), float(proposal["end_s"])
    # the proposal spans the recording without its idle start and end: a cut outside it cannot be placed
    inside = [s for i, s in enumerate(truth) if i == 0 or start < float(s["start_s"]) < end]
    cuts = [float(s["start_s"]) for s in inside[1:]]
    same_cuts = len(cuts) == len(predicted) - 1
    library = library_skills(review.lake)
    segments = []
    for i, skill in enumerate(str(s["skill"]) for s in inside):
        if same_cuts and predicted[i] == skill:
            segments.append(SegmentDecision(decision="accept"))
        elif library.get(skill) == "library":
            segments.append(SegmentDecision(decision="relabel", skill=skill))
        else:
            segments.append(SegmentDecision(decision="new", skill=skill))
    draft = review.draft(recording_id, reviewer, shown=str(proposal["proposal_id"]))
    return draft.model_copy(update={"change_points_s": cuts, "segments": segments})


def answerable(review: Review) -> list[dict]:
    """The queue's rows the operator can answer, in the queue's order: waiting or review
    again, with ground truth, not of a held-out plan (its recordings are the test set: an
    answer would train on them). Each row gains ``truth`` (``true_skills``)."""
    catalogue = read_table(table_path(review.lake, RAW_RECORDINGS)).set_index("recording_id")
    rows = []
    for row in review.queue():
        rid = row["recording_id"]
        if row["status"] not in ANSWERABLE or rid not in catalogue.index:
            continue
        info = catalogue.loc[rid]
        if info.get("split", "dev") == "heldout":
            continue
        truth = true_skills(review.home.root, str(info["path"]))
        if truth:
            rows.append({**row, "truth": truth})
    return rows


def ordered(rows: list[dict], ordering: str) -> list[dict]:
    """``rows`` (the queue's order) in ``ordering``: useful keeps it, oldest sorts by the recording's time."""
    if ordering == "useful":
        return rows
    if ordering == "oldest":
        return sorted(rows, key=lambda r: (r["recorded"], r["recording_id"]))
    raise ValueError(f"ordering {ordering!r}: one of {', '.join(ORDERINGS)}")


def answer_round(review: Review, ordering: str, k: int, reviewer: str) -> list[dict]:
    """Answer the first ``k`` answerable recordings in ``ordering`` from their ground truth,
    each as a decision in the inbox (the next ``skillbank run`` takes them in). Returns
    {recording_id, status, decisions} of each answered ("new:figure_eight", ...)."""
    answered = []
    for row in ordered(answerable(review), ordering)[:k]:
        decision = true_decision(review, row["recording_id"], row["truth"], reviewer)
        review.submit(decision)
        said = [s.decision if s.decision == "accept" else f"{s.decision}:{s.skill}" for s in decision.segments]
        answered.append({"recording_id": row["recording_id"], "status": row["status"], "decisions": said})
    return answered
