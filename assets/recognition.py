"""Recognition: the Detach-ROCKET skill classifier and the LOF novelty detector, fitted on
the training set and kept by the model store (``SKILLBANK_HOME/models``), never pickled.
They are candidates: ``current_models`` makes them current only through the promotion gate
(skillbank.evaluation.gate), and what cuts and names recordings follows it."""

import time
from dataclasses import asdict
from typing import TYPE_CHECKING

import dagster as dg
import pandas as pd

from assets.automation import after_candidate, retrain_on_change
from assets.params import DomainConfig, config_class
from assets.partitions import FanIn, all_partitions
from assets.resources import SkillbankHome
from skillbank.evaluation.gate import GateConfig, evaluation_items, judge
from skillbank.io import atomic_write_bytes
from skillbank.learning.calibration import segmentation_calibration
from skillbank.learning.preprocess import PreprocessConfig
from skillbank.learning.recognition import (
    RecognitionConfig,
    Recognizer,
    fit_classifier,
    fit_novelty,
    load_classifier,
    model_version,
    panel,
    promote,
    save_classifier,
    save_novelty,
)
from skillbank.plots import markdown_image, sfd_figure
from skillbank.review.promotions import promotion_of, write_verdict
from skillbank.review.queue import calibration_line
from skillbank.review.store import AnnotationFolders
from skillbank.review.tables import decided_segments

if TYPE_CHECKING:  # made at run time by config_class: the type checker knows its base
    RecognitionParams = DomainConfig
else:
    RecognitionParams = config_class(
        RecognitionConfig, "RecognitionParams", "How the classifier and the novelty detector are fitted."
    )


def templates_preprocessing(context: dg.AssetExecutionContext, skill_library: pd.DataFrame) -> PreprocessConfig:
    """The preprocessing the library's templates were made with: the settings the
    preprocessed asset recorded for each template's recording (its run's config, which the
    Launchpad may change). A table made before they were recorded counts as made with the
    defaults; templates made with different settings are refused (no one model fits both)."""
    recordings = sorted(
        {str(t).split("#")[0] for t in skill_library["template_id"]}
    )  # "<recording>#<n>": a reviewed segment
    made: dict[PreprocessConfig, list[str]] = {}
    for recording in recordings:
        records = context.instance.fetch_materializations(
            dg.AssetRecordsFilter(asset_key=dg.AssetKey("preprocessed"), asset_partitions=[recording]), limit=1
        ).records
        recorded = records[0].asset_materialization.metadata.get("preprocess") if records else None
        made.setdefault(PreprocessConfig(**recorded.value) if recorded else PreprocessConfig(), []).append(recording)
    if len(made) > 1:
        which = "; ".join(f"{', '.join(r[:3])}{' ...' if len(r) > 3 else ''} with {c}" for c, r in made.items())
        raise dg.Failure(
            f"the library's templates were preprocessed with different settings ({which}): "
            "materialise preprocessed again for all of them with one config"
        )
    return next(iter(made), PreprocessConfig())


