"""People's decisions as assets, per recording (see skillbank.review.decisions for the format).

annotation_decisions  the newest decision kept for a recording, one row per segment: what
                      the person decided. Materialised by the annotation sensor's runs only;
                      the skill library reads it (a segment declared new is a template).
confirmed_segments    the same beside the current proposal: lineage from the proposal and
                      the models to the decision, and a check that flags a recording for
                      review again when the proposal has changed since it was decided on.
task_programs         the confirmed sequence of skills of a recording, each step measured
                      from the demonstration.
program_executions    a task program (two skills or more) executed on the simulated FR3,
                      recorded into raw/executions/ and read back by the current models:
                      made with its task program (a multi-asset: a single skill's confirmation
                      makes no run of its own), executed again when the library changes.

The loop proposal -> decision -> library -> models -> proposal is no cycle in the graph:
the library depends on the decisions, which depend on no asset (they come from people).
"""

from collections.abc import Iterator

import dagster as dg
import pandas as pd

from assets.automation import after_library, where_decided
from assets.partitions import PerRecording, as_batch, batch_output, per_recording, problem_of
from assets.resources import SkillbankHome
from assets.schema import column_schema
from skillbank.columns import content_version
from skillbank.execution.programs import (
    EXECUTION_COLUMNS,
    execute_program,
    execution_path,
    execution_row,
    execution_table,
    is_task_program,
    made_from_hash,
    read_back,
    refused_row,
    write_execution,
)
from skillbank.home import Home
from skillbank.io import read_table, write_lake_bytes
from skillbank.lake import PROGRAM_EXECUTIONS, RAW_RECORDINGS, SKILL_LIBRARY, figure_path, table_path
from skillbank.learning.library import CHANNELS
from skillbank.plots import execution_figure, markdown_image
from skillbank.progress import Progress
from skillbank.review.programs import PROGRAM_COLUMNS, task_program
from skillbank.review.store import AnnotationFolders
from skillbank.review.tables import DECISION_COLUMNS, confirmed_table, decision_table


class Group(PerRecording):
    """The arguments of an annotation asset (``@dg.asset(**group)``)."""

    group_name: str
    kinds: set[str]


group = Group(group_name="annotations", kinds={"parquet"}, **per_recording)


@dg.asset(**group, metadata=column_schema(DECISION_COLUMNS))
def annotation_decisions(context: dg.AssetExecutionContext, home: SkillbankHome) -> dg.Output:
    """The newest decision kept under annotations/decisions/<recording>/ (the sensor checked
    it against the proposal it answers), one row per decided segment."""
    folders = AnnotationFolders(home.get().annotations)
    out = {}
    for key in context.partition_keys:
        latest = folders.latest(key)
        if latest is None:
            raise dg.Failure(f"{key}: no decision kept under {folders.decisions / key}")
        decision, resolved = latest
        out[key] = decision_table(decision, resolved)
        context.add_asset_metadata(
            {
                "reviewer": decision.reviewer,
                "proposal_id": decision.proposal_id,
                "decision_sha256": resolved["sha256"],
                "decided_at": decision.decided_at.isoformat(),
                "skills": dg.MetadataValue.json(list(out[key]["skill"])),
                "new_skills": dg.MetadataValue.json(sorted(set(out[key].loc[out[key]["template"], "skill"]))),
                "dagster/row_count": len(out[key]),
            },
            partition_key=key,
        )
    return dg.Output(batch_output(context, out))


@dg.asset(
    **group,
    metadata=column_schema(
        {
            **DECISION_COLUMNS,
            "predicted_now": "the skill the current proposal predicts there",
            "proposal_current": "the decision answers the current proposal",
            "review_again": "the proposal changed since the decision and now disagrees with it",
        }
    ),
    automation_condition=where_decided,
    check_specs=[
        dg.AssetCheckSpec(
            "decision_still_agrees",
            asset="confirmed_segments",
            description="a re-trained model's proposal agrees with the decision, or the proposal is unchanged",
        )
    ],
)
def confirmed_segments(context: dg.AssetExecutionContext, annotation_decisions, segment_proposals, segment_predictions):
    """The decided segments beside the current proposal of the recording."""
    decisions, proposals, predictions = (
        as_batch(context, v) for v in (annotation_decisions, segment_proposals, segment_predictions)
    )
    out = {
        key: confirmed_table(decisions[key], proposals[key].iloc[0].to_dict(), predictions[key])
        for key in context.partition_keys
    }
    again = sorted(key for key, table in out.items() if len(table) and table["review_again"].iloc[0])
    yield dg.Output(batch_output(context, out))
    yield dg.AssetCheckResult(
        check_name="decision_still_agrees",
        passed=not again,
        severity=dg.AssetCheckSeverity.WARN,
        metadata={"review_again": dg.MetadataValue.json(again)},
    )


