"""``skillbank run``: what the daemon would do, now, in process, with the same definitions
and instance the UI uses.

It takes in what is new the way the sensors do (``pipelines.intake``): recordings become
partitions and per-recording runs, decisions in the annotation inbox become annotation
runs. Then it evaluates the assets' automation conditions (assets/automation.py), the ones
the daemon's automation sensor evaluates, and materialises what they ask for, round after
round, until they ask for nothing: one run per phase and contiguous range of partitions
(their single-run backfill policy loops over the range), not one per recording. What
changed since the last ``skillbank run`` (its cursor is kept in the instance) is what runs:
nothing new, nothing runs. It also makes the reports that do not exist yet
(``missing_reports``), and runs a launch of reports side by side, a process per report
(``side_by_side_config``); every other run is in process. While a run works it says how it
goes (pipelines.app.run_progress). Files still being written are waited for before
anything runs (``register``); SIGINT and SIGTERM stop it, within a run or between runs
(``SignalStop``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import time
import uuid
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import dagster as dg

from assets.partitions import RECORDINGS
from pipelines.app.run_progress import LAUNCH_TAG, RunProgress, last_step_seconds
from pipelines.intake import (
    RecordingIntake,
    decisions_taken_in,
    promotion_run_requests,
    recording_intake,
    take_in_decisions,
    unprocessed_recordings,
)
from pipelines.sensors import SETTLE_S
from skillbank.home import REPO_ROOT, Home
from skillbank.lake import REPORTS, ROCKET_VARIANTS, table_folder, table_path
from skillbank.progress import clock
from skillbank.recordings.registry import Registration, Registry
from skillbank.review.store import AnnotationFolders


def contiguous_ranges(ordered: Sequence[str], wanted: set[str]) -> list[tuple[str, str]]:
    """(first, last) of each run of consecutive ``ordered`` keys that are all ``wanted``."""
    ranges: list[tuple[str, str]] = []
    start: str | None = None
    prev = ""  # the last wanted key, once there is a start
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

    def __enter__(self) -> SignalStop:
        self._read, self._write = os.pipe()
        for fd in (self._read, self._write):
            os.set_blocking(fd, False)
        self._wakeup = signal.set_wakeup_fd(self._write)
        # a signal ignored on purpose (a shell's background job ignores SIGINT) stays ignored
        self._handlers = {
            s: signal.signal(s, self._note) for s in STOP_SIGNALS if signal.getsignal(s) is not signal.SIG_IGN
        }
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
        assert self._read is not None  # set by __enter__
        os.close(self._read)
        os.close(self._write)


# `make run` simulates just before `skillbank run`: files that changed in the last SETTLE_S
# (perhaps still being copied in, as the sensor sees them) are waited for, this long at most;
# one still changing then is left for the next run.
SETTLE_WAIT_MAX_S = 60.0


def register(
    instance: dg.DagsterInstance, home: Home, progress: bool = True, stop: SignalStop | None = None
) -> RecordingIntake:
    """Update the registry, once every file has settled (see SETTLE_WAIT_MAX_S), add the new
    keys to the instance, and say which per-recording runs to make (``recording_intake``,
    as the recordings sensor would, and for partitions a stopped run left unprocessed)."""
    stop = stop or SignalStop()
    registry = Registry(home, settle_s=SETTLE_S)
    deadline = time.monotonic() + SETTLE_WAIT_MAX_S
    seen, told = Registration(), set()
    while True:
        with stop.at_once():
            update = registry.update()
        seen.added += update.added
        seen.changed.update(update.changed)
        seen.quarantined.update(update.quarantined)
        seen.unsettled = update.unsettled
        if not update.unsettled or time.monotonic() >= deadline:
            break
        fresh = [rel for rel in update.unsettled if rel not in told]
        if progress and fresh:
            more = f" and {len(fresh) - 3} more" if len(fresh) > 3 else ""
            print(
                f"waiting for {', '.join(fresh[:3])}{more} to settle (changed in the last {SETTLE_S:g} s: "
                f"perhaps still being copied in)",
                flush=True,
            )
        told.update(fresh)
        time.sleep(1.0)
        stop.check()
    known = set(instance.get_dynamic_partitions(RECORDINGS))
    taken = recording_intake(seen, registry, known, unprocessed_recordings(instance))
    if taken.new_partitions:
        instance.add_dynamic_partitions(RECORDINGS, taken.new_partitions)
    return taken


def slow_variant_fits(home: Home) -> dict[str, float]:
    """Fit seconds of ROCKET and MULTIROCKET in reports/rocket_variants (a comparison the
    thesis made; the production model is MINIROCKET)."""
    from skillbank.io import read_table

    path = table_path(home.lake, ROCKET_VARIANTS)
    if not path.exists():
        return {}
    table = read_table(path)
    return {
        str(r.transform): round(float(r.fit_s), 1)
        for r in table.itertuples()
        if r.transform in ("rocket", "multirocket")
    }


QUIET = {"loggers": {"console": {"config": {"log_level": "WARNING"}}}}
SILENT = {"loggers": {"console": {"config": {"log_level": "CRITICAL"}}}}


def implicit_asset_job():
    """The job every launch runs, as the multiprocess executor rebuilds it in each step's own
    process: by where the code location's definitions are (the way `dagster job execute -m` does)."""
    from dagster._core.definitions.reconstruct import ReconstructableRepository

    from pipelines.definitions import defs

    repository = ReconstructableRepository.for_module("pipelines.definitions", "defs", str(REPO_ROOT))
    return repository.get_reconstructable_job(defs.resolve_implicit_global_asset_job_def().name)


