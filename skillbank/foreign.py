"""A library that is not ours: real recordings nobody here simulated, through `skillbank import`.

The data: sktime's bundled BasicMotions (a smartwatch's 3-axis accelerometer and 3-axis
gyroscope at 10 Hz, 10 s of standing, running, walking or badminton; 40 TRAIN and 40 TEST
recordings of four people). It goes the way a user's data goes: written as tabular files
(one row per sample), imported with ``import_tabular`` saying its channels are sensor
channels, read back and preprocessed with the settings each recording asks for. Then the
production code path (``fit_evaluation_models``: library, training set, classifier, novelty
detector calibrated from the library) with the production parameters: nothing is set for
this data set.

classification   the library of every TRAIN recording, each TEST recording classified
novelty          each activity left out of the library in turn: are its TEST recordings
                 flagged new (and the others not)?

The report's columns (``COLUMNS``): ``test`` (classification | novelty), ``held_out`` (the
activity left out; empty for classification), ``n`` (TEST recordings scored), ``n_held_out``
(of them, of the left-out activity), ``flagged`` (flagged new), ``accuracy`` (of the skill,
over the recordings of activities in the library) with ``accuracy_ci_low`` /
``accuracy_ci_high``, ``precision``, ``recall``, ``f1`` of flagging the left-out activity
with ``f1_ci_low`` / ``f1_ci_high`` (percentile bootstrap 95 %), ``novelty_method`` (the
detector that library's own skills chose, ``recognition.fit_novelty``), ``threshold`` (the
novelty threshold calibrated from that library), ``templates`` (in the library), ``kept_features``
(after feature detachment).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from skillbank.augment import AugmentConfig
from skillbank.evaluate import _series, bootstrap_interval, fit_evaluation_models, flag_scores
from skillbank.home import Home
from skillbank.library import SENSOR_ALIGNMENT, LibraryConfig
from skillbank.preprocess import PreprocessConfig, preprocess
from skillbank.recognition import RecognitionConfig
from skillbank.recordings.registry import sha256_of
from skillbank.recordings.tabular import (
    holds_positions, import_tabular, recorded_preprocess, recording_channels, tabular_meta,
)

DATA_SET = "BasicMotions"
CHANNELS = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")  # the order of the .ts file's dimensions
RATE_HZ = 10.0
SPLITS = {"TRAIN": "library", "TEST": "demo"}  # split -> the role it is imported with
COLUMNS = ["test", "held_out", "n", "n_held_out", "flagged", "accuracy", "accuracy_ci_low", "accuracy_ci_high",
           "precision", "recall", "f1", "f1_ci_low", "f1_ci_high", "novelty_method", "threshold", "templates", "kept_features"]


def basic_motions(split: str, per_class: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(series (n, 6, 100), activity names) of one split, the first ``per_class`` of each
    activity when given (the files ship with sktime: nothing is downloaded)."""
    from sktime.datasets import load_basic_motions

    X, y = load_basic_motions(split=split.lower(), return_type="numpy3D")
    y = np.char.lower(np.asarray(y).astype(str))
    if per_class is not None:
        keep = np.concatenate([np.flatnonzero(y == label)[:per_class] for label in np.unique(y)])
        X, y = X[np.sort(keep)], y[np.sort(keep)]
    return X, y


def write_tables(folder: Path, per_class: int | None = None) -> dict[str, Path]:
    """Each split as the CSV a user would give `skillbank import`: one row per sample,
    demo_id, skill, t (s), the six channels. {split: path}."""
    paths = {}
    for split in SPLITS:
        X, y = basic_motions(split, per_class)
        n, _, length = X.shape
        table = pd.DataFrame({"demo_id": np.repeat([f"{split.lower()}{i:02d}" for i in range(n)], length),
                              "skill": np.repeat(y, length), "t": np.tile(np.arange(length) / RATE_HZ, n),
                              **{c: X[:, k, :].ravel() for k, c in enumerate(CHANNELS)}})
        paths[split] = Path(folder) / f"{DATA_SET}_{split}.csv"
        table.to_csv(paths[split], index=False)
    return paths


def imported_recordings(home: Home, base: PreprocessConfig = PreprocessConfig()):
    """(catalogue: recording_id, label, role, sha256, positions; {recording_id: preprocessed
    table}; channels) of what was imported into ``home``, each preprocessed with the settings
    it recorded."""
    rows, tables, channels = [], {}, None
    for path in sorted((home.raw / "imported").glob("*.parquet")):
        meta = tabular_meta(path)
        channels = channels or recording_channels(meta)
        if recording_channels(meta) != channels:
            raise ValueError(f"{path.name}: channels {recording_channels(meta)}, not {channels} as the others")
        table = pd.read_parquet(path)
        t, series = preprocess(table["t"].to_numpy(), table[list(channels)].to_numpy(), recorded_preprocess(meta, base))
        tables[path.stem] = pd.DataFrame({"t": t, **{c: series[:, i] for i, c in enumerate(channels)}})
        rows.append({"recording_id": path.stem, "label": meta["skill"], "role": meta["role"], "sha256": sha256_of(path),
                     "positions": holds_positions(meta)})
    return pd.DataFrame(rows), tables, channels


