"""Isolation as a property, not a list of cases: random damage to the files of a batch (bit
flips, truncation, overwritten or inserted bytes, odd values, odd names) never stops the
others. Several batches go through the real recordings_sensor and the runs it requests on a
real instance: no tick raises, no run fails, every good recording is processed, every
damaged one is quarantined with a reason or processed with what was wrong in its metadata,
and no input is deleted or changed."""

import hashlib
import json
import os
import time
from dataclasses import dataclass

import dagster as dg
import numpy as np
import pandas as pd
import pytest
from conftest import run_request

from assets.resources import SkillbankHome
from pipelines.definitions import defs
from pipelines.sensors import recordings_sensor
from skillbank.recordings.bag import read_ground_truth, read_recording, write_recording
from skillbank.recordings.registry import Registry
from skillbank.recordings.state import RobotStateLog

BATCHES, DAMAGED_PER_BATCH, GOOD_PER_BATCH = 4, 52, 3
START_NS = 1_767_600_000_000_000_000


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _cut(log: RobotStateLog, n: int) -> RobotStateLog:
    def part(a):
        return None if a is None else a[:n]

    return RobotStateLog(
        log.t[:n], log.tcp_position[:n], *(part(a) for a in (log.tcp_orientation, log.q, log.dq, log.tau, log.wrench))
    )


def _with_position(log: RobotStateLog, p: np.ndarray) -> RobotStateLog:
    return RobotStateLog(log.t, p, log.tcp_orientation, log.q, log.dq, log.tau, log.wrench)


@dataclass(frozen=True)
class Good:
    log: RobotStateLog
    truth: dict
    data: bytes  # the recording's file


# Each damage writes ``path`` from the good recording: (rng, Good, path).
def _flip_bits(rng, good, path):
    data = good.data
    out = bytearray(data)
    for at in rng.integers(0, len(out), rng.integers(1, 65)):
        out[at] ^= 1 << int(rng.integers(0, 8))
    path.write_bytes(bytes(out))


def _truncate(rng, good, path):
    data = good.data
    path.write_bytes(data[: int(rng.integers(0, len(data)))])


def _overwrite_span(rng, good, path):
    data = good.data
    at, n = int(rng.integers(0, len(data))), int(rng.integers(1, 4096))
    fill = bytes([int(rng.choice([0x00, 0xFF]))]) * n if rng.random() < 0.5 else rng.bytes(n)
    path.write_bytes(data[:at] + fill + data[at + n :])


def _insert_bytes(rng, good, path):
    data = good.data
    at = int(rng.integers(0, len(data)))
    path.write_bytes(data[:at] + rng.bytes(int(rng.integers(1, 512))) + data[at:])


def _garbage(rng, good, path):
    data = good.data
    head = data[:8] if rng.random() < 0.5 else b""  # MCAP magic, then nothing that makes sense
    path.write_bytes(head + rng.bytes(int(rng.integers(0, 20000))))


def _odd_values(rng, good, path):
    p = good.log.tcp_position.copy()
    kind = rng.integers(0, 5)
    if kind == 0:
        p *= 10.0 ** rng.uniform(-6, 6)  # another unit, or none
    elif kind == 1:
        p[rng.integers(0, len(p), rng.integers(1, len(p)))] = np.nan
    elif kind == 2:
        p[:] = rng.uniform(-1e300, 1e300)
    elif kind == 3:
        p[rng.integers(0, len(p), 20)] = rng.choice([np.inf, -np.inf, 1e30, -1e30])
    else:
        p = p[::-1].copy()
    write_recording(path, _with_position(good.log, p), START_NS + int(rng.integers(1, 10**12)), good.truth)


DAMAGES = [_flip_bits, _truncate, _overwrite_span, _insert_bytes, _garbage, _odd_values]


def _odd_name(rng, i: int) -> str:
    names = [
        f"Messung {i} (Kopie).mcap",
        f"{i}..{i}.mcap",
        f"ünï-{i}-名前.mcap",
        "x" * int(rng.integers(60, 200)) + f"{i}.mcap",
        f"a|b {i}.mcap",
        f"-{i}-.mcap",
        os.fsdecode(f"M\xfcller-{i}.mcap".encode("latin-1")),
        f"a_b{i}.mcap",
        f"a b{i}.mcap",
    ]
    return names[int(rng.integers(0, len(names)))]