# Reports are independent of each other, each a minute or more: a launch of reports runs
# them side by side, a process per step and as many at once as there are cores. Spawned,
# not forked from a server: a fork server keeps the environment it started with, so a
# process that runs homes one after the other (the tests) would write into an earlier one.
def side_by_side_config(steps: int) -> dict:
    workers = max(1, min(steps, os.cpu_count() or 1))
    return {"execution": {"config": {"multiprocess": {"max_concurrent": workers, "start_method": {"spawn": {}}}}}}


LAUNCHED_BY = {"skillbank/launched_by": "skillbank run"}
# where `skillbank run` keeps the automation's cursor between runs, in the instance (its
# own: the daemon's automation sensor keeps another)
CURSOR_KEY = "skillbank/run_automation_cursor"
MAX_ROUNDS = 20  # evaluations of the automation in one run; the graph is a few levels deep


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def cancel_abandoned_runs(instance: dg.DagsterInstance) -> list[str]:
    """Mark as canceled the runs of an earlier `skillbank run` whose process is gone (killed,
    machine rebooted): an in-process run has no run worker for the daemon's run monitoring
    to watch, so without this it would show as started for ever. Canceled, not failed: what
    they were making is made again (``can_be_made``). Returns their run ids."""
    abandoned = []
    running = [dg.DagsterRunStatus.STARTED, dg.DagsterRunStatus.STARTING, dg.DagsterRunStatus.NOT_STARTED]
    for run in instance.get_runs(filters=dg.RunsFilter(statuses=running, tags=LAUNCHED_BY)):
        pid = int(run.tags.get("skillbank/pid", "0"))
        if pid != os.getpid() and not (pid and _alive(pid)):
            instance.report_run_canceled(run, f"the `skillbank run` process (pid {pid}) ended before the run did")
            abandoned.append(run.run_id)
    return abandoned


@dataclass(frozen=True)
class Launch:
    """One run: assets, and the partitions (a contiguous range) or None."""

    assets: tuple[dg.AssetKey, ...]
    partitions: tuple[str, str] | None = None
    tags: tuple[tuple[str, str], ...] = ()

    def describe(self) -> str:
        names = ", ".join(k.to_user_string() for k in self.assets)
        where = f" for {self.partitions[0]} .. {self.partitions[1]}" if self.partitions else ""
        return f"{names}{where}"


def launches_of(requests: list[dg.RunRequest]) -> list[Launch]:
    """The sensors' run requests as launches."""
    out = []
    for r in requests:
        tags = dict(r.tags)
        start, end = (
            tags.pop("dagster/asset_partition_range_start", None),
            tags.pop("dagster/asset_partition_range_end", None),
        )
        partitions: tuple[str, str] | None = None
        if r.partition_key:
            partitions = (r.partition_key, r.partition_key)
        elif start:
            assert end is not None  # a range's two tags come together
            partitions = (start, end)
        assert r.asset_selection is not None  # the sensors name the assets of every request
        out.append(Launch(tuple(r.asset_selection), partitions, tuple(sorted(tags.items()))))
    return out


