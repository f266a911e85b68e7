"""Links between a recording's Dagster partition and its review page, both ways.

SKILLBANK_REVIEW_URL   where the review page answers (`skillbank review serve`, `skillbank ui`),
                       default http://127.0.0.1:8080: the segment_proposals partition's
                       materialisation links to the page of its recording.
SKILLBANK_DAGSTER_URL  where the Dagster UI answers (`skillbank ui`, `dagster dev`), default
                       http://127.0.0.1:3000: the recording page links back to the partition.

Each is read when a link is made, so a page or a run started with another value uses it.
A recording id is URL-encoded in every link (ids hold ".", "-", "_", and names a lab chose).
"""

from __future__ import annotations

import os
from urllib.parse import quote

from skillbank.lake import SEGMENT_PROPOSALS

REVIEW_URL_VARIABLE, DEFAULT_REVIEW_URL = "SKILLBANK_REVIEW_URL", "http://127.0.0.1:8080"
DAGSTER_URL_VARIABLE, DEFAULT_DAGSTER_URL = "SKILLBANK_DAGSTER_URL", "http://127.0.0.1:3000"


def _base(variable: str, default: str) -> str:
    return (os.environ.get(variable, "").strip() or default).rstrip("/")


def review_page_url(recording_id: str) -> str:
    """The review page of one recording."""
    return f"{_base(REVIEW_URL_VARIABLE, DEFAULT_REVIEW_URL)}/recording/{quote(recording_id, safe='')}"


def dagster_partition_url(recording_id: str, asset: str = SEGMENT_PROPOSALS) -> str:
    """The Dagster UI's page of one partition of ``asset`` (its Partitions tab, the partition chosen)."""
    base = _base(DAGSTER_URL_VARIABLE, DEFAULT_DAGSTER_URL)
    return f"{base}/assets/{quote(asset, safe='')}?view=partitions&partition={quote(recording_id, safe='')}"
