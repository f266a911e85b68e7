"""The registry: safe, stable partition keys; new, changed and bad files told apart."""

import json
import os

from conftest import another_take

from skillbank.home import Home
from skillbank.names import KEY_PATTERN
from skillbank.recordings.registry import Registry


def _copy(src, dst):
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_bytes(src.read_bytes())
    return dst


def test_keys_are_safe_distinct_and_kept(small_session, tmp_path):
    src, specs, results = small_session
    home = Home(tmp_path)
    good = results[0].path
    names = [
        "plain-01.mcap",
        "with space.mcap",
        "ünïcode.mcap",
        "a..b.mcap",
        "pipe|x.mcap",
        "_lead.mcap",
        "x" * 120 + ".mcap",
    ]
    for i, name in enumerate(names):
        another_take(good, home.inbox / name, i + 1)
    another_take(good, home.raw / "b" / "plain-01.mcap", 99)  # the same name in another folder
    update = Registry(home).update()
    assert len(update.added) == len(names) + 1 and not update.quarantined
    assert len(set(update.added)) == len(update.added)  # distinct
    assert all(KEY_PATTERN.match(k) and ".." not in k for k in update.added)
    keys = Registry(home).recordings()
    assert keys["plain-01"] == home.inbox / "plain-01.mcap"  # sorted paths: inbox/ before raw/
    assert keys["plain-01"] != keys[[k for k in keys if k.startswith("plain-01-")][0]]
    before = dict(keys)
    another_take(good, home.raw / "a" / "plain-01.mcap", 100)  # sorts first, but the key stays taken
    again = Registry(home).update()
    assert len(again.added) == 1 and again.added[0] != "plain-01"
    assert all(Registry(home).recordings()[k] == p for k, p in before.items())


def test_unchanged_files_are_not_read_again_and_changed_ones_are_noticed(small_session, tmp_path, monkeypatch):
    import skillbank.recordings.registry as registry_module

    src, specs, results = small_session
    home = Home(tmp_path)
    path = _copy(results[0].path, home.raw / "s" / "one.mcap")
    assert Registry(home).update().added == ["one"]
    hashed = []
    real = registry_module.sha256_of
    monkeypatch.setattr(registry_module, "sha256_of", lambda p: hashed.append(p) or real(p))
    assert Registry(home).update().added == [] and Registry(home).update().changed == {}
    assert hashed == []  # unchanged size and time: not read again
    path.write_bytes(results[1].path.read_bytes())  # re-written with other content
    os.utime(path, ns=(1, 1))
    update = Registry(home).update()
    assert list(update.changed) == ["one"] and hashed == [path]
    entry = json.loads((home.root / "registry.json").read_text())["raw/s/one.mcap"]
    assert entry["sha256"] == update.changed["one"]


def test_files_that_cannot_be_recordings_are_quarantined_with_a_reason(small_session, tmp_path):
    from test_ingest import write_bag  # a real-style bag without the pose topic

    home = Home(tmp_path)
    junk = home.inbox / "junk.mcap"
    junk.parent.mkdir(parents=True)
    junk.write_bytes(b"not a recording at all")
    write_bag(home.inbox / "no_pose.mcap", pose=False)
    _copy(small_session[2][0].path, home.inbox / "fine.mcap")
    update = Registry(home).update()
    assert update.added == ["fine"]
    assert set(update.quarantined) == {"inbox/junk.mcap", "inbox/no_pose.mcap"}
    assert "current_pose is missing" in update.quarantined["inbox/no_pose.mcap"]
    assert not junk.exists() and (home.quarantine / "inbox" / "junk.mcap").read_bytes() == b"not a recording at all"
    reason = json.loads((home.quarantine / "inbox" / "no_pose.mcap.reason.json").read_text())
    assert reason["file"] == "inbox/no_pose.mcap" and "current_pose" in reason["reason"]


def test_a_look_reads_at_most_max_bytes_and_the_rest_waits_in_order(small_session, tmp_path):
    home = Home(tmp_path)
    paths = [another_take(small_session[2][0].path, home.inbox / f"r{i}.mcap", i + 1) for i in range(5)]
    budget = 2 * max(p.stat().st_size for p in paths)  # two files, not three
    first = Registry(home).update(max_bytes=budget)
    assert first.added == ["r0", "r1"] and first.waiting == ["inbox/r2.mcap", "inbox/r3.mcap", "inbox/r4.mcap"]
    assert Registry(home).update(max_bytes=1).added == ["r2"]  # at least one file a look, however small the budget
    rest = Registry(home).update(max_bytes=budget)
    assert rest.added == ["r3", "r4"] and not rest.waiting
    assert Registry(home).update(max_bytes=1).added == []  # registered files are not read again
    assert sorted(Registry(home).recordings()) == [f"r{i}" for i in range(5)]


def test_table_checks_name_the_failing_recordings():
    import numpy as np
    import pandas as pd

    from assets.checks import table_checks

    good = pd.DataFrame({"recording_id": "a", "t": [0.0, 0.01, 0.02], "x": 0.0, "y": 0.0, "z": 0.0})
    tables = {
        "good": good,
        "nan": good.assign(x=[0.0, np.nan, 0.0]),
        "backwards": good.assign(t=[0.0, 0.02, 0.01]),
        "no_z": good.drop(columns=["z"]),
    }
    results = {
        r.check_name: r for r in table_checks(tables, ("recording_id", "t", "x", "y", "z"), {"lost": "cannot be read"})
    }
    assert not results["no_nan"].passed and results["no_nan"].metadata["failing"].value == {"nan": 1}
    assert not results["monotonic_time"].passed and results["monotonic_time"].metadata["failing"].value == ["backwards"]
    assert not results["expected_columns"].passed and results["expected_columns"].metadata["failing"].value == {
        "no_z": ["z"]
    }
    assert not results["readable"].passed and results["readable"].severity.value == "WARN"
    assert all(r.passed for r in table_checks({"good": good}, ("t",), {}))