def automation_launches(requested: dict[dg.AssetKey, set[str] | None], graph, ordered: Sequence[str]) -> list[Launch]:
    """What one evaluation of the automation requested, as runs in an order that respects
    the graph: assets are grouped by their phase (how often partitioning changes on the way
    from a root: per-recording, then library-wide, then per-recording again), then by the
    partitions asked for, one run per contiguous range of them."""
    phase: dict[dg.AssetKey, int] = {}
    for key in graph.toposorted_asset_keys:
        partitioned = graph.get(key).partitions_def is not None
        phase[key] = max(
            (
                phase[p] + ((graph.get(p).partitions_def is not None) != partitioned)
                for p in graph.get(key).parent_keys
                if p in phase
            ),
            default=0,
        )
    groups: dict[tuple[int, frozenset | None], list[dg.AssetKey]] = {}
    for key in graph.toposorted_asset_keys:
        if key in requested:
            asked = requested[key]
            groups.setdefault((phase[key], None if asked is None else frozenset(asked)), []).append(key)
    out = []
    for (_, partitions), keys in sorted(groups.items(), key=lambda item: item[0][0]):
        if partitions is None:
            out.append(Launch(tuple(keys)))
        else:
            out += [Launch(tuple(keys), span) for span in contiguous_ranges(ordered, set(partitions))]
    return out


def missing_reports(defs, graph, instance: dg.DagsterInstance) -> list[dg.AssetKey]:
    """The reports that do not exist yet and whose inputs do (library-wide ones made,
    per-recording ones made for a recording at least: no execution report before a program
    was executed), with the other outputs of their multi-assets, in graph order (the daemon
    makes reports nightly; `skillbank run` makes a missing one now)."""

    def made(key):
        return instance.get_latest_materialization_event(key) is not None

    wanted = {k for k in graph.materializable_asset_keys if k.path[0] == REPORTS and not made(k)}
    for key in list(wanted):
        wanted |= set(defs.resolve_assets_def(key).keys)
    ready: list[dg.AssetKey] = []
    for k in graph.toposorted_asset_keys:
        if k in wanted and all(made(p) or p in ready for p in graph.get(k).parent_keys):
            ready.append(k)
    return ready


def _evaluate(defs, instance, cursor):
    dagster_log = logging.getLogger("dagster")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dg.BetaWarning)
        logging.getLogger("dagster.automation_condition_tester").setLevel(logging.WARNING)
        dagster_log.addFilter(_timestamp_fallback)
        try:
            return dg.evaluate_automation_conditions(defs=defs, instance=instance, cursor=cursor)
        finally:
            dagster_log.removeFilter(_timestamp_fallback)


def _timestamp_fallback(record: logging.LogRecord) -> bool:
    """False for Dagster's note that an asset has too many updated partitions to fetch each
    one's timestamp (it then uses the tick's, which is all this runner needs): printed for
    every per-recording asset on every round, it buried the progress lines."""
    return "per-partition timestamp fetching" not in str(record.msg)


def _requested(result, graph) -> dict[dg.AssetKey, set[str] | None]:
    out = {}
    for key in graph.materializable_asset_keys:
        if result.get_num_requested(key):
            out[key] = set(result.get_requested_partitions(key)) if graph.get(key).partitions_def else None
    return out


def _load_cursor(instance: dg.DagsterInstance):
    stored = instance.run_storage.get_cursor_values({CURSOR_KEY}).get(CURSOR_KEY)
    return dg.deserialize_value(stored) if stored else None


def _save_cursor(instance: dg.DagsterInstance, cursor) -> None:
    instance.run_storage.set_cursor_values({CURSOR_KEY: dg.serialize_value(cursor)})


