"""The real thing: `dagster dev` with its daemon registers recordings through the sensor,
in one batched run; declarative automation builds the catalogue, the skill library, the
training set, the models and the proposals, the very tables `skillbank run` makes of the
same files; the daemon is stopped, a file arrives meanwhile, and after the restart the
sensor takes in exactly that file: no run twice, no file missed. The daemon's automation
runs the promotion gate: a template that makes a known skill worse is refused, and the
models in use stay."""

import shutil

import dagster as dg
import pandas as pd
import pytest
from conftest import another_take
from dagster_dev import cli, dagster_dev, wait

from skillbank.learning.model_store import current_version
from skillbank.review.promotions import refusal


def _catalogue_ids(home):
    return sorted(pd.read_parquet(home.lake / "raw_recordings.parquet")["recording_id"])


# the one column that names the home itself
HOME_COLUMNS = {"raw_recording": ["path"], "raw_recordings": ["path"]}


def assert_same_tables(home, other, names):
    """Each named table (a file, or a folder of per-recording files) the same in both homes."""
    for name in names:
        ours, theirs = home.lake / name, other.lake / name
        files = sorted(p.name for p in ours.glob("*.parquet")) if ours.is_dir() else [None]
        assert files and files == (sorted(p.name for p in theirs.glob("*.parquet")) if ours.is_dir() else [None]), name
        for f in files:
            a, b = (pd.read_parquet(x / f if f else x.with_suffix(".parquet")) for x in (ours, theirs))
            dropped = HOME_COLUMNS.get(name, [])
            pd.testing.assert_frame_equal(a.drop(columns=dropped), b.drop(columns=dropped), obj=f"{name}/{f}")


def gate_evaluation(dagster_home, candidate: str):
    """The promotion gate's latest check evaluation if it judged ``candidate``, else None."""
    gate = dg.AssetCheckKey(dg.AssetKey("current_models"), "promotion_gate")
    with dg.DagsterInstance.from_config(str(dagster_home)) as instance:
        checked = instance.event_log_storage.get_latest_asset_check_execution_by_key([gate]).get(gate)
    evaluation = checked.event.dagster_event.event_specific_data if checked and checked.event else None
    return evaluation if evaluation and evaluation.metadata["candidate"].value == candidate else None


def refused_by_the_daemon(home, take: str, first: str, current: str, proc) -> None:
    """The promotion gate run by the daemon: the ``take`` confirmed as circle_ccw (a known
    skill, an evaluation item), then the ``first`` circle declared a new skill; the
    candidate learns it from the same motion and reads the take as it: refused, with the
    reason where the UI and `skillbank review` show it, and the models in use stay."""
    # the proposal and its predictions are two tables written one after the other: wait for both
    made = [home.lake / name / f"{take}.parquet" for name in ("segment_proposals", "segment_predictions")]
    wait(lambda: all(p.exists() for p in made), 240, "the take's proposal and predictions", proc)
    proposed = pd.read_parquet(home.lake / "segment_predictions" / f"{take}.parquet")
    assert list(proposed["skill"]) == ["circle_ccw"], "the current model reads the take as the known skill"
    assert cli(home, "review", "confirm", take, "--reviewer", "tester").returncode == 0
    wait(lambda: (home.lake / "confirmed_segments" / f"{take}.parquet").exists(), 240, "the confirmed take", proc)
    assert cli(home, "review", "new-skill", first, "0", "my_circle", "--reviewer", "tester").returncode == 0
    refused = wait(lambda: refusal(home.models, home.annotations, current), 600, "the gate's verdict", proc)
    assert "from 100 % to 0 %" in refused["reason"] and "my_circle" in refused["reason"]
    assert current_version(home.models, "skill_classifier") == current, "the models in use stay"
    said = cli(home, "review", "list").stdout
    assert f"re-trained model {refused['candidate']} NOT made current (still {current})" in said
    evaluation = wait(lambda: gate_evaluation(home.dagster_home, refused["candidate"]), 60, "the check's result", proc)
    assert not evaluation.passed and evaluation.metadata["verdict"].value == refused["reason"]  # what the UI shows


@pytest.mark.slow
def test_sensor_and_automation_under_dagster_dev(small_session, home, tmp_path, monkeypatch):
    # long: one daemon's life as a story: started, the tables `skillbank run` makes, restarted, the gate
    from pipelines.app.runner import run_all
    from skillbank.home import Home

    src, specs, _ = small_session
    shutil.copytree(src.raw, home.raw)
    dagster_home = home.dagster_home
    with dagster_dev(home, tmp_path / "dagster_dev.log") as (proc, port):
        expected = sorted(s.recording_id for s in specs)
        wait(lambda: _catalogue_ids(home) == expected, 240, "the catalogue of the first recordings", proc)
        # declarative automation carries on to the library, the training set, the models and
        # every recording's proposal
        proposals = lambda: sorted(p.stem for p in (home.lake / "segment_predictions").glob("*.parquet")) == expected  # noqa: E731
        wait(proposals, 400, "the proposals of the first recordings", proc)
        assert len(pd.read_parquet(home.lake / "skill_library.parquet")) == 3

    # `skillbank run` on the same files takes them in and materialises the same tables
    other = Home(tmp_path / "other")
    shutil.copytree(src.raw, other.raw)
    monkeypatch.setenv("SKILLBANK_HOME", str(other.root))
    with dg.instance_for_test() as instance:
        assert run_all(other, progress=False, instance=instance)["ok"]
    assert_same_tables(
        home,
        other,
        [
            "raw_recording",
            "trajectories",
            "preprocessed",
            "raw_recordings",
            "skill_library",
            "training_set",
            "segment_proposals",
            "segment_predictions",
        ],
    )
    monkeypatch.setenv("SKILLBANK_HOME", str(home.root))

    # while the daemon is down a lab drops a new recording (an awkward file name) into the
    # inbox: a second take of the novice's circle, the same motion
    circle = next(s.recording_id for s in specs if s.kind == "skill" and s.role != "library")
    home.inbox.mkdir()
    another_take(home.raw / "small" / f"{circle}.mcap", home.inbox / "new session 1.mcap")
    current = current_version(home.models, "skill_classifier")
    with dagster_dev(home, tmp_path / "dagster_dev_restarted.log") as (proc, port):
        ids = wait(
            lambda: (lambda i: i if len(i) == len(expected) + 1 else None)(_catalogue_ids(home)),
            240,
            "the catalogue to grow",
            proc,
        )
        (new,) = set(ids) - set(expected)
        assert new.startswith("new_session_1-")

        refused_by_the_daemon(home, take=new, first=circle, current=current, proc=proc)

    with dg.DagsterInstance.from_config(str(dagster_home)) as instance:
        assert sorted(instance.get_dynamic_partitions("recordings")) == sorted(ids)
        sensor_runs = instance.get_runs(filters=dg.RunsFilter(tags={"dagster/sensor_name": "recordings_sensor"}))
        assert len(sensor_runs) == 2  # one batch for the first files, one for the new file: none twice
        assert len({r.tags["dagster/run_key"] for r in sensor_runs}) == 2
        assert all(r.status == dg.DagsterRunStatus.SUCCESS for r in sensor_runs)
