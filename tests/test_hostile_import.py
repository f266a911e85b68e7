"""`skillbank import` against careless and hostile input: names that clash or cannot be file
names, labels that are markup, time and positions in the wrong unit, file names that are not
UTF-8. Nothing is ever silently replaced, one bad demonstration never stops the others, and
the input files are never changed."""

import hashlib
import json
import os
import re

import numpy as np
import pandas as pd
import pytest
from test_tabular import _demo

from skillbank.names import KEY_PATTERN
from skillbank.recordings import tabular
from skillbank.recordings.registry import Registry
from skillbank.recordings.tabular import import_tabular, tabular_meta


def _digest(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def _imported_dir(home):
    return home.raw / "imported"


def _listing(home) -> dict[str, str]:
    """Every file in raw/imported (hidden ones too: a temporary file left behind counts)."""
    folder = _imported_dir(home)
    return {name: _digest(folder / name) for name in sorted(os.listdir(folder))} if folder.is_dir() else {}


@pytest.fixture
def untouched():
    """Register input files; at the end of the test each must have the bytes it had."""
    seen = {}

    def register(*paths):
        for path in paths:
            seen[path] = _digest(path)
        return paths[0] if len(paths) == 1 else paths

    yield register
    for path, digest in seen.items():
        assert _digest(path) == digest, f"{path} was changed by the import"


def _cli(argv, capsys):
    from pipelines.app.cli import main

    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


# 1. names that clash -------------------------------------------------------------------


def test_ids_that_clean_to_the_same_name_get_files_of_their_own(home, tmp_path, untouched):
    csv = tmp_path / "demos.csv"
    pd.concat([_demo("a/b", "line_px"), _demo("a_b", "line_px", rate=40.0), _demo("a b", "line_px", rate=30.0)]).to_csv(
        csv, index=False
    )
    untouched(csv)
    result = import_tabular([csv], home.raw)
    assert [i["demo_id"] for i in result.imported] == ["a/b", "a_b", "a b"] and not result.rejected
    paths = [i["path"] for i in result.imported]
    assert len(set(paths)) == 3 and len(_listing(home)) == 3
    assert [tabular_meta(p)["demo_id"] for p in paths] == ["a/b", "a_b", "a b"]
    assert paths[1].endswith("/demos-a_b.parquet")  # a name that needs no cleaning stays as it is


def test_the_same_file_name_from_two_folders_replaces_nothing(home, tmp_path, untouched, capsys):
    files = []
    for week, rate in (("week1", 50.0), ("week2", 40.0)):
        (tmp_path / week).mkdir()
        files.append(tmp_path / week / "demos.csv")
        pd.concat([_demo(d, "line_px", rate=rate) for d in ("d1", "d2", "d3")]).to_csv(files[-1], index=False)
    untouched(*files)
    code, out, _ = _cli(["import", *map(str, files)], capsys)
    assert code == 0 and "6 demonstrations imported" in out
    listing = _listing(home)
    assert len(listing) == 6 and len(set(listing.values())) == 6
    shas = {tabular_meta(_imported_dir(home) / name)["source_sha256"] for name in listing}
    assert shas == {_digest(f) for f in files}


def test_importing_the_same_demonstrations_again_writes_nothing(home, tmp_path, untouched, capsys):
    csv = tmp_path / "demos.csv"
    pd.concat([_demo("d1", "line_px"), _demo("x/y", "")]).to_csv(csv, index=False)
    untouched(csv)
    first = import_tabular([csv], home.raw)
    assert len(first.imported) == 2
    before = _listing(home)
    stamps = {name: (_imported_dir(home) / name).stat().st_mtime_ns for name in before}
    again = import_tabular([csv], home.raw)
    assert again.imported == [] and again.rejected == []
    assert [a["path"] for a in again.already] == [i["path"] for i in first.imported]
    assert _listing(home) == before
    assert {name: (_imported_dir(home) / name).stat().st_mtime_ns for name in before} == stamps  # not even rewritten
    code, out, _ = _cli(["import", str(csv)], capsys)
    assert code == 0 and "already imported" in out and "0 demonstrations imported, 2 already imported" in out


def test_a_changed_file_imported_again_keeps_the_old_demonstrations(home, tmp_path, untouched):
    csv = tmp_path / "demos.csv"
    _demo("d1", "line_px").to_csv(csv, index=False)
    first = import_tabular([csv], home.raw).imported[0]["path"]
    old = _digest(first)
    _demo("d1", "line_px", rate=40.0).to_csv(csv, index=False)  # the same name, other samples
    untouched(csv)
    second = import_tabular([csv], home.raw).imported[0]["path"]
    assert second != first and _digest(first) == old and len(_listing(home)) == 2
    # a stranger's file in the way is not replaced either
    (_imported_dir(home) / "other-d1.parquet").write_bytes(b"not mine")
    other = tmp_path / "other.csv"
    _demo("d1", "line_px").to_csv(other, index=False)
    untouched(other)
    third = import_tabular([other], home.raw).imported[0]["path"]
    assert (
        not third.endswith("/other-d1.parquet")
        and (_imported_dir(home) / "other-d1.parquet").read_bytes() == b"not mine"
    )


# 2. ids that cannot be file names; all or nothing per demonstration --------------------

HARD_IDS = ["a" * 300, "!!!", "..", "../../etc/passwd", "a\x00b", "名前", ".hidden", "-x", "ok"]


def test_ids_that_cannot_be_file_names_become_bounded_registry_keys(home, tmp_path, untouched):
    table = pd.concat([_demo(d, "line_px", rate=50.0 + i) for i, d in enumerate(HARD_IDS)])
    parquet = tmp_path / "hard.parquet"
    table.to_parquet(parquet)
    untouched(parquet)
    result = import_tabular([parquet], home.raw)
    assert not result.rejected and [i["demo_id"] for i in result.imported] == HARD_IDS
    stems = [os.path.basename(i["path"])[: -len(".parquet")] for i in result.imported]
    assert len(set(stems)) == len(HARD_IDS)
    for stem, path in zip(stems, (i["path"] for i in result.imported)):
        assert KEY_PATTERN.match(stem) and ".." not in stem, stem
        assert os.path.dirname(path) == str(_imported_dir(home))
    assert "ok" in stems[-1] and stems[-1] == "hard-ok"
    registered = Registry(home).update()
    assert (
        sorted(registered.added) == sorted(stems) and not registered.quarantined
    )  # the registry keeps each name as its key


def test_one_demonstration_that_cannot_be_written_stops_nothing(home, tmp_path, untouched, monkeypatch):
    csv = tmp_path / "demos.csv"
    pd.concat([_demo(d, "line_px") for d in ("d1", "d2", "d3")]).to_csv(csv, index=False)
    untouched(csv)
    real = tabular.atomic_write_bytes

    def failing(path, data, **options):
        if "d2" in str(path):  # the disk is full for this one
            raise OSError(28, "No space left on device")
        return real(path, data, **options)

    monkeypatch.setattr(tabular, "atomic_write_bytes", failing)
    result = import_tabular([csv], home.raw)
    assert [i["demo_id"] for i in result.imported] == ["d1", "d3"]
    assert [(r["demo_id"], r["reason"]) for r in result.rejected] == [
        ("d2", "could not be imported (OSError: [Errno 28] No space left on device)")
    ]
    assert sorted(_listing(home)) == ["demos-d1.parquet", "demos-d3.parquet"]


def test_a_csv_that_is_not_utf8_is_refused_and_the_others_imported(home, tmp_path, untouched):
    latin = tmp_path / "latin.csv"
    text = _demo("M\u00fcller", "line_px").to_csv(index=False)
    latin.write_bytes(text.encode("latin-1"))
    good = tmp_path / "good.csv"
    _demo("d1", "line_px").to_csv(good, index=False)
    untouched(latin, good)
    result = import_tabular([latin, good], home.raw)
    assert [i["demo_id"] for i in result.imported] == ["d1"]
    [refused] = result.rejected
    assert refused["file"].endswith("latin.csv") and "not UTF-8" in refused["reason"]
    assert len(_listing(home)) == 1


def test_rows_without_a_demo_id_are_refused_not_imported_as_nan(home, tmp_path, untouched):
    csv = tmp_path / "blank.csv"
    pd.concat([_demo("", "line_px"), _demo("d1", "line_px")]).to_csv(csv, index=False)
    untouched(csv)
    result = import_tabular([csv], home.raw)
    assert [i["demo_id"] for i in result.imported] == ["d1"] and sorted(_listing(home)) == ["blank-d1.parquet"]
    assert [(r["demo_id"], r["reason"]) for r in result.rejected] == [
        ("", "200 rows without a demo_id (first at row 0)")
    ]


def test_a_file_with_a_header_and_no_rows_is_refused_not_passed_over(home, tmp_path, untouched):
    csv = tmp_path / "header.csv"
    csv.write_text("demo_id,skill,t,x,y,z\n")
    untouched(csv)
    result = import_tabular([csv], home.raw)
    assert result.imported == [] and [r["reason"] for r in result.rejected] == ["no rows: no demonstration to import"]


# 3. skill names ------------------------------------------------------------------------


def test_skill_labels_must_be_skill_names(home, tmp_path, untouched, capsys):
    csv = tmp_path / "labels.csv"
    labels = {"d1": "<img src=x onerror=alert(1)>", "d2": "Wipe Table", "d3": "", "d4": "wipe_table"}
    pd.concat([_demo(d, s) for d, s in labels.items()]).to_csv(csv, index=False)
    untouched(csv)
    code, out, err = _cli(["import", str(csv)], capsys)
    assert code == 0 and "2 demonstrations imported, 2 refused" in out
    assert "labels.csv [d1]: skill '<img src=x onerror=alert(1)>' is not a skill name" in err
    assert "labels.csv [d2]: skill 'Wipe Table' is not a skill name" in err
    kept = {
        tabular_meta(_imported_dir(home) / n)["demo_id"]: tabular_meta(_imported_dir(home) / n)["skill"]
        for n in _listing(home)
    }
    assert kept == {"d3": "", "d4": "wipe_table"}


def test_ids_are_shown_as_text(home, tmp_path, untouched, capsys):
    csv = tmp_path / "ids.csv"
    pd.concat([_demo("\x1b[31mred", "Bad"), _demo("x" * 300, "Bad")]).to_csv(csv, index=False)
    untouched(csv)
    code, _, err = _cli(["import", str(csv)], capsys)
    assert code == 1 and "\x1b" not in err and r"['\x1b[31mred']" in err
    assert all(len(line) < 400 for line in err.splitlines())


# 4. units ------------------------------------------------------------------------------


def _in_unit(demo, factor, integer=True):
    t = demo["t"] * factor
    return demo.assign(t=t.round().astype("int64") if integer else t)


@pytest.mark.parametrize("unit, factor, offset", [("ms", 1e3, 0), ("us", 1e6, 0), ("ns", 1e9, 1_700_000_000 * 10**9)])
def test_time_in_another_unit_is_refused_with_the_fix_and_imported_with_it(
    home, tmp_path, untouched, unit, factor, offset
):
    csv = tmp_path / f"in_{unit}.csv"
    demo = _in_unit(_demo("d1", "line_px", rate=100.0), factor)
    demo.assign(t=demo["t"] + offset).to_csv(csv, index=False)
    untouched(csv)
    result = import_tabular([csv], home.raw)
    assert result.imported == [] and _listing(home) == {}
    [refused] = result.rejected
    assert f"pass --time-unit {unit}" in refused["reason"] and "100 Hz if " + unit in refused["reason"], refused[
        "reason"
    ]
    assert "\n" not in refused["reason"]
    result = import_tabular([csv], home.raw, time_unit=unit)
    [done] = result.imported
    t = pd.read_parquet(done["path"])["t"]
    assert t.iloc[0] == 0 and t.iloc[-1] == pytest.approx(1.99)


def test_time_unit_messages_name_the_likely_unit(home, tmp_path):
    csv = tmp_path / "ms.csv"
    _in_unit(_demo("d1", "line_px", rate=1000.0, n=400), 1e3, integer=False).to_csv(csv, index=False)
    [refused] = import_tabular([csv], home.raw).rejected
    assert (
        refused["reason"] == "t looks like milliseconds (median step 1 = 1 kHz if ms, 1 Hz if s): pass --time-unit ms"
    )
    seconds = tmp_path / "seconds.csv"
    _demo("d1", "line_px", rate=100.0).to_csv(seconds, index=False)
    [refused] = import_tabular([seconds], home.raw, time_unit="ms").rejected  # seconds are not milliseconds either
    assert (
        refused["reason"] == "t looks like seconds (median step 0.01 = 100 Hz if s, 100 kHz if ms): pass --time-unit s"
    )


def test_a_time_span_longer_than_any_demonstration_is_refused(home, tmp_path, untouched):
    demo = _demo("d1", "line_px")
    demo.loc[demo.index[-1], "t"] = 5e6  # a gap of two months
    csv = tmp_path / "gap.csv"
    demo.to_csv(csv, index=False)
    untouched(csv)
    [refused] = import_tabular([csv], home.raw).rejected
    assert refused["reason"].startswith("t spans 5e+06 s") and "at most 600 s" in refused["reason"]
    assert _listing(home) == {}


def test_timestamps_and_durations_are_refused_unless_asked_for(home, tmp_path, untouched):
    demo = _demo("d1", "line_px")
    start = pd.Timestamp("2024-05-02T10:00:00Z")
    stamps = tmp_path / "stamps.parquet"
    demo.assign(t=start + pd.to_timedelta(demo["t"], unit="s")).to_parquet(stamps)
    durations = tmp_path / "durations.parquet"
    demo.assign(t=pd.to_timedelta(demo["t"], unit="s")).to_parquet(durations)
    iso = tmp_path / "iso.csv"
    demo.assign(t=(start + pd.to_timedelta(demo["t"], unit="s")).map(lambda s: s.isoformat())).to_csv(iso, index=False)
    untouched(stamps, durations, iso)
    result = import_tabular([stamps, durations, iso], home.raw)
    assert result.imported == [] and len(result.rejected) == 3 and _listing(home) == {}
    for refused in result.rejected:
        assert "column t holds timestamps" in refused["reason"] and "--time-unit timestamp" in refused["reason"], (
            refused
        )
    result = import_tabular([stamps, durations, iso], home.raw, time_unit="timestamp")
    assert len(result.imported) == 3 and not result.rejected
    for done in result.imported:
        t = pd.read_parquet(done["path"])["t"]
        assert t.iloc[0] == 0 and t.iloc[-1] == pytest.approx(3.98)
    [refused] = import_tabular([iso], home.raw, time_unit="ms").rejected  # date-times have their own unit
    assert "--time-unit timestamp" in refused["reason"]
    plain = tmp_path / "plain.csv"
    demo.to_csv(plain, index=False)
    [refused] = import_tabular([plain], home.raw, time_unit="timestamp").rejected
    assert "holds numbers, not timestamps" in refused["reason"]


def test_positions_in_millimetres_are_refused_with_the_fix_and_imported_with_it(home, tmp_path, untouched, capsys):
    demo = _demo("d1", "line_px")
    csv = tmp_path / "mm.csv"
    demo.assign(x=demo.x * 1000 + 400, y=demo.y * 1000, z=demo.z * 1000).to_csv(csv, index=False)
    untouched(csv)
    code, out, err = _cli(["import", str(csv)], capsys)
    assert code == 1 and "pass --position-unit mm" in err and "0.855 m" in err and _listing(home) == {}
    code, out, err = _cli(["import", str(csv), "--position-unit", "mm"], capsys)
    assert code == 0 and "1 demonstrations imported" in out
    [name] = _listing(home)
    out = pd.read_parquet(_imported_dir(home) / name)
    np.testing.assert_allclose(out["x"], demo.x + 0.4)
    np.testing.assert_allclose(out["z"], demo.z)


def test_the_time_unit_flag_of_the_command(home, tmp_path, untouched, capsys):
    csv = tmp_path / "ms.csv"
    _in_unit(_demo("d1", "line_px", rate=1000.0, n=400), 1e3).to_csv(csv, index=False)
    untouched(csv)
    code, out, err = _cli(["import", str(csv), "--time-unit", "ms", "--json"], capsys)
    answer = json.loads(out)
    assert code == 0 and len(answer["imported"]) == 1, err
    assert pd.read_parquet(answer["imported"][0]["path"])["t"].iloc[-1] == pytest.approx(0.399)


# 5. file names that are not UTF-8 ------------------------------------------------------


def test_a_file_name_that_is_not_utf8_imports(home, tmp_path, untouched, capsys):
    folder = os.fsencode(tmp_path)
    raw_name = os.path.join(folder, b"M\xfcller.csv")
    with open(raw_name, "wb") as f:
        f.write(_demo("d1", "line_px").to_csv(index=False).encode())
    path = os.fsdecode(raw_name)  # how Python names it: a surrogate escape for the byte \xfc
    untouched(path)
    code, out, err = _cli(["import", path], capsys)
    assert code == 0 and "1 demonstrations imported" in out, err
    assert "M\\xfcller.csv" in out
    [name] = _listing(home)
    assert KEY_PATTERN.match(name[: -len(".parquet")])
    meta = tabular_meta(_imported_dir(home) / name)
    assert meta["source_file"] == "M\\xfcller.csv"
    code, out, _ = _cli(["import", path, "--json"], capsys)
    assert code == 0 and json.loads(out)["already"][0]["file"].endswith("M\\xfcller.csv")
    assert not Registry(home).update().quarantined
    assert re.fullmatch(r"M_ller-d1-[0-9a-f]{10}\.parquet", name)
