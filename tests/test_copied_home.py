"""A whole home made by `skillbank run` on the small session, and what it shows:

- copied to another folder (a lab moves its data to a bigger disk, a colleague takes a
  copy) it still works there: nothing in it points back to where it was made. The original
  is moved out of the way so a path to it fails; then `skillbank review list`, `classify`,
  `skillbank run` (nothing to do) and `skillbank ui` (what `make ui` runs: the Dagster UI
  and the review page) are used on the copy, and every lake table still says what it is;
- one recording followed from its MCAP file to its proposal, through the real assets,
  visits each skillbank module once, in order: the modules it passes call each other one
  way only (a function a caller hands down, a lambda or closure, is the caller's own code).
"""

import graphlib
import json
import os
import shutil
import sys
import urllib.request

import pandas as pd
import pyarrow.parquet as pq
import pytest
from dagster_dev import cli, skillbank_ui

from skillbank.columns import table_description
from skillbank.home import Home


@pytest.mark.slow
def test_a_copied_home_works_where_it_is_copied(small_session, ran_home, tmp_path):
    # long: one walkthrough on one copied home, each step on what the one before left
    src, specs, results = small_session
    made = Home(tmp_path / "made-here")
    shutil.copytree(ran_home.root, made.root, symlinks=True)

    copy = Home(tmp_path / "elsewhere" / "copy")
    shutil.copytree(made.root, copy.root, symlinks=True)
    made.root.rename(tmp_path / "moved-away")  # any path into the original now fails

    catalogue = pd.read_parquet(copy.lake / "raw_recordings.parquet")
    assert not any(os.path.isabs(p) for p in catalogue["path"]), "the catalogue's paths are relative to the home"
    assert all((copy.root / p).exists() for p in catalogue["path"])
    for table in copy.lake.rglob("*.parquet"):
        described = table_description(table)
        assert described["producer"].startswith("skillbank") and described["columns"], table
        undocumented = [name for name, c in described["columns"].items() if not c["description"]]
        assert not undocumented, f"{table}: columns without a meaning {undocumented}"
        if pq.read_metadata(table).num_rows:  # real types (an empty column has none)
            assert "null" not in json.dumps([c["type"] for c in described["columns"].values()]), table
        assert str(made.root) not in json.dumps(described), table

    listed = cli(copy, "review", "list")
    assert listed.returncode == 0, listed.stderr
    assert {s.recording_id for s in specs if s.role == "demo"} <= set(listed.stdout.split())

    demo = next(r.path for s, r in zip(specs, results) if s.role == "demo" and s.kind == "skill")
    answer = cli(copy, "classify", str(copy.raw / demo.relative_to(src.raw)), "--json")
    assert answer.returncode == 0, answer.stderr
    (line,) = json.loads(answer.stdout)
    assert line["skill"]

    saved = cli(copy, "figures", "--save", str(tmp_path / "snapshot"))  # what the docs quote, from this home
    assert saved.returncode == 0, saved.stderr
    assert {"run.json", "runs.csv", "steps.csv", "headline.csv"} <= {p.name for p in (tmp_path / "snapshot").iterdir()}

    again = cli(copy, "run", "--json")
    assert again.returncode == 0, again.stderr
    summary = json.loads(again.stdout)
    assert summary["ok"] and summary["runs"] == [] and summary["new"] == 0  # the copy is up to date as it is

    env = {k: v for k, v in os.environ.items() if k != "DAGSTER_HOME"} | {"SKILLBANK_HOME": str(copy.root)}
    with skillbank_ui(env, tmp_path / "ui.log") as (_, port, review_port):
        queue = urllib.request.urlopen(f"http://127.0.0.1:{review_port}/", timeout=30).read().decode()
        task = next(s.recording_id for s in specs if s.kind == "task")
        assert task in queue
        page = urllib.request.urlopen(f"http://127.0.0.1:{review_port}/api/recording/{task}", timeout=30)
        assert page.status == 200 and task in page.read().decode()
        query = json.dumps({"query": "{ assetNodes { assetKey { path } } }"}).encode()
        request = urllib.request.Request(
            f"http://127.0.0.1:{port}/graphql", data=query, headers={"Content-Type": "application/json"}
        )
        nodes = json.loads(urllib.request.urlopen(request, timeout=30).read())["data"]["assetNodes"]
        assert {"raw_recordings", "segment_proposals"} <= {"/".join(n["assetKey"]["path"]) for n in nodes}


PATH_OF_A_RECORDING = ["raw_recording", "trajectories", "preprocessed", "segment_proposals", "segment_predictions"]


@pytest.mark.slow
def test_one_recording_visits_each_module_once_in_order(small_session, ran_home, monkeypatch, tmp_path):
    import dagster as dg

    from pipelines.definitions import defs

    _, specs, _ = small_session
    task = next(s.recording_id for s in specs if s.kind == "task")
    home = Home(tmp_path / "home")  # a copy: the shared home is the other tests' too
    shutil.copytree(ran_home.root, home.root, symlinks=True)
    monkeypatch.setenv("SKILLBANK_HOME", str(home.root))
    calls: dict[tuple[str, str], str] = {}

    def record(frame, event, _):
        if event != "call" or frame.f_back is None:
            return
        callee, caller = frame.f_globals.get("__name__", ""), frame.f_back.f_globals.get("__name__", "")
        handed_down = "<locals>" in frame.f_code.co_qualname or frame.f_code.co_name == "<lambda>"
        if callee != caller and callee.startswith("skillbank.") and caller.startswith(("skillbank.", "assets.")):
            if not handed_down:
                calls.setdefault((caller, callee), frame.f_code.co_qualname)

    job = defs.resolve_implicit_global_asset_job_def()
    with dg.DagsterInstance.from_config(str(home.dagster_home)) as instance:  # its recordings are partitions there
        sys.setprofile(record)
        try:
            result = job.execute_in_process(
                instance=instance,
                asset_selection=[dg.AssetKey(a) for a in PATH_OF_A_RECORDING],
                partition_key=task,
                raise_on_error=False,
            )
        finally:
            sys.setprofile(None)
    assert result.success
    graph: dict[str, set[str]] = {}
    for caller, callee in calls:
        graph.setdefault(caller, set()).add(callee)
    order = list(graphlib.TopologicalSorter(graph).static_order())  # CycleError names a module entered twice
    visited = [m for m in reversed(order) if m.startswith("skillbank.")]
    assert ("skillbank.recordings.trajectory", "skillbank.recordings.bag") in calls  # the trace sees the path
    for needed in ("recordings.catalog", "recordings.trajectory", "learning.preprocess", "segmentation.proposals"):
        assert f"skillbank.{needed}" in visited, (needed, visited)
