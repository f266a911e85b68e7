"""`skillbank run` makes only what changed, and what it makes equals a run from scratch.

A home made by `skillbank run` on the small session gets one new demonstration, as a lab
drops it into the inbox (a real recording: no plan, no ground truth). The next run makes
that recording's tables and proposal, and the catalogue and library, which come out the
same but for its row: no training set, model or report is made again. The home is then
compared, table by table, with one made from scratch from the same files. A person naming
a new skill re-trains the library, the training set and the models once each, proposes
every recording again once, and rebuilds the reports that score the models.
"""

import json
import shutil

import pandas as pd
import pytest
from dagster_dev import cli

from skillbank.home import Home
from skillbank.lake import table_path
from skillbank.recordings.bag import read_recording, write_recording

# what the recording's own run, the catalogue's and the library's rebuild make, and only that
ONE_NEW_RECORDING = {
    "raw_recording",
    "trajectories",
    "preprocessed",
    "raw_recordings",
    "evaluation_recordings",
    "skill_library",
    "segment_proposals",
    "segment_predictions",
}
# wall-clock seconds a report measured: they differ from run to run, whatever ran
MEASURED_TIMES = {"fit_s", "transform_s", "sfd_s"}


def lab_recording(small_session, folder) -> str:
    """A recording as a lab's robot writes it: the motion of a simulated one, no ground truth."""
    src, specs, results = small_session
    rec = read_recording(results[-1].path)
    path = write_recording(folder / "lab session 1.mcap", rec.state, int(rec.stamp_ns[0]) + 10**9)
    return str(path)


def tables(home: Home) -> dict[str, pd.DataFrame]:
    found = {}
    for path in sorted(home.lake.rglob("*.parquet")):
        table = pd.read_parquet(path)
        found[str(path.relative_to(home.lake))] = table.drop(columns=sorted(MEASURED_TIMES & set(table.columns)))
    return found


@pytest.mark.slow
def test_one_new_recording_makes_only_its_own_tables_and_the_same_as_from_scratch(small_session, ran_home, tmp_path):
    # long: one incremental run and one from scratch, then every table compared
    new = lab_recording(small_session, tmp_path)
    home = Home(tmp_path / "incremental")
    shutil.copytree(ran_home.root, home.root, symlinks=True)
    models_before = sorted(p.name for p in home.models.rglob("*") if p.is_file())

    unchanged = json.loads(cli(home, "run", "--json").stdout)
    assert unchanged["ok"] and unchanged["runs"] == []  # nothing new, nothing runs

    home.inbox.mkdir(parents=True)
    shutil.copy2(new, home.inbox)
    done = cli(home, "run", "--json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["ok"] and summary["new"] == 1
    made = {asset for run in summary["runs"] for asset in run["assets"]}
    assert made == ONE_NEW_RECORDING, "a recording that changes no template re-trains nothing"
    new_key = next(r["range"][0] for r in summary["runs"] if r["range"])
    assert all(run["range"] in (None, [new_key, new_key]) for run in summary["runs"]), "only the new recording"
    assert sorted(p.name for p in home.models.rglob("*") if p.is_file()) == models_before
    assert json.loads(cli(home, "run", "--json").stdout)["runs"] == []  # and then nothing again

    scratch = Home(tmp_path / "scratch")
    shutil.copytree(small_session[0].raw, scratch.raw)
    scratch.inbox.mkdir(parents=True)
    shutil.copy2(new, scratch.inbox)
    assert json.loads(cli(scratch, "run", "--json").stdout)["ok"]

    incremental, from_scratch = tables(home), tables(scratch)
    assert sorted(incremental) == sorted(from_scratch)
    assert new_key in set(pd.read_parquet(table_path(home.lake, "raw_recordings"))["recording_id"])
    for name, table in from_scratch.items():
        pd.testing.assert_frame_equal(incremental[name], table, obj=name)


@pytest.mark.slow
def test_a_new_template_retrains_each_model_and_proposal_once(small_session, ran_home, tmp_path):
    home = Home(tmp_path / "home")
    shutil.copytree(ran_home.root, home.root, symlinks=True)
    task = next(s.recording_id for s in small_session[1] if s.kind == "task")
    named = cli(home, "review", "new-skill", task, "0", "whole_flow", "--reviewer", "tester")
    assert named.returncode == 0, named.stderr
    summary = json.loads(cli(home, "run", "--json").stdout)
    assert summary["ok"]
    runs_of: dict[str, list] = {}
    for run in summary["runs"]:
        for asset in run["assets"]:
            runs_of.setdefault(asset, []).append(run["range"])
    for asset in ("skill_library", "training_set", "skill_classifier", "novelty_detector", "reports/headline"):
        assert len(runs_of[asset]) == 1, f"{asset} made {len(runs_of[asset])} times"
    recordings = sorted(s.recording_id for s in small_session[1])
    (proposals,) = runs_of["segment_proposals"]  # every recording's proposal, in one run
    assert proposals == [recordings[0], recordings[-1]]
    assert len(runs_of["reports/segmentation_accuracy"]) == 1  # the reports that score the models
    # the reports that fit models of their own on the plans' recordings have nothing new
    assert not {"reports/classification", "reports/novelty", "reports/rocket_variants"} & set(runs_of)
    assert "whole_flow" in set(pd.read_parquet(table_path(home.lake, "skill_library"))["skill"])
