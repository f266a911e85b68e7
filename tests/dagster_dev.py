"""Start `dagster dev` on a home as a user would, wait for things, and stop everything it
started (shared by the tests that need the real webserver and daemon); the `skillbank`
command in a subprocess on a home (``cli``)."""

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request

from pipelines.app.cli import UI_SHUTDOWN_S
from pipelines.environment import DAGSTER_YAML
from skillbank.home import REPO_ROOT


def cli(home, *argv: str, **extra_env: str) -> subprocess.CompletedProcess:
    """`skillbank ARGV` on ``home`` in a fresh process, as a person types it."""
    env = {k: v for k, v in os.environ.items() if k != "DAGSTER_HOME"} | {"SKILLBANK_HOME": str(home.root), **extra_env}
    return subprocess.run(
        [sys.executable, "-m", "pipelines.app.cli", *argv], capture_output=True, text=True, env=env, cwd=REPO_ROOT
    )


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait(predicate, timeout: float, what: str, proc):
    """Poll ``predicate`` every second until it returns something true; fail if dagster dev
    exits or ``timeout`` s pass."""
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


def answers(url: str):
    """A ``wait`` predicate: ``url`` answers 200 (within 10 s: a page that gives up sooner
    and asks again can queue behind its own unanswered questions on a busy machine)."""
    return lambda: urllib.request.urlopen(url, timeout=10).status == 200


@contextlib.contextmanager
def dagster_dev(home, log_path):
    """`dagster dev` on ``home`` (its own instance with the project's dagster.yaml), the
    webserver up; yields (process, port). Stops the whole process group afterwards and
    checks nothing is left running."""
    dagster_home = home.dagster_home
    dagster_home.mkdir(parents=True, exist_ok=True)
    if not (dagster_home / "dagster.yaml").exists():
        shutil.copyfile(DAGSTER_YAML, dagster_home / "dagster.yaml")
    port = free_port()
    env = {**os.environ, "SKILLBANK_HOME": str(home.root), "DAGSTER_HOME": str(dagster_home)}
    log = open(log_path, "w")
    proc = start(["-m", "dagster", "dev", "-w", "workspace.yaml", "-h", "127.0.0.1", "-p", str(port)], env, log)
    try:
        wait(answers(f"http://127.0.0.1:{port}/server_info"), 180, "the webserver", proc)
        yield proc, port
    finally:
        stop(proc, 30)
        log.close()
    leftover = subprocess.run(["pgrep", "-f", "--", f"-p {port}"], capture_output=True, text=True).stdout.split()
    assert not leftover, f"processes left running: {leftover}"


def start(argv: list[str], env: dict, log) -> subprocess.Popen:
    """A command of this repository in its own process group, as a user starts it in a terminal."""
    return subprocess.Popen(
        [sys.executable, *argv],
        cwd=REPO_ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
        # a non-interactive shell starts children with SIGINT ignored, and dagster maps
        # SIGTERM onto SIGINT: restore SIGINT so the test can stop what it started
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def stop(proc: subprocess.Popen, timeout: float) -> None:
    """Ctrl-C to the whole process group; killed when it has not ended within ``timeout`` s."""
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=timeout)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)


@contextlib.contextmanager
def skillbank_ui(env: dict, log_path):
    """`skillbank ui` (what `make ui` runs) with ``env``, until the Dagster UI and the review
    page answer; yields (process, UI port, review page port) and stops it with Ctrl-C after."""
    port, review_port = free_port(), free_port()
    log = open(log_path, "w")
    proc = start(["-m", "pipelines.app.cli", "ui", "--port", str(port), "--review-port", str(review_port)], env, log)
    try:
        wait(answers(f"http://127.0.0.1:{port}/server_info"), 180, "the Dagster UI", proc)
        wait(
            answers(f"http://127.0.0.1:{review_port}/"),
            60,
            "the review page",
            proc,
        )
        yield proc, port, review_port
    finally:
        stop(proc, UI_SHUTDOWN_S + 10)
        log.close()
