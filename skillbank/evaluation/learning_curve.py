"""The learning curve of the review loop: what the models in use read of the held-out plan
after each round of answers (the benchmark ``loop_learning_curve``).

``heldout_reading`` scores the current classifier and novelty detector of a home on every
single-skill recording of its held-out plan, whole, as the promotion gate reads them:
accuracy over all of them (a skill the library lacks is always read wrong), accuracy over
those whose skill the model knows, and the F1 of flagging the ones it does not know as new.
``curve_frame`` makes the rows of the rounds the report's table (``CURVE_COLUMNS``);
``answers_to_reach`` is the figure the report is for.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from skillbank.columns import Column, Columns, frame
from skillbank.evaluation.gate import heldout_single_skills
from skillbank.evaluation.recognition import bootstrap_interval, flag_scores
from skillbank.home import Home
from skillbank.io import read_table
from skillbank.lake import PREPROCESSED, RAW_RECORDINGS, table_path

CURVE_COLUMNS: Columns = {
    "ordering": "the order the queue was answered in: useful (the queue's own, most useful first) or oldest",
    "round": "0 before any answer, then 1, 2, ...: one round is k answers, then `skillbank run`",
    "answers": "recordings answered so far (one decision each), of this ordering",
    "answered": "the recordings answered in this round",
    "accuracy": "held-out single skills read as their true skill by the models in use (a skill they lack: wrong)",
    "accuracy_ci_low": "lower end of its bootstrap 95 % interval (over the held-out recordings)",
    "accuracy_ci_high": "upper end of its bootstrap 95 % interval",
    "known_accuracy": "the same over the held-out single skills whose skill the models in use know",
    "novelty_f1": "F1 of flagging as new the held-out single skills whose skill the models lack (NaN: none is)",
    "heldout_items": "held-out single-skill recordings scored",
    "heldout_new": "of them, of a skill the models in use lack",
    "skills": "skills the classifier in use knows",
    "model_version": "the classifier (and novelty detector) in use after the round",
    "promoted": "this round's `skillbank run` made another model current",
    "gate_reason": "the promotion gate's verdict on this round's candidate (empty: no candidate this round)",
    "run_s": Column("wall time of this round's `skillbank run` (0 for round 0)", "s"),
}


def heldout_reading(home: Home) -> dict:
    """The current models of ``home`` on its held-out single skills: {model_version,
    skills, heldout_items, heldout_new, accuracy, known_accuracy, novelty_f1}; NaN figures
    (and an empty version) when there is no current model or no held-out recording."""
    from skillbank.learning.model_store import current_or_none
    from skillbank.learning.recognition import CLASSIFIER, load_recognizer

    catalogue = read_table(table_path(home.lake, RAW_RECORDINGS))
    held = heldout_single_skills(catalogue)
    version = current_or_none(home.models, CLASSIFIER)
    empty = {"model_version": version or "", "skills": 0, "heldout_items": 0, "heldout_new": 0}
    if version is None or held.empty:
        return {**empty, **scores([], [], [], set())}
    recognizer = load_recognizer(home.models, version)
    known = {str(c) for c in recognizer.classifier.classes_}
    truth, read, flagged = [], [], []
    for rid, label in zip(held["recording_id"], held["label"]):
        table = read_table(table_path(home.lake, PREPROCESSED, rid))
        if len(table) < 2:  # a recording that could not be preprocessed is no test item
            continue
        answer = recognizer.classify_preprocessed(table[list(recognizer.channels)].to_numpy())
        truth.append(str(label))
        read.append(answer.skill)
        flagged.append(answer.novel)
    return {**empty, "skills": len(known), **scores(truth, read, flagged, known)}


def scores(truth: list[str], read: list[str], flagged: list[bool], known: set[str]) -> dict:
    """Accuracy, known-skill accuracy and novelty F1 of readings ``read`` (and flags) of
    items of skills ``truth`` by a model that knows the skills ``known``."""
    t, r = np.asarray(truth, dtype=object), np.asarray(read, dtype=object)
    new = np.array([s not in known for s in truth], dtype=bool)
    correct = (t == r).astype(float)
    low, high = bootstrap_interval(correct)
    return {
        "heldout_items": len(truth),
        "heldout_new": int(new.sum()),
        "accuracy": float(correct.mean()) if len(t) else math.nan,
        "accuracy_ci_low": low,
        "accuracy_ci_high": high,
        "known_accuracy": float(correct[~new].mean()) if (~new).any() else math.nan,
        "novelty_f1": flag_scores(np.asarray(flagged, dtype=bool), new)[2] if new.any() else math.nan,
    }


def curve_frame(rows: list[dict]) -> pd.DataFrame:
    """The rounds of every ordering as the report's table (``CURVE_COLUMNS``)."""
    return frame(rows, CURVE_COLUMNS)


def answers_to_reach(curve: pd.DataFrame, ordering: str, target: float) -> int | None:
    """The fewest answers after which ``ordering``'s accuracy is at least ``target`` (None: never)."""
    mine = curve[(curve["ordering"] == ordering) & (curve["accuracy"] >= target - 1e-12)]
    return int(mine["answers"].min()) if len(mine) else None