def run_all(
    home: Home, progress: bool = True, instance: dg.DagsterInstance | None = None, stop: SignalStop | None = None
) -> dict:
    """Take in what is new and materialise what the automation asks for (see the module's
    docstring); the summary. With ``stop`` entered, a signal ends it with KeyboardInterrupt
    and no further run starts."""
    from pipelines.definitions import defs

    stop = stop or SignalStop()
    started = time.monotonic()
    instance = instance or dg.DagsterInstance.get()
    abandoned = cancel_abandoned_runs(instance)
    if abandoned and progress:
        print(f"{len(abandoned)} runs of an earlier `skillbank run` that was stopped are marked canceled", flush=True)
    tags = {**LAUNCHED_BY, "skillbank/pid": str(os.getpid())}
    job = defs.resolve_implicit_global_asset_job_def()
    graph = defs.resolve_asset_graph()
    cursor = _starting_cursor(defs, instance)
    runs: list[dict] = []

    def execute(launch: Launch) -> None:
        launch = _with_missing_reports(launch, defs, graph, instance)
        if progress:
            print(f"[run {len(runs) + 1}, {clock(time.monotonic() - started)}] {launch.describe()}", flush=True)
        runs.append(_execute(defs, job, launch, instance, tags, stop, progress))

    taken = register(instance, home, progress, stop)
    for launch in launches_of(taken.run_requests):
        execute(launch)
    folders = AnnotationFolders(home.annotations)
    decisions, refused = take_in_decisions(folders, home.lake, decisions_taken_in(instance))
    for name, reason in refused.items():
        print(f"decision {name} refused, moved to {folders.rejected}: {reason}", flush=True)
    for launch in launches_of(decisions + promotion_run_requests(instance, home.models, home.annotations)):
        execute(launch)
    cursor = _automation_rounds(defs, graph, instance, cursor, execute, stop)
    reports = missing_reports(defs, graph, instance)
    if reports:
        execute(Launch(tuple(reports)))
    stop.check()
    ok = all(r["success"] for r in runs)
    if ok:  # after a failure the next run evaluates from the last good cursor again: what failed is retried
        _save_cursor(instance, cursor)
    tables = _tables(home, graph)
    return {
        "seconds": round(time.monotonic() - started, 1),
        "slow_variant_fits_s": slow_variant_fits(home),
        "abandoned_runs_canceled": abandoned,
        "recordings": len(taken.registered),
        "new": len(taken.new_partitions),
        "quarantined": taken.update.quarantined,
        "unsettled": taken.update.unsettled,  # left for the next run
        "decisions_refused": refused,
        "runs": runs,
        "ok": ok,
        "lake": str(home.lake),
        "tables": tables,
    }


def _with_missing_reports(launch: Launch, defs, graph, instance: dg.DagsterInstance) -> Launch:
    """A launch of reports with the missing reports beside it, to run side by side; not one
    that reads a report of the launch: the automation makes it next, once, from what this
    launch made. Any other launch as it is."""
    if not all(k.path[0] == REPORTS for k in launch.assets):
        return launch
    missing = [
        k
        for k in missing_reports(defs, graph, instance)
        if k not in launch.assets and not set(graph.get(k).parent_keys) & set(launch.assets)
    ]
    return Launch(launch.assets + tuple(missing), launch.partitions, launch.tags)


def _starting_cursor(defs, instance: dg.DagsterInstance):
    """The automation cursor of the last `skillbank run`; on the first run on this instance,
    one evaluated now (and kept): what is there now is where changes count from."""
    cursor = _load_cursor(instance)
    if cursor is None:
        cursor = _evaluate(defs, instance, None).cursor
        _save_cursor(instance, cursor)
    return cursor


