"""Channels that are not positions: the import's statement, a library of six sensor channels
through the training set and the classifier, and the foreign-library report on a few
recordings of sktime's real BasicMotions and of the LASA Handwriting data set."""

from __future__ import annotations

import zlib

import numpy as np
import pandas as pd
import pytest

from skillbank.learning.augment import AugmentConfig, training_table
from skillbank.learning.library import SENSOR_ALIGNMENT, LibraryConfig, build_library, channels_of, series_of
from skillbank.learning.preprocess import preprocess
from skillbank.learning.recognition import RecognitionConfig, fit_classifier, fit_novelty, panel
from skillbank.recordings.tabular import (
    POSITIONS,
    check_tabular_recording,
    holds_positions,
    import_tabular,
    recorded_preprocess,
    recording_channels,
    tabular_meta,
)

SENSORS = ["acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z"]
SMALL = dict(recognition=RecognitionConfig(num_kernels=840), augment=AugmentConfig(per_template=10))


def _sensor_demo(demo_id: str, skill: str, amplitude: float, hz: float, rest_s: float = 2.0) -> pd.DataFrame:
    """10 s at 10 Hz: a still start (rest_s) then a wrist's shaking, accelerations of tens of m/s^2,
    which no position of an FR3 could be."""
    t = np.arange(100) / 10.0
    moving = t >= rest_s
    rng = np.random.default_rng(zlib.crc32(f"{demo_id}/{skill}".encode()))
    columns = {
        c: 9.81 * (i == 2) + moving * amplitude * np.sin(2 * np.pi * hz * t + i) + 0.05 * rng.standard_normal(100)
        for i, c in enumerate(SENSORS)
    }
    return pd.DataFrame({"demo_id": demo_id, "skill": skill, "t": t, **columns})


def test_an_import_of_sensor_channels_is_recorded_as_such_and_kept_whole(tmp_path):
    demo = _sensor_demo("d1", "shake", 30.0, 1.5)
    path = tmp_path / "watch.csv"
    demo.to_csv(path, index=False)
    # as positions it is refused: no x, y; with x, y of these values, far beyond the FR3's reach
    assert "missing columns: x, y" in import_tabular([path], tmp_path / "raw").rejected[0]["reason"]
    as_positions = demo.rename(columns={"acc_x": "x", "acc_y": "y", "acc_z": "z"})
    as_positions.to_csv(tmp_path / "positions.csv", index=False)
    assert (
        "beyond the FR3's reach" in import_tabular([tmp_path / "positions.csv"], tmp_path / "raw").rejected[0]["reason"]
    )

    result = import_tabular([path], tmp_path / "raw", role="library", sensor_channels=SENSORS)
    assert not result.rejected and len(result.imported) == 1
    recording = result.imported[0]["path"]
    meta = tabular_meta(recording)
    assert recording_channels(meta) == tuple(SENSORS) and not holds_positions(meta) and meta["position_dims"] == 0
    assert check_tabular_recording(recording) is None
    table = pd.read_parquet(recording)
    assert list(table.columns) == ["t", *SENSORS]
    settings = recorded_preprocess(meta)
    assert not settings.trim_by_speed and not settings.upsample
    t, series = preprocess(table["t"].to_numpy(), table[SENSORS].to_numpy(), settings)
    assert len(t) == 100 and t[0] == 0.0 and series.shape == (100, 6)  # the still start is kept, at its own 10 Hz
    assert import_tabular([path], tmp_path / "raw", role="library", sensor_channels=SENSORS).already  # the same again

    # a position recording's metadata says nothing new: positions, as before
    assert recording_channels({}) == POSITIONS and holds_positions({})
    with pytest.raises(ValueError, match="channel"):
        import_tabular([path], tmp_path / "raw", sensor_channels=["acc_x", "acc_x"])
    with pytest.raises(ValueError, match="position_unit"):
        import_tabular([path], tmp_path / "raw", sensor_channels=SENSORS, position_unit="mm")


def test_the_import_command_takes_sensor_channels(tmp_path, monkeypatch, capsys):
    from pipelines.app.cli import main

    monkeypatch.setenv("SKILLBANK_HOME", str(tmp_path / "home"))
    path = tmp_path / "watch.csv"
    _sensor_demo("d1", "shake", 30.0, 1.5).to_csv(path, index=False)
    assert main(["import", str(path), "--sensor-channels", ",".join(SENSORS), "--json"]) == 0
    assert '"rejected": []' in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["import", str(path), "--sensor-channels", "t,acc_x"])
    with pytest.raises(SystemExit):
        main(["import", str(path), "--sensor-channels", ",".join(SENSORS), "--position-unit", "mm"])