@dg.multi_asset(
    outs={
        "task_programs": dg.AssetOut(
            group_name="annotations",
            kinds={"parquet"},
            metadata=column_schema(PROGRAM_COLUMNS),
            automation_condition=where_decided,
            description="each recording's confirmed skills in order, measured from the demonstration",
        ),
        "program_executions": dg.AssetOut(
            group_name="execution",
            kinds={"parquet", "mujoco"},
            metadata=column_schema(EXECUTION_COLUMNS),
            automation_condition=after_library,
            is_required=False,
            description="a task program executed on the simulated FR3, recorded and read back",
        ),
    },
    ins={"confirmed_segments": dg.AssetIn(), "preprocessed": dg.AssetIn()},
    deps=["skill_library", "current_models"],
    internal_asset_deps={
        "task_programs": {dg.AssetKey("confirmed_segments"), dg.AssetKey("preprocessed")},
        "program_executions": {
            dg.AssetKey("task_programs"),
            dg.AssetKey("preprocessed"),
            dg.AssetKey("skill_library"),
            dg.AssetKey("current_models"),
        },
    },
    can_subset=False,
    **per_recording,
)
def confirmed_programs(
    context: dg.AssetExecutionContext, home: SkillbankHome, confirmed_segments, preprocessed
) -> Iterator[dg.Output]:
    """Each recording's confirmed skills in order, with each step's start and end position
    (m, base frame), duration (s), size (m) and path length (m) from the demonstration; the
    task programs among them executed (``execute_confirmed``), with a figure of the executed
    path over the demonstrated one."""
    segments, tables = as_batch(context, confirmed_segments), as_batch(context, preprocessed)
    programs = {}
    for key in context.partition_keys:
        table = tables[key]
        programs[key] = task_program(segments[key], table["t"].to_numpy(), table[list(CHANNELS)].to_numpy())
        context.add_asset_metadata(
            {"program": dg.MetadataValue.json(list(programs[key]["skill"])), "dagster/row_count": len(programs[key])},
            asset_key="task_programs",
            partition_key=key,
        )
    yield dg.Output(batch_output(context, programs), output_name="task_programs")
    lake = home.get().lake
    # executions where there is a task program, or one to replace (the program became a single skill)
    if any(is_task_program(p) or table_path(lake, PROGRAM_EXECUTIONS, k).exists() for k, p in programs.items()):
        executions = execute_confirmed(context, home.get(), programs, tables)
        yield dg.Output(batch_output(context, executions), output_name="program_executions")


def execute_confirmed(
    context: dg.AssetExecutionContext, home: Home, programs: dict[str, pd.DataFrame], tables: dict[str, pd.DataFrame]
) -> dict[str, pd.DataFrame]:
    """Each task program planned, executed and recorded (``skillbank execute``'s steps), then
    read back by the current models; a refused program is a row saying why, with nothing
    written; a single skill's program an empty table. One program fails only itself."""
    from skillbank.execution.primitives import library_primitives
    from skillbank.learning.recognition import load_recognizer

    library = read_table(table_path(home.lake, SKILL_LIBRARY))
    primitives, library_version = library_primitives(library), content_version(library)
    recognizer = load_recognizer(home.models)
    catalogue = read_table(table_path(home.lake, RAW_RECORDINGS))
    sources = {row["recording_id"]: row for row in catalogue.to_dict("records")}
    beside = context.asset_key_for_output("program_executions").to_user_string()
    progress = Progress("program_executions", len(programs), context.log.info, unit="programs")
    out = {}
    for key, program in programs.items():
        metadata: dict = {"model_version": recognizer.version}
        rows = []
        made_from = made_from_hash(program, library_version, recognizer.version)
        previous = _previous_execution(home, key, made_from)
        if previous is not None:  # a refresh of the same program, library and models: the same row
            rows, metadata["reused"] = previous.to_dict("records"), True
            figure = figure_path(home.lake, beside, key)
            if figure.exists():
                metadata["plot"] = dg.MetadataValue.md(markdown_image(figure.read_bytes(), key))
        elif is_task_program(program):
            figure = figure_path(home.lake, beside, key)
            try:
                row, shown = _execute_and_record(
                    home, key, program, primitives, recognizer, sources.get(key, {}), tables[key], made_from, figure
                )
            except Exception as exc:  # this program only: refused (ProgramError names the step) or broken
                rows.append(refused_row(key, program, problem_of(exc), made_from))
                metadata["error"] = problem_of(exc)
                context.log.warning(f"{key}: not executed: {metadata['error']}")
            else:
                rows.append(row)
                metadata.update(shown)
        out[key] = execution_table(rows)
        context.add_asset_metadata(
            {**metadata, "dagster/row_count": len(rows)}, asset_key="program_executions", partition_key=key
        )
        progress.advance()
    return out


def _execute_and_record(
    home: Home, key, program, primitives, recognizer, source, demonstration: pd.DataFrame, made_from: str, figure
) -> tuple[dict, dict]:
    """One task program executed, recorded into raw/executions/, read back by ``recognizer``
    and drawn over its ``demonstration`` (its preprocessed table) into ``figure``: its row
    and the metadata the UI shows."""
    executed = execute_program(key, program, primitives)
    path = write_execution(execution_path(home.raw, key), executed, source)
    shown = str(path.relative_to(home.root)) if path.is_relative_to(home.root) else str(path)
    demonstrated = demonstration[list(CHANNELS)].to_numpy()
    row = execution_row(executed, shown, demonstrated, read_back(path, recognizer), recognizer.version, made_from)
    png = execution_figure(
        demonstrated,
        executed.plan.position,
        executed.execution.log.tcp_position,
        f"{key}: [{row['skills']}] executed, read back as [{row['read_back']}]",
    )
    written = write_lake_bytes(figure, png)
    metadata = {k: row[k] for k in ("skills", "read_back", "same_sequence", "tracking_rms_mm", "path_distance_mm")}
    return row, metadata | {
        "recording": row["recording"],
        "figure": dg.MetadataValue.path(str(written)),
        "plot": dg.MetadataValue.md(markdown_image(png, key)),
    }


def _previous_execution(home: Home, key: str, made_from: str) -> pd.DataFrame | None:
    """The recording's program_executions rows when they were made from the same program,
    library, models and settings (``made_from``) and what they recorded is still there."""
    table = table_path(home.lake, PROGRAM_EXECUTIONS, key)
    if not table.exists():
        return None
    rows = read_table(table)
    if rows.empty or "made_from" not in rows or rows["made_from"].iloc[0] != made_from:
        return None
    recording = str(rows["recording"].iloc[0])
    if recording and not (home.root / recording).exists():
        return None
    return rows
