"""People's decisions as assets, per recording (see skillbank.review.decisions for the format).

annotation_decisions  the newest decision kept for a recording, one row per segment: what
                      the person decided. Materialised by the annotation sensor's runs only;
                      the skill library reads it (a segment declared new is a template).
confirmed_segments    the same beside the current proposal: lineage from the proposal and
                      the models to the decision, and a check that flags a recording for
                      review again when the proposal has changed since it was decided on.
task_programs         the confirmed sequence of skills of a recording, each step measured
                      from the demonstration.

The loop proposal -> decision -> library -> models -> proposal is no cycle in the graph:
the library depends on the decisions, which depend on no asset (they come from people).
"""

import dagster as dg

from assets.automation import where_decided
from assets.partitions import PerRecording, as_batch, batch_output, per_recording
from assets.resources import SkillbankHome
from assets.schema import column_schema
from skillbank.learning.library import CHANNELS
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


@dg.asset(**group, metadata=column_schema(PROGRAM_COLUMNS), automation_condition=where_decided)
def task_programs(context: dg.AssetExecutionContext, confirmed_segments, preprocessed):
    """Each recording's confirmed skills in order, with each step's start and end position
    (m, base frame), duration (s), size (m) and path length (m) from the demonstration."""
    segments, tables = as_batch(context, confirmed_segments), as_batch(context, preprocessed)
    out = {}
    for key in context.partition_keys:
        table = tables[key]
        out[key] = task_program(segments[key], table["t"].to_numpy(), table[list(CHANNELS)].to_numpy())
        context.add_asset_metadata(
            {"program": dg.MetadataValue.json(list(out[key]["skill"])), "dagster/row_count": len(out[key])},
            partition_key=key,
        )
    return dg.Output(batch_output(context, out))
