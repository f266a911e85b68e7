"""The code location: every asset, sensor and resource of skillbank, in one Definitions."""

from __future__ import annotations

import dagster as dg

from assets import ingest, library, preprocess, raw, recognition, reports
from assets.resources import SkillbankHome
from pipelines.io_managers import LakeIOManager
from pipelines.sensors import recordings_sensor

automation_sensor = dg.AutomationConditionSensorDefinition(
    "automation_sensor",
    target=dg.AssetSelection.all(),
    default_status=dg.DefaultSensorStatus.RUNNING,
    minimum_interval_seconds=30,
)

defs = dg.Definitions(
    assets=dg.load_assets_from_modules([raw, ingest, preprocess, library, recognition, reports]),
    sensors=[recordings_sensor, automation_sensor],
    resources={"io_manager": LakeIOManager(), "home": SkillbankHome()},
)
