"""Per recording: where skillbank proposes to cut it, and what it calls each segment, for a
person to confirm or correct. Both come from the current models and the segmentation
settings learnt for them from people's cuts, so they wait for them and follow every
re-training and every change of the settings."""

import hashlib
import json
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import dagster as dg
from pydantic import Field

from assets.automation import after_decision, after_settings, can_be_made
from assets.params import DomainConfig, config_class
from assets.partitions import FanIn, all_partitions, as_batch, batch_output, per_recording, problem_of
from assets.resources import SkillbankHome
from assets.schema import column_schema
from skillbank.errors import SkillbankError
from skillbank.io import write_lake_bytes
from skillbank.lake import figure_path
from skillbank.learning.library import CHANNELS
from skillbank.plots import markdown_image, segmentation_figure
from skillbank.progress import Progress
from skillbank.review.links import review_page_url
from skillbank.review.store import AnnotationFolders
from skillbank.review.tables import decided_segments
from skillbank.segmentation.change_points import SegmentConfig
from skillbank.segmentation.proposals import PREDICTION_COLUMNS, PROPOSAL_COLUMNS, no_proposal, proposal_tables

# after the models exist: a proposal without a classifier to name its segments is no proposal;
# again when the settings change (new current models, not when the gate kept them; a person's
# cuts that teach other settings) or the recording's tables
after_models = (after_settings | can_be_made) & ~dg.AutomationCondition.any_deps_missing()


@dg.asset(
    deps=["current_models", "annotation_decisions"],  # decisions read from the store: most recordings have none
    ins={"preprocessed": dg.AssetIn(**FanIn(metadata={"allow_missing_partitions": True}))},
    group_name="segmentation",
    kinds={"json"},
    automation_condition=after_decision,
)
def segmentation_settings(context: dg.AssetExecutionContext, home: SkillbankHome, preprocessed):
    """The current models' segmentation settings, re-chosen from the cuts people confirmed or
    moved on task demonstrations (skillbank.learning.confirmed_cuts), kept beside the models
    (models/segmentation_settings/<version>.json, which load_recognizer reads). An asset of
    its own, not a step of the model fit: a confirmed cut re-calibrates and, if the settings
    change, re-proposes, without re-training any model (a confirmation that adds no
    template changes no model). Its data version is the models' version and the settings."""
    from skillbank.learning.confirmed_cuts import decided_recordings, learn_from_cuts, usable_confirmations
    from skillbank.learning.recognition import (
        library_calibration,
        load_recognizer,
        remembering,
        save_learnt_segmentation,
    )

    models = home.get().models
    recognizer = load_recognizer(models)
    library = library_calibration(models, recognizer.version)
    if library is None:  # a model from before calibration: the proposals use SegmentConfig's settings
        return dg.MaterializeResult(data_version=dg.DataVersion(recognizer.version), metadata={"learnt": False})
    decisions = decided_segments(AnnotationFolders(home.get().annotations))
    tables = all_partitions(context, "preprocessed", preprocessed)
    usable, problems = usable_confirmations(decided_recordings(decisions, tables))
    for recording_id, problem in problems.items():
        context.log.warning(f"cuts of {recording_id} not learnt from: {problem}")
    learnt = learn_from_cuts(library, usable, remembering(recognizer).cuts)
    save_learnt_segmentation(models, recognizer.version, learnt)
    settings = json.dumps(asdict(learnt.config()), sort_keys=True, default=str)
    version = hashlib.sha256(f"{recognizer.version}\n{settings}".encode()).hexdigest()[:16]
    return dg.MaterializeResult(
        data_version=dg.DataVersion(version),
        metadata={
            "model_version": recognizer.version,
            "learnt": bool(learnt.learnt_from and learnt.learnt_from["adopted"]),
            "segmentation": dg.MetadataValue.json(learnt.to_dict()),
            "not_learnt_from": dg.MetadataValue.json(problems),
        },
    )


