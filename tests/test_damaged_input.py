"""The damaged-input corpus (tests/damaged_corpus.py) through the real sensors and the
per-recording assets on a real instance: each file ends as its case says, with a clear
message, nothing is deleted, every good recording is processed, and the sensors keep
ticking afterwards. Decision files that cannot be right end in rejected/ with a reason."""

import hashlib
import json
import os
import time

import dagster as dg
import pandas as pd
import pytest
from conftest import another_take, run_request
from damaged_corpus import CASES, LONG, write_corpus
from test_annotations import decision, write_proposal

from assets.resources import SkillbankHome
from pipelines.definitions import defs
from pipelines.sensors import annotations_sensor, recordings_sensor
from skillbank.names import KEY_PATTERN
from skillbank.recordings.registry import Registry
from skillbank.review.store import AnnotationFolders


def _settle(folder):
    old = time.time() - 60  # written a minute ago: not still being copied in
    for path in folder.rglob("*"):
        if path.is_file():
            os.utime(path, (old, old))


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.slow
def test_every_damaged_input_ends_as_its_case_says(small_session, home):
    # long: one inbox of every damaged file, ticked once, then each case checked
    good = small_session[2][0].path
    write_corpus(good, home.inbox)
    _settle(home.inbox)
    written = {p.name: _sha(p) for p in home.inbox.iterdir()}
    resources = {"home": SkillbankHome(root=str(home.root))}

    with dg.instance_for_test() as instance:
        context = dg.build_sensor_context(instance=instance, resources=resources, definitions=defs)
        tick = recordings_sensor(context)
        (added,) = tick.dynamic_partitions_requests
        instance.add_dynamic_partitions("recordings", list(added.partition_keys))
        results = [run_request(instance, r) for r in tick.run_requests]
        assert all(r.success for r in results)  # a bad recording fails its check, not the run

        keys = {Registry(home).recordings()[k].name: k for k in added.partition_keys}
        checks = {
            (e.check_name, e.asset_key.to_user_string()): e for r in results for e in r.get_asset_check_evaluations()
        }
        trajectory_meta = {
            m.partition: m.metadata for r in results for m in r.asset_materializations_for_node("trajectories")
        }
        lake = home.lake / "preprocessed"

        for case in CASES:
            if case.outcome == "quarantined":
                moved = home.quarantine / "inbox" / case.name
                assert moved.exists() and _sha(moved) == written[case.name], case.name  # kept, byte for byte
                reason = json.loads((moved.parent / f"{case.name}.reason.json").read_text())
                assert reason["file"] == f"inbox/{case.name}" and case.message in reason["reason"], (case.name, reason)
                assert case.name not in keys
                continue
            key = keys[case.name]
            assert KEY_PATTERN.match(key) and (home.inbox / case.name).exists()  # registered where it was dropped
            table = pd.read_parquet(lake / f"{key}.parquet")
            if case.outcome == "refused":
                assert len(table) == 0
                failing = checks[("readable", "preprocessed")].metadata["failing"].value
                assert case.message in failing[key], (case.name, failing)
            else:
                assert len(table) > 100 and table[["x", "y", "z"]].abs().max().max() < 2.0, case.name
                meta = {k: v.value for k, v in trajectory_meta[key].items()}
                flag, _, number = case.message.partition("=")
                name, _, fragment = flag.partition(":")
                if fragment:
                    assert fragment in meta[name], (case.name, meta)
                elif number:
                    assert meta[flag] == int(number), (case.name, meta)
                elif flag:
                    assert meta[flag] is True, (case.name, meta)
        assert len(pd.read_parquet(lake / "good.parquet")) > 100
        assert len(keys[LONG]) <= 64 and all(
            (lake / f"{k}.parquet").resolve().parent == lake.resolve() for k in keys.values()
        )

        # nothing was deleted: every file written is in the inbox or in quarantine
        kept = [p for p in home.inbox.iterdir()] + [
            p for p in (home.quarantine / "inbox").iterdir() if not p.name.endswith(".reason.json")
        ]
        assert sorted(written.items()) == sorted((p.name, _sha(p)) for p in kept)

        # the sensor keeps ticking: nothing new, then a new recording registered exactly once
        assert isinstance(recordings_sensor(context), dg.SkipReason)
        another_take(good, home.inbox / "after the storm.mcap")
        _settle(home.inbox)
        later = recordings_sensor(context)
        (key,) = later.dynamic_partitions_requests[0].partition_keys
        assert key.startswith("after_the_storm-") and len(later.run_requests) == 1


def test_decisions_that_cannot_be_right_are_rejected_with_a_reason_and_the_sensor_goes_on(home):
    home.lake.mkdir(parents=True)
    pd.DataFrame({"skill": ["line_px", "circle_cw"], "source": ["simulated:p/expert"] * 2}).to_parquet(
        home.lake / "skill_library.parquet"
    )
    old = write_proposal(home.lake, change_s=4.0)
    current = write_proposal(home.lake, change_s=5.0)  # a re-trained model proposed again
    folders = AnnotationFolders(home.annotations)
    folders.inbox.mkdir(parents=True)
    files = {
        "malformed.json": (b"{not json", "not JSON"),
        "no_reviewer.json": (
            decision(current).model_dump_json().replace('"reviewer":"anna",', "").encode(),
            "reviewer: Field required",
        ),
        "unknown_recording.json": (
            decision(current, recording_id="never-recorded").model_dump_json().encode(),
            "never-recorded",
        ),
        "stale.json": (decision(old).model_dump_json().encode(), "proposal"),
    }
    for name, (data, _) in files.items():
        (folders.inbox / name).write_bytes(data)
    folders.submit(decision(current))
    resources = {"home": SkillbankHome(root=str(home.root))}
    with dg.instance_for_test() as instance:
        tick = annotations_sensor(dg.build_sensor_context(instance=instance, resources=resources))
        assert len(tick.run_requests) == 1  # only the valid one
        for name, (data, message) in files.items():
            assert (folders.rejected / name).read_bytes() == data  # kept as it came
            assert message in (folders.rejected / f"{name}.reason.txt").read_text(), name
        again = annotations_sensor(dg.build_sensor_context(instance=instance, resources=resources, cursor=tick.cursor))
        assert not again.run_requests and not list(folders.inbox.iterdir())
