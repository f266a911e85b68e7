"""``skillbank run``: register the recordings on disk and materialise every asset, in
process, with the same definitions and instance the UI uses.

Per-recording assets run as one run per contiguous range of partitions (their
single-run backfill policy loops over the range), then the unpartitioned assets (library,
models, reports) in one more run, then the per-recording assets that need the models
(segment proposals) in ranges again: a few runs, not one per recording. Decisions waiting
in the annotation inbox are taken in first, as the annotation sensor would, and the
annotation assets run for the recordings that have decisions.
"""

from __future__ import annotations

import dagster as dg

from assets.annotations import annotation_decisions
from assets.partitions import recordings
from pipelines.sensors import ANNOTATIONS
from skillbank.annotations import AnnotationFolders, intake
from skillbank.home import Home
from skillbank.recordings.registry import Registry


def contiguous_ranges(ordered: list[str], wanted: set[str]) -> list[tuple[str, str]]:
    """(first, last) of each run of consecutive ``ordered`` keys that are all ``wanted``."""
    ranges, start, prev = [], None, None
    for key in ordered:
        if key in wanted:
            start = key if start is None else start
            prev = key
        elif start is not None:
            ranges.append((start, prev))
            start = None
    if start is not None:
        ranges.append((start, prev))
    return ranges


def register(instance: dg.DagsterInstance, home: Home) -> tuple[dict, list[str], dict]:
    """Update the registry and add its keys to the instance: (key -> file, new keys, quarantined)."""
    registry = Registry(home)
    update = registry.update()
    found = registry.recordings()
    known = set(instance.get_dynamic_partitions(recordings.name))
    new = [k for k in found if k not in known]
    if new:
        instance.add_dynamic_partitions(recordings.name, new)
    return found, new, update.quarantined


QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}


def run_all(home: Home, progress: bool = True, instance: dg.DagsterInstance | None = None) -> dict:
    from pipelines.definitions import defs

    instance = instance or dg.DagsterInstance.get()
    found, new, quarantined = register(instance, home)
    job = defs.resolve_implicit_global_asset_job_def()
    graph = defs.resolve_asset_graph()
    partitioned = [k for k in graph.materializable_asset_keys if graph.get(k).partitions_def is not None]
    unpartitioned = [k for k in graph.materializable_asset_keys if graph.get(k).partitions_def is None]
    human = set(ANNOTATIONS)  # materialised for the recordings people decided on, not for all
    after_models = [k for k in partitioned if k not in human
                    and any(graph.get(a).partitions_def is None for a in graph.upstream_key_iterator(k))]
    before_models = [k for k in partitioned if k not in human and k not in after_models]

    runs = []
    ordered = instance.get_dynamic_partitions(recordings.name)

    def per_recording(selection, keys):
        for first, last in contiguous_ranges(ordered, set(keys)) if selection else []:
            if progress:
                print(f"materialising {len(selection)} per-recording assets for {first} .. {last}", flush=True)
            result = job.execute_in_process(
                instance=instance,
                asset_selection=selection,
                run_config=QUIET,
                tags={"dagster/asset_partition_range_start": first, "dagster/asset_partition_range_end": last,
                      "skillbank/launched_by": "skillbank run"},
                raise_on_error=False,
            )
            runs.append({"run_id": result.run_id, "range": [first, last], "success": result.success})

    per_recording(before_models, found)
    folders = AnnotationFolders(home.annotations)
    _, refused = intake(folders, home.lake)
    for name, reason in refused.items():
        print(f"decision {name} refused, moved to {folders.rejected}: {reason}", flush=True)
    decided = sorted({p.parent.name for p in folders.kept()} & set(found))
    per_recording([k for k in ANNOTATIONS if k == annotation_decisions.key], decided)
    if unpartitioned:
        if progress:
            print(f"materialising {len(unpartitioned)} library-wide assets", flush=True)
        result = job.execute_in_process(
            instance=instance, asset_selection=unpartitioned, raise_on_error=False, run_config=QUIET,
            tags={"skillbank/launched_by": "skillbank run"},
        )
        runs.append({"run_id": result.run_id, "assets": [k.to_user_string() for k in unpartitioned], "success": result.success})
    per_recording(after_models, found)
    per_recording([k for k in ANNOTATIONS if k != annotation_decisions.key], decided)
    tables = {k.to_user_string(): str(home.lake / k.to_user_string()) + "/" for k in partitioned}
    tables.update({k.to_user_string(): str(home.lake / f"{k.to_user_string()}.parquet") for k in unpartitioned
                   if (home.lake / f"{k.to_user_string()}.parquet").exists()})  # models live in models/
    return {
        "recordings": len(found),
        "new": len(new),
        "quarantined": quarantined,
        "decisions_refused": refused,
        "runs": runs,
        "ok": all(r["success"] for r in runs),
        "lake": str(home.lake),
        "tables": tables,
    }
