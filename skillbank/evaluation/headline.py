"""The headline figures of the reports, per split, with bootstrap 95 % intervals: the one
table the README's figures are read from (``reports/headline.parquet``).

Each figure is a mean over test items (demonstrations, recordings or segments), so its
interval resamples those items (``skillbank.evaluation.recognition.bootstrap_interval``). ``tuned_on``
says what the figure's parameters were chosen on: always the dev split (the default plan),
never the held-out one.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from skillbank.columns import Columns
from skillbank.evaluation.recognition import bootstrap_interval
from skillbank.lake import FOREIGN_LIBRARY, HEADLINE, ROCKET_VARIANTS, SEGMENT_CLASSIFICATION, SEGMENTATION_ACCURACY

HEADLINE_COLUMNS: Columns = {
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
SHORT_SKILL_S = 3.0  # the issue's "short skill": the thesis' lines took ~2.6-4.5 s
DEFAULT_METHOD = "same skill merged (default)"  # the parameter text of skillbank's default segmentation


def _row(report: str, figure: str, split: str, values) -> dict:
    values = np.asarray(values, dtype=float)
    low, high = bootstrap_interval(values)
    return {
        "report": report,
        "figure": figure,
        "split": split,
        "value": float(values.mean()) if len(values) else float("nan"),
        "ci_low": low,
        "ci_high": high,
        "n": len(values),
        "tuned_on": TUNED_ON,
    }


def short_skill_boundaries(accuracy: pd.DataFrame, segments: pd.DataFrame) -> pd.DataFrame:
    """One row per true task boundary with a skill shorter than SHORT_SKILL_S on either side
    (the skills' spans from the true-boundaries rows of ``segments``), and whether one of
    ``accuracy``'s proposed change points lies within its tolerance (columns split,
    recording_id, boundary_s, found)."""
    truth = segments[segments["parameter"] == "true boundaries"] if len(segments) else segments
    rows = []
    for r in accuracy[accuracy["kind"] == "task"].itertuples() if len(accuracy) else []:
        spans = truth[truth["recording_id"] == r.recording_id].sort_values("segment")
        durations = (spans["end_s"] - spans["start_s"]).to_numpy()
        proposed = np.atleast_1d(np.asarray(r.change_points_s, dtype=float))
        for i, boundary in enumerate(np.asarray(r.true_change_points_s, dtype=float)):
            if i + 1 < len(durations) and min(durations[i], durations[i + 1]) < SHORT_SKILL_S:
                found = bool(len(proposed) and np.abs(proposed - boundary).min() <= r.tolerance_s)
                rows.append(
                    {"split": r.split, "recording_id": r.recording_id, "boundary_s": float(boundary), "found": found}
                )
    return pd.DataFrame(rows, columns=["split", "recording_id", "boundary_s", "found"])


def headline_figures(
    classification: pd.DataFrame,
    novelty: pd.DataFrame,
    segmentation_accuracy: pd.DataFrame,
    segment_classification: pd.DataFrame,
) -> pd.DataFrame:
    """One row per figure and split (columns HEADLINE_COLUMNS)."""
    rows = _novelty_rows(novelty)
    for (protocol, split, group), part in (
        classification.groupby(["protocol", "split", "group"]) if len(classification) else []
    ):
        rows.append(_row("classification", f"{group} single skills recognised ({protocol})", split, part["correct"]))
    rows += _segmentation_rows(segmentation_accuracy, segment_classification)
    segments = (
        segment_classification[
            segment_classification["parameter"].str.endswith(DEFAULT_METHOD)
            & (segment_classification["kind"] == "task")
        ]
        if len(segment_classification)
        else segment_classification
    )
    for split, part in segments.groupby("split") if len(segments) else []:
        rows.append(_row("segment_classification", "task segments recognised", split, part["correct"]))
    return pd.DataFrame(rows, columns=list(HEADLINE_COLUMNS))


def _novelty_rows(novelty: pd.DataFrame) -> list[dict]:
    """The novelty report's F1 of the default detector (centred, the one chosen), as it is:
    F1 is no mean over items, so its interval comes from the novelty report."""
    default = (novelty["alignment"] == "centre") & novelty["chosen"].astype(bool) if len(novelty) else None
    centred = novelty[default] if len(novelty) else novelty
    return [
        {
            "report": "novelty",
            "figure": f"novelty F1, {r.held_out} left out ({r.test_set})",
            "split": r.split,
            "value": r.f1,
            "ci_low": r.f1_ci_low,
            "ci_high": r.f1_ci_high,
            "n": r.test_demonstrations,
            "tuned_on": TUNED_ON,
        }
        for r in centred.itertuples()
    ]


def _segmentation_rows(segmentation_accuracy: pd.DataFrame, segment_classification: pd.DataFrame) -> list[dict]:
    """The figures of skillbank's default segmentation: task boundaries' F1, single skills
    left uncut, and the boundaries next to a short skill found."""
    rows = []
    default = (
        segmentation_accuracy[segmentation_accuracy["parameter"].str.endswith(DEFAULT_METHOD)]
        if len(segmentation_accuracy)
        else segmentation_accuracy
    )
    for split, part in default.groupby("split") if len(default) else []:
        tasks, singles = part[part["kind"] == "task"], part[part["kind"] == "skill"]
        if len(tasks):
            rows.append(
                _row(
                    "segmentation_accuracy",
                    "task boundaries: F1 within 1 s (mean per demonstration)",
                    split,
                    tasks["f1"],
                )
            )
        if len(singles):
            rows.append(_row("segmentation_accuracy", "single skills left uncut", split, singles["count_right"]))
    for split, found in (
        short_skill_boundaries(default, segment_classification).groupby("split") if len(default) else []
    ):
        rows.append(
            _row(
                "segmentation_accuracy",
                f"task boundaries next to a skill shorter than {SHORT_SKILL_S:g} s found within 1 s",
                split,
                found["found"],
            )
        )
    return rows


def _percent_or_f1(figure: str, value: float) -> str:
    if not np.isfinite(value):
        return "-"
    return f"{value:.2f}" if "F1" in figure else f"{100 * value:.1f} %"


def headline_markdown(table: pd.DataFrame) -> str:
    """The headline table as Markdown, one row per figure, dev and held-out side by side
    with their intervals: what the README quotes (``skillbank figures`` prints it)."""
    lines = ["| report | figure | dev | held-out |", "|---|---|---|---|"]
    for (report, figure), rows in table.groupby(["report", "figure"], sort=False):
        cells = []
        for split in ("dev", "heldout"):
            r = rows[rows["split"] == split]
            if not len(r):
                cells.append("-")
                continue
            r = r.iloc[0]
            cells.append(
                f"{_percent_or_f1(figure, r['value'])} [{_percent_or_f1(figure, r['ci_low'])}, "
                f"{_percent_or_f1(figure, r['ci_high'])}] (n={int(r['n'])})"
            )
        lines.append(f"| `{report}` | {figure} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def segmentation_methods_markdown(accuracy: pd.DataFrame, segments: pd.DataFrame) -> str:
    """Every segmentation method of the reports side by side, per split: task count right,
    boundary F1 within the tolerance, error of the boundaries found, single skills left
    uncut, task segments recognised (means over demonstrations or segments)."""
    lines = [
        "| method | split | task count right | boundary F1 | error of found boundaries | single skills uncut "
        "| task segments recognised |",
        "|---|---|---|---|---|---|---|",
    ]
    keys = list(dict.fromkeys(zip(segments["method"], segments["parameter"]))) if len(segments) else []
    keys += (
        [k for k in dict.fromkeys(zip(accuracy["method"], accuracy["parameter"])) if k not in keys]
        if len(accuracy)
        else []
    )
    for method, parameter in keys:
        for split in ("dev", "heldout"):
            acc = (
                accuracy[
                    (accuracy["method"] == method) & (accuracy["parameter"] == parameter) & (accuracy["split"] == split)
                ]
                if len(accuracy)
                else accuracy
            )
            seg = (
                segments[
                    (segments["method"] == method)
                    & (segments["parameter"] == parameter)
                    & (segments["split"] == split)
                    & (segments["kind"] == "task")
                ]
                if len(segments)
                else segments
            )
            if not len(acc) and not len(seg):
                continue
            tasks, singles = (acc[acc["kind"] == "task"], acc[acc["kind"] == "skill"]) if len(acc) else (acc, acc)
            cells = [
                f"{100 * tasks['count_right'].mean():.0f} %" if len(tasks) else "",
                f"{tasks['f1'].mean():.2f}" if len(tasks) else "",
                f"{tasks['mean_abs_error_s'].mean():.2f} s"
                if len(tasks) and tasks["mean_abs_error_s"].notna().any()
                else "",
                f"{100 * singles['count_right'].mean():.0f} %" if len(singles) else "",
                f"{100 * seg['correct'].mean():.1f} %" if len(seg) else "",
            ]
            lines.append(f"| {method}: {parameter} | {split} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def foreign_markdown(table: pd.DataFrame) -> str:
    """The foreign_library report (skillbank.evaluation.foreign) as Markdown: per data set, accuracy on
    the library's skills and, per group of skills left out, the F1 of flagging them new with
    the detector the library chose, beside the F1 each candidate would have given."""
    lines = [
        "| data set | test | left out | known skills recognised | novelty F1 | detector chosen | F1 dtw / lof |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        f1 = f"{r.f1:.2f} [{r.f1_ci_low:.2f}, {r.f1_ci_high:.2f}]" if np.isfinite(r.f1) else ""
        candidates = (
            " / ".join(f"{v:.2f}" if np.isfinite(v) else "-" for v in (r.f1_dtw, r.f1_lof))
            if r.test == "novelty"
            else ""
        )
        accuracy = (
            f"{100 * r.accuracy:.1f} % [{100 * r.accuracy_ci_low:.1f} %, {100 * r.accuracy_ci_high:.1f} %] "
            f"(n={int(r.n - r.n_held_out)})"
        )
        name = r.data_set if r.untouched else f"{r.data_set} (looked at)"
        lines.append(
            f"| {name} | {r.test} | {r.held_out or '-'} | {accuracy} | {f1} | {r.novelty_method} | {candidates} |"
        )
    return "\n".join(lines)


def rocket_variants_markdown(table: pd.DataFrame) -> str:
    """The rocket_variants report as Markdown: each transform under Detach-ROCKET, per split,
    its features before and after detachment, non-experts recognised and its fit time."""
    lines = [
        "| transform | split | kernels | features | kept | validation accuracy | non-experts recognised | fit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        lines.append(
            f"| {r.transform} | {r.split} | {int(r.kernels):,} | {int(r.features):,} | {int(r.kept_features):,} | "
            f"{100 * r.validation_accuracy:.1f} % | {100 * r.non_expert_accuracy:.1f} % | {r.fit_s:.1f} s |"
        )
    return "\n".join(lines)


# -- the docs' snapshot: what the docs quote, copied from a home's reports ------------------

# snapshot file -> (the lake table it copies, the columns the renderers read)
SNAPSHOT_TABLES = {
    "headline.csv": (HEADLINE, list(HEADLINE_COLUMNS)),
    "segmentation_accuracy.csv": (
        SEGMENTATION_ACCURACY,
        ["method", "parameter", "split", "kind", "count_right", "f1", "mean_abs_error_s"],
    ),
    "segment_classification.csv": (SEGMENT_CLASSIFICATION, ["method", "parameter", "split", "kind", "correct"]),
    "foreign_library.csv": (
        FOREIGN_LIBRARY,
        [
            "data_set",
            "untouched",
            "test",
            "held_out",
            "n",
            "n_held_out",
            "accuracy",
            "accuracy_ci_low",
            "accuracy_ci_high",
            "f1",
            "f1_ci_low",
            "f1_ci_high",
            "f1_dtw",
            "f1_lof",
            "novelty_method",
        ],
    ),
    "rocket_variants.csv": (
        ROCKET_VARIANTS,
        [
            "transform",
            "split",
            "kernels",
            "features",
            "kept_features",
            "validation_accuracy",
            "non_expert_accuracy",
            "fit_s",
            "transform_s",
            "sfd_s",
        ],
    ),
}
RUNS_FILE = (
    "runs.csv"  # the Dagster runs of the `skillbank run` that made the reports (run_id, what, start_s, seconds, status)
)
STEPS_FILE = "steps.csv"  # their step times summed per step (step, runs, seconds)
RUN_FILE = "run.json"  # commit, dates, plans, recordings


def load_snapshot(folder) -> dict:
    """The snapshot's tables by file name (text columns with empty cells as ""), and run.json."""
    import json
    from pathlib import Path

    folder = Path(folder)
    tables = {}
    for name in [*SNAPSHOT_TABLES, RUNS_FILE, STEPS_FILE]:
        table = pd.read_csv(folder / name)
        text = table.select_dtypes(include="object").columns
        tables[name] = table.astype({c: object for c in text}).fillna({c: "" for c in text})
    tables[RUN_FILE] = json.loads((folder / RUN_FILE).read_text())
    return tables