@dg.asset(group_name="recognition", kinds={"sklearn"}, automation_condition=retrain_on_change, pool="cpu_heavy")
def skill_classifier(
    context: dg.AssetExecutionContext,
    config: RecognitionParams,
    home: SkillbankHome,
    training_set: pd.DataFrame,
    skill_library: pd.DataFrame,
) -> dg.MaterializeResult:
    """Detach-ROCKET fitted on the training set, stored under models/ by the version of what
    it was fitted on, with how its inputs were made (the library's length and alignment, the
    templates' preprocessing): `classify`, `segment` and the pipeline make theirs the same way."""
    settings = config.to_domain()
    if settings.transform != "minirocket":
        raise dg.Failure(
            "only a MINIROCKET classifier can be stored (ROCKET and MULTIROCKET are compared in the reports)"
        )
    if len(training_set) == 0:
        raise dg.Failure("the training set is empty: the library has no templates yet")
    started = time.perf_counter()
    preprocessing = templates_preprocessing(context, skill_library)
    clf = fit_classifier(training_set, settings, skill_library)  # SFD validated on stressed held-out templates
    version = model_version(training_set, settings, preprocessing)
    library = {"length": int(skill_library["length"].iloc[0]), "alignment": str(skill_library["alignment"].iloc[0])}
    models = home.get().models
    save_classifier(models, version, clf, settings, library, preprocessing)
    png = sfd_figure(clf.sfd_.n_active, clf.sfd_.accuracy, clf.sfd_.selected)
    figure = atomic_write_bytes(models / "skill_classifier" / f"{version}_sfd.png", png)
    return dg.MaterializeResult(
        data_version=dg.DataVersion(version),
        metadata={
            "version": version,
            "models": dg.MetadataValue.path(str(models)),
            "skills": len(clf.classes_),
            "kept_features": clf.n_kept_,
            "features": int(clf.sfd_.n_active[0]),
            "detached_percent": round(float(100 * (1 - clf.n_kept_ / clf.sfd_.n_active[0])), 2),
            "validation_accuracy": float(clf.sfd_.accuracy[clf.sfd_.selected]),
            "validated_on": "held-out templates" if clf.held_out_templates_ else "augmentations of seen templates",
            "sfd_trade_off": clf.trade_off_,
            "full_alpha": clf.full_alpha_,
            "alpha": clf.alpha_,
            "fit_seconds": round(time.perf_counter() - started, 2),
            **{k: round(float(v), 3) for k, v in clf.timings_.items()},
            "sfd_curve": dg.MetadataValue.md(markdown_image(png, "SFD curve")),
            "sfd_figure": dg.MetadataValue.path(str(figure)),
            "library": dg.MetadataValue.json(library),
            "preprocess": dg.MetadataValue.json(asdict(preprocessing)),
            "params": dg.MetadataValue.json(asdict(settings)),
        },
    )


@dg.asset(
    deps=["skill_classifier"], group_name="recognition", kinds={"sklearn"}, automation_condition=retrain_on_change
)
def novelty_detector(
    context: dg.AssetExecutionContext,
    config: RecognitionParams,
    home: SkillbankHome,
    training_set: pd.DataFrame,
    skill_library: pd.DataFrame,
) -> dg.MaterializeResult:
    """Local Outlier Factor (novelty=True) on the current classifier's kept, standardised
    features of the training set, its threshold calibrated from the library; and the
    segmentation calibrated from the library's templates (skillbank.learning.calibration), stored
    with it: both become current with the classifier."""
    models = home.get().models
    settings = config.to_domain()
    preprocessing = templates_preprocessing(context, skill_library)
    clf, manifest = load_classifier(
        models, model_version(training_set, settings, preprocessing)
    )  # the classifier of this training set
    novelty = fit_novelty(clf, training_set, settings, skill_library)
    params = manifest["params"]
    recognizer = Recognizer(
        clf, novelty, int(params["length"]), params["alignment"], preprocessing, manifest["version"]
    )
    segmentation = segmentation_calibration(skill_library, recognizer).to_dict()
    save_novelty(models, manifest["version"], novelty, segmentation, current=False)  # a candidate: see current_models
    training_panel = panel(training_set)
    scores = novelty.score_demonstrations(training_panel, clf.kept_features(training_panel))
    calibrated = {
        "stored": True,
        "threshold": novelty.threshold_,
        "calibration": novelty.calibration_,
        "segmentation": segmentation,
    }
    return dg.MaterializeResult(
        data_version=dg.DataVersion(manifest["version"]),
        metadata={
            "version": manifest["version"],
            "calibrated": calibration_line(calibrated),  # as `skillbank review` and the review page say it
            "method": novelty.method,
            "n_neighbors": getattr(novelty, "n_neighbors_", 0),  # LOF's; 0 for the template distance
            "threshold": novelty.threshold_,
            "calibration": dg.MetadataValue.json(novelty.calibration_),
            "segmentation": dg.MetadataValue.json(segmentation),
            "training_score_median": float(pd.Series(scores).median()),
            "training_flagged_fraction": float((scores > novelty.threshold_).mean()),
        },
    )


