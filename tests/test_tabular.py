"""Tabular import: good demonstrations in, each bad one refused with a clear reason."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from skillbank.recordings.tabular import import_tabular, tabular_meta


def _demo(demo_id, skill, n=200, rate=50.0, dims=3):
    t = np.arange(n) / rate
    out = {"demo_id": demo_id, "skill": skill, "t": t, "x": 0.1 * np.cos(t), "y": 0.1 * np.sin(t)}
    if dims == 3:
        out["z"] = 0.2 + 0.0 * t
    out["gripper"] = np.linspace(0, 1, n)
    return pd.DataFrame(out)


def test_csv_with_a_bad_demonstration_among_good_ones(home, tmp_path):
    bad_values = _demo("d3", "circle_ccw")
    bad_values.loc[5, "x"] = np.inf
    unsorted = _demo("d4", "line_px")
    unsorted.loc[10, "t"] = 0.0
    short = _demo("d5", "line_px", n=4)
    table = pd.concat([_demo("d1", "circle_ccw"), _demo("d2", ""), bad_values, unsorted, short])
    csv = tmp_path / "lab demos.csv"
    table.to_csv(csv, index=False)

    result = import_tabular([csv], home.raw, role="library")
    assert [i["demo_id"] for i in result.imported] == ["d1", "d2"]
    reasons = {r["demo_id"]: r["reason"] for r in result.rejected}
    assert "'x' has 1 missing or non-finite" in reasons["d3"]
    assert "not sorted" in reasons["d4"] and "fewer than 10" in reasons["d5"]
    out = pd.read_parquet(result.imported[0]["path"])
    assert list(out.columns) == ["t", "x", "y", "z", "gripper"]
    meta = tabular_meta(result.imported[0]["path"])
    assert meta["skill"] == "circle_ccw" and meta["role"] == "library" and meta["source_file"] == "lab demos.csv"
    assert tabular_meta(result.imported[1]["path"])["skill"] == ""


def test_planar_parquet_and_whole_file_errors(home, tmp_path):
    flat = tmp_path / "flat.parquet"
    pd.concat(
        [
            _demo("a", "line_py", dims=2),
            _demo("b", "line_py", dims=2).assign(t=lambda d: d.t.where(d.index != 7, d.t.shift(1))),
        ]
    ).to_parquet(flat)
    no_y = tmp_path / "no_y.csv"
    _demo("a", "x").drop(columns=["y"]).to_csv(no_y, index=False)
    text = tmp_path / "text.csv"
    _demo("a", "x").astype({"x": str}).assign(x=lambda d: d.x.where(d.index != 3, "oops")).to_csv(text, index=False)
    result = import_tabular([flat, no_y, text, tmp_path / "absent.csv"], home.raw)
    assert [i["demo_id"] for i in result.imported] == ["a"]
    assert (pd.read_parquet(result.imported[0]["path"])["z"] == 0.0).all()  # planar: z = 0
    reasons = [(r["file"].split("/")[-1], r["demo_id"], r["reason"]) for r in result.rejected]
    assert ("flat.parquet", "b", "duplicate time stamps (first at t = 0.12 s)") in reasons
    assert any(f == "no_y.csv" and "missing columns: y" in why for f, _, why in reasons)
    assert any(f == "text.csv" and "'x' has values that are not numbers" in why for f, _, why in reasons)
    assert any(f == "absent.csv" and "cannot be read" in why for f, _, why in reasons)


@pytest.mark.slow
def test_import_command_then_run(home, tmp_path):
    csv = tmp_path / "demos.csv"
    pd.concat([_demo("one", "circle_ccw", n=400, rate=100.0), _demo("two", "circle_ccw", n=3)]).to_csv(csv, index=False)
    proc = subprocess.run(
        [sys.executable, "-m", "pipelines.app.cli", "import", str(csv), "--role", "library"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert "demos.csv [two]: 3 samples, fewer than 10" in proc.stderr
    assert "1 demonstrations imported, 1 refused" in proc.stdout
    run = subprocess.run([sys.executable, "-m", "pipelines.app.cli", "run", "--json"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    library = pd.read_parquet(home.lake / "skill_library.parquet")
    assert list(library["template_id"]) == ["demos-one"] and library["source"].iloc[0] == "imported:demos-one.parquet"