def _source(run: dict) -> str:
    return (
        f"_(From the reports of a `make run` of commit {run['commit'][:7]} (plans {', '.join(run['plans'])}, "
        f"{run['recordings']} recordings), saved {run['saved'][:10]} in `docs/results/`.)_"
    )


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


def run_time_line(runs: pd.DataFrame, run: dict) -> str:
    """How long the `make run` of the snapshot took, in one sentence."""
    total = runs["start_s"].add(runs["seconds"]).max() - runs["start_s"].min()
    return (
        f"The `make run` the docs' figures come from simulated its {run['recordings']} recordings in "
        f"{_duration(run['simulate_s'])} (first to last file written) and `skillbank run` took {_duration(total)} "
        f"in {len(runs)} Dagster runs, on a {run['cpus']}-core machine."
    )


def step_times_markdown(steps: pd.DataFrame) -> str:
    """Seconds per step (an asset, or an asset's checks) over the runs of one `skillbank run`, slowest first."""
    lines = ["| step | runs | seconds | share |", "|---|---|---|---|"]
    total = steps["seconds"].sum()
    for r in steps.sort_values("seconds", ascending=False).itertuples():
        lines.append(f"| `{r.step}` | {int(r.runs)} | {r.seconds:.1f} | {100 * r.seconds / total:.1f} % |")
    lines.append(f"| all steps | | {total:.1f} | |")
    return "\n".join(lines)


