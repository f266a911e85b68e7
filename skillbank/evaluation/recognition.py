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
evaluation, never the production model. Templates always come from the dev split (the
default plan); every test set is scored on both splits, each row saying which (``split``),
so the held-out figures are of recordings no choice looked at.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from skillbank.columns import Column, Columns, frame
from skillbank.learning.augment import AugmentConfig, training_table
from skillbank.learning.library import CHANNELS, LibraryConfig, build_library, to_library_series
from skillbank.learning.novelty import NoveltyDetector
from skillbank.learning.preprocess import PreprocessConfig, preprocess
from skillbank.learning.recognition import RecognitionConfig, fit_classifier, fit_novelty
from skillbank.learning.rocket.detach import DetachRocketClassifier
from skillbank.learning.rocket.transforms import KINDS
from skillbank.learning.template_distance import TemplateDistance
from skillbank.progress import Progress

CATEGORIES = {
    "lines": ["line_py", "line_ny", "line_px", "diagonal_pxpy"],
    "circle shapes": ["circle_ccw", "circle_cw", "semicircle_ccw"],
    "S-Z shapes": ["s_shape", "z_mirrored"],
    "up-down": ["updown_y", "updown_z"],
}
MULTIROCKET_KERNELS = 6250  # sktime's default: ~50,000 features (4 pooling operators, series and differences)
THESIS_NOVELTY_F1 = {"lines": 1.00, "circle shapes": 0.50, "S-Z shapes": 0.67, "up-down": 1.00}


def _split_of(catalogue: pd.DataFrame) -> pd.Series:
    return catalogue["split"] if "split" in catalogue else pd.Series("dev", index=catalogue.index)


def protocol(catalogue: pd.DataFrame) -> tuple[pd.DataFrame, list[tuple[str, str, pd.DataFrame]]]:
    """The thesis' protocol on both splits: (templates: the dev expert's first recording of
    each skill; test sets [(split, group, recordings)]: on dev the expert's second recordings
    and the non-experts' single skills; on the held-out plan its expert's and its
    non-experts' single skills, none of which any choice looked at)."""
    singles = catalogue[(catalogue["kind"] == "skill") & (catalogue["label"] != "")]
    split = _split_of(singles)
    library = singles[(singles["role"] == "library") & (split == "dev")].sort_values("recording_id")
    first = library.groupby("label").head(1)
    held = singles[split == "heldout"]
    tests = [
        ("dev", "expert held-out", library.drop(first.index)),
        ("dev", "non-expert", singles[(singles["role"] == "demo") & (split == "dev")]),
        ("heldout", "expert held-out", held[held["role"] == "library"]),
        ("heldout", "non-expert", held[held["role"] == "demo"]),
    ]
    return first, [(sp, group, test) for sp, group, test in tests if len(test)]


