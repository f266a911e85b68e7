"""Careless and hostile input beyond the damaged-input corpus: copies in progress, files
that break the checks themselves, demonstrations too long to allocate, and skill names that
are markup, each failing only itself."""

import json
import os

import numpy as np
import pandas as pd
import pytest
from conftest import another_take

from skillbank.learning.library import MAX_TEMPLATE_S, LibraryConfig, build_library, refused_templates
from skillbank.learning.preprocess import PreprocessConfig, PreprocessError, preprocess
from skillbank.recordings.registry import Registry


def test_a_file_that_grows_while_it_is_read_is_left_for_the_next_look(small_session, home, monkeypatch):
    """A copy still in progress: the size, time and hash registered are of the same bytes."""
    import skillbank.recordings.registry as registry_module

    good = small_session[2][0].path
    path = another_take(good, home.inbox / "copying.mcap")
    full = path.read_bytes()
    path.write_bytes(full[: len(full) // 2])
    os.utime(path, ns=(1, 1))
    real = registry_module.sha256_of

    def copier_writes_on(p):  # the copy goes on between the registry's look and its hash
        if p == path and p.stat().st_size < len(full):
            p.write_bytes(full)
        return real(p)

    monkeypatch.setattr(registry_module, "sha256_of", copier_writes_on)
    first = Registry(home).update()
    assert first.unsettled == ["inbox/copying.mcap"] and not first.added and not first.quarantined
    second = Registry(home).update()
    (entry,) = Registry(home).load().values()
    assert second.added == ["copying"] and entry["size"] == len(full) and entry["sha256"] == real(path)


def test_a_file_that_breaks_the_checks_is_quarantined_and_the_others_go_on(small_session, home, monkeypatch):
    import skillbank.recordings.registry as registry_module

    good = small_session[2][0].path
    for name in ("a.mcap", "b.mcap", "c.mcap"):
        another_take(good, home.inbox / name, later_s=ord(name[0]))
    real = registry_module.recording_problem

    def checks_that_break_on_b(p):  # whatever a file does to the checks (a bug in a library it meets)
        if p.name == "b.mcap":
            raise MemoryError("cannot allocate 3.7 TiB")
        return real(p)

    monkeypatch.setattr(registry_module, "recording_problem", checks_that_break_on_b)
    update = Registry(home).update()
    assert sorted(update.added) == ["a", "c"]
    assert update.quarantined == {"inbox/b.mcap": "could not be checked (MemoryError: cannot allocate 3.7 TiB)"}
    reason = json.loads((home.quarantine / "inbox" / "b.mcap.reason.json").read_text())
    assert "MemoryError" in reason["reason"] and (home.quarantine / "inbox" / "b.mcap").exists()


@pytest.mark.parametrize("unit", [1e3, 1e6, 1e9])
def test_a_demonstration_too_long_to_allocate_is_refused_before_anything_is(unit):
    t = np.arange(2000) * 1e-3  # 2 s at 1 kHz ...
    x = np.column_stack([0.4 + 0.1 * np.sin(3 * t), 0.1 * np.cos(3 * t), np.full_like(t, 0.2)])
    assert len(preprocess(t, x)[0]) > 100
    with pytest.raises(PreprocessError, match="longer than the 600 s a demonstration may last"):
        preprocess(t * unit, x)  # ... with its time in ms, us or ns read as seconds
    with pytest.raises(PreprocessError, match="longer than the 1 s"):  # the bound is a parameter
        preprocess(t, x, PreprocessConfig(max_duration_s=1.0))


def _table(seconds: float, rate_hz: float = 100.0) -> pd.DataFrame:
    t = np.arange(int(seconds * rate_hz)) / rate_hz
    return pd.DataFrame({"t": t, "x": np.sin(t), "y": np.cos(t), "z": 0.0})


def test_the_library_refuses_names_that_are_no_skill_names_and_templates_longer_than_a_skill():
    payload = '<img src=x onerror="alert(1)">'
    templates = [
        {"recording_id": rid, "label": label, "source": "test", "sha256": rid}
        for rid, label in (("ok", "wipe_table"), ("markup", payload), ("upper", "Wipe"), ("long", "wipe_table"))
    ]
    tables = {"ok": _table(5), "markup": _table(5), "upper": _table(5), "long": _table(MAX_TEMPLATE_S + 10)}
    refused = refused_templates(templates, tables)
    assert sorted(refused) == ["long", "markup", "upper"]
    assert repr(payload) in refused["markup"] and "not a skill name" in refused["markup"]
    assert f"at most {MAX_TEMPLATE_S:g} s" in refused["long"]
    library = build_library(templates, tables, LibraryConfig())
    assert list(library["template_id"]) == ["ok"] and library["length"].iloc[0] == len(tables["ok"])


def test_a_decision_file_that_breaks_the_checks_is_refused_and_the_others_are_kept(home, monkeypatch):
    """Not only a DecisionError: whatever a file does to the intake (a name that is not UTF-8,
    a check that fails for it), it ends in rejected/ with its reason and the rest goes on."""
    from test_annotations import decision, write_proposal

    import skillbank.review.store as store
    from skillbank.review.store import AnnotationFolders, intake

    proposal = write_proposal(home.lake)
    folders = AnnotationFolders(home.annotations)
    good = folders.submit(decision(proposal))
    odd = folders.inbox / os.fsdecode("M\xfcller.json".encode("latin-1"))
    odd.write_bytes(good.read_bytes().replace(b'"note": ""', b'"note": "odd"'))
    os.utime(odd, (1, 1))  # oldest, so taken first: it must not stop the one after it
    real = store.check_decision

    def breaks_on_the_odd_one(d, lake):
        if d.note == "odd":
            raise KeyError("proposal_id")
        return real(d, lake)

    monkeypatch.setattr(store, "check_decision", breaks_on_the_odd_one)  # where intake looks it up
    kept, refused = intake(folders, home.lake)
    assert len(kept) == 1 and list(refused) == ["M\\xfcller.json"]
    assert "could not be checked (KeyError: 'proposal_id')" in refused["M\\xfcller.json"]
    (moved,) = [p for p in folders.rejected.iterdir() if not p.name.endswith(".reason.txt")]
    assert moved.read_bytes().endswith(b"}") and "KeyError" in (
        folders.rejected / (moved.name + ".reason.txt")
    ).read_text(errors="replace")
