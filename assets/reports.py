"""Reports for analysts: Parquet under lake/reports/, figures beside them. Each refits its
own models on the thesis' protocol (see skillbank.evaluation.recognition), never the
production model (the segmentation reports also score it). They rebuild when what they
score changed, nightly after any upstream update (assets/automation.py), from the UI, and
with `skillbank run` when they do not exist yet."""

from typing import Any, TypedDict

import dagster as dg
import pandas as pd

from assets.automation import report_rebuild
from assets.partitions import FanIn, all_partitions
from assets.resources import SkillbankHome
from assets.schema import column_schema
from skillbank.columns import Columns
from skillbank.evaluation.execution import QUALITY_COLUMNS, quality_summary, summary_line
from skillbank.evaluation.execution import execution_quality as quality_table
from skillbank.evaluation.foreign import FOREIGN_COLUMNS
from skillbank.evaluation.headline import HEADLINE_COLUMNS, headline_figures
from skillbank.evaluation.learning_curve import CURVE_COLUMNS
from skillbank.evaluation.recognition import (
    CLASSIFICATION_COLUMNS,
    DOWNSAMPLING_COLUMNS,
    NOVELTY_COLUMNS,
    ROCKET_VARIANT_COLUMNS,
    classification,
    downsampling_sweep,
    novelty_leave_one_out,
    rocket_variants,
)
from skillbank.evaluation.segmentation import (
    ACCURACY_COLUMNS,
    CONSISTENCY_COLUMNS,
    SEGMENT_CLASSIFICATION_COLUMNS,
    SEGMENTATION_DOWNSAMPLING_COLUMNS,
)
from skillbank.io import write_lake_bytes
from skillbank.lake import LOOP_LEARNING_CURVE
from skillbank.plots import confusion_figure, markdown_image

fan_in = FanIn(metadata={"allow_missing_partitions": True})
# shown with every report in the UI: which split its parameters were chosen on
TUNED = {
    "tuned_on": "every parameter chosen on the dev split (the default plan); rows of split heldout never looked at"
}


class Report(TypedDict):
    """The arguments of a report asset (``@dg.asset(**report(COLUMNS))``)."""

    key_prefix: str
    group_name: str
    kinds: set[str]
    automation_condition: dg.AutomationCondition
    metadata: dict[str, Any]


def report(columns: Columns | None = None) -> Report:
    """A Parquet report under reports/, with its documented columns."""
    return Report(
        key_prefix="reports",
        group_name="reports",
        kinds={"parquet"},
        automation_condition=report_rebuild,
        metadata=TUNED | (column_schema(columns) if columns else {}),
    )


def report_out(description: str, columns: Columns | None = None) -> dg.AssetOut:
    """One Parquet report of a multi-asset, under reports/."""
    return dg.AssetOut(
        key_prefix="reports",
        kinds={"parquet"},
        automation_condition=report_rebuild,
        description=description,
        metadata=TUNED | (column_schema(columns) if columns else {}),
    )


