"""The code location loads, its asset graph is what we expect, and its sensors register recordings."""

import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import dagster as dg
from conftest import another_take

from skillbank.home import REPO_ROOT

ROOT = Path(REPO_ROOT)


def test_dagster_definitions_validate_passes(tmp_path):
    env = {**os.environ, "SKILLBANK_HOME": str(tmp_path), "DAGSTER_HOME": str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, "-m", "dagster", "definitions", "validate", "-w", "workspace.yaml"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_asset_graph_snapshot():
    # long: one literal of the whole graph, read at a glance as it is
    from pipelines.definitions import defs

    graph = defs.resolve_asset_graph()
    edges = {
        k.to_user_string(): sorted(p.to_user_string() for p in graph.get(k).parent_keys)
        for k in graph.materializable_asset_keys
    }
    assert edges == {
        "raw_recording": [],
        "raw_recordings": ["raw_recording"],
        "evaluation_recordings": ["raw_recordings"],
        "trajectories": ["raw_recording"],
        "preprocessed": ["trajectories"],
        "skill_library": ["annotation_decisions", "preprocessed", "raw_recordings"],
        "training_set": ["skill_library"],
        "skill_classifier": ["skill_library", "training_set"],
        "novelty_detector": ["skill_classifier", "skill_library", "training_set"],
        # the candidate becomes current through the promotion gate, on the evaluation set
        "current_models": [
            "annotation_decisions",
            "evaluation_recordings",
            "novelty_detector",
            "preprocessed",
            "skill_library",
            "training_set",
        ],
        "reports/classification": ["evaluation_recordings", "preprocessed", "trajectories"],
        "reports/downsampling_sweep": ["evaluation_recordings", "preprocessed", "trajectories"],
        "reports/foreign_library": [],
        "reports/novelty": ["evaluation_recordings", "preprocessed"],
        "reports/rocket_variants": ["evaluation_recordings", "preprocessed"],
        "reports/headline": [
            "reports/classification",
            "reports/novelty",
            "reports/segment_classification",
            "reports/segmentation_accuracy",
        ],
        "reports/segmentation_consistency": [
            "current_models",
            "evaluation_recordings",
            "preprocessed",
            "trajectories",
        ],
        "reports/segmentation_downsampling": [
            "current_models",
            "evaluation_recordings",
            "preprocessed",
            "trajectories",
        ],
        "reports/segmentation_accuracy": ["current_models", "evaluation_recordings", "preprocessed", "trajectories"],
        "reports/segment_classification": ["current_models", "evaluation_recordings", "preprocessed", "trajectories"],
        # learnt from people's cuts for the current models: a confirmed cut re-proposes, re-trains nothing
        "segmentation_settings": ["annotation_decisions", "current_models", "preprocessed"],
        "segment_proposals": ["current_models", "preprocessed", "segmentation_settings"],
        "segment_predictions": ["current_models", "preprocessed", "segmentation_settings"],
        # decisions come from people (no upstream asset): proposal -> decision -> library is no cycle
        "annotation_decisions": [],
        "confirmed_segments": ["annotation_decisions", "segment_predictions", "segment_proposals"],
        "task_programs": ["confirmed_segments", "preprocessed"],
        # a task program executed with the library's primitives, read back by the current models
        "program_executions": ["current_models", "preprocessed", "skill_library", "task_programs"],
        "reports/execution_quality": ["program_executions"],
    }
    per_recording = {k.to_user_string() for k in graph.materializable_asset_keys if graph.get(k).partitions_def}
    assert per_recording == {
        "raw_recording",
        "trajectories",
        "preprocessed",
        "segment_proposals",
        "segment_predictions",
        "annotation_decisions",
        "confirmed_segments",
        "task_programs",
        "program_executions",
    }
    assert {graph.get(dg.AssetKey(k)).partitions_def.name for k in per_recording} == {"recordings"}
    checks = {(c.asset_key.to_user_string(), c.name) for c in graph.asset_check_keys}
    assert ("preprocessed", "no_nan") in checks and ("training_set", "count_per_template") in checks
    assert ("current_models", "promotion_gate") in checks
    sensors = {s.name: s.default_status for s in defs.sensors}
    running = dg.DefaultSensorStatus.RUNNING
    assert sensors == {"recordings_sensor": running, "annotations_sensor": running, "automation_sensor": running}
    assert {s.name: s.default_status for s in defs.schedules} == {
        "weekly_full_retrain": dg.DefaultScheduleStatus.STOPPED
    }


def test_dagster_packages_are_one_lock_step_set():
    core = version("dagster")
    assert core == "1.13.27"
    for package in ("dagster-webserver", "dagster-graphql", "dagster-pipes", "dagster-shared"):
        assert version(package) == core, package


def test_sensor_picks_a_dropped_file_up_exactly_once(small_session, home):
    from assets.resources import SkillbankHome
    from pipelines.definitions import defs
    from pipelines.sensors import recordings_sensor

    src, specs, results = small_session
    import os
    import time

    def settled(path):  # written a minute ago: not still being copied in
        os.utime(path, (time.time() - 60, time.time() - 60))

    home.raw.mkdir()
    for r in results:
        (home.raw / r.path.name).write_bytes(r.path.read_bytes())
        settled(home.raw / r.path.name)
    with dg.instance_for_test() as instance:
        context = dg.build_sensor_context(
            instance=instance, resources={"home": SkillbankHome(root=str(home.root))}, definitions=defs
        )
        first = recordings_sensor(context)
        (request,) = first.dynamic_partitions_requests
        assert sorted(request.partition_keys) == sorted(s.recording_id for s in specs)
        (run,) = first.run_requests  # one run for the whole batch, all per-recording assets
        assert run.tags["dagster/asset_partition_range_start"] == request.partition_keys[0]
        assert run.tags["dagster/asset_partition_range_end"] == request.partition_keys[-1]
        assert {k.to_user_string() for k in run.asset_selection} == {"raw_recording", "trajectories", "preprocessed"}
        instance.add_dynamic_partitions("recordings", list(request.partition_keys))
        assert isinstance(recordings_sensor(context), dg.SkipReason)  # the same files: nothing

        home.inbox.mkdir()
        dropped = home.inbox / "dropped file.mcap"
        another_take(results[0].path, dropped)
        assert isinstance(recordings_sensor(context), dg.SkipReason)  # just written: maybe still being copied
        settled(dropped)
        second = recordings_sensor(context)
        (key,) = second.dynamic_partitions_requests[0].partition_keys
        (run,) = second.run_requests
        assert run.partition_key == key and key.startswith("dropped_file-")
        sha = __import__("hashlib").sha256(dropped.read_bytes()).hexdigest()
        assert run.run_key == f"rec:{key}..{key}:" + __import__("hashlib").sha256(sha.encode()).hexdigest()[:16]
        instance.add_dynamic_partitions("recordings", [key])
        assert isinstance(recordings_sensor(context), dg.SkipReason)  # exactly once