if TYPE_CHECKING:  # made at run time by config_class: the type checker knows its base
    GateParams = DomainConfig
else:
    GateParams = config_class(GateConfig, "GateParams", "When a re-trained model may become current.")


@dg.asset(
    deps=["novelty_detector", "annotation_decisions"],  # decisions read from the store: most recordings have none
    ins={
        "evaluation_recordings": dg.AssetIn(),
        "preprocessed": dg.AssetIn(**FanIn(metadata={"allow_missing_partitions": True})),
    },
    group_name="recognition",
    kinds={"sklearn"},
    automation_condition=after_candidate,
    check_specs=[
        dg.AssetCheckSpec(
            "promotion_gate",
            asset="current_models",
            blocking=True,
            description="the candidate reads known skills no worse than the margin allows, and its new skills",
        )
    ],
)
def current_models(
    context: dg.AssetExecutionContext,
    config: GateParams,
    home: SkillbankHome,
    evaluation_recordings: pd.DataFrame,
    preprocessed,
    training_set: pd.DataFrame,
    skill_library: pd.DataFrame,
):
    """The models in use: the newest candidate (``novelty_detector``'s version) if it passes
    the promotion gate on the evaluation set that grows with the loop, else the models that
    were current. Its data version is the current models' version, so a refused candidate
    changes nothing downstream; the verdict is kept beside the models for `skillbank review`."""
    models = home.get().models
    latest = context.instance.get_latest_materialization_event(dg.AssetKey("novelty_detector"))
    if latest is None or latest.asset_materialization is None:
        raise dg.Failure("no novelty_detector materialised yet: no candidate to promote")
    candidate = str(latest.asset_materialization.metadata["version"].value)
    items = evaluation_items(evaluation_recordings, decided_segments(AnnotationFolders(home.get().annotations)))
    tables = all_partitions(context, "preprocessed", preprocessed)
    verdict, table = judge(models, candidate, items, tables, training_set, skill_library, config.to_domain())
    write_verdict(models, verdict.to_dict())
    anyway = None if verdict.passed else promotion_of(home.get().annotations, candidate)
    if verdict.passed or anyway:
        promote(models, candidate)
    else:
        context.log.warning(f"candidate {candidate} not made current: {verdict.reason}")
    current = candidate if verdict.passed or anyway else verdict.current
    figures = _gate_figures(candidate, verdict, anyway)
    yield dg.MaterializeResult(
        data_version=dg.DataVersion(str(current)),
        metadata={
            "version": str(current),
            **figures,
            "evaluation_set": dg.MetadataValue.md(
                table.groupby(["source", "known"]).size().reset_index(name="items").to_markdown(index=False)
            ),
            "dagster/row_count": len(table),
        },
        check_results=[
            dg.AssetCheckResult(check_name="promotion_gate", passed=bool(verdict.passed or anyway), metadata=figures)
        ],
    )


def _gate_figures(candidate: str, verdict, anyway) -> dict:
    """The verdict as the UI shows it, on the asset and on its check."""
    nan = float("nan")
    return {
        "candidate": candidate,
        "verdict": verdict.reason,
        "known_items": verdict.n_known,
        "known_accuracy_current": nan if verdict.known_current is None else verdict.known_current,
        "known_accuracy_candidate": nan if verdict.known_candidate is None else verdict.known_candidate,
        "margin": verdict.margin,
        "new_skills": dg.MetadataValue.json(verdict.new_skills),
        "promoted_anyway_by": f"{anyway.reviewer} ({anyway.decided_at.isoformat()}): {anyway.reason}" if anyway else "",
    }
