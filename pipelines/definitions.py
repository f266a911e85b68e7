"""The code location: every asset, sensor and resource of skillbank, in one Definitions."""

import dagster as dg

from assets import annotations, ingest, library, preprocess, raw, recognition, reports, segmentation
from assets.resources import SkillbankHome
from pipelines.interrupts import redeliver_lost_interrupts
from pipelines.io_managers import LakeIOManager
from pipelines.loggers import console
from pipelines.sensors import annotations_sensor, recordings_sensor

redeliver_lost_interrupts()  # every process that loads the code location: the step processes too

automation_sensor = dg.AutomationConditionSensorDefinition(
    "automation_sensor",
    target=dg.AssetSelection.all(),
    default_status=dg.DefaultSensorStatus.RUNNING,
    minimum_interval_seconds=30,
)

weekly_full_retrain = dg.ScheduleDefinition(
    name="weekly_full_retrain",
    cron_schedule="0 3 * * 0",
    target=dg.AssetSelection.assets(
        "skill_library", "training_set", "skill_classifier", "novelty_detector", "current_models"
    ),
    default_status=dg.DefaultScheduleStatus.STOPPED,
    description="Sundays 03:00 UTC: rebuild the library and re-train the models whether or not anything changed "
    "(switch it on where the on-change and nightly automation is not enough).",
)

defs = dg.Definitions(
    assets=[
        *dg.load_assets_from_modules(
            [raw, ingest, preprocess, library, recognition, segmentation, annotations, reports]
        ),
        reports.loop_learning_curve,  # an AssetSpec: load_assets_from_modules takes only assets definitions
    ],
    sensors=[recordings_sensor, annotations_sensor, automation_sensor],
    schedules=[weekly_full_retrain],
    resources={"io_manager": LakeIOManager(), "home": SkillbankHome()},
    loggers={"console": console},  # Dagster's, less the gate's refusal printed as a crash
)