@dg.multi_asset(
    outs={
        "classification": report_out(
            "one row per held-out demonstration: truth, prediction, novelty", CLASSIFICATION_COLUMNS
        ),
        "downsampling_sweep": report_out("accuracy as the test downsampling factor grows", DOWNSAMPLING_COLUMNS),
    },
    ins={
        "evaluation_recordings": dg.AssetIn(),
        "preprocessed": dg.AssetIn(**fan_in),
        "trajectories": dg.AssetIn(**fan_in),
    },
    group_name="reports",
    can_subset=False,
)
def classification_reports(
    context: dg.AssetExecutionContext,
    home: SkillbankHome,
    evaluation_recordings: pd.DataFrame,
    preprocessed,
    trajectories,
):
    """Accuracy on the expert's second recordings (library: the first ones, the thesis'
    protocol) and on non-expert demonstrations, also with the whole library (as in
    production), per skill with a confusion matrix; then the thesis' model on test series
    downsampled x10 .. x200."""
    tables = all_partitions(context, "preprocessed", preprocessed)
    table, model = classification(evaluation_recordings, tables)
    full = all_partitions(context, "trajectories", trajectories)
    sweep = downsampling_sweep(evaluation_recordings, full, model)
    metadata: dict[str, Any] = {"dagster/row_count": len(table)}
    if len(table):
        assert model is not None  # a table of rows comes with the model that made them
        accuracy = table.groupby(["protocol", "split", "group"])["correct"].mean()
        accuracy = {" / ".join(key): float(value) for key, value in accuracy.items()}
        png = confusion_figure(
            table["true_skill"], table["predicted_skill"], "held-out and non-expert demonstrations, both protocols"
        )
        path = write_lake_bytes(home.get().reports / "classification_confusion.png", png)
        metadata.update(
            accuracy=dg.MetadataValue.json(accuracy),
            kept_features=model.kept_features,
            confusion=dg.MetadataValue.md(markdown_image(png, "confusion")),
            figure=dg.MetadataValue.path(str(path)),
        )
    yield dg.Output(table, output_name="classification", metadata=metadata)
    by_factor = sweep.groupby("factor")["correct"].mean().to_dict() if len(sweep) else {}
    yield dg.Output(
        sweep,
        output_name="downsampling_sweep",
        metadata={"accuracy_by_factor": dg.MetadataValue.json({str(k): float(v) for k, v in by_factor.items()})},
    )


@dg.asset(**report(QUALITY_COLUMNS), ins={"program_executions": dg.AssetIn(**fan_in)})
def execution_quality(context: dg.AssetExecutionContext, program_executions) -> pd.DataFrame:
    """The confirmed task programs as executed on the simulated FR3: tracking (mm), distance
    to the demonstrated path (mm), joint and torque margins, and whether the execution was
    read back as the skills taught (skillbank.evaluation.execution)."""
    quality = quality_table(all_partitions(context, "program_executions", program_executions))
    summary = quality_summary(quality)
    context.add_output_metadata(
        {"summary": summary_line(summary), "figures": dg.MetadataValue.json(summary), "dagster/row_count": len(quality)}
    )
    return quality


@dg.asset(**report(NOVELTY_COLUMNS), ins={"evaluation_recordings": dg.AssetIn(), "preprocessed": dg.AssetIn(**fan_in)})
def novelty(context: dg.AssetExecutionContext, evaluation_recordings: pd.DataFrame, preprocessed) -> pd.DataFrame:
    """Leave one category of skills out of the library; precision, recall and F1 of flagging
    its demonstrations as new: the distance to the nearest template (the default) with and
    without SVD alignment, and the thesis' LOF, beside the thesis' F1."""
    tables = all_partitions(context, "preprocessed", preprocessed)
    table = novelty_leave_one_out(evaluation_recordings, tables, say=context.log.info)
    context.add_output_metadata(
        {
            "dagster/row_count": len(table),
            "f1": dg.MetadataValue.md(table.to_markdown(index=False)) if len(table) else "",
        }
    )
    return table


@dg.asset(
    key=["reports", "rocket_variants"],
    group_name="reports",
    kinds={"parquet"},
    automation_condition=report_rebuild,
    metadata=TUNED | column_schema(ROCKET_VARIANT_COLUMNS),
    ins={"evaluation_recordings": dg.AssetIn(), "preprocessed": dg.AssetIn(**fan_in)},
)
def rocket_variants_report(
    context: dg.AssetExecutionContext, evaluation_recordings: pd.DataFrame, preprocessed
) -> pd.DataFrame:
    """ROCKET, MINIROCKET and MULTIROCKET under Detach-ROCKET on the same training set (both
    expert recordings of each skill): features, kept features, fit time, accuracy on the
    non-expert demonstrations."""
    table = rocket_variants(evaluation_recordings, all_partitions(context, "preprocessed", preprocessed))
    context.add_output_metadata(
        {
            "dagster/row_count": len(table),
            "variants": dg.MetadataValue.md(table.round(3).to_markdown(index=False)) if len(table) else "",
        }
    )
    return table


