"""Faults: a writer killed half-way leaves the old table, and readers of the lake during
writes see the old table or the new one, never a mix. (A killed `skillbank run` is in
tests/test_pipeline.py, a daemon restart in tests/test_dagster_dev.py.)"""

import io
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pyarrow.dataset as ds

from skillbank.io import atomic_write_bytes


def _parquet(n: int, value: float) -> bytes:
    buffer = io.BytesIO()
    pd.DataFrame({"t": np.arange(n) / 100.0, "x": np.full(n, value)}).to_parquet(buffer, index=False)
    return buffer.getvalue()


def test_a_writer_killed_before_its_rename_leaves_the_old_table(tmp_path):
    table = tmp_path / "lake" / "preprocessed" / "rec-1.parquet"
    old = atomic_write_bytes(table, _parquet(100, 1.0)).read_bytes()
    # the writer stops for good inside fsync (after the bytes, before the rename): killed there
    script = textwrap.dedent(f"""
        import os, time, numpy as np, pandas as pd, io
        os.fsync = lambda fd: (open({str(tmp_path / "syncing")!r}, 'w').close(), time.sleep(120))
        from skillbank.io import atomic_write_bytes
        buffer = io.BytesIO()
        pd.DataFrame({{"t": np.arange(10**6) / 100.0, "x": 2.0}}).to_parquet(buffer)
        atomic_write_bytes(__import__("pathlib").Path({str(table)!r}), buffer.getvalue())
    """)
    writer = subprocess.Popen([sys.executable, "-c", script])
    deadline = time.monotonic() + 60
    while not (tmp_path / "syncing").exists():
        assert writer.poll() is None and time.monotonic() < deadline, "the writer never got to its fsync"
        time.sleep(0.05)
    writer.send_signal(signal.SIGKILL)
    writer.wait()
    assert table.read_bytes() == old  # the old table, whole
    leftovers = [p.name for p in table.parent.iterdir() if p != table]
    assert leftovers and all(name.startswith(".rec-1.parquet.") and name.endswith(".tmp") for name in leftovers)
    assert ds.dataset(table.parent).to_table().num_rows == 100  # a dataset reader skips the hidden leftover
    atomic_write_bytes(table, _parquet(7, 3.0))  # the re-run writes over it
    assert len(pd.read_parquet(table)) == 7


def _keep_writing(folder: str, rounds: int) -> None:
    tables = [_parquet(50_000, 1.0), _parquet(80_000, 2.0)]
    for i in range(rounds):
        atomic_write_bytes(os.path.join(folder, "rec-1.parquet"), tables[i % 2])
        atomic_write_bytes(os.path.join(folder, f"rec-{2 + i % 5}.parquet"), tables[(i + 1) % 2])


def test_readers_see_the_old_table_or_the_new_one_never_a_mix(tmp_path):
    folder = tmp_path / "preprocessed"
    atomic_write_bytes(folder / "rec-1.parquet", _parquet(50_000, 1.0))
    writer = multiprocessing.get_context("spawn").Process(target=_keep_writing, args=(str(folder), 150))
    writer.start()
    seen, datasets = set(), 0
    try:
        while writer.is_alive() or not seen:
            one = pd.read_parquet(folder / "rec-1.parquet")
            assert (len(one), one["x"].nunique()) in ((50_000, 1), (80_000, 1)), "a torn table"
            seen.add(len(one))
            whole = ds.dataset(folder, format="parquet").to_table()  # the folder as an analyst reads it
            assert whole.num_rows % 10_000 == 0 and set(np.unique(whole["x"].to_numpy())) <= {1.0, 2.0}
            datasets += 1
    finally:
        writer.join(timeout=60)
    assert writer.exitcode == 0
    assert seen == {50_000, 80_000} and datasets > 5  # both versions were read while the writer ran


def test_an_exclusive_write_never_replaces_a_file_even_when_two_writers_race(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from skillbank.io import atomic_write_bytes

    target = tmp_path / "one.parquet"

    def write(i):
        try:
            atomic_write_bytes(target, f"writer {i}".encode() * 1000, exclusive=True)
            return i
        except FileExistsError:
            return None

    with ThreadPoolExecutor(8) as pool:
        won = [i for i in pool.map(write, range(32)) if i is not None]
    assert len(won) == 1 and target.read_bytes() == f"writer {won[0]}".encode() * 1000
    assert [p.name for p in tmp_path.iterdir()] == ["one.parquet"]  # no temporary file left behind
