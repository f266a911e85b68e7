"""One dynamic partition per recording, and the helper that runs a stage over a batch.

Per-recording assets use a single-run backfill policy: a batch of recordings is one run
that loops over ``context.partition_keys`` (a run per recording costs seconds of process
start-up, too much for hundreds of recordings).
"""

from __future__ import annotations

from typing import Callable, TypeVar

import dagster as dg

# Partitions live in the instance under this name: renaming it orphans them.
recordings = dg.DynamicPartitionsDefinition(name="recordings")

per_recording = dict(partitions_def=recordings, backfill_policy=dg.BackfillPolicy.single_run())

T = TypeVar("T")


def for_each_recording(context: dg.AssetExecutionContext, fn: Callable[[str], T]) -> T | dict[str, T]:
    """``fn(key)`` for every partition of the run: one value, or {key: value} for a batch,
    as the IO manager expects."""
    keys = context.partition_keys
    results = {key: fn(key) for key in keys}
    return results if len(keys) > 1 else results[keys[0]]