def _scored(templates, tables, tests, library_config, augment, recognition):
    """Fit on ``templates`` as the production models are; (predicted skills, novelty
    scores) of the ``tests`` recordings, the library and the two models."""
    library, clf, novelty = fit_evaluation_models(templates, tables, library_config, augment, recognition)
    series = _series(tables, list(tests["recording_id"]), int(library["length"].iloc[0]), library_config.alignment,
                     library_config.channels)
    kept = clf.kept_features(series)
    predicted = clf.classes_[clf.decision_from_kept(kept).argmax(axis=1)].astype(str)
    return predicted, novelty.score_demonstrations(series, kept), library, clf, novelty


def foreign_library(per_class: int | None = None, recognition: RecognitionConfig = RecognitionConfig(),
                    augment: AugmentConfig = AugmentConfig()) -> tuple[pd.DataFrame, dict]:
    """The report (one row for classification, one per left-out activity; columns in the
    module's docstring) and what the models calibrated ({"classification": {...},
    "novelty": {activity: {...}}, "run_s": ...}). ``per_class``: a few recordings of each
    activity per split (tests), else all."""
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="skillbank-foreign-") as tmp:
        home = Home(Path(tmp) / "home")
        files = write_tables(Path(tmp), per_class)
        for split, role in SPLITS.items():
            result = import_tabular([files[split]], home.raw, role=role, sensor_channels=list(CHANNELS))
            if result.rejected:
                raise ValueError(f"{DATA_SET} {split}: refused on import: {result.rejected[0]}")
        catalogue, tables, channels = imported_recordings(home)
    positions = bool(catalogue["positions"].all())
    # the import's statement decides the library's channels and invariance, not this data set
    library_config = LibraryConfig(alignment="centre" if positions else SENSOR_ALIGNMENT, channels=channels)
    train, test = catalogue[catalogue["role"] == "library"], catalogue[catalogue["role"] == "demo"]
    truth = test["label"].to_numpy()

    predicted, scores, library, clf, novelty = _scored(train, tables, test, library_config, augment, recognition)
    correct = predicted == truth
    low, high = bootstrap_interval(correct)
    rows = [{"test": "classification", "held_out": "", "n": len(test), "n_held_out": 0, "flagged": int((scores > novelty.threshold_).sum()),
             "accuracy": float(correct.mean()), "accuracy_ci_low": low, "accuracy_ci_high": high,
             "novelty_method": novelty.method, "threshold": novelty.threshold_, "templates": len(library), "kept_features": clf.n_kept_}]
    calibrated = {"classification": {"channels": list(channels), "alignment": library_config.alignment,
                                     "length": int(library["length"].iloc[0]), "features": int(clf.sfd_.n_active[0]),
                                     "kept_features": clf.n_kept_, "novelty": novelty.calibration_},
                  "novelty": {}}

    for activity in sorted(set(train["label"])):
        kept_train = train[train["label"] != activity]
        predicted, scores, library, clf, novelty = _scored(kept_train, tables, test, library_config, augment, recognition)
        flagged, new = scores > novelty.threshold_, truth == activity
        precision, recall, f1 = flag_scores(flagged, new)
        f1_low, f1_high = bootstrap_interval(np.arange(len(new)), lambda i: flag_scores(flagged[i.astype(int)], new[i.astype(int)])[2])
        known = predicted[~new] == truth[~new]
        low, high = bootstrap_interval(known)
        rows.append({"test": "novelty", "held_out": activity, "n": len(test), "n_held_out": int(new.sum()), "flagged": int(flagged.sum()),
                     "accuracy": float(known.mean()), "accuracy_ci_low": low, "accuracy_ci_high": high,
                     "precision": precision, "recall": recall, "f1": f1, "f1_ci_low": f1_low, "f1_ci_high": f1_high,
                     "novelty_method": novelty.method, "threshold": novelty.threshold_, "templates": len(library),
                     "kept_features": clf.n_kept_})
        calibrated["novelty"][activity] = novelty.calibration_
    calibrated["run_s"] = time.perf_counter() - started
    return pd.DataFrame(rows, columns=COLUMNS), calibrated
