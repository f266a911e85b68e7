"""Sensors: recording files become partitions, decision files become annotations, and runs
process them.

``recordings_sensor`` registers new files under SKILLBANK_HOME/raw and inbox (the
registry keeps each file's key, size, time and hash), quarantines files that cannot be
recordings, and requests one run per batch of new recordings and one per changed file. A
tick reads at most MAX_BYTES_PER_TICK of new files; the rest wait for the next tick.
Run keys carry the files' hashes, so a daemon restart or a second tick never runs a file
twice, and a re-written file runs again.

``annotations_sensor`` checks each decision file in SKILLBANK_HOME/annotations/inbox
against the current proposal and library (skillbank.review.store.intake): a refused one is
moved to rejected/ with its reason, a valid one is kept and its recording's annotation
assets run, with a run key from the file's hash. Kept decisions not yet requested (a tick
that stopped between keeping and requesting) are requested on the next tick.
"""

import hashlib
import json

import dagster as dg

from assets.annotations import annotation_decisions, confirmed_segments, task_programs
from assets.ingest import trajectories
from assets.partitions import recordings
from assets.preprocess import preprocessed
from assets.raw import raw_recording
from assets.resources import SkillbankHome

BATCH = 200  # recordings per run: one run's start-up is paid per batch, not per file
SETTLE_S = 5.0  # a file written to in the last seconds may still be being copied in
# A tick reads (checks and hashes) at most this much of new files, the rest wait for the next
# tick: thousands of recordings dropped at once must not make a tick run into Dagster's 60 s
# sensor timeout (a tick that times out fails, its partitions and runs are not requested).
# benchmarks/bench_load.py: ~1.1 s a GiB from the page cache, ~7 s a GiB from a 150 MB/s disk.
MAX_BYTES_PER_TICK = 2 * 1024**3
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
    update = registry.update(max_bytes=MAX_BYTES_PER_TICK)
    if update.waiting:
        context.log.info(f"{len(update.waiting)} files wait for the next tick (at most {MAX_BYTES_PER_TICK / 2**30:.0f} GiB read a tick)")
    for rel, reason in update.quarantined.items():
        context.log.warning(f"{rel}: {reason} (moved to {home.get().quarantine})")
    known = set(context.instance.get_dynamic_partitions(recordings.name))
    entries = {e["key"]: e["sha256"] for e in registry.load().values()}
    # keys the registry holds that the instance lacks (a new instance, a lost tick) are added too
    added = update.added + sorted(k for k in entries if k not in known and k not in update.added)
    if not added and not update.changed:
        waiting = f", {len(update.unsettled)} still being written" if update.unsettled else ""
        waiting += f", {len(update.waiting)} waiting for the next tick" if update.waiting else ""
        return dg.SkipReason(f"no new or changed recordings ({len(entries)} registered, {len(update.quarantined)} quarantined{waiting})")
    return dg.SensorResult(
        dynamic_partitions_requests=[recordings.build_add_request(added)] if added else [],
        run_requests=recording_run_requests(added, update.changed, entries),
    )


ANNOTATIONS = [annotation_decisions.key, confirmed_segments.key, task_programs.key]


def decision_run_requests(kept: list, requested: set[str]) -> list[dg.RunRequest]:
    """One run per kept decision (decisions/<recording>/<sha16>.decision.json) not yet requested."""
    requests = []
    for path in kept:
        recording, sha = path.parent.name, path.name.split(".")[0]
        if sha not in requested:
            requests.append(dg.RunRequest(partition_key=recording, run_key=f"decision:{recording}:{sha}",
                                          asset_selection=ANNOTATIONS, tags={"skillbank/decision": sha}))
    return requests


@dg.sensor(
    name="annotations_sensor",
    target=ANNOTATIONS,
    minimum_interval_seconds=15,
    default_status=dg.DefaultSensorStatus.RUNNING,
    description="Checks the decision files in SKILLBANK_HOME/annotations/inbox and turns each valid one into annotation assets.",
)
def annotations_sensor(context: dg.SensorEvaluationContext, home: SkillbankHome):
    from skillbank.review.store import AnnotationFolders, intake

    folders = AnnotationFolders(home.get().annotations)
    _, refused = intake(folders, home.get().lake)
    for name, reason in refused.items():
        context.log.warning(f"decision {name} refused, moved to {folders.rejected}: {reason}")
    requested = set(json.loads(context.cursor)) if context.cursor else set()
    requests = decision_run_requests(folders.kept(), requested)
    cursor = json.dumps(sorted(requested | {r.tags["skillbank/decision"] for r in requests}))
    if not requests:
        return dg.SensorResult(skip_reason=f"no new decisions ({len(refused)} refused this tick)", cursor=cursor)
    return dg.SensorResult(run_requests=requests, cursor=cursor)
