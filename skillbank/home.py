"""SKILLBANK_HOME: the one data root. Everything the pipeline reads or writes lives under it,
except the lake when SKILLBANK_LAKE puts it elsewhere (another folder, or object storage
such as ``s3://bucket/lake``; the rest of the home stays on a POSIX filesystem).

Default: the repository's ``datasets/``. Two homes never share a file, so tests and
benchmarks point it at a temporary folder.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from skillbank.lake import REPORTS, table_folder

if TYPE_CHECKING:
    from upath import UPath

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_HOME = REPO_ROOT / "datasets"
BUNDLED_PLANS = DEFAULT_HOME / "plans"
DEFAULT_PLAN = "thesis"


@dataclass(frozen=True)
class Home:
    root: Path
    lake_uri: str = ""  # empty: lake/ inside the home

    @classmethod
    def from_env(cls) -> Home:
        return cls(
            Path(os.environ.get("SKILLBANK_HOME") or DEFAULT_HOME).expanduser().resolve(),
            os.environ.get("SKILLBANK_LAKE", ""),
        )

    @property
    def plans(self) -> Path:
        return self.root / "plans"

    @property
    def raw(self) -> Path:
        """Recordings: simulated sessions and copied bags (``raw/<plan>/<id>.mcap``)."""
        return self.root / "raw"

    @property
    def inbox(self) -> Path:
        """Where a lab drops new recordings."""
        return self.root / "inbox"

    @property
    def quarantine(self) -> Path:
        """Inputs that could not be used, each with a ``.reason.json`` beside it."""
        return self.root / "quarantine"

    @property
    def annotations(self) -> Path:
        return self.root / "annotations"

    @property
    def lake(self) -> UPath:
        """Parquet tables, one folder per asset, and their figures: a local folder (a UPath that
        is also a pathlib.Path) or an object-store path. Write into it with
        skillbank.io.write_lake_bytes, read its tables with skillbank.io.read_table."""
        from upath import UPath  # here, not at import: fsspec costs 0.1 s, and most commands need no lake

        if not self.lake_uri:
            return UPath(self.root / "lake")
        lake = UPath(self.lake_uri)
        if lake.protocol == "":
            return UPath(Path(lake.path).expanduser().resolve())
        # other processes (run pods, the sensors) write the lake while the review page reads
        # it: never answer from a cached listing, which fsspec would keep for ever
        return UPath(self.lake_uri, use_listings_cache=False)

    @property
    def reports(self) -> UPath:
        return table_folder(self.lake, REPORTS)

    @property
    def models(self) -> Path:
        return self.root / "models"

    @property
    def dagster_home(self) -> Path:
        """The Dagster instance (runs, event log, schedules) that belongs to this home."""
        return self.root / "dagster"

    def relative(self, path: str | Path) -> str:
        """``path`` as the catalogue and the metadata show it: relative to the home when it is
        inside it, so a home copied or mounted elsewhere still finds its files."""
        path = Path(path)
        try:
            return path.relative_to(self.root).as_posix()
        except ValueError:
            return str(path)

    def find_plan(self, plan: str | Path) -> Path:
        """A plan by path, or by name in this home's plans/ or the bundled ones."""
        p = Path(plan)
        if p.suffix in (".yaml", ".yml") or p.is_file():
            return p
        for folder in (self.plans, BUNDLED_PLANS):
            candidate = folder / f"{plan}.yaml"
            if candidate.exists():
                return candidate
        return self.plans / f"{plan}.yaml"  # load_plan names it in its error
