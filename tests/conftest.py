"""Shared fixtures: a temporary SKILLBANK_HOME and a small simulated session, made once."""

import contextlib
import json
import os
import shutil
import socket
import threading
import time
from pathlib import Path

import pytest

os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(__file__).resolve().parents[1] / ".cache" / "numba"))
os.environ.setdefault("SKILLBANK_CACHE_DIR", str(Path(__file__).resolve().parents[1] / ".cache" / "skillbank"))
os.environ.setdefault("MUJOCO_GL", "egl")
# the foreign_library report's real data sets at a few recordings of a few skills (full size in `make run`)
os.environ.setdefault("SKILLBANK_FOREIGN_PER_CLASS", "2")
os.environ.setdefault("SKILLBANK_FOREIGN_CLASSES", "4")

SMALL_PLAN = """\
name: small
seed: 11
demonstrators:
  expert: {profile: expert}
  novice: {profile: novice}
tasks:
  flow: [line_px, updown_z, circle_ccw]
recordings:
  - {demonstrators: [expert], skills: [line_py, circle_ccw, z_mirrored], repeats: 1, role: library}
  - {demonstrators: [novice], skills: [circle_ccw], repeats: 1}
  - {demonstrators: [novice], tasks: [flow], repeats: 1, size_scale: 0.7}
"""

# the files of the real `dagster dev` stories: the longest by far (its daemon's ticks and
# launched runs), so they go first
LONGEST = ("test_dagster_dev.py", "test_review_loop.py")


def pytest_collection_modifyitems(items):
    """The longest files first, then those with a slow test, then the rest, each file's
    tests together and in their order: `make test`'s two workers take a file at a time, and
    a long file taken last would run alone at the end while the other worker idles."""
    slow = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: 0 if item.path.name in LONGEST else 1 if item.path in slow else 2)


CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
NO_BROWSER = "needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)"


def write_plan(folder: Path, text: str = SMALL_PLAN, name: str = "small.yaml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(text)
    return path


def another_take(src: Path, dst: Path, later_s: int = 1) -> Path:
    """The recording ``src`` as if recorded again ``later_s`` seconds later: the same motion
    and ground truth, other bytes (the registry refuses a second file of the same content)."""
    from skillbank.recordings.bag import read_ground_truth, read_recording, write_recording

    rec = read_recording(src)
    return write_recording(dst, rec.state, int(rec.stamp_ns[0]) + later_s * 10**9, read_ground_truth(src))


def run_request(instance, request):
    """A sensor's run request executed in process, as the daemon would launch it."""
    from pipelines.definitions import defs

    job = defs.resolve_implicit_global_asset_job_def()
    tags = dict(request.tags)
    if request.partition_key:
        tags["dagster/partition"] = request.partition_key
    return job.execute_in_process(
        instance=instance,
        asset_selection=list(request.asset_selection),
        tags=tags,
        raise_on_error=False,
        run_config={"loggers": {"console": {"config": {"log_level": "ERROR"}}}},
    )


@contextlib.contextmanager
def serving(app):
    """An ASGI app served by uvicorn on a free localhost port in a thread; yields its URL."""
    import uvicorn

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.1)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=10)


@pytest.fixture
def home(tmp_path, monkeypatch):
    """An empty SKILLBANK_HOME of this test's own."""
    root = tmp_path / "home"
    root.mkdir()
    monkeypatch.setenv("SKILLBANK_HOME", str(root))
    monkeypatch.delenv("DAGSTER_HOME", raising=False)
    monkeypatch.delenv("SKILLBANK_LAKE", raising=False)  # a developer's own lake must not get the tests' tables
    from skillbank.home import Home

    return Home(root)


@pytest.fixture(scope="session")
def small_session(tmp_path_factory):
    """The small plan simulated once into a home shared (read-only) by the tests."""
    from skillbank.home import Home
    from skillbank.sim.plan import expand, load_plan
    from skillbank.sim.session import simulate_plan

    root = tmp_path_factory.mktemp("small_home")
    plan = load_plan(write_plan(root / "plans"))
    specs = expand(plan)
    results = simulate_plan(specs, Home(root).raw, workers=2)
    return Home(root), specs, results


@pytest.fixture(scope="session")
def ran_home(small_session, tmp_path_factory):
    """The small session after one `skillbank run` (read-only: tests copy it)."""
    from dagster_dev import cli

    from skillbank.home import Home

    src, _, _ = small_session
    home = Home(tmp_path_factory.mktemp("ran") / "home")
    shutil.copytree(src.raw, home.raw)
    # Dagster notes each asset with more updated partitions than this on every round: a lab's
    # hundreds of recordings, here with the bound lowered to the small session's size
    first = cli(home, "run", "--json", DAGSTER_MAX_PARTITIONS_FOR_DA_TIMESTAMP_FETCH="1")
    assert first.returncode == 0, first.stderr
    assert json.loads(first.stdout)["ok"]
    assert "per-partition timestamp fetching" not in first.stderr  # not printed between the progress lines
    return home


@pytest.fixture
def browser():
    """Headless chromium through Selenium (the review page's tests and the hostile labels'
    test); skipped where it is not installed."""
    if not (CHROMIUM and DRIVER):
        pytest.skip(NO_BROWSER)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1300,1400",
    ):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    yield driver
    driver.quit()
