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
that stopped between keeping and requesting) are requested on the next tick. A person's
promotion of a model the gate refused (`skillbank review promote`) runs ``current_models``.
"""

import json

import dagster as dg

from assets.partitions import RECORDINGS, recordings
from assets.resources import SkillbankHome
from pipelines.intake import (
    ANNOTATIONS,
    CURRENT_MODELS,
    DECISION_TAG,
    PER_RECORDING,
    promotion_run_requests,
    take_in_decisions,
    take_in_recordings,
)

SETTLE_S = 5.0  # a file written to in the last seconds may still be being copied in
# A tick reads (checks and hashes) at most this much of new files, the rest wait for the next
# tick: thousands of recordings dropped at once must not make a tick run into Dagster's 60 s
# sensor timeout (a tick that times out fails, its partitions and runs are not requested).
# benchmarks/bench_load.py measures how long a GiB takes.
MAX_BYTES_PER_TICK = 2 * 1024**3


@dg.sensor(
    name="recordings_sensor",
    target=PER_RECORDING,
    minimum_interval_seconds=30,
    default_status=dg.DefaultSensorStatus.RUNNING,
    description="Registers new recordings under SKILLBANK_HOME/raw and inbox as partitions and processes them.",
)
def recordings_sensor(context: dg.SensorEvaluationContext, home: SkillbankHome):
    known = set(context.instance.get_dynamic_partitions(RECORDINGS))
    taken = take_in_recordings(home.registry(settle_s=SETTLE_S), known, max_bytes=MAX_BYTES_PER_TICK)
    update = taken.update
    if update.waiting:
        context.log.info(
            f"{len(update.waiting)} files wait for the next tick "
            f"(at most {MAX_BYTES_PER_TICK / 2**30:.0f} GiB read a tick)"
        )
    for rel, reason in update.quarantined.items():
        context.log.warning(f"{rel}: {reason} (moved to {home.get().quarantine})")
    if not taken.run_requests:
        waiting = f", {len(update.unsettled)} still being written" if update.unsettled else ""
        waiting += f", {len(update.waiting)} waiting for the next tick" if update.waiting else ""
        return dg.SkipReason(
            f"no new or changed recordings ({len(taken.registered)} registered, "
            f"{len(update.quarantined)} quarantined{waiting})"
        )
    return dg.SensorResult(
        dynamic_partitions_requests=[recordings.build_add_request(taken.new_partitions)]
        if taken.new_partitions
        else [],
        run_requests=taken.run_requests,
    )


@dg.sensor(
    name="annotations_sensor",
    target=[*ANNOTATIONS, CURRENT_MODELS],
    minimum_interval_seconds=15,
    default_status=dg.DefaultSensorStatus.RUNNING,
    description=(
        "Checks the decision files in SKILLBANK_HOME/annotations/inbox and turns each valid one into annotation assets."
    ),
)
def annotations_sensor(context: dg.SensorEvaluationContext, home: SkillbankHome):
    from skillbank.review.store import AnnotationFolders

    folders = AnnotationFolders(home.get().annotations)
    requested = set(json.loads(context.cursor)) if context.cursor else set()
    requests, refused = take_in_decisions(folders, home.get().lake, requested)
    for name, reason in refused.items():
        context.log.warning(f"decision {name} refused, moved to {folders.rejected}: {reason}")
    cursor = json.dumps(sorted(requested | {r.tags[DECISION_TAG] for r in requests}))
    requests += promotion_run_requests(context.instance, home.get().models, home.get().annotations)
    if not requests:
        return dg.SensorResult(skip_reason=f"no new decisions ({len(refused)} refused this tick)", cursor=cursor)
    return dg.SensorResult(run_requests=requests, cursor=cursor)
