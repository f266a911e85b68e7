"""The resource every stage uses to find its data: the skillbank home."""

from __future__ import annotations

from pathlib import Path

import dagster as dg

from skillbank.home import Home
from skillbank.recordings.catalog import discover


class SkillbankHome(dg.ConfigurableResource):
    """SKILLBANK_HOME (empty: the environment variable, or the repository's datasets/)."""

    root: str = ""

    def get(self) -> Home:
        return Home(Path(self.root).resolve()) if self.root else Home.from_env()

    def recordings(self) -> dict[str, Path]:
        """Partition key -> file of every recording in raw/ and inbox/."""
        home = self.get()
        return discover(home.raw, home.inbox)
