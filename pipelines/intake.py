"""Taking things in, one way for the daemon's sensors and for ``skillbank run``: recording
files become partitions and per-recording runs, decision files become annotation runs.
Each function returns what to do (``RunRequest``s); the sensors hand them to the daemon,
``skillbank run`` executes them in process."""

from __future__ import annotations

import hashlib
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field

import dagster as dg

from assets.annotations import annotation_decisions, confirmed_programs, confirmed_segments
from assets.ingest import trajectories
from assets.partitions import RECORDINGS
from assets.preprocess import preprocessed
from assets.raw import raw_recording
from skillbank.recordings.registry import Registration, Registry
from skillbank.review.store import AnnotationFolders, intake

BATCH = 200  # recordings per run: one run's start-up is paid per batch, not per file
PER_RECORDING = [raw_recording.key, trajectories.key, preprocessed.key]
# the task program and its execution are one multi-asset: a decision's run makes both
ANNOTATIONS = [annotation_decisions.key, confirmed_segments.key, *sorted(confirmed_programs.keys)]
CURRENT_MODELS = dg.AssetKey("current_models")
DECISION_TAG = "skillbank/decision"  # the decision file's sha256 (16 hex digits) on the run that took it in


def _digest(shas: list[str]) -> str:
    return hashlib.sha256("".join(shas).encode()).hexdigest()[:16]


def recording_run_requests(added: list[str], changed: dict[str, str], sha_of: dict[str, str]) -> list[dg.RunRequest]:
    """One run per batch of ``added`` keys (a contiguous range once added) and one per
    changed file. Run keys carry the files' hashes: a second look never runs a file twice."""
    requests = []
    for i in range(0, len(added), BATCH):
        batch = added[i : i + BATCH]
        key = f"rec:{batch[0]}..{batch[-1]}:{_digest([sha_of[k] for k in batch])}"
        if len(batch) == 1:
            requests.append(dg.RunRequest(partition_key=batch[0], run_key=key, asset_selection=PER_RECORDING))
        else:
            requests.append(
                dg.RunRequest(
                    run_key=key,
                    asset_selection=PER_RECORDING,
                    tags={
                        "dagster/asset_partition_range_start": batch[0],
                        "dagster/asset_partition_range_end": batch[-1],
                    },
                )
            )
    for key, sha in changed.items():
        requests.append(
            dg.RunRequest(partition_key=key, run_key=f"rec:{key}:{sha[:16]}", asset_selection=PER_RECORDING)
        )
    return requests


@dataclass
class RecordingIntake:
    """One look at the recording folders: the keys to add as partitions, the runs to make."""

    update: Registration  # what the registry saw: added, changed, quarantined, unsettled, waiting
    registered: dict[str, str]  # every registered key -> its file's sha256
    new_partitions: list[str] = field(default_factory=list)
    run_requests: list[dg.RunRequest] = field(default_factory=list)


def take_in_recordings(
    registry: Registry, known: set[str], max_bytes: float = float("inf"), unprocessed: AbstractSet[str] = frozenset()
) -> RecordingIntake:
    """Register new files (``registry.update``) and say what the instance needs
    (``recording_intake``)."""
    return recording_intake(registry.update(max_bytes=max_bytes), registry, known, unprocessed)


def recording_intake(
    update: Registration, registry: Registry, known: set[str], unprocessed: AbstractSet[str] = frozenset()
) -> RecordingIntake:
    """What the instance needs after ``update``: partitions for the keys it does not
    ``know`` (new files, and any a lost tick or a new instance missed) and per-recording
    runs for them, for changed files and for ``unprocessed`` keys (registered, their
    per-recording assets missing: a run that was stopped)."""
    registered = {e["key"]: e["sha256"] for e in registry.load().values()}
    new = update.added + sorted(k for k in registered if k not in known and k not in update.added)
    again = sorted(k for k in unprocessed if k in registered and k not in new and k not in update.changed)
    requests = recording_run_requests(new, update.changed, registered) + recording_run_requests(again, {}, registered)
    return RecordingIntake(update, registered, new, requests)


def decision_run_requests(kept: list, requested: set[str]) -> list[dg.RunRequest]:
    """One run per kept decision (decisions/<recording>/<sha16>.decision.json) not yet requested."""
    requests = []
    for path in kept:
        recording, sha = path.parent.name, path.name.split(".")[0]
        if sha not in requested:
            requests.append(
                dg.RunRequest(
                    partition_key=recording,
                    run_key=f"decision:{recording}:{sha}",
                    asset_selection=ANNOTATIONS,
                    tags={DECISION_TAG: sha},
                )
            )
    return requests


def take_in_decisions(
    folders: AnnotationFolders, lake, requested: set[str]
) -> tuple[list[dg.RunRequest], dict[str, str]]:
    """Check the decision files in the inbox against the current proposals and library
    (``skillbank.review.store.intake``: a refused one is moved to rejected/ with its reason);
    a run for each kept decision not ``requested`` yet, and the refused ones' reasons."""
    _, refused = intake(folders, lake)
    return decision_run_requests(folders.kept(), requested), refused


def unprocessed_recordings(instance: dg.DagsterInstance) -> set[str]:
    """Partitions whose per-recording assets were never all made (a run stopped midway)."""
    made = instance.get_materialized_partitions(PER_RECORDING[-1])
    return set(instance.get_dynamic_partitions(RECORDINGS)) - set(made)


def decisions_taken_in(instance: dg.DagsterInstance) -> set[str]:
    """The decisions (sha16) a successful run took in, whoever launched it."""
    runs = instance.get_runs(filters=dg.RunsFilter(statuses=[dg.DagsterRunStatus.SUCCESS]))
    return {r.tags[DECISION_TAG] for r in runs if DECISION_TAG in r.tags}


def waiting_promotion(instance: dg.DagsterInstance, models, annotations) -> str | None:
    """The newest candidate's version when a person promoted it anyway and it is not current
    yet (skillbank.review.promotions), else None: ``current_models`` makes it current."""
    from skillbank.learning.model_store import current_or_none
    from skillbank.review.promotions import promotion_of

    latest = instance.get_latest_materialization_event(dg.AssetKey("novelty_detector"))
    if latest is None or latest.asset_materialization is None:
        return None
    candidate = str(latest.asset_materialization.metadata["version"].value)
    current = current_or_none(models, "skill_classifier")
    return candidate if candidate != current and promotion_of(annotations, candidate) else None


def promotion_run_requests(instance: dg.DagsterInstance, models, annotations) -> list[dg.RunRequest]:
    """A run of ``current_models`` for a promotion waiting, keyed by its version (once)."""
    version = waiting_promotion(instance, models, annotations)
    return [dg.RunRequest(run_key=f"promotion-{version}", asset_selection=[CURRENT_MODELS])] if version else []