def test_a_library_of_six_sensor_channels_trains_a_classifier():
    demos = {
        f"{skill}{k}": _sensor_demo(f"{skill}{k}", skill, amplitude, hz)
        for skill, amplitude, hz in (("still", 0.2, 0.5), ("walk", 5.0, 1.0), ("run", 20.0, 2.5))
        for k in range(2)
    }
    tables = {key: d[["t", *SENSORS]] for key, d in demos.items()}
    templates = [
        {"recording_id": key, "label": d["skill"].iloc[0], "source": "test", "sha256": key} for key, d in demos.items()
    ]
    library = build_library(templates, tables, LibraryConfig(alignment=SENSOR_ALIGNMENT, channels=tuple(SENSORS)))
    assert channels_of(library) == tuple(SENSORS) and series_of(library).shape == (6, 100, 6)
    # as recorded: the amplitude that tells running from standing is kept
    assert np.allclose(series_of(library)[library["template_id"] == "still0"][0], tables["still0"][SENSORS].to_numpy())
    training = training_table(library, SMALL["augment"])
    assert channels_of(training) == tuple(SENSORS) and panel(training).shape == (60, 6, 100)
    clf = fit_classifier(training, SMALL["recognition"], library)
    novelty = fit_novelty(clf, training, SMALL["recognition"], library)
    assert list(clf.predict(panel(library))) == list(library["skill"])
    assert np.isfinite(novelty.threshold_)


def test_the_default_library_is_of_positions():
    t = np.linspace(0, 2, 200)
    table = pd.DataFrame({"t": t, "x": np.cos(t), "y": np.sin(t), "z": 0 * t})
    library = build_library(
        [{"recording_id": "a", "label": "arc", "source": "test", "sha256": "a"}], {"a": table}, LibraryConfig()
    )
    assert channels_of(library) == ("x", "y", "z") and library["alignment"].iloc[0] == "centre"
    assert channels_of(library.drop(columns="channels")) == (
        "x",
        "y",
        "z",
    )  # a table from before channels were recorded
    with pytest.raises(ValueError, match="channels"):
        LibraryConfig(channels=("x", "x"))


def test_the_foreign_library_report_on_a_few_basic_motions_and_lasa_shapes():
    from skillbank.evaluation.foreign import FOREIGN_COLUMNS, NOVELTY_GROUPS, foreign_library, left_out_groups

    table, calibrated = foreign_library(per_class=3, classes=4, **SMALL)
    assert list(table.columns) == list(FOREIGN_COLUMNS)
    motions, lasa = table[table["data_set"] == "BasicMotions"], table[table["data_set"] == "LASA"]
    assert list(motions["test"]) == ["classification"] + ["novelty"] * 4 and not motions["untouched"].any()
    assert set(motions["held_out"]) == {"", "badminton", "running", "standing", "walking"}
    assert (motions["n"] == 12).all() and (motions.loc[motions["test"] == "novelty", "n_held_out"] == 3).all()
    assert motions["accuracy"].iloc[0] >= 0.75  # chance is 0.25
    assert calibrated["BasicMotions"]["classification"]["alignment"] == SENSOR_ALIGNMENT
    assert calibrated["BasicMotions"]["classification"]["length"] == 100
    # LASA: planar positions in mm, imported as positions: centred, x y z with z = 0
    groups = left_out_groups(["angle", "bendedline", "cshape", "doublebendedline"], NOVELTY_GROUPS)
    assert lasa["untouched"].all() and list(lasa["test"]) == ["classification"] + ["novelty"] * len(groups)
    assert list(lasa["held_out"]) == ["", *(", ".join(g) for g in groups)]
    assert (lasa["templates"].iloc[0] == 8) and (lasa["n"] == 12).all()  # two templates and three tests per shape
    assert lasa["accuracy"].iloc[0] >= 0.75
    assert calibrated["LASA"]["classification"]["alignment"] == "centre"
    assert calibrated["LASA"]["classification"]["channels"] == ["x", "y", "z"]
    novelty = table[table["test"] == "novelty"]
    assert novelty["f1"].between(0, 1).all()
    # the chosen detector's F1 is its candidate's
    for r in novelty.itertuples():
        assert r.f1 == (r.f1_dtw if r.novelty_method == "dtw" else r.f1_lof)


def test_lasa_shapes_are_left_out_in_seeded_groups():
    from skillbank.evaluation.foreign import left_out_groups

    skills = [f"s{i:02d}" for i in range(26)]
    groups = left_out_groups(skills, 5)
    assert len(groups) == 5 and sorted(s for g in groups for s in g) == skills and {len(g) for g in groups} == {5, 6}
    assert groups == left_out_groups(list(reversed(skills)), 5)  # the order given does not matter
    assert left_out_groups(skills[:3], 5) == [["s00"], ["s01"], ["s02"]]
