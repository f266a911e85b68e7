"""The skill library (labelled templates) and its augmented training set."""

from typing import TYPE_CHECKING, Any

import dagster as dg
import pandas as pd

from assets.automation import library_rebuild, retrain_on_change
from assets.params import DomainConfig, config_class
from assets.partitions import FanIn, all_partitions
from assets.resources import SkillbankHome
from assets.schema import column_schema, content_output
from skillbank.io import write_lake_bytes
from skillbank.lake import figure_path
from skillbank.learning.augment import TRAINING_COLUMNS, AugmentConfig, training_table
from skillbank.learning.library import CHANNELS, LIBRARY_COLUMNS, LibraryConfig, build_library, refused_templates
from skillbank.plots import augmentation_figure, finite_series, markdown_image
from skillbank.review.store import AnnotationFolders
from skillbank.review.tables import decided_segments

fan_in = FanIn(metadata={"allow_missing_partitions": True})


# the pipeline's preprocessed tables hold x, y, z: other channels come through skillbank import
if TYPE_CHECKING:  # made at run time by config_class: the type checker knows its base
    LibraryParams = DomainConfig
else:
    LibraryParams = config_class(
        LibraryConfig,
        "LibraryParams",
        "How the library turns templates into series: a property of this library.",
        exclude=["channels"],
    )
if TYPE_CHECKING:  # made at run time by config_class: the type checker knows its base
    AugmentParams = DomainConfig
else:
    AugmentParams = config_class(
        AugmentConfig, "AugmentParams", "How each template is augmented into the training set."
    )


def _source(row) -> str:
    if row["plan"]:
        return f"simulated:{row['plan']}/{row['demonstrator']}"
    return f"imported:{row['file_name']}"


@dg.asset(
    ins={"raw_recordings": dg.AssetIn(), "preprocessed": dg.AssetIn(**fan_in)},
    deps=["annotation_decisions"],  # read from the decision store: most recordings have none
    group_name="library",
    kinds={"parquet"},
    metadata=column_schema(LIBRARY_COLUMNS),
    automation_condition=library_rebuild,
    check_specs=[
        dg.AssetCheckSpec(
            "templates_finite", asset="skill_library", blocking=True, description="no NaN in any template"
        ),
        dg.AssetCheckSpec(
            "has_templates", asset="skill_library", blocking=True, description="at least one skill with a template"
        ),
    ],
)
def skill_library(
    context: dg.AssetExecutionContext,
    config: LibraryParams,
    home: SkillbankHome,
    raw_recordings: pd.DataFrame,
    preprocessed,
):
    """One row per template: its skill, source and version, and its series resampled to the
    library's length (list columns x, y, z). Templates are the recordings of role library
    (not of a held-out plan) and every segment a person declared a new skill (source
    review:<reviewer>)."""
    catalogue = raw_recordings
    chosen = catalogue[
        (catalogue["role"] == "library")
        & (catalogue["kind"] == "skill")
        & (catalogue["label"] != "")
        & (catalogue["split"] != "heldout")
    ]  # held-out recordings are only ever tested on
    templates = [{**row, "source": _source(row)} for row in chosen.to_dict("records")]
    for decided in decided_segments(AnnotationFolders(home.get().annotations)):
        templates += [
            {
                "recording_id": s.recording_id,
                "template_id": f"{s.recording_id}#{s.segment}",
                "label": s.skill,
                "source": f"review:{s.reviewer}",
                "sha256": s.decision_sha256,
                "start_s": s.start_s,
                "end_s": s.end_s,
            }
            for s in decided[decided["template"]].itertuples()
        ]
    tables = all_partitions(context, "preprocessed", preprocessed)
    refused = refused_templates(templates, tables)
    for template_id, problem in refused.items():
        context.log.warning(f"template {template_id} refused: {problem}")
    library = build_library(templates, tables, config.to_domain())
    counts = library.groupby("skill").size().to_dict() if len(library) else {}
    yield content_output(
        library,
        {
            "dagster/row_count": len(library),
            "skills": len(counts),
            "templates_per_skill": dg.MetadataValue.json(counts),
            "length": int(library["length"].iloc[0]) if len(library) else 0,
            "alignment": config.alignment,
            "refused_templates": dg.MetadataValue.json(refused),
            "templates": dg.MetadataValue.md(library.drop(columns=list(CHANNELS)).to_markdown(index=False))
            if len(library)
            else "",
        },
    )
    yield dg.AssetCheckResult(check_name="templates_finite", passed=bool(len(library) == 0 or finite_series(library)))
    yield dg.AssetCheckResult(check_name="has_templates", passed=len(library) > 0, metadata={"skills": len(counts)})


@dg.asset(
    group_name="library",
    kinds={"parquet"},
    metadata=column_schema(TRAINING_COLUMNS),
    automation_condition=retrain_on_change,
    check_specs=[
        dg.AssetCheckSpec(
            "series_finite", asset="training_set", blocking=True, description="no NaN in any augmented series"
        ),
        dg.AssetCheckSpec(
            "count_per_template",
            asset="training_set",
            blocking=True,
            description="per_template samples of every template",
        ),
    ],
)
def training_set(
    context: dg.AssetExecutionContext, config: AugmentParams, home: SkillbankHome, skill_library: pd.DataFrame
):
    """Every template augmented (smooth drift, random time warp), ``per_template`` each, with
    the parameters of each sample so it can be regenerated."""
    settings = config.to_domain()
    table = training_table(skill_library, settings)
    metadata: dict[str, Any] = {"dagster/row_count": len(table), "templates": len(skill_library)}
    if len(table):
        png = augmentation_figure(skill_library, table)
        figure = write_lake_bytes(figure_path(home.get().lake, context.asset_key.to_user_string()), png)
        metadata.update(
            figure=dg.MetadataValue.path(str(figure)),
            augmentations=dg.MetadataValue.md(markdown_image(png, "templates and augmentations")),
        )
    yield content_output(table, metadata)
    per_template = table.groupby("template_id").size() if len(table) else pd.Series(dtype=int)
    yield dg.AssetCheckResult(check_name="series_finite", passed=bool(len(table) == 0 or finite_series(table)))
    yield dg.AssetCheckResult(
        check_name="count_per_template",
        passed=bool(len(per_template) == len(skill_library) and (per_template == settings.per_template).all()),
        metadata={"expected": settings.per_template, "templates": len(per_template)},
    )
