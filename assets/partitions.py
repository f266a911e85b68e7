"""One dynamic partition per recording, and the helper that runs a stage over a batch.

Per-recording assets use a single-run backfill policy: a batch of recordings is one run
that loops over ``context.partition_keys`` (a run per recording costs seconds of process
start-up, too much for hundreds of recordings).
"""

from collections.abc import Callable
from typing import Any, TypedDict

import dagster as dg

# Partitions live in the instance under this name: renaming it orphans them.
RECORDINGS = "recordings"
recordings = dg.DynamicPartitionsDefinition(name=RECORDINGS)


class PerRecording(TypedDict):
    """The arguments of a per-recording asset (``@dg.asset(**per_recording)``)."""

    partitions_def: dg.DynamicPartitionsDefinition
    backfill_policy: dg.BackfillPolicy


class FanIn(TypedDict):
    """The arguments of a fan-in input (``dg.AssetIn(**fan_in)``): every partition of a
    per-recording asset, however many are there."""

    metadata: dict[str, bool]


per_recording = PerRecording(partitions_def=recordings, backfill_policy=dg.BackfillPolicy.single_run())


def for_each_recording(
    context: dg.AssetExecutionContext, fn: Callable[[str], tuple[Any, dict]], failed: Callable[[str, str], Any]
) -> tuple[Any, dict[str, str]]:
    """``fn(key) -> (value, metadata)`` for every partition of the run; each partition's
    metadata goes to its own materialisation; how far it got is logged every few seconds. A
    recording fails only itself: when ``fn`` raises, whatever the error, its value is
    ``failed(key, problem)``, the problem is logged and kept in its metadata as ``error``,
    and the batch goes on. Returns (one value, or
    {key: value} for a batch as the IO manager expects; {key: problem} of the failed ones)."""
    from skillbank.progress import Progress

    values, errors = {}, {}
    progress = Progress(context.op_def.name, len(context.partition_keys), context.log.info, unit="recordings")
    for key in context.partition_keys:
        try:
            values[key], metadata = fn(key)
        except Exception as exc:  # bad input of one recording (or a bug it alone meets): never the batch's failure
            errors[key] = problem_of(exc)
            values[key], metadata = failed(key, errors[key]), {"error": errors[key]}
            context.log.warning(f"{key}: {errors[key]}")
        context.add_asset_metadata(metadata, partition_key=key)
        progress.advance()
    return batch_output(context, values), errors


def problem_of(exc: Exception) -> str:
    """One line saying what went wrong: our own errors say it themselves, others by type."""
    from skillbank.errors import SkillbankError

    text = str(exc).splitlines()[0] if str(exc) else ""
    return text if isinstance(exc, SkillbankError) else f"{type(exc).__name__}: {text}".rstrip(": ")


def all_partitions(context: dg.AssetExecutionContext, input_name: str, value) -> dict:
    """A fan-in input (every partition of an upstream asset) as {key: value}: the IO manager
    hands over None when there is no partition and the bare value when there is one."""
    if value is None:
        return {}
    if isinstance(value, dict):
        return value
    return {context.asset_partition_keys_for_input(input_name)[0]: value}


def as_batch(context: dg.AssetExecutionContext, value) -> dict:
    """The {key: value} form of an input or output, whatever the size of the run."""
    keys = context.partition_keys
    return value if len(keys) > 1 else {keys[0]: value}


def batch_output(context: dg.AssetExecutionContext, values: dict):
    """What an output hands the IO manager: {key: value} for a batch, the bare value for one."""
    keys = context.partition_keys
    return values if len(keys) > 1 else values[keys[0]]
