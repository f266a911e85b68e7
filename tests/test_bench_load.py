"""The load benchmark's registration part, small: recordings dropped into the inbox at once
are all registered, over several sensor ticks when a tick may read only so much, each file
once, each tick's partitions in the instance, no run requested twice."""

import sys
from pathlib import Path

import dagster as dg

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import bench_load  # noqa: E402


def test_recordings_dropped_at_once_are_registered_once_over_capped_ticks(home, tmp_path, monkeypatch):
    import pipelines.sensors as sensors
    from skillbank.recordings.registry import Registry

    n = 100
    total = bench_load.drop_recordings(home, n, tmp_path / "sources")
    monkeypatch.setattr(
        sensors, "SETTLE_S", 0.0
    )  # just written: the benchmark waits for them to settle, the test need not
    monkeypatch.setattr(sensors, "MAX_BYTES_PER_TICK", total // 4)  # a tick reads a quarter: several ticks
    with dg.instance_for_test() as instance:
        reg = bench_load.register(home, instance)
        bench_load.check_registration(home, instance, reg, n)  # once each, partitions added, no run twice
    working, last = reg["ticks"][:-1], reg["ticks"][-1]
    assert "skip" in last and last["added"] == 0  # it ended because nothing was new
    assert 4 <= len(working) <= 6 and all(t["added"] and t["runs"] for t in working)
    size = {e["key"]: (home.root / rel).stat().st_size for rel, e in Registry(home).load().items()}
    assert all(sum(size[k] for k in t["keys"]) <= total // 4 for t in working)  # no tick read more than its budget
    assert [k for t in working for k in t["keys"]] == sorted(size)  # taken in file order, none left behind