if TYPE_CHECKING:  # made at run time by config_class: the type checker knows its base
    SegmentParams = DomainConfig
else:
    SegmentParams = config_class(
        SegmentConfig,
        "SegmentParams",
        "How recordings are cut: the model's calibrated settings, or these.",
        calibrated=(
            bool,
            Field(
                True,
                description="the model's own segmentation, calibrated from its library "
                "(skillbank.learning.calibration); false: the settings below",
            ),
        ),
    )


@dg.multi_asset(
    outs={
        "segment_proposals": dg.AssetOut(
            kinds={"parquet"},
            automation_condition=after_models,
            metadata=column_schema(PROPOSAL_COLUMNS),
            description="one row per recording: the proposed change points, how they were found",
        ),
        "segment_predictions": dg.AssetOut(
            kinds={"parquet"},
            automation_condition=after_models,
            metadata=column_schema(PREDICTION_COLUMNS),
            description="one row per proposed segment: skill, scores, novelty",
        ),
    },
    ins={"preprocessed": dg.AssetIn()},
    deps=["current_models", "segmentation_settings"],
    group_name="segmentation",
    can_subset=False,
    **per_recording,
)
def segmentation(context: dg.AssetExecutionContext, config: SegmentParams, home: SkillbankHome, preprocessed):
    """Each recording cut into skills (PELT on the standardised TCP path, neighbours the
    classifier names alike merged) and every segment recognised, with a figure of the path
    over time beside the Parquet."""
    from skillbank.learning.recognition import load_recognizer

    recognizer = load_recognizer(home.get().models)
    settings = recognizer.segmentation if config.calibrated and recognizer.segmentation else config.to_domain()
    # each figure beside its recording's predictions table
    lake, beside = home.get().lake, context.asset_key_for_output("segment_predictions").to_user_string()
    proposals, predictions = {}, {}
    batch = as_batch(context, preprocessed)
    progress = Progress("segmentation", len(batch), context.log.info, unit="recordings")
    for key, table in batch.items():
        # the partition's review page (SKILLBANK_REVIEW_URL), with or without a proposal: it says which
        metadata: dict[str, Any] = {
            "model_version": recognizer.version,
            "review_page": dg.MetadataValue.url(review_page_url(key)),
        }
        try:
            if len(table) < 2:
                raise SkillbankError("no preprocessed data (see the preprocessed asset's error)")
            t, xyz = table["t"].to_numpy(), table[list(CHANNELS)].to_numpy()
            found = recognizer.segment_preprocessed(t, xyz, settings)
            proposals[key], predictions[key] = proposal_tables(key, t, found, settings, recognizer.version)
            png = segmentation_figure(t, xyz, found.change_points_s, found.segments, key)
            path = write_lake_bytes(figure_path(lake, beside, key), png)
            metadata.update(
                proposal_id=proposals[key]["proposal_id"].iloc[0],
                change_points_s=dg.MetadataValue.json(list(found.change_points_s)),
                skills=dg.MetadataValue.json([s.classification.skill for s in found.segments]),
                flagged_new=sum(s.classification.novel for s in found.segments),
                merged=found.merged,
                figure=dg.MetadataValue.path(str(path)),
                plot=dg.MetadataValue.md(markdown_image(png, key)),
            )
        except Exception as exc:  # this recording only: the batch goes on
            proposals[key], predictions[key] = no_proposal(key, problem_of(exc))
            metadata["error"] = problem_of(exc)
            context.log.warning(f"{key}: no proposal: {metadata['error']}")
        context.add_asset_metadata(metadata, asset_key="segment_proposals", partition_key=key)
        context.add_asset_metadata(
            {"dagster/row_count": len(predictions[key])}, asset_key="segment_predictions", partition_key=key
        )
        progress.advance()
    yield dg.Output(batch_output(context, proposals), output_name="segment_proposals")
    yield dg.Output(batch_output(context, predictions), output_name="segment_predictions")
