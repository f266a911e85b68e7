"""The code location loads, its asset graph is what we expect, and its sensors register recordings."""

import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import dagster as dg

from skillbank.home import REPO_ROOT

ROOT = Path(REPO_ROOT)


def test_dagster_definitions_validate_passes(tmp_path):
    env = {**os.environ, "SKILLBANK_HOME": str(tmp_path), "DAGSTER_HOME": str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, "-m", "dagster", "definitions", "validate", "-w", "workspace.yaml"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_asset_graph_snapshot():
    from pipelines.definitions import defs

    graph = defs.resolve_asset_graph()
    edges = {
        k.to_user_string(): sorted(p.to_user_string() for p in graph.get(k).parent_keys)
        for k in graph.materializable_asset_keys
    }
    assert edges == {"raw_recording": [], "raw_recordings": ["raw_recording"]}
    assert graph.get(dg.AssetKey("raw_recording")).partitions_def.name == "recordings"
    sensors = {s.name: s.default_status for s in defs.sensors}
    assert sensors == {"recordings_sensor": dg.DefaultSensorStatus.RUNNING, "automation_sensor": dg.DefaultSensorStatus.RUNNING}


def test_dagster_packages_are_one_lock_step_set():
    core = version("dagster")
    assert core == "1.13.27"
    for package in ("dagster-webserver", "dagster-graphql", "dagster-pipes", "dagster-shared"):
        assert version(package) == core, package


def test_sensor_registers_new_recordings_once(small_session):
    from assets.resources import SkillbankHome
    from pipelines.definitions import defs
    from pipelines.sensors import recordings_sensor

    home, specs, results = small_session
    with dg.instance_for_test() as instance:
        context = dg.build_sensor_context(instance=instance, resources={"home": SkillbankHome(root=str(home.root))}, definitions=defs)
        result = recordings_sensor(context)
        (request,) = result.dynamic_partitions_requests
        assert sorted(request.partition_keys) == sorted(s.recording_id for s in specs)
        (run,) = result.run_requests  # one run for the whole batch
        assert run.tags["dagster/asset_partition_range_start"] == request.partition_keys[0]
        assert run.tags["dagster/asset_partition_range_end"] == request.partition_keys[-1]
        instance.add_dynamic_partitions("recordings", list(request.partition_keys))
        again = recordings_sensor(context)
        assert isinstance(again, dg.SkipReason)
