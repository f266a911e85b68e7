"""``skillbank run``: register the recordings on disk and materialise every asset, in
process, with the same definitions and instance the UI uses.

Per-recording assets run as one run per contiguous range of partitions (their
single-run backfill policy loops over the range), then the unpartitioned assets (library,
models, reports) in one more run, then the per-recording assets that need the models
(segment proposals) in ranges again: a few runs, not one per recording. Decisions waiting
in the annotation inbox are taken in first, as the annotation sensor would, and the
annotation assets run for the recordings that have decisions. The comparison of ROCKET
variants (minutes of fits the production model does not need) runs last and alone, so
everything else is ready sooner and its time is measured apart. Files still being written
are waited for before anything runs (``register``); SIGINT and SIGTERM stop it, within a run
or between runs (``SignalStop``).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time

import dagster as dg

from assets.annotations import annotation_decisions
from assets.partitions import recordings
from pipelines.sensors import ANNOTATIONS, SETTLE_S
from skillbank.home import Home
from skillbank.lake import ROCKET_VARIANTS, table_folder, table_path
from skillbank.recordings.registry import Registry
from skillbank.review.store import AnnotationFolders, intake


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


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class SignalStop:
    """SIGINT (Ctrl-C) and SIGTERM stop `skillbank run` alike: the run in progress is
    interrupted (Dagster marks it failed) and no further run starts; ``signum`` says which
    came. The handler only notes the signal, and ``check`` (before and after each run) raises
    KeyboardInterrupt: raised wherever the signal lands, it could break off a write to the
    instance's database. While a run executes, Dagster takes both signals over and only fails
    that run, so they are also read from the wakeup fd, where Python writes the number of
    every signal whichever handler takes it. A signal whose handler raises inside a
    garbage-collection callback is discarded by Python with a traceback on stderr and the run
    would go on, so such an interrupt is raised once more (``_interrupt_lost``). Not entered,
    it never stops."""

    signum: int | None = None
    _read: int | None = None
    _handlers: dict = {}
    _at_once = False

    def __enter__(self) -> "SignalStop":
        self._read, self._write = os.pipe()
        for fd in (self._read, self._write):
            os.set_blocking(fd, False)
        self._wakeup = signal.set_wakeup_fd(self._write)
        # a signal ignored on purpose (a shell's background job ignores SIGINT) stays ignored
        self._handlers = {s: signal.signal(s, self._note) for s in STOP_SIGNALS
                          if signal.getsignal(s) is not signal.SIG_IGN}
        self._unraisablehook, sys.unraisablehook = sys.unraisablehook, self._interrupt_lost
        return self

    def _interrupt_lost(self, unraisable) -> None:
        if not isinstance(unraisable.exc_value, (KeyboardInterrupt, dg.DagsterExecutionInterruptedError)):
            return self._unraisablehook(unraisable)
        self._read_wakeup()
        # sent again from a thread, a little later: a handler that ran inside this hook would
        # raise here, and Python would discard that too
        threading.Timer(0.05, os.kill, (os.getpid(), self.signum or signal.SIGINT)).start()

    def _note(self, signum, frame) -> None:
        self.signum = self.signum or signum
        if self._at_once:
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def at_once(self):
        """Within: a signal stops it where it lands (work on files only, each written whole)."""
        self.check()
        self._at_once = True
        try:
            yield
        finally:
            self._at_once = False

    def _read_wakeup(self) -> None:
        if self._read is not None:
            try:
                received = os.read(self._read, 1024)
            except BlockingIOError:
                received = b""
            for signum in received:
                if signum in self._handlers:
                    self.signum = self.signum or signum

    def check(self) -> None:
        """KeyboardInterrupt if a stop signal has come."""
        self._read_wakeup()
        if self.signum:
            raise KeyboardInterrupt

    def __exit__(self, *exc) -> None:
        for s, handler in self._handlers.items():
            signal.signal(s, handler)
        signal.set_wakeup_fd(self._wakeup)
        sys.unraisablehook = self._unraisablehook
        os.close(self._read)
        os.close(self._write)


# `make run` simulates just before `skillbank run`: files that changed in the last SETTLE_S
# (perhaps still being copied in, as the sensor sees them) are waited for, this long at most;
# one still changing then is left for the next run.
SETTLE_WAIT_MAX_S = 60.0


def register(instance: dg.DagsterInstance, home: Home, progress: bool = True,
             stop: SignalStop | None = None) -> tuple[dict, list[str], dict, list[str]]:
    """Update the registry, once every file has settled (see SETTLE_WAIT_MAX_S), and add its
    keys to the instance: (key -> file, new keys, quarantined, still unsettled)."""
    stop = stop or SignalStop()
    registry = Registry(home, settle_s=SETTLE_S)
    deadline = time.monotonic() + SETTLE_WAIT_MAX_S
    quarantined, told = {}, set()
    while True:
        with stop.at_once():
            update = registry.update()
        quarantined.update(update.quarantined)
        if not update.unsettled or time.monotonic() >= deadline:
            break
        fresh = [rel for rel in update.unsettled if rel not in told]
        if progress and fresh:
            more = f" and {len(fresh) - 3} more" if len(fresh) > 3 else ""
            print(f"waiting for {', '.join(fresh[:3])}{more} to settle (changed in the last {SETTLE_S:g} s: "
                  f"perhaps still being copied in)", flush=True)
        told.update(fresh)
        time.sleep(1.0)
        stop.check()
    found = registry.recordings()
    known = set(instance.get_dynamic_partitions(recordings.name))
    new = [k for k in found if k not in known]
    if new:
        instance.add_dynamic_partitions(recordings.name, new)
    return found, new, quarantined, update.unsettled


VARIANTS_REPORT = dg.AssetKey.from_user_string(ROCKET_VARIANTS)


def slow_variant_fits(home: Home) -> dict[str, float]:
    """Fit seconds of ROCKET and MULTIROCKET in reports/rocket_variants (a comparison the
    thesis made; the production model is MINIROCKET), timed apart from the rest of a run."""
    from skillbank.io import read_table

    path = table_path(home.lake, ROCKET_VARIANTS)
    if not path.exists():
        return {}
    table = read_table(path)
    return {str(r.transform): round(float(r.fit_s), 1) for r in table.itertuples() if r.transform in ("rocket", "multirocket")}


QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}
LAUNCHED_BY = {"skillbank/launched_by": "skillbank run"}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def fail_abandoned_runs(instance: dg.DagsterInstance) -> list[str]:
    """Mark as failed the runs of an earlier `skillbank run` whose process is gone (killed,
    machine rebooted): an in-process run has no run worker for the daemon's run monitoring
    to watch, so without this it would show as started for ever. Returns their run ids."""
    abandoned = []
    running = [dg.DagsterRunStatus.STARTED, dg.DagsterRunStatus.STARTING, dg.DagsterRunStatus.NOT_STARTED]
    for run in instance.get_runs(filters=dg.RunsFilter(statuses=running, tags=LAUNCHED_BY)):
        pid = int(run.tags.get("skillbank/pid", "0"))
        if pid != os.getpid() and not (pid and _alive(pid)):
            instance.report_run_failed(run, f"the `skillbank run` process (pid {pid}) ended before the run did")
            abandoned.append(run.run_id)
    return abandoned


def run_all(home: Home, progress: bool = True, instance: dg.DagsterInstance | None = None,
            stop: SignalStop | None = None) -> dict:
    """Register and materialise everything (see the module's docstring); the summary. With
    ``stop`` entered, a signal ends it with KeyboardInterrupt and no further run starts."""
    from pipelines.definitions import defs

    stop = stop or SignalStop()
    started = time.monotonic()
    instance = instance or dg.DagsterInstance.get()
    abandoned = fail_abandoned_runs(instance)
    if abandoned and progress:
        print(f"{len(abandoned)} runs of an earlier `skillbank run` that was stopped are marked failed", flush=True)
    tags = {**LAUNCHED_BY, "skillbank/pid": str(os.getpid())}
    found, new, quarantined, unsettled = register(instance, home, progress, stop)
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
            stop.check()
            if progress:
                print(f"materialising {len(selection)} per-recording assets for {first} .. {last}", flush=True)
            result = job.execute_in_process(
                instance=instance,
                asset_selection=selection,
                run_config=QUIET,
                tags={"dagster/asset_partition_range_start": first, "dagster/asset_partition_range_end": last, **tags},
                raise_on_error=False,
            )
            stop.check()  # a signal Dagster took during the run: no further run
            runs.append({"run_id": result.run_id, "range": [first, last], "success": result.success})

    per_recording(before_models, found)
    folders = AnnotationFolders(home.annotations)
    _, refused = intake(folders, home.lake)
    for name, reason in refused.items():
        print(f"decision {name} refused, moved to {folders.rejected}: {reason}", flush=True)
    decided = sorted({p.parent.name for p in folders.kept()} & set(found))
    per_recording([k for k in ANNOTATIONS if k == annotation_decisions.key], decided)
    def library_wide(selection, what):
        stop.check()
        if progress:
            print(f"materialising {len(selection)} library-wide {what}", flush=True)
        result = job.execute_in_process(instance=instance, asset_selection=selection, raise_on_error=False,
                                        run_config=QUIET, tags=tags)
        stop.check()
        runs.append({"run_id": result.run_id, "assets": [k.to_user_string() for k in selection], "success": result.success})

    last = [k for k in unpartitioned if k == VARIANTS_REPORT]
    if unpartitioned:
        library_wide([k for k in unpartitioned if k not in last], "assets")
    per_recording(after_models, found)
    per_recording([k for k in ANNOTATIONS if k != annotation_decisions.key], decided)
    before_variants = time.monotonic() - started
    if last:
        library_wide(last, "asset (the ROCKET variants report, last: it only compares)")
    tables = {k.to_user_string(): str(table_folder(home.lake, k.to_user_string())) + "/" for k in partitioned}
    for name in (k.to_user_string() for k in unpartitioned):
        if table_path(home.lake, name).exists():  # models live in models/
            tables[name] = str(table_path(home.lake, name))
    return {
        "seconds": round(time.monotonic() - started, 1),
        "seconds_before_variants_report": round(before_variants, 1),
        "slow_variant_fits_s": slow_variant_fits(home),
        "abandoned_runs_failed": abandoned,
        "recordings": len(found),
        "new": len(new),
        "quarantined": quarantined,
        "unsettled": unsettled,  # left for the next run
        "decisions_refused": refused,
        "runs": runs,
        "ok": all(r["success"] for r in runs),
        "lake": str(home.lake),
        "tables": tables,
    }