def _execute(
    defs, job, launch: Launch, instance: dg.DagsterInstance, tags: dict, stop: SignalStop, progress: bool
) -> dict:
    """Materialise one launch in process, its steps followed as they go (``RunProgress``)
    when ``progress``; what ran and whether it succeeded. A signal taken during the run
    cancels the run and raises KeyboardInterrupt."""
    stop.check()
    launch_id = str(uuid.uuid4())
    steps = list(dict.fromkeys(defs.resolve_assets_def(key).op.name for key in launch.assets))
    # a range of recordings took as long last time as its size then: the steps' own lines estimate it
    expected = {} if launch.partitions else last_step_seconds(instance, defs, launch.assets)
    follow = RunProgress(instance, launch_id, steps, expected) if progress else contextlib.nullcontext()
    run_tags = {**tags, **dict(launch.tags), LAUNCH_TAG: launch_id}
    if launch.partitions:
        run_tags.update(
            {
                "dagster/asset_partition_range_start": launch.partitions[0],
                "dagster/asset_partition_range_end": launch.partitions[1],
            }
        )
    side_by_side = launch.partitions is None and len(steps) > 1 and all(k.path[0] == REPORTS for k in launch.assets)
    with follow:
        if side_by_side:
            result = dg.execute_job(
                implicit_asset_job(),
                instance,
                # the steps' processes print nothing: a failure is one line (RunProgress), in full in the UI
                run_config={**SILENT, **side_by_side_config(len(steps))},
                tags=run_tags,
                asset_selection=list(launch.assets),
                raise_on_error=False,
            )
        else:
            result = job.execute_in_process(
                instance=instance,
                asset_selection=list(launch.assets),
                run_config=QUIET,
                tags=run_tags,
                raise_on_error=False,
                run_id=launch_id,
            )
    try:
        stop.check()  # a signal Dagster took during the run: no further run
    except KeyboardInterrupt:  # and the run stopped is canceled, not failed: made again next time
        run = instance.get_run_by_id(result.run_id)
        assert run is not None and stop.signum is not None  # the run just made; check raised on a signal
        instance.report_run_canceled(run, f"stopped by {signal.Signals(stop.signum).name}")
        raise
    refused = None if result.success else gate_refusal(instance, result.run_id)
    if refused and progress:
        print(f"  to use it anyway: skillbank review promote {refused['candidate']} --reviewer NAME", flush=True)
    return {
        "run_id": result.run_id,
        "assets": [k.to_user_string() for k in launch.assets],
        "range": list(launch.partitions) if launch.partitions else None,
        "success": result.success or refused is not None,  # a refused candidate is the gate working
        "not_made_current": refused or {},
    }


def gate_refusal(instance: dg.DagsterInstance, run_id: str) -> dict | None:
    """{candidate, reason} when the run failed only because the promotion gate refused a
    candidate (``current_models``' blocking check), else None."""
    failed = instance.get_records_for_run(run_id, of_type=dg.DagsterEventType.STEP_FAILURE).records
    if not failed or any(r.event_log_entry.step_key != "current_models" for r in failed):
        return None
    event = failed[0].event_log_entry.dagster_event
    error = event.step_failure_data.error if event and event.step_failure_data else None
    if error is None or error.cls_name != "DagsterAssetCheckFailedError":
        return None
    made = instance.get_records_for_run(run_id, of_type=dg.DagsterEventType.ASSET_MATERIALIZATION).records
    materialization = made[-1].event_log_entry.asset_materialization if made else None
    metadata = materialization.metadata if materialization else {}
    if "candidate" not in metadata:
        return None
    return {"candidate": str(metadata["candidate"].value), "reason": str(metadata["verdict"].value)}


def _automation_rounds(defs, graph, instance: dg.DagsterInstance, cursor, execute, stop: SignalStop):
    """Evaluate the automation conditions and ``execute`` what they ask for, round after
    round until they ask for nothing (at most MAX_ROUNDS); the cursor after the last round."""
    ordered = instance.get_dynamic_partitions(RECORDINGS)
    for _ in range(MAX_ROUNDS):
        stop.check()
        result = _evaluate(defs, instance, cursor)
        todo = automation_launches(_requested(result, graph), graph, ordered)
        for launch in todo:
            execute(launch)
        cursor = result.cursor
        if not todo:
            break
    return cursor


def _tables(home: Home, graph) -> dict[str, str]:
    """Where each asset's table is, for those that exist: a folder of partitions, or one file
    (models live in models/, not here)."""
    tables = {}
    for key in graph.materializable_asset_keys:
        name = key.to_user_string()
        if graph.get(key).partitions_def is not None:
            if table_folder(home.lake, name).exists():
                tables[name] = str(table_folder(home.lake, name)) + "/"
        elif table_path(home.lake, name).exists():  # models live in models/
            tables[name] = str(table_path(home.lake, name))
    return tables