def render_blocks(snapshot) -> dict[str, str]:
    """Every ``<!-- skillbank figures: NAME -->`` block's text, rendered from a snapshot folder."""
    s = load_snapshot(snapshot)
    run, source = s[RUN_FILE], _source(s[RUN_FILE])
    return {
        "headline": headline_markdown(s["headline.csv"]) + "\n\n" + source,
        "segmentation methods": segmentation_methods_markdown(
            s["segmentation_accuracy.csv"], s["segment_classification.csv"]
        )
        + "\n\n"
        + source,
        "foreign library": foreign_markdown(s["foreign_library.csv"]) + "\n\n" + source,
        "rocket variants": rocket_variants_markdown(s["rocket_variants.csv"]) + "\n\n" + source,
        "step times": step_times_markdown(s[STEPS_FILE]) + "\n\n" + source,
        "make run time": run_time_line(s[RUNS_FILE], run),
    }


FIGURES_BLOCK = "skillbank figures"  # <!-- skillbank figures: NAME --> ... <!-- end -->
BENCHMARK_BLOCK = "benchmark output"  # <!-- benchmark output: NAME --> ... <!-- end -->, NAME's text is bench_NAME.txt


def benchmark_blocks(snapshot) -> dict[str, str]:
    """Each saved benchmark output (``bench_NAME.txt`` in the snapshot) as the block that quotes it."""
    from pathlib import Path

    return {
        p.stem.removeprefix("bench_"): "```text\n" + p.read_text().rstrip("\n") + "\n```"
        for p in sorted(Path(snapshot).glob("bench_*.txt"))
    }


def doc_blocks(text: str, kind: str) -> list[tuple[str, str]]:
    """(NAME, body) of every ``<!-- KIND: NAME -->`` ... ``<!-- end -->`` block of a document."""
    import re

    return re.findall(rf"<!-- {kind}: ([^>]+?) -->\n(.*?)\n?<!-- end -->", text, flags=re.S)


def rewrite_blocks(text: str, kind: str, blocks: dict[str, str]) -> tuple[str, list[str]]:
    """``text`` with every KIND block's body replaced by ``blocks[NAME]``; the names it has no text for."""
    import re

    missing = []

    def body(match):
        name = match.group(1)
        if name not in blocks:
            missing.append(name)
            return match.group(0)
        return f"<!-- {kind}: {name} -->\n{blocks[name]}\n<!-- end -->"

    return re.sub(rf"<!-- {kind}: ([^>]+?) -->\n.*?<!-- end -->", body, text, flags=re.S), missing
