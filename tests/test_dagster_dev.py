"""The real thing: `dagster dev` with its daemon registers recordings through the sensor,
in one batched run; declarative automation builds the catalogue, the skill library, the
training set, the models and the proposals, the very tables `skillbank run` makes of the
same files; the daemon is stopped, a file arrives meanwhile, and after the restart the
sensor takes in exactly that file: no run twice, no file missed."""

import shutil

import dagster as dg
import pandas as pd
import pytest
from conftest import another_take
from dagster_dev import dagster_dev, wait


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


@pytest.mark.slow
def test_sensor_and_automation_under_dagster_dev(small_session, home, tmp_path, monkeypatch):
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

    # while the daemon is down a lab drops a new recording (an awkward file name) into the inbox
    home.inbox.mkdir()
    another_take(home.raw / "small" / f"{specs[0].recording_id}.mcap", home.inbox / "new session 1.mcap")
    with dagster_dev(home, tmp_path / "dagster_dev_restarted.log") as (proc, port):
        ids = wait(
            lambda: (lambda i: i if len(i) == len(expected) + 1 else None)(_catalogue_ids(home)),
            240,
            "the catalogue to grow",
            proc,
        )
        (new,) = set(ids) - set(expected)
        assert new.startswith("new_session_1-")

    with dg.DagsterInstance.from_config(str(dagster_home)) as instance:
        assert sorted(instance.get_dynamic_partitions("recordings")) == sorted(ids)
        sensor_runs = instance.get_runs(filters=dg.RunsFilter(tags={"dagster/sensor_name": "recordings_sensor"}))
        assert len(sensor_runs) == 2  # one batch for the first files, one for the new file: none twice
        assert len({r.tags["dagster/run_key"] for r in sensor_runs}) == 2
        assert all(r.status == dg.DagsterRunStatus.SUCCESS for r in sensor_runs)
