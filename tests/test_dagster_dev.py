"""The real thing: `dagster dev` with its daemon registers recordings through the sensor,
in one batched run; declarative automation builds the catalogue, the skill library and
the training set, and rebuilds the catalogue when a file arrives."""

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import dagster as dg
import pandas as pd
import pytest

from pipelines.environment import DAGSTER_YAML
from skillbank.home import REPO_ROOT


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(predicate, timeout: float, what: str, proc):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"dagster dev exited with {proc.returncode} while waiting for {what}")
        try:
            value = predicate()
            if value:
                return value
        except Exception:
            pass
        time.sleep(1.0)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def _catalogue_ids(home):
    return sorted(pd.read_parquet(home.lake / "raw_recordings.parquet")["recording_id"])


@pytest.mark.slow
def test_sensor_and_automation_under_dagster_dev(small_session, home, tmp_path):
    src, specs, _ = small_session
    shutil.copytree(src.raw, home.raw)
    dagster_home = home.dagster_home
    dagster_home.mkdir(parents=True)
    shutil.copyfile(DAGSTER_YAML, dagster_home / "dagster.yaml")
    port = _free_port()
    env = {**os.environ, "SKILLBANK_HOME": str(home.root), "DAGSTER_HOME": str(dagster_home)}
    log = open(tmp_path / "dagster_dev.log", "w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "dagster", "dev", "-w", "workspace.yaml", "-h", "127.0.0.1", "-p", str(port)],
        cwd=REPO_ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        # a non-interactive shell starts children with SIGINT ignored, and dagster maps
        # SIGTERM onto SIGINT: restore SIGINT so the test can stop what it started
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        _wait(lambda: urllib.request.urlopen(f"http://127.0.0.1:{port}/server_info", timeout=2).status == 200, 180, "the webserver", proc)
        expected = sorted(s.recording_id for s in specs)
        _wait(lambda: _catalogue_ids(home) == expected, 240, "the catalogue of the first recordings", proc)
        # declarative automation carries on to the library and the training set
        _wait(lambda: (home.lake / "training_set.parquet").exists(), 240, "the training set", proc)
        assert len(pd.read_parquet(home.lake / "skill_library.parquet")) == 3

        # a lab drops a new recording (an awkward file name) into the inbox
        home.inbox.mkdir()
        shutil.copyfile(home.raw / "small" / f"{specs[0].recording_id}.mcap", home.inbox / "new session 1.mcap")
        ids = _wait(lambda: (lambda i: i if len(i) == len(expected) + 1 else None)(_catalogue_ids(home)), 240, "the catalogue to grow", proc)
        (new,) = set(ids) - set(expected)
        assert new.startswith("new_session_1-")

        with dg.DagsterInstance.from_config(str(dagster_home)) as instance:
            assert sorted(instance.get_dynamic_partitions("recordings")) == sorted(ids)
            sensor_runs = instance.get_runs(filters=dg.RunsFilter(tags={"dagster/sensor_name": "recordings_sensor"}))
            assert len(sensor_runs) == 2  # one batch for the first files, one for the new file
            assert all(r.status == dg.DagsterRunStatus.SUCCESS for r in sensor_runs)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=30)
        except (subprocess.TimeoutExpired, ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        log.close()
    leftover = subprocess.run(["pgrep", "-f", "--", f"-p {port}"], capture_output=True, text=True).stdout.split()
    assert not leftover, f"processes left running: {leftover}"