def bootstrap_interval(
    values, statistic=np.mean, level: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """The percentile bootstrap interval of ``statistic`` over ``values`` (one per test
    demonstration or boundary): resampled with replacement, seeded, so a report is the same
    every time. (nan, nan) for no values."""
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    stats = np.array([statistic(values[rng.integers(0, len(values), len(values))]) for _ in range(resamples)])
    tail = (1 - level) / 2 * 100
    return float(np.percentile(stats, tail)), float(np.percentile(stats, 100 - tail))


def fit_evaluation_models(templates, preprocessed, library_config, augment, recognition):
    rows = [{**r, "source": "evaluation"} for r in templates.to_dict("records")]
    library = build_library(rows, preprocessed, library_config)
    training = training_table(library, augment)
    clf = fit_classifier(training, recognition, library)
    return library, clf, fit_novelty(clf, training, recognition, library, clf.training_kept_)


def library_panel(tables, ids, length, alignment, channels=CHANNELS):
    """The recordings ``ids`` of ``tables`` (recording id -> preprocessed table) as one panel
    (n, channels, length) of library series, as the classifier takes them."""
    return np.stack([to_library_series(tables[i], length, alignment, channels).T for i in ids])


THESIS_PROTOCOL = "one template per skill"  # the thesis': the expert's first recording of each skill
LIBRARY_PROTOCOL = "every template"  # as in production: every recording of the library


def _test_rows(clf, novelty, library, alignment, preprocessed, tests, protocol: str) -> list[dict]:
    length = int(library["length"].iloc[0])
    rows, templates = [], set(library["template_id"])
    for split, group, test in tests:
        ids = [i for i in test["recording_id"] if i in preprocessed and len(preprocessed[i]) and i not in templates]
        if not ids:
            continue
        series = library_panel(preprocessed, ids, length, alignment)
        kept = clf.kept_features(series)
        predicted = clf.classes_[clf.decision_from_kept(kept).argmax(axis=1)]
        scores = novelty.score_demonstrations(series, kept)
        truth = test.set_index("recording_id").loc[ids]
        for i, p, n in zip(ids, predicted, scores):
            rows.append(
                {
                    "recording_id": i,
                    "protocol": protocol,
                    "split": split,
                    "group": group,
                    "demonstrator": truth.loc[i, "demonstrator"],
                    "true_skill": truth.loc[i, "label"],
                    "predicted_skill": str(p),
                    "correct": truth.loc[i, "label"] == p,
                    "novelty_score": float(n),
                    "flagged_new": bool(n > novelty.threshold_),
                }
            )
    return rows


@dataclass(frozen=True)
class EvaluationModel:
    """The model ``classification`` fitted on the thesis' protocol, and what it is."""

    classifier: DetachRocketClassifier
    novelty: NoveltyDetector | TemplateDistance
    length: int  # of its library series
    kept_features: int  # after feature detachment
    features: int  # before
    fit_s: float  # the classifier's fit


CLASSIFICATION_COLUMNS: Columns = {
    "recording_id": "the test demonstration",
    "protocol": "one template per skill (the thesis': the expert's first recording of each skill) "
    "or every template (as the production model is trained)",
    "split": "dev or heldout",
    "group": "the test group: expert held-out or non-expert",
    "demonstrator": "who demonstrated",
    "true_skill": "the skill demonstrated (ground truth)",
    "predicted_skill": "the skill the classifier recognised",
    "correct": "predicted_skill == true_skill",
    "novelty_score": "the novelty detector's score (above its threshold: looks new)",
    "flagged_new": "flagged as a possible new skill",
}
ROCKET_VARIANT_COLUMNS: Columns = {
    "transform": "ROCKET, MINIROCKET or MULTIROCKET under Detach-ROCKET",
    "split": "dev or heldout",
    "kernels": "convolution kernels of the transform",
    "features": "features the transform makes",
    "kept_features": "features kept by sequential feature detachment",
    "validation_accuracy": "accuracy on the validation set the detachment is chosen on",
    "fit_s": Column("fit time (transform, detachment, refit)", "s"),
    "transform_s": Column("time of the transform within the fit", "s"),
    "sfd_s": Column("time of the sequential feature detachment", "s"),
    "test_demonstrations": "demonstrations tested on",
    "non_expert_accuracy": "accuracy on the non-expert single skills",
}
DOWNSAMPLING_COLUMNS: Columns = {
    "factor": "test recordings downsampled by this factor from 1 kHz",
    "rate_hz": Column("their rate", "Hz"),
    "samples": "samples of the downsampled demonstration",
    "recording_id": "the test demonstration (the expert's held-out recordings)",
    "split": "dev or heldout",
    "true_skill": "the skill demonstrated (ground truth)",
    "predicted_skill": "the skill the thesis-protocol model recognised",
    "correct": "predicted_skill == true_skill",
}
NOVELTY_COLUMNS: Columns = {
    "method": "the novelty detector: dtw (template distance, the default) or lof (the thesis')",
    "chosen": "the detector the library's own skills chose (novelty_method auto)",
    "alignment": "the library's alignment: none, centre or svd",
    "held_out": "the category left out of the library",
    "held_out_skills": "its skills, comma-separated",
    "split": "dev or heldout",
    "test_set": "expert (the thesis' test) or expert + non-expert",
    "test_demonstrations": "demonstrations tested",
    "held_out_demonstrations": "of them, of the left-out category",
    "flagged": "demonstrations flagged new",
    "precision": "flagged that are of the left-out category",
    "recall": "of the left-out category, flagged",
    "f1": "F1 of flagging the left-out category",
    "f1_ci_low": "lower end of its bootstrap 95 % interval",
    "f1_ci_high": "upper end of its bootstrap 95 % interval",
    "thesis_f1": "the thesis' F1 for this category (expert test set)",
    "kept_features": "features the classifier kept (the LOF's space)",
    "median_score_held_out": "median novelty score of the left-out category's demonstrations",
    "median_score_known": "median novelty score of the library's skills' demonstrations",
}


def classification(
    catalogue, preprocessed, recognition=RecognitionConfig(), augment=AugmentConfig(), library_config=LibraryConfig()
) -> tuple[pd.DataFrame, EvaluationModel | None]:
    """One row per test demonstration and protocol: truth, prediction, novelty; and the
    fitted model of the thesis' protocol (None with fewer than two skills). Two protocols: the thesis' (a library of the
    expert's first recordings) and the library's (every recording of the dev library, as
    the production model is trained; its own recordings are not tested)."""
    templates, tests = protocol(catalogue)
    if templates["label"].nunique() < 2:
        return frame([], CLASSIFICATION_COLUMNS), None
    library, clf, novelty = fit_evaluation_models(templates, preprocessed, library_config, augment, recognition)
    rows = _test_rows(clf, novelty, library, library_config.alignment, preprocessed, tests, THESIS_PROTOCOL)
    singles = catalogue[(catalogue["kind"] == "skill") & (catalogue["label"] != "")]
    every = singles[(singles["role"] == "library") & (_split_of(singles) == "dev")]
    if len(every) > len(templates):
        whole = fit_evaluation_models(every, preprocessed, library_config, augment, recognition)
        rows += _test_rows(
            whole[1], whole[2], whole[0], library_config.alignment, preprocessed, tests, LIBRARY_PROTOCOL
        )
    model = EvaluationModel(
        classifier=clf,
        novelty=novelty,
        length=int(library["length"].iloc[0]),
        kept_features=clf.n_kept_,
        features=int(clf.sfd_.n_active[0]),
        fit_s=clf.timings_["fit_s"],
    )
    return frame(rows, CLASSIFICATION_COLUMNS), model


def rocket_variants(
    catalogue,
    preprocessed,
    kinds=KINDS,
    recognition=RecognitionConfig(),
    augment=AugmentConfig(),
    library_config=LibraryConfig(),
) -> pd.DataFrame:
    """One row per transform: features, kept features, fit times, accuracy on non-experts."""
    singles = catalogue[(catalogue["kind"] == "skill") & (catalogue["label"] != "")]
    split = _split_of(singles)
    templates = singles[(singles["role"] == "library") & (split == "dev")]
    tests = [
        (name, test[test["recording_id"].isin([k for k, v in preprocessed.items() if len(v)])])
        for name, test in (
            ("dev", singles[(singles["role"] == "demo") & (split == "dev")]),
            ("heldout", singles[(singles["role"] == "demo") & (split == "heldout")]),
        )
    ]
    tests = [(name, test) for name, test in tests if len(test)]
    if templates["label"].nunique() < 2 or not tests:
        return frame([], ROCKET_VARIANT_COLUMNS)
    library = build_library(
        [{**r, "source": "evaluation"} for r in templates.to_dict("records")], preprocessed, library_config
    )
    training = training_table(library, augment)
    length = int(library["length"].iloc[0])
    series = {
        name: library_panel(preprocessed, list(test["recording_id"]), length, library_config.alignment)
        for name, test in tests
    }
    rows = []
    for kind in kinds:
        kernels = MULTIROCKET_KERNELS if kind == "multirocket" else recognition.num_kernels
        clf = fit_classifier(training, replace(recognition, transform=kind, num_kernels=kernels), library)
        for name, test in tests:  # one fit, scored on each split
            correct = clf.predict(series[name]) == test["label"].to_numpy()
            rows.append(
                {
                    "transform": kind,
                    "split": name,
                    "kernels": kernels,
                    "features": int(clf.sfd_.n_active[0]),
                    "kept_features": clf.n_kept_,
                    "validation_accuracy": float(clf.sfd_.accuracy[clf.sfd_.selected]),
                    "fit_s": clf.timings_["fit_s"],
                    "transform_s": clf.timings_["transform_s"],
                    "sfd_s": clf.timings_["sfd_s"],
                    "test_demonstrations": len(test),
                    "non_expert_accuracy": float(correct.mean()),
                }
            )
    return frame(rows, ROCKET_VARIANT_COLUMNS)


def downsampling_sweep(
    catalogue, trajectories, model: EvaluationModel | None, factors=(10, 20, 50, 100, 200), alignment="centre"
) -> pd.DataFrame:
    """Accuracy on the expert's held-out recordings preprocessed at 1 kHz / factor."""
    experts = [(split, test) for split, group, test in protocol(catalogue)[1] if group == "expert held-out"]
    if model is None:
        return frame([], DOWNSAMPLING_COLUMNS)
    clf, rows = model.classifier, []
    for factor, (split, test) in ((f, e) for f in factors for e in experts):
        for _, r in test.iterrows():
            table = trajectories.get(r["recording_id"])
            if table is None or not len(table):
                continue
            rate = 1000.0 / factor
            t, xyz = preprocess(
                table["t"].to_numpy(),
                table[list(CHANNELS)].to_numpy(),
                PreprocessConfig(target_rate_hz=rate, min_samples=4),
            )
            series = to_library_series(pd.DataFrame(xyz, columns=list(CHANNELS)), model.length, alignment)
            predicted = str(clf.predict(series.T[None])[0])
            rows.append(
                {
                    "factor": factor,
                    "rate_hz": rate,
                    "samples": len(t),
                    "recording_id": r["recording_id"],
                    "split": split,
                    "true_skill": r["label"],
                    "predicted_skill": predicted,
                    "correct": predicted == r["label"],
                }
            )
    return frame(rows, DOWNSAMPLING_COLUMNS)


def flag_scores(flagged: np.ndarray, truth: np.ndarray) -> tuple[float, float, float]:
    """(precision, recall, F1) of flagging the ``truth`` items (0 where undefined)."""
    tp, fp, fn = int((flagged & truth).sum()), int((flagged & ~truth).sum()), int((~flagged & truth).sum())
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    return precision, recall, 2 * precision * recall / (precision + recall) if precision + recall else 0.0


NOVELTY_VARIANTS = (("auto", "centre"), ("dtw", "svd"))  # (novelty_method, alignment): the default first


def novelty_leave_one_out(
    catalogue,
    preprocessed,
    recognition=RecognitionConfig(),
    augment=AugmentConfig(),
    variants=NOVELTY_VARIANTS,
    say: Callable[[str], object] | None = None,
) -> pd.DataFrame:
    """Per category left out, novelty method, alignment and test set (the expert's held-out
    recordings, as in the thesis, and those with the non-expert demonstrations): precision,
    recall, F1 of flagging the left-out category's demonstrations as new. With "auto", both
    detectors it chose between are scored, ``chosen`` saying which one the model keeps.
    ``say`` gets a line of progress every few seconds."""
    templates, tests = protocol(catalogue)
    usable = [k for k, v in preprocessed.items() if len(v)]
    test = (
        pd.concat([t.assign(split=sp, group=g) for sp, g, t in tests])
        if tests
        else pd.DataFrame(columns=["recording_id"])
    )
    test = test[test["recording_id"].isin(usable)].reset_index(drop=True)
    # a category can be left out when it has templates and at least two skills stay
    left_out = {
        category: skills
        for category, skills in CATEGORIES.items()
        if templates["label"].isin(skills).any() and templates[~templates["label"].isin(skills)]["label"].nunique() >= 2
    }
    fits = [(m, a, c, s) for m, a in variants for c, s in left_out.items()] if not test.empty else []
    progress = Progress("novelty models", len(fits), say or (lambda line: None), unit="fitted")
    rows = []
    for method, alignment, category, skills in fits:
        library, clf, novelty = fit_evaluation_models(
            templates[~templates["label"].isin(skills)],
            preprocessed,
            LibraryConfig(alignment=alignment),
            augment,
            replace(recognition, novelty_method=method),
        )
        series = library_panel(preprocessed, list(test["recording_id"]), int(library["length"].iloc[0]), alignment)
        kept = clf.kept_features(series)
        for detector in getattr(novelty, "candidates_", {novelty.method: novelty}).values():
            scores = detector.score_demonstrations(series, kept)
            rows += _novelty_rows(detector, detector is novelty, scores, test, skills, alignment, category, clf)
        progress.advance()
    return frame(rows, NOVELTY_COLUMNS)


def _novelty_rows(novelty, chosen: bool, all_scores, test, skills, alignment, category, clf) -> list[dict]:
    """The novelty report's rows of one detector of one left-out category."""
    rows = []
    for split in ("dev", "heldout"):
        in_split = (test["split"] == split).to_numpy()
        expert_only = in_split & (test["group"] == "expert held-out").to_numpy()
        for test_set, rows_in in (("expert", expert_only), ("expert + non-expert", in_split)):
            if not rows_in.any():
                continue
            scores = all_scores[rows_in]
            flagged, truth = scores > novelty.threshold_, test["label"].isin(skills).to_numpy()[rows_in]
            precision, recall, f1 = flag_scores(flagged, truth)
            f1_low, f1_high = bootstrap_interval(
                np.arange(len(truth)),
                lambda i, flagged=flagged, truth=truth: flag_scores(flagged[i.astype(int)], truth[i.astype(int)])[2],
            )
            rows.append(
                {
                    "method": novelty.method,
                    "chosen": chosen,
                    "alignment": alignment,
                    "held_out": category,
                    "held_out_skills": ", ".join(skills),
                    "split": split,
                    "test_set": test_set,
                    "test_demonstrations": int(rows_in.sum()),
                    "held_out_demonstrations": int(truth.sum()),
                    "flagged": int(flagged.sum()),
                    "precision": precision,
                    "recall": recall,
                    "f1": f1,
                    "f1_ci_low": f1_low,
                    "f1_ci_high": f1_high,
                    "thesis_f1": THESIS_NOVELTY_F1[category],
                    "kept_features": clf.n_kept_,
                    "median_score_held_out": float(np.median(scores[truth])) if truth.any() else float("nan"),
                    "median_score_known": float(np.median(scores[~truth])) if (~truth).any() else float("nan"),
                }
            )
    return rows