@dg.multi_asset(
    outs={
        "segmentation_consistency": report_out(
            "change points of every task demonstration per method (the thesis' tables)", CONSISTENCY_COLUMNS
        ),
        "segmentation_downsampling": report_out(
            "the same change points at x10, x50, x100 downsampling", SEGMENTATION_DOWNSAMPLING_COLUMNS
        ),
        "segmentation_accuracy": report_out("each method against the simulator's true boundaries", ACCURACY_COLUMNS),
        "segment_classification": report_out(
            "every segment of every method (and of the true boundaries) recognised", SEGMENT_CLASSIFICATION_COLUMNS
        ),
    },
    ins={
        "evaluation_recordings": dg.AssetIn(),
        "preprocessed": dg.AssetIn(**fan_in),
        "trajectories": dg.AssetIn(**fan_in),
    },
    deps=["current_models"],
    group_name="reports",
    can_subset=False,
)
def segmentation_reports(
    context: dg.AssetExecutionContext,
    home: SkillbankHome,
    evaluation_recordings: pd.DataFrame,
    preprocessed,
    trajectories,
):
    """The thesis' segmentation tables on the task demonstrations, and every method scored
    against the true boundaries; skillbank's default, the online baseline and the segment
    classification use the current models (trained on the library, as in production)."""
    from skillbank.evaluation.segmentation import (
        KernelSegmentations,
        segment_classification,
        segmentation_accuracy,
        segmentation_consistency,
        segmentation_downsampling,
        segmentations,
        true_boundaries,
    )
    from skillbank.learning.model_store import ModelError
    from skillbank.learning.recognition import load_recognizer

    tables = all_partitions(context, "preprocessed", preprocessed)
    try:
        recognizer = load_recognizer(home.get().models)
    except ModelError:
        recognizer = None  # no model yet: the methods that need one are left out
    # the tables ask the same segmentations of the same series: each is run once, every
    # method of a demonstration first (they share its kernel matrix), then the tables reuse them
    segmenter = KernelSegmentations()
    runs = segmentations(
        evaluation_recordings, tables, true_boundaries(evaluation_recordings, home.get().root), recognizer, segmenter
    )
    consistency = segmentation_consistency(evaluation_recordings, tables, segmenter)
    yield dg.Output(
        consistency, output_name="segmentation_consistency", metadata={"dagster/row_count": len(consistency)}
    )
    downsampled = segmentation_downsampling(
        evaluation_recordings, all_partitions(context, "trajectories", trajectories), segmenter=segmenter
    )
    yield dg.Output(
        downsampled, output_name="segmentation_downsampling", metadata={"dagster/row_count": len(downsampled)}
    )
    accuracy = segmentation_accuracy(runs)
    yield dg.Output(
        accuracy,
        output_name="segmentation_accuracy",
        metadata={"dagster/row_count": len(accuracy), "summary": dg.MetadataValue.md(_accuracy_summary(accuracy))},
    )
    segments = segment_classification(runs, recognizer) if recognizer is not None else pd.DataFrame()
    yield dg.Output(
        segments,
        output_name="segment_classification",
        metadata={"dagster/row_count": len(segments), "accuracy": dg.MetadataValue.md(_segments_summary(segments))},
    )


def _accuracy_summary(accuracy: pd.DataFrame) -> str:
    """The segmentation_accuracy report per method, tasks and single skills apart, as Markdown."""
    if not len(accuracy):
        return ""
    by = accuracy.assign(task=accuracy["kind"] == "task").groupby(["method", "parameter", "task"])
    return (
        by.agg(
            demonstrations=("recording_id", "count"),
            count_right=("count_right", "mean"),
            f1=("f1", "mean"),
            error_s=("mean_abs_error_s", "mean"),
        )
        .round(3)
        .reset_index()
        .to_markdown(index=False)
    )


