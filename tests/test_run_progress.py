"""What `skillbank run` shows while a run works (pipelines/app/run_progress.py): the step
that runs, and the step's own progress lines, appear while the step is still running,
not when the run is over; in a terminal as a bar redrawn in place."""

import io
import threading
import time
import uuid

import dagster as dg
import pytest

from pipelines.app.run_progress import RunProgress
from skillbank.progress import Progress, clock

seen_while_running = threading.Event()


@dg.asset
def slow_step(context: dg.AssetExecutionContext) -> bool:
    """Says how far it got, then waits until the lines have been seen (or 20 s pass):
    whether they were seen while it ran."""
    context.log.info("slow_step: 1/2 items, 0:00 elapsed")
    return seen_while_running.wait(20)


def watch_for(out: io.StringIO, *texts: str) -> threading.Thread:
    def look():
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not all(t in out.getvalue() for t in texts):
            time.sleep(0.05)
        if all(t in out.getvalue() for t in texts):
            seen_while_running.set()

    watcher = threading.Thread(target=look, daemon=True)
    watcher.start()
    return watcher


@pytest.mark.parametrize("tty", [False, True])
def test_the_step_and_its_own_lines_show_while_it_runs(tmp_path, tty):
    seen_while_running.clear()
    job = dg.Definitions(assets=[slow_step]).resolve_implicit_global_asset_job_def()
    out = io.StringIO()
    with dg.instance_for_test(temp_dir=str(tmp_path)) as instance:
        run_id = str(uuid.uuid4())
        watcher = watch_for(out, "step 1/1: slow_step (took 0:10 last time)", "slow_step: 1/2 items")
        with RunProgress(instance, run_id, ["slow_step"], {"slow_step": 10.0}, out=out, tty=tty):
            result = job.execute_in_process(instance=instance, run_id=run_id)
        watcher.join()
    assert result.success
    assert result.output_for_node("slow_step"), f"the lines came only after the step: {out.getvalue()!r}"
    text = out.getvalue()
    assert "slow_step done in" in text and text.index("slow_step: 1/2") < text.index("slow_step done in")
    if tty:
        assert "\r\033[K" in text and "[" in text and "steps]" in text  # the bar, redrawn in place
    else:
        assert "\r" not in text  # a log gets plain lines


def test_progress_says_how_far_and_how_long_is_left():
    said, now = [], [0.0]
    progress = Progress("trajectories", 4, said.append, unit="recordings", every_s=5.0, now=lambda: now[0])
    for at in (1.0, 6.0, 7.0, 12.0):
        now[0] = at
        progress.advance()
    # at most one line every 5 s, and the last one always
    assert said == [
        "trajectories: 2/4 recordings, 0:06 elapsed, about 0:06 left",
        "trajectories: 4/4 recordings, 0:12 elapsed",
    ]
    assert clock(3725) == "1:02:05" and clock(59.6) == "1:00"
