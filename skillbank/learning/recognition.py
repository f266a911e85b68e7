"""Skill recognition end to end: fit the classifier and the novelty detector on a training
set, store them, and classify new demonstrations with what is stored.

A demonstration is classified the way templates were made: trimmed and downsampled
(``preprocess``), resampled to the library's length with the library's invariance
(``to_library_series``), then Detach-ROCKET for the skill and LOF for novelty.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from skillbank.io import atomic_write_bytes
from skillbank.learning.augment import validation_table
from skillbank.learning.calibration import SegmentCalibration
from skillbank.learning.library import CHANNELS, SERIES_FORMAT, channels_of, pieces_as_library_series, series_of
from skillbank.learning.model_store import ModelError, load_model, make_current, read_manifest, save_model
from skillbank.learning.novelty import NoveltyDetector
from skillbank.learning.preprocess import PreprocessConfig, preprocess
from skillbank.learning.rocket.detach import DetachRocketClassifier
from skillbank.learning.template_distance import TemplateDistance
from skillbank.parameters import setting
from skillbank.segmentation.change_points import (
    Segmentation,
    SegmentConfig,
    SegmentError,
    merge_same_skill,
    min_size_samples,
    refine_by_score,
    segment,
    segment_by_scores,
)

CLASSIFIER, DETECTOR = "skill_classifier", "novelty_detector"
LEARNT_SEGMENTATION = "segmentation_settings"  # under models/: settings learnt from people's cuts, per model
REFINE_STEP_S = 0.1  # candidate positions of a refined change point, s apart


@dataclass(frozen=True)
class RecognitionConfig:
    transform: str = setting("minirocket", "minirocket (the one a model can be saved with), rocket or multirocket")
    num_kernels: int = setting(10000, "kernels of the transform")
    drop_fraction: float = setting(0.05, "SFD: fraction of the active features detached per step")
    trade_off: float = setting(0.02, "SFD: the classifier's step maximises accuracy + trade_off x fraction detached")
    # Detach-ROCKET's default; the docs say why the novelty detector sees a later step
    novelty_trade_off: float = setting(0.1, "SFD: the same for the (later) step whose features LOF sees")
    min_kept_fraction: float = setting(0.02, "SFD keeps at least this fraction of the features")
    novelty_min_kept_fraction: float = setting(0.005, "LOF sees at least this fraction of the features")
    random_state: int = setting(0, "seed of the kernels and the validation split")
    n_jobs: int = setting(2, "threads of the transform, in the fit and in every prediction")
    # "dtw": template_distance.py; "lof": novelty.py; "auto": fit_novelty
    novelty_method: str = setting(
        "auto",
        "'dtw': distance to the nearest template; 'lof': the thesis' LOF on the features; "
        "'auto': the one of the two that separates the library's own skills better",
    )
    novelty_false_alarm_rate: float = setting(
        0.05,
        "the novelty threshold, calibrated from the library, flags this fraction "
        "of unseen demonstrations of known skills",
    )
    n_neighbors: int = setting(0, "LOF neighbours; 0: the samples of the smallest skill")


def panel(training: pd.DataFrame) -> np.ndarray:
    """(n_series, channels, length) from a library or training-set table."""
    return series_of(training).transpose(0, 2, 1)


def model_version(training: pd.DataFrame, config: RecognitionConfig, preprocess: PreprocessConfig) -> str:
    """What a model depends on: the training set (its templates, which carry the library's
    settings and series format in their version, and every augmentation's parameters), the
    parameters, and the preprocessing its templates were made with (a model of 50 Hz series
    is not the model of 100 Hz ones, even at one library length)."""
    described = [c for c in training.columns if c not in channels_of(training)]
    signature = training[described].to_json(orient="values")
    settings = json.dumps([asdict(config), asdict(preprocess)], sort_keys=True)
    return hashlib.sha256(f"{signature}{settings}".encode()).hexdigest()[:16]


def fit_classifier(
    training: pd.DataFrame, config: RecognitionConfig, library: pd.DataFrame | None = None
) -> DetachRocketClassifier:
    """With the ``library`` the training set was augmented from, feature detachment is
    validated on its held-out templates replayed with more variability than the training
    set has (augment.validation_table); without, on their training augmentations."""
    clf = DetachRocketClassifier(
        config.transform,
        config.num_kernels,
        config.drop_fraction,
        config.trade_off,
        random_state=config.random_state,
        n_jobs=config.n_jobs,
        min_kept_fraction=config.min_kept_fraction,
    )

    def validation(template_ids):
        stressed = validation_table(library, training, template_ids)
        return panel(stressed), stressed["skill"].to_numpy()

    return clf.fit(
        panel(training),
        training["skill"].to_numpy(),
        groups=training["template_id"].to_numpy(),
        validation=None if library is None else validation,
    )


def novelty_columns(clf: DetachRocketClassifier, config: RecognitionConfig) -> np.ndarray:
    """Which of the classifier's kept features LOF sees: those still active at the SFD step
    ``novelty_trade_off`` would choose (never an earlier step than the classifier's)."""
    trade_off = (
        config.novelty_trade_off if clf.trade_off_ else 0.0
    )  # as the classifier's (see DetachRocketClassifier.fit)
    floor = int(np.ceil(config.novelty_min_kept_fraction * clf.sfd_.n_active[0]))
    step = max(clf.sfd_.selected, clf.sfd_.step_for(trade_off, floor))
    return clf.sfd_.mask(step)[clf.feature_mask_]


NOVELTY_METHODS = ("auto", "dtw", "lof")


def separation(detector: NoveltyDetector | TemplateDistance) -> float:
    """How well a detector tells the library's skills apart inside the library itself, in
    its calibration: the AUC of its scores of left-out skills against known ones (a skill
    left out of the library in turn, a template scored against the rest); -1 without it."""
    value = detector.calibration_.get("auc", np.nan)
    return float(value) if np.isfinite(value) else -1.0


def fit_novelty(
    clf: DetachRocketClassifier,
    training: pd.DataFrame,
    config: RecognitionConfig,
    library: pd.DataFrame | None = None,
    training_features: np.ndarray | None = None,
) -> NoveltyDetector | TemplateDistance:
    """The novelty detector ``config.novelty_method`` names. "dtw" needs the ``library`` (its
    templates are what a demonstration is compared with). For "lof", with the ``library``
    the threshold is calibrated on its templates replayed with more variability than the
    training set has (as the classifier's SFD is validated). "auto" (the default) fits both
    and keeps the one that separates the library's own skills better (``separation``; a tie
    goes to dtw): the distance to a template suits shapes drawn at any speed, LOF on the
    features suits signals whose phase wanders (a library of sensor recordings); both are
    kept in ``candidates_`` of the one chosen, with their separations in its calibration.
    ``training_features``: ``clf.kept_features`` of the training set, when the caller has
    them (``clf.training_kept_`` of a classifier just fitted on it)."""
    if config.novelty_method not in NOVELTY_METHODS:
        raise ValueError(f"novelty_method must be one of {NOVELTY_METHODS}, not {config.novelty_method!r}")
    if config.novelty_method == "auto":
        candidates = {
            m: fit_novelty(clf, training, replace(config, novelty_method=m), library, training_features)
            for m in ("dtw", "lof")
        }
        separations = {m: separation(d) for m, d in candidates.items()}
        chosen = candidates["dtw"] if separations["dtw"] >= separations["lof"] else candidates["lof"]
        chosen.calibration_ = {**chosen.calibration_, "chosen_by": "separation", "separations": separations}
        chosen.candidates_ = candidates
        return chosen
    if config.novelty_method == "dtw":
        if library is None:
            raise ValueError("the dtw novelty detector compares with the library's templates: give the library")
        # the training augmentations stand in for a second template of a skill that has one
        return TemplateDistance(None, config.novelty_false_alarm_rate).fit(
            series_of(library),
            library["skill"].to_numpy(),
            library["template_id"].to_numpy(),
            (series_of(training), training["template_id"].to_numpy()),
        )
    detector = NoveltyDetector(
        config.n_neighbors or None, None, novelty_columns(clf, config), config.novelty_false_alarm_rate
    )
    unseen = None
    if library is not None:
        stressed = validation_table(library, training, library["template_id"])
        unseen = (clf.kept_features(panel(stressed)), stressed["template_id"].to_numpy())
    if training_features is None:
        training_features = clf.kept_features(panel(training))
    return detector.fit(training_features, training["skill"].to_numpy(), training["template_id"].to_numpy(), unseen)


def save_classifier(
    models: Path,
    version: str,
    clf: DetachRocketClassifier,
    config: RecognitionConfig,
    library: dict,
    preprocess: PreprocessConfig,
) -> Path:
    """Stored, not yet current: it becomes current with its novelty detector (``save_novelty``).
    With it, how its inputs are made, so that what it classifies is made the same way:
    ``library`` (the series ``length`` and ``alignment``), the library series format, and
    the ``preprocess`` settings its templates were preprocessed with."""
    params = {**asdict(config), **library, "series_format": SERIES_FORMAT, "preprocess": asdict(preprocess)}
    return save_model(models, CLASSIFIER, version, clf.to_arrays(), params, current=False)


def load_classifier(models: Path, version: str | None = None) -> tuple[DetachRocketClassifier, dict]:
    arrays, manifest = load_model(models, CLASSIFIER, version)
    n_jobs = int(manifest["params"].get("n_jobs", RecognitionConfig.n_jobs))  # the threads it was fitted with
    return DetachRocketClassifier.from_arrays(
        arrays, transform=manifest["params"]["transform"], n_jobs=n_jobs
    ), manifest


def save_novelty(
    models: Path,
    version: str,
    novelty: NoveltyDetector | TemplateDistance,
    segmentation: dict | None = None,
    current: bool = True,
) -> Path:
    """The detector of the classifier ``version``, with the segmentation calibrated for them
    (skillbank.learning.calibration.SegmentCalibration as a dict); then, unless ``current``
    is False (a candidate for the promotion gate), both become the current models together
    (``promote``)."""
    params = {
        "method": novelty.method,
        "threshold": novelty.threshold_,
        "calibration": novelty.calibration_,
        "segmentation": segmentation or {},
    }
    if isinstance(novelty, TemplateDistance):
        arrays = novelty.to_arrays()
    else:
        arrays = {"training_features": novelty.training_features_, "columns": np.asarray(novelty.columns, dtype=bool)}
        params["n_neighbors"] = novelty.n_neighbors_
    path = save_model(models, DETECTOR, version, arrays, params, current=False)
    if current:
        promote(models, version)
    return path


def promote(models: Path, version: str) -> None:
    """The classifier and detector ``version`` become the current models, together, so
    `classify` never finds one without the other."""
    make_current(models, CLASSIFIER, version)
    make_current(models, DETECTOR, version)


@dataclass(frozen=True)
class Classification:
    """What the models say of one demonstration or piece (``Recognizer.classify``)."""

    skill: str  # the recognised skill: the best decision score, unless the templates name another (named_by)
    scores: Mapping[str, float]  # the classifier's decision score of each library skill, in its class order
    novelty_score: float  # the novelty detector's: above its threshold the piece looks like no library skill
    novel: bool  # flagged as a possible new skill
    named_by: str = "classifier"  # "template": the templates named it without doubt, and not the classifier's best

    @property
    def decision_score(self) -> float:
        """The decision score of the recognised skill."""
        return self.scores[self.skill]

    @property
    def ranked(self) -> list[tuple[str, float]]:
        """(skill, decision score) of every library skill, best first."""
        return sorted(self.scores.items(), key=lambda kv: -kv[1])

    def to_dict(self) -> dict[str, Any]:
        """As `skillbank classify --json` writes it."""
        return {
            "skill": self.skill,
            "scores": dict(self.scores),
            "novelty_score": self.novelty_score,
            "novel": self.novel,
            "named_by": self.named_by,
        }


@dataclass(frozen=True)
class RecognizedSegment:
    """One segment of a ``RecognizedSegmentation``: its span and what the models say of it."""

    start_s: float  # its first sample, s on the recording's clock
    end_s: float  # its last sample (the next segment's first), s
    start_sample: int  # first sample of the preprocessed series
    end_sample: int  # one past its last sample
    classification: Classification

    def to_dict(self) -> dict[str, Any]:
        """As `skillbank segment --json` writes it."""
        return {"start_s": self.start_s, "end_s": self.end_s, **self.classification.to_dict()}


@dataclass(frozen=True)
class RecognizedSegmentation(Segmentation):
    """``Recognizer.segment``'s answer: the change points (after merging and refining) and
    how they were found, and every segment recognised."""

    merged: int = 0  # change points dropped because both neighbours were named the same skill
    binseg_candidates: int | None = None  # binseg at a count: the kernel's cuts the classifier chose among
    segments: tuple[RecognizedSegment, ...] = ()  # in time order


@dataclass
class Recognizer:
    classifier: DetachRocketClassifier
    novelty: NoveltyDetector | TemplateDistance
    length: int
    alignment: str
    preprocess: PreprocessConfig
    version: str
    segmentation: SegmentConfig | None = (
        None  # calibrated from the library (skillbank.learning.calibration); segment's default
    )
    channels: tuple[str, ...] = CHANNELS  # the library's channels, in the order of a series' columns

    def classify_series(self, series: list[np.ndarray]) -> list[Classification]:
        """For library series (length, channels): skill, scores per skill, novelty score and flag.

        The skill is the classifier's best score, except where the template distance names
        a skill without doubt (``TemplateDistance.read``: within the threshold of one skill's
        templates, beyond every other's): a skill taught from a single demonstration is
        shaped by one template's augmentations, and the classifier can then read another
        person's drawing of it as a neighbour by a hair while the shape leaves no doubt
        (docs/recognition.md, "Which skill a proposal names")."""
        X = np.stack([s.T for s in series])
        kept = self.classifier.kept_features(X)
        scores = self.classifier.decision_from_kept(kept)
        classes = [str(c) for c in self.classifier.classes_]
        if isinstance(self.novelty, TemplateDistance):
            novelty, named = self.novelty.read(np.transpose(X, (0, 2, 1)))
        else:
            novelty, named = self.novelty.score_demonstrations(X, kept), [""] * len(X)
        out = []
        for s, n, by_template in zip(scores, novelty, named):
            best = classes[int(np.argmax(s))]
            overruled = by_template not in ("", best) and by_template in classes
            out.append(
                Classification(
                    skill=by_template if overruled else best,
                    scores=dict(zip(classes, map(float, s))),
                    novelty_score=float(n),
                    novel=bool(n > self.novelty.threshold_),
                    named_by="template" if overruled else "classifier",
                )
            )
        return out

    def classify(self, t: np.ndarray, xyz: np.ndarray) -> Classification:
        """One demonstration at any rate: (t s, positions (n, 3) m)."""
        grid, series = preprocess(t, xyz, self.preprocess)
        return self.classify_preprocessed(series)

    def classify_preprocessed(self, series: np.ndarray) -> Classification:
        """A piece already preprocessed (n, 3), a segment for instance."""
        return self.classify_series([self._library_series(series)])[0]

    def classify_pieces(self, series: np.ndarray, spans) -> list[Classification]:
        """The pieces ``series[a:b]`` of one preprocessed demonstration, in one batch."""
        return self.classify_series(self._pieces(series, spans))

    def segment(self, t: np.ndarray, xyz: np.ndarray, config: SegmentConfig | None = None) -> RecognizedSegmentation:
        """One demonstration at any rate cut into skills: the change points (s, on the
        recording's clock), how they were found, and per segment its span, skill, scores
        and novelty. Without a ``config``: the calibrated ``segmentation``, else SegmentConfig()."""
        grid, series = preprocess(t, xyz, self.preprocess)
        return self.segment_preprocessed(grid, series, config)

    def segment_preprocessed(
        self, grid: np.ndarray, series: np.ndarray, config: SegmentConfig | None = None
    ) -> RecognizedSegmentation:
        """The same for a demonstration already preprocessed (t s, positions (n, 3))."""
        config = config or self.segmentation or SegmentConfig()
        binseg_candidates = None
        if config.method == "score":
            found = self._segment_by_scores(grid, series, config)
        else:
            found = segment(grid, series, config)
            if config.method == "binseg" and config.n_changes:
                found, binseg_candidates = self._choose_among_binseg(grid, series, config, found, config.n_changes)
        changes, merged = list(found.change_points), 0
        if config.method != "score" and config.merge_same_skill and changes:
            changes = merge_same_skill(changes, len(grid), lambda a, b: self.classify_preprocessed(series[a:b]).skill)
            merged = len(found.change_points) - len(changes)
        if config.refine_s > 0 and changes:
            rate = found.rate_hz
            changes = refine_by_score(
                changes,
                len(grid),
                found.min_size,
                int(round(config.refine_s * rate)),
                max(1, int(round(REFINE_STEP_S * rate))),
                lambda spans: self._best_scores(series, spans),
            )
        bounds = [0, *changes, len(grid)]
        spans = list(zip(bounds[:-1], bounds[1:]))
        answers = self.classify_pieces(series, spans)
        segments = tuple(
            RecognizedSegment(
                start_s=round(float(grid[a]), 6),
                end_s=round(float(grid[min(b, len(grid) - 1)]), 6),
                start_sample=a,
                end_sample=b,
                classification=answer,
            )
            for (a, b), answer in zip(spans, answers)
        )
        return RecognizedSegmentation(
            **{**vars(found), "change_points": tuple(changes), "change_points_s": _seconds(grid, changes)},
            merged=merged,
            binseg_candidates=binseg_candidates,
            segments=segments,
        )

    def _segment_by_scores(self, grid: np.ndarray, series: np.ndarray, config: SegmentConfig) -> Segmentation:
        """``segment_by_scores`` with this classifier's decision scores (one batch)."""
        if len(grid) < 2 or not np.all(np.isfinite(series)):
            raise SegmentError("nothing to segment" if len(grid) < 2 else "the signal holds NaN or infinite samples")
        rate = 1.0 / float(np.median(np.diff(grid)))
        changes, _ = segment_by_scores(len(grid), rate, config, lambda spans: self._scores(series, spans))
        return Segmentation(
            change_points=tuple(changes),
            change_points_s=_seconds(grid, changes),
            method="score",
            rate_hz=rate,
            min_size=min_size_samples(config.min_size_s, rate),
        )

    def _choose_among_binseg(
        self, grid: np.ndarray, series: np.ndarray, config: SegmentConfig, found: Segmentation, n_changes: int
    ) -> tuple[Segmentation, int | None]:
        """A count asked of binseg (``n_changes``, config's): the kernel cost proposes more cuts (binseg with up to
        ``max_changes``), the classifier keeps the ``n_changes`` whose segments it
        recognises most surely (``segment_by_scores`` with exactly that count). The kernel
        alone splits a long circle before it finds a short line's end. With the number of
        the kernel's cuts (None: no more fit than were asked, ``found`` stands)."""
        fits = len(grid) // found.min_size - 1
        wider = min(max(config.max_changes, n_changes), fits)
        if wider <= n_changes:
            return found, None
        candidates = segment(grid, series, replace(config, n_changes=wider)).change_points
        changes, _ = segment_by_scores(
            len(grid),
            found.rate_hz,
            config,
            lambda spans: self._scores(series, spans),
            points=list(candidates),
            n_changes=n_changes,
        )
        return replace(found, change_points=tuple(changes), change_points_s=_seconds(grid, changes)), len(candidates)

    def _scores(self, series: np.ndarray, spans, batch: int = 256) -> np.ndarray:
        """The decision scores of each (a, b) piece of ``series`` (n_spans, n_skills)."""
        pieces, out = self._pieces(series, spans), []
        for i in range(0, len(spans), batch):
            X = np.stack([piece.T for piece in pieces[i : i + batch]])
            out.append(self.classifier.decision_from_kept(self.classifier.kept_features(X)))
        return np.concatenate(out) if out else np.zeros((0, len(self.classifier.classes_)))

    def _best_scores(self, series: np.ndarray, spans) -> np.ndarray:
        """The best decision score of each (a, b) piece of ``series``, in one batch."""
        X = np.stack([piece.T for piece in self._pieces(series, spans)])
        return self.classifier.decision_from_kept(self.classifier.kept_features(X)).max(axis=1)

    def _library_series(self, series: np.ndarray) -> np.ndarray:
        return self._pieces(series, [(0, len(series))])[0]

    def _pieces(self, series: np.ndarray, spans) -> list[np.ndarray]:
        """The library series of the pieces series[a:b] (the library's channels: the first columns)."""
        return pieces_as_library_series(series[:, : len(self.channels)], spans, self.length, self.alignment)


def _seconds(grid: np.ndarray, changes) -> tuple[float, ...]:
    """Change points (samples) in s on the clock of ``grid``, as every answer gives them."""
    return tuple(round(float(grid[c]), 6) for c in changes)


class RememberingRecognizer(Recognizer):
    """A Recognizer that keeps every piece's decision scores: a search over segmentation
    settings (skillbank.learning.confirmed_cuts) asks the same pieces of the same series
    again, and the scores do not depend on the settings."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._remembered: dict[tuple[bytes, int, int], np.ndarray] = {}

    def _scores(self, series: np.ndarray, spans, batch: int = 256) -> np.ndarray:
        key = hashlib.sha1(repr(series.shape).encode() + np.ascontiguousarray(series).tobytes()).digest()
        new = sorted({(int(a), int(b)) for a, b in spans if (key, int(a), int(b)) not in self._remembered})
        if new:
            for (a, b), row in zip(new, super()._scores(series, new, batch)):
                self._remembered[key, a, b] = row
        if not len(spans):
            return np.zeros((0, len(self.classifier.classes_)))
        return np.stack([self._remembered[key, int(a), int(b)] for a, b in spans])

    def _best_scores(self, series: np.ndarray, spans) -> np.ndarray:
        return self._scores(series, spans).max(axis=1)

    def cuts(self, t: np.ndarray, xyz: np.ndarray, config: SegmentConfig) -> tuple[float, ...]:
        """The change points (s) ``segment_preprocessed`` finds with ``config``."""
        return self.segment_preprocessed(t, xyz, config).change_points_s


def remembering(recognizer: Recognizer) -> RememberingRecognizer:
    return RememberingRecognizer(**{f.name: getattr(recognizer, f.name) for f in fields(Recognizer)})


def learnt_segmentation_path(models: Path, version: str) -> Path:
    """Where the segmentation settings learnt from people's cuts for model ``version`` are kept."""
    return Path(models) / LEARNT_SEGMENTATION / f"{version}.json"


def save_learnt_segmentation(models: Path, version: str, calibration: SegmentCalibration) -> Path:
    data = json.dumps(calibration.to_dict(), indent=1, sort_keys=True).encode()
    return atomic_write_bytes(learnt_segmentation_path(models, version), data)


def segment_calibration(models: Path, version: str) -> SegmentCalibration | None:
    """The segmentation of model ``version``: learnt from people's cuts when it was
    (``save_learnt_segmentation``), else calibrated from its library (the detector's
    manifest); None for a model from before either."""
    learnt = learnt_segmentation_path(models, version)
    if learnt.exists():
        return SegmentCalibration(**json.loads(learnt.read_text()))
    return library_calibration(models, version)


def library_calibration(models: Path, version: str) -> SegmentCalibration | None:
    """The segmentation calibrated from model ``version``'s library, as its detector stored it."""
    calibrated = read_manifest(models, DETECTOR, version)["params"].get("segmentation") or {}
    return SegmentCalibration(**calibrated) if calibrated else None


def load_recognizer(models: Path, version: str | None = None) -> Recognizer:
    clf, manifest = load_classifier(models, version)
    params = manifest["params"]
    novelty_arrays, novelty_manifest = load_model(models, DETECTOR, manifest["version"])
    stored = novelty_manifest["params"]
    if stored.get("method", "lof") == "dtw":
        novelty = TemplateDistance.from_arrays(novelty_arrays, stored["threshold"], stored.get("calibration") or {})
    else:
        novelty = NoveltyDetector(stored["n_neighbors"], stored["threshold"], novelty_arrays["columns"].astype(bool))
        # LOF is refitted on the stored features: deterministic, and no estimator is unpickled
        novelty.fit(novelty_arrays["training_features"], np.zeros(len(novelty_arrays["training_features"])))
    calibration = segment_calibration(models, manifest["version"])
    segmentation = calibration.config() if calibration else None
    # how the model's inputs were made; a manifest from before they were recorded: the defaults
    if params.get("series_format", SERIES_FORMAT) != SERIES_FORMAT:
        raise ModelError(
            f"{CLASSIFIER} model {manifest['version']} was fitted on library series of format "
            f"{params['series_format']}, "
            f"this skillbank makes format {SERIES_FORMAT}: re-train it (`skillbank run`)"
        )
    preprocessing = PreprocessConfig(**params.get("preprocess", {}))
    return Recognizer(
        clf,
        novelty,
        int(params["length"]),
        params["alignment"],
        preprocessing,
        manifest["version"],
        segmentation,
        tuple(params.get("channels", CHANNELS)),
    )
