"""The Dagster instance of a skillbank home: DAGSTER_HOME lives inside SKILLBANK_HOME,
persistent (not the temporary folder ``dagster dev`` deletes on exit), seeded with the
project's ``deploy/dagster.yaml``."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from skillbank.home import REPO_ROOT, Home

DAGSTER_YAML = REPO_ROOT / "deploy" / "dagster.yaml"


def prepare_dagster_home(home: Home) -> Path:
    """Create the instance folder if needed and point DAGSTER_HOME at it."""
    # always the home's own instance: an inherited DAGSTER_HOME would let two homes share runs
    dagster_home = home.dagster_home.resolve()
    dagster_home.mkdir(parents=True, exist_ok=True)
    target = dagster_home / "dagster.yaml"
    if not target.exists():
        shutil.copyfile(DAGSTER_YAML, target)
    os.environ["DAGSTER_HOME"] = str(dagster_home)
    return dagster_home
