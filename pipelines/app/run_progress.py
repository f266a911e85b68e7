"""What `skillbank run` shows while a run works: which step runs now, how many of how many,
elapsed and about how long is left; the assets' own progress lines (``skillbank.progress``,
logged to the Dagster run, so the UI's run log shows them too) as they come.

The run's events are read from the instance while the run executes (a thread polls its
event log), the way the UI follows a run. In a terminal the state is one line redrawn in
place under the lines that stay; in a log or CI only lines, each said once, and a "still
running" line when a step has been quiet for a while.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from typing import TextIO

import dagster as dg

from skillbank.progress import clock

POLL_S = 0.5
LAUNCH_TAG = "skillbank/launch"  # which launch a run is: a run made by execute_job is found by it
QUIET_S = 30.0  # in a log: a "still running" line after this long without one
STEP_EVENTS = {
    dg.DagsterEventType.STEP_START,
    dg.DagsterEventType.STEP_SUCCESS,
    dg.DagsterEventType.STEP_FAILURE,
}


def last_step_seconds(instance: dg.DagsterInstance, defs, keys) -> dict[str, float]:
    """How long each step (op) of these assets took the last time it materialised them:
    {op name: seconds}; steps never run are left out."""
    seconds: dict[str, float] = {}
    for key in keys:
        op = defs.resolve_assets_def(key).op.name
        if op in seconds:
            continue
        event = instance.get_latest_materialization_event(key)
        if event is None:
            continue
        for stats in instance.get_run_step_stats(event.run_id, step_keys=[op]):
            if stats.start_time and stats.end_time:
                seconds[op] = stats.end_time - stats.start_time
    return seconds


class RunProgress:
    """Follows one run (``with RunProgress(...)`` around its execution) and says how it goes.

    ``launch``: the run's id, or the value of its ``skillbank/launch`` tag (a run made by
    ``execute_job`` gets its id there); ``steps``: the op names the run will execute, in
    order; ``expected``: {op: seconds it took last time}, for the estimate."""

    def __init__(
        self,
        instance: dg.DagsterInstance,
        launch: str,
        steps: list[str],
        expected: dict[str, float],
        out: TextIO | None = None,
        tty: bool | None = None,
        now: Callable[[], float] = time.monotonic,
    ):
        self.instance, self.launch, self.steps, self.expected = instance, launch, steps, expected
        self.run_id: str | None = None
        self.out = out or sys.stdout
        self.tty = self.out.isatty() if tty is None else tty
        self.now = now
        self.started = now()
        self.running: dict[str, float] = {}  # step -> when it started (steps may run side by side)
        self.done: list[str] = []
        self._cursor: str | None = None
        self._said = self.started
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._follow, name="skillbank-run-progress", daemon=True)

    def __enter__(self) -> RunProgress:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._poll()  # what came after the last look
        if self.tty:
            self.out.write("\r\033[K")
            self.out.flush()

    def _follow(self) -> None:
        while not self._stop.wait(POLL_S):
            try:
                self._poll()
            except Exception:  # the display must never break the run; the next look tries again
                continue
            self._heartbeat()

    def _find_run(self) -> str | None:
        if self.instance.get_run_by_id(self.launch) is not None:
            return self.launch
        runs = self.instance.get_runs(filters=dg.RunsFilter(tags={LAUNCH_TAG: self.launch}), limit=1)
        return runs[0].run_id if runs else None

    def _poll(self) -> None:
        self.run_id = self.run_id or self._find_run()
        if self.run_id is None:  # not made yet
            return
        while True:
            page = self.instance.get_records_for_run(self.run_id, cursor=self._cursor, limit=200)
            for record in page.records:
                self._on(record.event_log_entry)
            self._cursor = page.cursor
            if not page.has_more:
                return

    def _on(self, entry) -> None:
        event = entry.dagster_event
        if event is None:  # an asset's own log line (its progress, a recording it could not use)
            if entry.level >= 20 and entry.user_message:
                self.say(f"    {entry.user_message}")
            return
        if event.event_type not in STEP_EVENTS:
            return
        step = event.step_key or ""
        if event.event_type == dg.DagsterEventType.STEP_START:
            self.running[step] = self.now()
            started = len(self.done) + len(self.running)
            self.say(f"  step {started}/{len(self.steps)}: {step}{self._estimate(step)}")
        else:
            self.done.append(step)
            took = clock(self.now() - self.running.pop(step, self.started))
            if event.event_type == dg.DagsterEventType.STEP_SUCCESS:
                self.say(f"  {step} done in {took}")
            else:  # what went wrong in one line; the whole trace is in the run's log in the UI
                error = event.step_failure_data.error if event.step_failure_data else None
                if error is not None and error.cls_name == "DagsterAssetCheckFailedError":
                    checks = " ".join(error.message.strip().splitlines()[1:])  # "<asset>: <check>,<check>"
                    self.say(f"  {step} stopped by its blocking check after {took} ({checks}; the reason above)")
                    return
                why = (error.message.strip().splitlines() or [""])[0] if error else ""
                self.say(f"  {step} FAILED after {took}: {why}".rstrip(": "))

    def _estimate(self, step: str) -> str:
        return f" (took {clock(self.expected[step])} last time)" if step in self.expected else ""

    def left(self) -> float | None:
        """Seconds left by the last run's step times, where every step left has one."""
        todo = [s for s in self.steps if s not in self.done]
        if not all(s in self.expected for s in todo):
            return None
        # steps side by side: as long as the longest share of what is left, at most the sum
        ran = sum(min(self.now() - at, self.expected[s]) for s, at in self.running.items())
        return max(0.0, (sum(self.expected[s] for s in todo) - ran) / max(1, len(self.running)))

    def timing(self) -> str:
        """``0:31 elapsed, about 4:45 left`` (the estimate where there is one)."""
        left = self.left()
        tail = f", about {clock(left)} left" if left is not None else ""
        return f"{clock(self.now() - self.started)} elapsed{tail}"

    def status(self) -> str:
        doing = f" {', '.join(self.running)}," if self.running else ""
        return f"  [{len(self.done)}/{len(self.steps)} steps]{doing} {self.timing()}"

    def say(self, line: str) -> None:
        self._said = self.now()
        if self.tty:
            self.out.write(f"\r\033[K{line}\n{self._bar()}")
        else:
            self.out.write(line + "\n")
        self.out.flush()

    def _heartbeat(self) -> None:
        if self.tty:
            self.out.write(f"\r\033[K{self._bar()}")
            self.out.flush()
        elif self.running and self.now() - self._said >= QUIET_S:
            self.say(f"  still running {', '.join(self.running)}: {self.timing()}")

    def _bar(self, width: int = 24) -> str:
        total = sum(self.expected.get(s, 0.0) for s in self.steps)
        left = self.left()
        share = (1 - left / total) if total and left is not None else len(self.done) / max(1, len(self.steps))
        filled = int(round(width * min(1.0, max(0.0, share))))
        return f"[{'#' * filled}{'.' * (width - filled)}]{self.status()}"
