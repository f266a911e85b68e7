"""The lake's layout: where each table lies, written down once. The IO manager
(pipelines.io_managers) writes it; the review, the decision checks, the command line and
the benchmarks read it through these functions, so a renamed asset fails
tests/test_lake_layout.py instead of silently breaking review and decision intake.

A table is named by its asset key as Dagster writes it (``reports/headline`` for
AssetKey(["reports", "headline"])), and lies at::

    <lake>/<name>/<recording>.parquet   a table per recording (a partitioned asset)
    <lake>/<name>.parquet               one table (an unpartitioned asset)
    <lake>/<name>/<recording>.png       a figure beside a per-recording table
    <lake>/<name>.png                   a figure beside an unpartitioned table

Per recording: raw_recording, trajectories, preprocessed, segment_proposals,
segment_predictions (and the annotation assets). One table: raw_recordings, skill_library,
training_set and the reports (``reports/<report>``). The models are not in the lake
(``models/``).

``lake`` is a pathlib.Path or a upath.UPath (object storage): paths are built with ``/``
only, so the same code serves both.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    from upath import UPath

Lake = TypeVar("Lake", Path, "UPath")  # what comes in goes out

# tables per recording
RAW_RECORDING = "raw_recording"
TRAJECTORIES = "trajectories"
PREPROCESSED = "preprocessed"
SEGMENT_PROPOSALS = "segment_proposals"
SEGMENT_PREDICTIONS = "segment_predictions"
TASK_PROGRAMS = "task_programs"  # an annotation asset: a recording's confirmed program
PROGRAM_EXECUTIONS = "program_executions"  # its execution on the simulated FR3
PER_RECORDING = frozenset(
    {
        RAW_RECORDING,
        TRAJECTORIES,
        PREPROCESSED,
        SEGMENT_PROPOSALS,
        SEGMENT_PREDICTIONS,
        TASK_PROGRAMS,
        PROGRAM_EXECUTIONS,
    }
)

# one table each
RAW_RECORDINGS = "raw_recordings"
SKILL_LIBRARY = "skill_library"
TRAINING_SET = "training_set"

# the reports: one table each, in one folder (the key prefix of their assets)
REPORTS = "reports"
HEADLINE = f"{REPORTS}/headline"
SEGMENTATION_ACCURACY = f"{REPORTS}/segmentation_accuracy"
SEGMENT_CLASSIFICATION = f"{REPORTS}/segment_classification"
FOREIGN_LIBRARY = f"{REPORTS}/foreign_library"
ROCKET_VARIANTS = f"{REPORTS}/rocket_variants"
EXECUTION_QUALITY = f"{REPORTS}/execution_quality"
# written by a benchmark (benchmarks/bench_learning_curve.py), not by an asset: Dagster sees it as external
LOOP_LEARNING_CURVE = f"{REPORTS}/loop_learning_curve"


def table_folder(lake: Lake, name: str) -> Lake:
    """The folder of a per-recording table (every recording's file), or a folder of tables (REPORTS)."""
    return lake / name


def table_path(lake: Lake, name: str, key: str | None = None) -> Lake:
    """The file of table ``name``: of recording ``key`` when given, else the one table."""
    return _file(lake, name, key, ".parquet")


def figure_path(lake: Lake, name: str, key: str | None = None) -> Lake:
    """The figure beside ``table_path(lake, name, key)``."""
    return _file(lake, name, key, ".png")


def recording_tables(lake: Lake, name: str) -> list[Lake]:
    """Every recording's file of a per-recording table, sorted (the recording is the stem)."""
    return sorted(table_folder(lake, name).glob("*.parquet"))


def _file(lake: Lake, name: str, key: str | None, suffix: str) -> Lake:
    # the suffix is appended, never swapped (with_suffix would cut a recording id at its last dot)
    return lake / name / f"{key}{suffix}" if key is not None else lake / f"{name}{suffix}"
