"""The headline figures of the reports, per split, with bootstrap 95 % intervals: the one
table the README's figures are read from (``reports/headline.parquet``).

Each figure is a mean over test items (demonstrations, recordings or segments), so its
interval resamples those items (``skillbank.evaluate.bootstrap_interval``). ``tuned_on``
says what the figure's parameters were chosen on: always the dev split (the default plan),
never the held-out one.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from skillbank.evaluate import bootstrap_interval

HEADLINE_COLUMNS = {
    "report": "the report the figure comes from (reports/<report>.parquet)",
    "figure": "what is measured",
    "split": "dev (the default plan, where parameters are chosen) or heldout (never looked at for a choice)",
    "value": "the figure: a fraction of the test items, or an F1 (0-1)",
    "ci_low": "lower end of its bootstrap 95 % interval",
    "ci_high": "upper end of its bootstrap 95 % interval",
    "n": "test items it is a mean over",
    "tuned_on": "what its parameters were chosen on",
}
TUNED_ON = "dev (default plan)"
DEFAULT_METHOD = "same skill merged (default)"  # the parameter text of skillbank's default segmentation


def _row(report: str, figure: str, split: str, values) -> dict:
    values = np.asarray(values, dtype=float)
    low, high = bootstrap_interval(values)
    return {"report": report, "figure": figure, "split": split, "value": float(values.mean()) if len(values) else float("nan"),
            "ci_low": low, "ci_high": high, "n": len(values), "tuned_on": TUNED_ON}


def headline_figures(classification: pd.DataFrame, novelty: pd.DataFrame, segmentation_accuracy: pd.DataFrame,
                     segment_classification: pd.DataFrame) -> pd.DataFrame:
    """One row per figure and split (columns HEADLINE_COLUMNS)."""
    rows = []
    centred = novelty[novelty["alignment"] == "centre"] if len(novelty) else novelty
    for r in centred.itertuples():  # F1 is no mean over items: its interval comes from the novelty report
        rows.append({"report": "novelty", "figure": f"novelty F1, {r.held_out} left out ({r.test_set})", "split": r.split,
                     "value": r.f1, "ci_low": r.f1_ci_low, "ci_high": r.f1_ci_high, "n": r.test_demonstrations, "tuned_on": TUNED_ON})
    for (protocol, split, group), part in classification.groupby(["protocol", "split", "group"]) if len(classification) else []:
        rows.append(_row("classification", f"{group} single skills recognised ({protocol})", split, part["correct"]))
    default = segmentation_accuracy[segmentation_accuracy["parameter"].str.endswith(DEFAULT_METHOD)] if len(segmentation_accuracy) else segmentation_accuracy
    for split, part in default.groupby("split") if len(default) else []:
        tasks, singles = part[part["kind"] == "task"], part[part["kind"] == "skill"]
        if len(tasks):
            rows.append(_row("segmentation_accuracy", "task boundaries: F1 within 1 s (mean per demonstration)", split, tasks["f1"]))
        if len(singles):
            rows.append(_row("segmentation_accuracy", "single skills left uncut", split, singles["count_right"]))
    segments = segment_classification[segment_classification["parameter"].str.endswith(DEFAULT_METHOD)
                                      & (segment_classification["kind"] == "task")] if len(segment_classification) else segment_classification
    for split, part in segments.groupby("split") if len(segments) else []:
        rows.append(_row("segment_classification", "task segments recognised", split, part["correct"]))
    return pd.DataFrame(rows, columns=list(HEADLINE_COLUMNS))
