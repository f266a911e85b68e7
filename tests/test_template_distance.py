"""Novelty as the DTW distance to the nearest template: blind to speed and pauses, its
threshold calibrated from the library (it follows the library's spread)."""

import numpy as np

from skillbank.learning.library import unit_size
from skillbank.learning.template_distance import TemplateDistance, distances, shapes

LENGTH = 300


def _shape(kind: str, rng, wobble: float, warp: float = 0.0) -> np.ndarray:
    """A library series (LENGTH, 3): a planar shape, drawn with a smooth wobble of
    ``wobble`` (its size is 1) and at a speed that varies by up to ``warp``."""
    u = np.linspace(0, 1, LENGTH)
    if warp:
        speed = 1 + warp * np.sin(2 * np.pi * (u + rng.random()))
        u = np.cumsum(speed) / np.sum(speed)
    path = {
        "circle": np.column_stack([np.cos(2 * np.pi * u), np.sin(2 * np.pi * u), 0 * u]),
        "line": np.column_stack([u, 0 * u, 0 * u]),
        "updown": np.column_stack([0 * u, 0 * u, np.abs(np.sin(3 * np.pi * u))]),
        "s": np.column_stack([np.sin(2 * np.pi * u), u, 0 * u]),
        "eight": np.column_stack([np.sin(2 * np.pi * u), np.sin(4 * np.pi * u), 0 * u]),
    }[kind]
    knots = rng.normal(0, wobble, (5, 3))
    drift = np.column_stack([np.interp(u, np.linspace(0, 1, 5), knots[:, i]) for i in range(3)])
    centred = path + drift - (path + drift).mean(axis=0)
    return unit_size(centred)


def _library(rng, wobble: float, skills=("circle", "line", "updown", "s")):
    series, y, ids = [], [], []
    for skill in skills:
        for k in range(2):
            series.append(_shape(skill, rng, wobble))
            y.append(skill)
            ids.append(f"{skill}-{k}")
    return np.stack(series), np.array(y), np.array(ids)


def test_a_slower_part_or_a_pause_is_near_its_template_a_new_shape_is_not():
    rng = np.random.default_rng(0)
    circle = shapes(np.stack([_shape("circle", rng, 0.0)]))
    warped = shapes(np.stack([_shape("circle", rng, 0.0, warp=0.3)]))  # parts up to ~1.9x slower than others
    eight = shapes(np.stack([_shape("eight", rng, 0.0)]))
    assert distances(warped, circle)[0, 0] < 0.15 * distances(eight, circle)[0, 0]
    assert distances(warped, circle)[0, 0] < 0.8 * np.sqrt(
        np.mean((warped - circle) ** 2)
    )  # warping is what brings it near


def test_the_threshold_follows_the_library_and_holds_its_rates():
    rng = np.random.default_rng(1)
    thresholds = {}
    for wobble in (0.02, 0.15):  # two demonstrations of a skill alike, or less alike
        series, y, ids = _library(rng, wobble)
        detector = TemplateDistance().fit(series, y, ids)
        thresholds[wobble] = detector.threshold_
        calibration = detector.calibration_
        assert calibration["known_quantile"] < detector.threshold_ < calibration["novel_quantile"]
        new_people = np.stack(
            [_shape(s, rng, wobble, warp=0.3) for s in ("circle", "line", "updown", "s") for _ in range(10)]
        )
        assert detector.is_novel(new_people).mean() <= 0.1
        assert detector.is_novel(np.stack([_shape("eight", rng, wobble) for _ in range(10)])).mean() >= 0.9
    assert thresholds[0.15] > thresholds[0.02] * 1.2  # a wider library gets a wider threshold


def test_a_skill_of_one_template_is_calibrated_on_its_augmentations_and_the_model_round_trips():
    rng = np.random.default_rng(2)
    series, y, ids = _library(rng, 0.05)
    first = np.char.endswith(ids, "-0")
    augmentations = np.stack([s + rng.normal(0, 0.02, s.shape) for s in series[first] for _ in range(5)])
    detector = TemplateDistance().fit(series[first], y[first], ids[first], (augmentations, np.repeat(ids[first], 5)))
    assert detector.calibration_["known_distances"] == len(augmentations)
    again = TemplateDistance.from_arrays(detector.to_arrays(), detector.threshold_, detector.calibration_)
    np.testing.assert_array_equal(again.score(series), detector.score(series))
    fixed = TemplateDistance(threshold=0.3).fit(series, y, ids)
    assert fixed.threshold_ == 0.3 and fixed.calibration_ == {}


def test_the_templates_name_a_skill_only_without_doubt_and_then_overrule_the_classifier():
    from skillbank.learning.preprocess import PreprocessConfig
    from skillbank.learning.recognition import Recognizer

    rng = np.random.default_rng(11)
    series, y, ids = _library(rng, 0.02)
    detector = TemplateDistance().fit(series, y, ids)
    drawn = np.stack([_shape("circle", rng, 0.05, warp=0.3), _shape("eight", rng, 0.05)])
    novelty, named = detector.read(drawn)
    assert named == ["circle", ""]  # a circle beyond doubt; a new shape near no skill names none
    assert np.allclose(novelty, detector.score(drawn))
    # a threshold so wide that two skills' templates are within it: no doubtless name
    assert TemplateDistance(threshold=5.0).fit(series, y, ids).read(drawn)[1] == ["", ""]
    # without a recording's templates, a skill of that recording alone is no longer named
    assert detector.without("circle-").read(drawn)[1] == ["", ""]
    assert len(detector.without("nothing-").templates_) == len(series)

    class Mistaken:  # a classifier that reads everything as a line, by a hair
        classes_ = np.array(["circle", "line", "s", "updown"])

        def kept_features(self, X):
            return X

        def decision_from_kept(self, kept):
            return np.tile([0.0, 0.01, -1.0, -1.0], (len(kept), 1))

    recognizer = Recognizer(Mistaken(), detector, LENGTH, "centre", PreprocessConfig(), "v")
    circle, eight = recognizer.classify_series(list(drawn))
    assert (circle.skill, circle.named_by, circle.novel) == ("circle", "template", False)
    assert circle.decision_score == 0.0  # the classifier's score of the skill named
    assert (eight.skill, eight.named_by, eight.novel) == ("line", "classifier", True)