@pytest.fixture(scope="module")
def short_good(small_session, tmp_path_factory) -> Good:
    """A good recording cut to its first 3 s (small files make hundreds cheap)."""
    src = small_session[2][0].path
    log, truth = _cut(read_recording(src).state, 3000), read_ground_truth(src)
    path = write_recording(tmp_path_factory.mktemp("good") / "good.mcap", log, START_NS, truth)
    return Good(log, truth, path.read_bytes())


@pytest.mark.slow
def test_random_damage_to_one_file_never_stops_the_others(short_good, home):
    # long: one seeded round of damage, processing and checks
    good = short_good
    resources = {"home": SkillbankHome(root=str(home.root))}
    written: dict[str, str] = {}  # relative path -> sha256 of every file dropped in
    damaged, goods = set(), set()
    with dg.instance_for_test() as instance:
        context = dg.build_sensor_context(instance=instance, resources=resources, definitions=defs)
        for batch in range(BATCHES):
            rng = np.random.default_rng(20261215 + batch)
            folder = home.inbox / f"batch{batch}"
            folder.mkdir(parents=True)
            for i in range(DAMAGED_PER_BATCH):
                name = _odd_name(rng, i) if rng.random() < 0.3 else f"damaged-{i}.mcap"
                DAMAGES[int(rng.integers(0, len(DAMAGES)))](rng, good, folder / name)
                damaged.add(f"inbox/batch{batch}/{name}")
            for i in range(GOOD_PER_BATCH):
                write_recording(
                    folder / f"good-{i}.mcap", good.log, START_NS + (batch * 10 + i + 1) * 10**9, good.truth
                )
                goods.add(f"inbox/batch{batch}/good-{i}.mcap")
            old = time.time() - 60  # copied in a minute ago: settled
            for path in folder.iterdir():
                os.utime(path, (old, old))
                written[path.relative_to(home.root).as_posix()] = _sha(path)

            tick = recordings_sensor(context)  # never raises, whatever the files are
            assert isinstance(tick, dg.SensorResult), tick
            for request in tick.dynamic_partitions_requests:
                instance.add_dynamic_partitions("recordings", list(request.partition_keys))
            results = [run_request(instance, r) for r in tick.run_requests]
            assert results and all(r.success for r in results), batch  # a bad recording fails only itself

        registered = {rel: entry["key"] for rel, entry in Registry(home).load().items()}
        errors, materialised = {}, {}
        for node in ("trajectories", "preprocessed"):
            for record in instance.fetch_materializations(dg.AssetKey(node), limit=10_000).records:
                m = record.asset_materialization
                materialised.setdefault(node, {})[m.partition] = {k: v.value for k, v in m.metadata.items()}
        lake = home.lake / "preprocessed"
        for rel in goods:
            assert len(pd.read_parquet(lake / f"{registered[rel]}.parquet")) > 100, rel
        quarantined = 0
        for rel in damaged:
            if rel in registered:  # processed: with data, or with what was wrong said in its metadata
                key = registered[rel]
                assert key in materialised["trajectories"] and key in materialised["preprocessed"], rel
                if len(pd.read_parquet(lake / f"{key}.parquet")) == 0:
                    said = materialised["trajectories"][key].get("error") or materialised["preprocessed"][key].get(
                        "error"
                    )
                    assert said, (rel, materialised["preprocessed"][key])
                    errors[rel] = said
            else:  # quarantined, with its reason beside it
                moved = home.quarantine / rel
                reason = json.loads(moved.with_name(moved.name + ".reason.json").read_text())
                assert reason["reason"], rel
                quarantined += 1
        assert quarantined and errors and len(damaged) >= 200  # the damage reached every outcome

        # nothing deleted or changed: every file dropped in is where it was or in quarantine, byte for byte
        for rel, sha in written.items():
            here, aside = home.root / rel, home.quarantine / rel
            assert _sha(here if here.exists() else aside) == sha, rel

        assert isinstance(recordings_sensor(context), dg.SkipReason)  # and the sensor goes on ticking
