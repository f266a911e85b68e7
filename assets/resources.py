"""The resource every stage uses to find its data: the skillbank home."""

from pathlib import Path

import dagster as dg

from skillbank.home import Home
from skillbank.recordings.registry import Registry


class SkillbankHome(dg.ConfigurableResource):
    """SKILLBANK_HOME (empty: the environment variable, or the repository's datasets/)."""

    root: str = ""

    def get(self) -> Home:
        return Home(Path(self.root).resolve()) if self.root else Home.from_env()

    def registry(self, settle_s: float = 0.0) -> Registry:
        return Registry(self.get(), settle_s)

    def recordings(self) -> dict[str, Path]:
        """Partition key -> file of every registered recording (read only)."""
        return self.registry().recordings()
