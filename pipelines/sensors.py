"""Sensors: recording files become partitions, and runs process them.

``recordings_sensor`` registers new files under SKILLBANK_HOME/raw and inbox (the
registry keeps each file's key, size, time and hash), quarantines files that cannot be
recordings, and requests one run per batch of new recordings and one per changed file.
Run keys carry the files' hashes, so a daemon restart or a second tick never runs a file
twice, and a re-written file runs again.
"""

import hashlib

import dagster as dg

from assets.ingest import trajectories
from assets.partitions import recordings
from assets.preprocess import preprocessed
from assets.raw import raw_recording
from assets.resources import SkillbankHome

BATCH = 200  # recordings per run: one run's start-up is paid per batch, not per file
SETTLE_S = 5.0  # a file written to in the last seconds may still be being copied in
PER_RECORDING = [raw_recording.key, trajectories.key, preprocessed.key]


def _digest(shas: list[str]) -> str:
    return hashlib.sha256("".join(shas).encode()).hexdigest()[:16]


def recording_run_requests(added: list[str], changed: dict[str, str], sha_of: dict[str, str]) -> list[dg.RunRequest]:
    """One run per batch of newly added keys (a contiguous range once added) and one per
    changed file."""
    requests = []
    for i in range(0, len(added), BATCH):
        batch = added[i : i + BATCH]
        key = f"rec:{batch[0]}..{batch[-1]}:{_digest([sha_of[k] for k in batch])}"
        if len(batch) == 1:
            requests.append(dg.RunRequest(partition_key=batch[0], run_key=key, asset_selection=PER_RECORDING))
        else:
            requests.append(dg.RunRequest(
                run_key=key, asset_selection=PER_RECORDING,
                tags={"dagster/asset_partition_range_start": batch[0], "dagster/asset_partition_range_end": batch[-1]},
            ))
    for key, sha in changed.items():
        requests.append(dg.RunRequest(partition_key=key, run_key=f"rec:{key}:{sha[:16]}", asset_selection=PER_RECORDING))
    return requests


@dg.sensor(
    name="recordings_sensor",
    target=PER_RECORDING,
    minimum_interval_seconds=30,
    default_status=dg.DefaultSensorStatus.RUNNING,
    description="Registers new recordings under SKILLBANK_HOME/raw and inbox as partitions and processes them.",
)
def recordings_sensor(context: dg.SensorEvaluationContext, home: SkillbankHome):
    registry = home.registry(settle_s=SETTLE_S)
    update = registry.update()
    for rel, reason in update.quarantined.items():
        context.log.warning(f"{rel}: {reason} (moved to {home.get().quarantine})")
    known = set(context.instance.get_dynamic_partitions(recordings.name))
    entries = {e["key"]: e["sha256"] for e in registry.load().values()}
    # keys the registry holds that the instance lacks (a new instance, a lost tick) are added too
    added = update.added + sorted(k for k in entries if k not in known and k not in update.added)
    if not added and not update.changed:
        waiting = f", {len(update.unsettled)} still being written" if update.unsettled else ""
        return dg.SkipReason(f"no new or changed recordings ({len(entries)} registered, {len(update.quarantined)} quarantined{waiting})")
    return dg.SensorResult(
        dynamic_partitions_requests=[recordings.build_add_request(added)] if added else [],
        run_requests=recording_run_requests(added, update.changed, entries),
    )
