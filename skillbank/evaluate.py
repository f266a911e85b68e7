"""Evaluation of recognition on the simulated sessions, reproducing the thesis' protocol.

classification   the library from the expert's first recording of each skill, tested on
                 the expert's second recordings (the thesis: 100 %) and on non-expert
                 demonstrations of single skills
downsampling     the same model on test demonstrations downsampled further (the thesis:
                 the first error at x100, mirrored Z read as S)
rocket_variants  ROCKET, MINIROCKET and MULTIROCKET under Detach-ROCKET, fitted on both of the
                 expert's recordings of each skill (so SFD is validated on held-out
                 templates), tested on the non-expert demonstrations
novelty          one category left out of the library at a time; is each held-out
                 demonstration flagged as new? (the thesis' F1: lines 1.00, circle shapes
                 0.50, S-Z shapes 0.67, up-down 1.00), with and without SVD alignment
Inputs are the catalogue and the preprocessed tables; every model here is fitted for the
evaluation, never the production model.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from skillbank.augment import AugmentConfig, training_table
from skillbank.library import CHANNELS, LibraryConfig, build_library, to_library_series
from skillbank.preprocess import PreprocessConfig, preprocess
from skillbank.recognition import RecognitionConfig, fit_classifier, fit_novelty
from skillbank.rocket.transforms import KINDS

CATEGORIES = {
    "lines": ["line_py", "line_ny", "line_px", "diagonal_pxpy"],
    "circle shapes": ["circle_ccw", "circle_cw", "semicircle_ccw"],
    "S-Z shapes": ["s_shape", "z_mirrored"],
    "up-down": ["updown_y", "updown_z"],
}
MULTIROCKET_KERNELS = 6250  # sktime's default: ~50,000 features (4 pooling operators, series and differences)
THESIS_NOVELTY_F1 = {"lines": 1.00, "circle shapes": 0.50, "S-Z shapes": 0.67, "up-down": 1.00}


def split(catalogue: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """(templates: the expert's first recordings, expert held-out: the second ones, non-expert single skills)."""
    singles = catalogue[(catalogue["kind"] == "skill") & (catalogue["label"] != "")]
    library = singles[singles["role"] == "library"].sort_values("recording_id")
    first = library.groupby("label").head(1)
    return first, library.drop(first.index), singles[singles["role"] == "demo"]


def fit_evaluation_models(templates, preprocessed, library_config, augment, recognition):
    rows = [{**r, "source": "evaluation"} for r in templates.to_dict("records")]
    library = build_library(rows, preprocessed, library_config)
    training = training_table(library, augment)
    clf = fit_classifier(training, recognition)
    return library, clf, fit_novelty(clf, training, recognition)


def _series(tables, ids, length, alignment):
    return np.stack([to_library_series(tables[i], length, alignment).T for i in ids])


def classification(catalogue, preprocessed, recognition=RecognitionConfig(), augment=AugmentConfig(),
                   library_config=LibraryConfig()) -> tuple[pd.DataFrame, dict]:
    """One row per test demonstration: truth, prediction, novelty; and the fitted model."""
    templates, expert_test, novice_test = split(catalogue)
    if templates["label"].nunique() < 2:
        return pd.DataFrame(columns=["recording_id", "group", "demonstrator", "skill", "predicted", "correct", "novelty_score", "flagged_new"]), None
    library, clf, novelty = fit_evaluation_models(templates, preprocessed, library_config, augment, recognition)
    length, alignment = int(library["length"].iloc[0]), library_config.alignment
    rows = []
    for group, test in (("expert held-out", expert_test), ("non-expert", novice_test)):
        ids = [i for i in test["recording_id"] if i in preprocessed and len(preprocessed[i])]
        if not ids:
            continue
        kept = clf.kept_features(_series(preprocessed, ids, length, alignment))
        predicted = clf.classes_[clf.decision_from_kept(kept).argmax(axis=1)]
        scores = novelty.score(kept)
        truth = test.set_index("recording_id").loc[ids]
        for i, p, n in zip(ids, predicted, scores):
            rows.append({"recording_id": i, "group": group, "demonstrator": truth.loc[i, "demonstrator"],
                         "skill": truth.loc[i, "label"], "predicted": str(p), "correct": truth.loc[i, "label"] == p,
                         "novelty_score": float(n), "flagged_new": bool(n > novelty.threshold)})
    model = {"classifier": clf, "novelty": novelty, "length": length, "kept_features": clf.n_kept_,
             "features": int(clf.sfd_.n_active[0]), "fit_s": clf.timings_["fit_s"]}
    return pd.DataFrame(rows), model


def rocket_variants(catalogue, preprocessed, kinds=KINDS, recognition=RecognitionConfig(), augment=AugmentConfig(),
                    library_config=LibraryConfig()) -> pd.DataFrame:
    """One row per transform: features, kept features, fit times, accuracy on non-experts."""
    singles = catalogue[(catalogue["kind"] == "skill") & (catalogue["label"] != "")]
    templates, test = singles[singles["role"] == "library"], singles[singles["role"] == "demo"]
    test = test[test["recording_id"].isin([k for k, v in preprocessed.items() if len(v)])]
    if templates["label"].nunique() < 2 or test.empty:
        return pd.DataFrame(columns=["transform", "features", "kept_features", "fit_s", "non_expert_accuracy"])
    library = build_library([{**r, "source": "evaluation"} for r in templates.to_dict("records")], preprocessed, library_config)
    training = training_table(library, augment)
    series = _series(preprocessed, list(test["recording_id"]), int(library["length"].iloc[0]), library_config.alignment)
    rows = []
    for kind in kinds:
        kernels = MULTIROCKET_KERNELS if kind == "multirocket" else recognition.num_kernels
        clf = fit_classifier(training, replace(recognition, transform=kind, num_kernels=kernels))
        correct = clf.predict(series) == test["label"].to_numpy()
        rows.append({"transform": kind, "kernels": kernels,
                     "features": int(clf.sfd_.n_active[0]), "kept_features": clf.n_kept_,
                     "validation_accuracy": float(clf.sfd_.accuracy[clf.sfd_.selected]),
                     "fit_s": clf.timings_["fit_s"], "transform_s": clf.timings_["transform_s"], "sfd_s": clf.timings_["sfd_s"],
                     "test_demonstrations": len(test), "non_expert_accuracy": float(correct.mean())})
    return pd.DataFrame(rows)


def downsampling_sweep(catalogue, trajectories, model, factors=(10, 20, 50, 100, 200), alignment="centre") -> pd.DataFrame:
    """Accuracy on the expert's held-out recordings preprocessed at 1 kHz / factor."""
    _, expert_test, _ = split(catalogue)
    if model is None:
        return pd.DataFrame(columns=["factor", "rate_hz", "samples", "recording_id", "skill", "predicted", "correct"])
    clf, rows = model["classifier"], []
    for factor in factors:
        for _, r in expert_test.iterrows():
            table = trajectories.get(r["recording_id"])
            if table is None or not len(table):
                continue
            rate = 1000.0 / factor
            t, xyz = preprocess(table["t"].to_numpy(), table[list(CHANNELS)].to_numpy(), PreprocessConfig(target_rate_hz=rate, min_samples=4))
            series = to_library_series(pd.DataFrame(xyz, columns=list(CHANNELS)), model["length"], alignment)
            predicted = str(clf.predict(series.T[None])[0])
            rows.append({"factor": factor, "rate_hz": rate, "samples": len(t), "recording_id": r["recording_id"],
                         "skill": r["label"], "predicted": predicted, "correct": predicted == r["label"]})
    return pd.DataFrame(rows)


def novelty_leave_one_out(catalogue, preprocessed, recognition=RecognitionConfig(), augment=AugmentConfig(),
                          alignments=("centre", "svd")) -> pd.DataFrame:
    """Per category left out, alignment and test set (the expert's held-out recordings, as
    in the thesis, and those with the non-expert demonstrations): precision, recall, F1 of
    flagging the left-out category's demonstrations as new."""
    templates, expert_test, novice_test = split(catalogue)
    test = pd.concat([expert_test, novice_test])
    test = test[test["recording_id"].isin([k for k, v in preprocessed.items() if len(v)])]
    expert_only = test["recording_id"].isin(expert_test["recording_id"]).to_numpy()
    rows = []
    for alignment in alignments:
        for category, skills in CATEGORIES.items():
            kept_templates = templates[~templates["label"].isin(skills)]
            if kept_templates["label"].nunique() < 2 or not templates["label"].isin(skills).any():
                continue  # nothing to leave out, or too little left to classify
            library, clf, novelty = fit_evaluation_models(kept_templates, preprocessed, LibraryConfig(alignment=alignment), augment, recognition)
            series = _series(preprocessed, list(test["recording_id"]), int(library["length"].iloc[0]), alignment)
            scores = novelty.score(clf.kept_features(series))
            for test_set, rows_in in (("expert", expert_only), ("expert + non-expert", np.ones(len(test), dtype=bool))):
                flagged, truth = scores[rows_in] > novelty.threshold, test["label"].isin(skills).to_numpy()[rows_in]
                tp, fp, fn = int((flagged & truth).sum()), int((flagged & ~truth).sum()), int((~flagged & truth).sum())
                precision = tp / (tp + fp) if tp + fp else 0.0
                recall = tp / (tp + fn) if tp + fn else 0.0
                f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
                rows.append({"alignment": alignment, "held_out": category, "held_out_skills": ", ".join(skills),
                             "test_set": test_set, "test_demonstrations": int(rows_in.sum()),
                             "held_out_demonstrations": int(truth.sum()), "flagged": int(flagged.sum()),
                             "precision": precision, "recall": recall, "f1": f1, "thesis_f1": THESIS_NOVELTY_F1[category],
                             "kept_features": clf.n_kept_,
                             "median_score_held_out": float(np.median(scores[rows_in][truth])) if truth.any() else float("nan"),
                             "median_score_known": float(np.median(scores[rows_in][~truth])) if (~truth).any() else float("nan")})
    return pd.DataFrame(rows, columns=None if rows else ["alignment", "held_out", "test_set", "precision", "recall", "f1", "thesis_f1"])