def _segments_summary(segments: pd.DataFrame) -> str:
    """The segment_classification report's accuracy per kind and method, as Markdown."""
    if not len(segments):
        return ""
    by = segments.groupby(["kind", "method", "parameter"])
    return (
        by.agg(segments=("correct", "size"), accuracy=("correct", "mean"))
        .round(3)
        .reset_index()
        .to_markdown(index=False)
    )


# The report's data set is fixed, not the home's: its size for quick runs and the tests
# (a few recordings of each activity per split; 0 or unset: all of them).
FOREIGN_PER_CLASS_ENV = "SKILLBANK_FOREIGN_PER_CLASS"  # a few recordings of each skill (tests), else all
FOREIGN_CLASSES_ENV = "SKILLBANK_FOREIGN_CLASSES"  # a few skills of each data set (tests), else all


@dg.asset(
    key=["reports", "foreign_library"],
    group_name="reports",
    kinds={"parquet"},
    automation_condition=report_rebuild,
    op_tags={"dagster/priority": "1"},  # the longest report starts first, the others fill the other core
    metadata={
        "tuned_on": "real recordings no parameter was chosen on; the novelty_method 'auto' rule "
        "was chosen looking at BasicMotions (rows untouched=False), not at LASA",
        **column_schema(FOREIGN_COLUMNS),
    },
)
def foreign_library_report(context: dg.AssetExecutionContext) -> pd.DataFrame:
    """Libraries that are not ours, through `skillbank import` with the production models'
    code path and parameters: sktime's real BasicMotions (smartwatch accelerometer and
    gyroscope, four activities, as sensor channels) and the LASA Handwriting data set (26
    planar shapes drawn by a person, as positions in mm). Accuracy on the test
    demonstrations and, skills left out of the library in turn, precision / recall / F1 of
    flagging them new."""
    import os

    from skillbank.evaluation.foreign import foreign_library

    per_class = int(os.environ.get(FOREIGN_PER_CLASS_ENV) or 0) or None
    classes = int(os.environ.get(FOREIGN_CLASSES_ENV) or 0) or None
    table, calibrated = foreign_library(per_class, classes, say=context.log.info)
    context.add_output_metadata(
        {
            "dagster/row_count": len(table),
            "run_s": dg.MetadataValue.json({name: round(c["run_s"], 1) for name, c in calibrated.items()}),
            "calibrated": dg.MetadataValue.json(calibrated),
            "figures": dg.MetadataValue.md(table.round(3).to_markdown(index=False)),
        }
    )
    return table


@dg.asset(
    **report(HEADLINE_COLUMNS),
    ins={
        name: dg.AssetIn(key=["reports", name])
        for name in ("classification", "novelty", "segmentation_accuracy", "segment_classification")
    },
)
def headline(
    context: dg.AssetExecutionContext,
    classification: pd.DataFrame,
    novelty: pd.DataFrame,
    segmentation_accuracy: pd.DataFrame,
    segment_classification: pd.DataFrame,
) -> pd.DataFrame:
    """The headline figures of the reports per split (dev: the default plan, where every
    parameter is chosen; heldout: never looked at), each with its bootstrap 95 % interval."""
    table = headline_figures(classification, novelty, segmentation_accuracy, segment_classification)
    context.add_output_metadata(
        {
            "dagster/row_count": len(table),
            "tuned_on": "every parameter on the dev split (default plan)",
            "figures": dg.MetadataValue.md(table.round(3).to_markdown(index=False)) if len(table) else "",
        }
    )
    return table


# made outside the pipeline, by benchmarks/bench_learning_curve.py (rounds of `skillbank run`
# cannot be an asset of the run they drive): declared so the UI shows it, its figure and
# summary in the materialisation the benchmark reports
loop_learning_curve = dg.AssetSpec(
    key=dg.AssetKey.from_user_string(LOOP_LEARNING_CURVE),
    group_name="reports",
    kinds={"parquet"},
    description="Held-out accuracy and novelty F1 after each round of ground-truth answers to the review queue, "
    "most useful first against oldest first (python benchmarks/bench_learning_curve.py)",
    metadata=column_schema(CURVE_COLUMNS),
)
