"""Segmentation by classifier scores, and its settings calibrated from the library: on a
toy classifier that knows which skill covers which samples, the dynamic programme finds the
true cuts, keeps a short skill, leaves one skill uncut; the calibration follows the library."""

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from skillbank.learning.calibration import (
    MIN_SIZE_FRACTION,
    SegmentCalibration,
    calibrate_segmentation,
    segmentation_calibration,
)
from skillbank.segmentation.change_points import (
    SegmentConfig,
    SegmentError,
    duration_plausible,
    score_grid,
    segment,
    segment_by_scores,
)

RATE = 100.0


def _toy_scores(labels: np.ndarray, n_skills: int, noise: float = 0.0, seed: int = 0):
    """Decision scores of a classifier that sees, in a span, the share of each true skill:
    2 x share - 1 (a pure span scores +1 for its skill, -1 for the others)."""
    rng = np.random.default_rng(seed)

    def scores_of(spans):
        out = np.array([[2 * np.mean(labels[a:b] == k) - 1 for k in range(n_skills)] for a, b in spans])
        return out + rng.normal(0, noise, out.shape)

    return scores_of


def _labels(durations_s, skills):
    return np.concatenate([np.full(int(round(d * RATE)), s) for d, s in zip(durations_s, skills)])


@pytest.mark.parametrize(
    "durations, skills",
    [((4.0, 9.0, 7.5), (0, 1, 2)), ((7.0, 2.5, 7.0), (1, 0, 2)), ((3.0, 3.0, 8.0, 3.0), (0, 1, 2, 0))],
)
def test_the_programme_finds_the_cuts_and_keeps_short_skills(durations, skills):
    labels = _labels(durations, skills)
    config = SegmentConfig(method="score", min_size_s=2.0, grid_s=0.5, segment_penalty=1.0)
    changes, found = segment_by_scores(len(labels), RATE, config, _toy_scores(labels, 3, noise=0.02))
    assert changes == list(np.cumsum([int(round(d * RATE)) for d in durations])[:-1])
    assert found == list(skills)


def test_one_skill_stays_one_segment_and_neighbours_differ():
    labels = _labels((9.0,), (1,))
    config = SegmentConfig(method="score", min_size_s=2.0, segment_penalty=1.0)
    assert segment_by_scores(len(labels), RATE, config, _toy_scores(labels, 3, noise=0.05)) == ([], [1])
    # the same skill twice in a row is one segment: no cut between neighbours of one skill
    twice = _labels((4.0, 4.0), (2, 2))
    assert segment_by_scores(len(twice), RATE, config, _toy_scores(twice, 3))[0] == []


def test_the_penalty_and_shortest_segment_bound_the_cuts():
    labels = _labels((1.5, 8.0), (0, 1))  # the first skill is shorter than min_size: it cannot stand alone
    changes, _ = segment_by_scores(
        len(labels), RATE, SegmentConfig(method="score", min_size_s=2.0), _toy_scores(labels, 2)
    )
    assert all(c >= 200 for c in changes)
    labels = _labels((4.0, 4.0), (0, 1))
    huge = SegmentConfig(method="score", min_size_s=2.0, segment_penalty=100.0)  # no segment is worth a cut
    assert segment_by_scores(len(labels), RATE, huge, _toy_scores(labels, 2))[0] == []
    points, spans = score_grid(800, RATE, SegmentConfig(method="score", min_size_s=2.0, max_size_s=5.0, grid_s=0.5))
    assert points[0] == 0 and points[-1] == 800 and (0, 800) in spans
    assert all(200 <= b - a <= 500 for a, b in spans if (a, b) != (0, 800))


def _squeezed(labels, n_skills, longer_than_s, skill, margin=3.0):
    """The toy classifier, except that any span longer than ``longer_than_s`` looks surely
    like ``skill`` (as a whole task squeezed to the library's length may look like one skill)."""
    toy = _toy_scores(labels, n_skills, noise=0.02)

    def scores_of(spans):
        out = toy(spans)
        for i, (a, b) in enumerate(spans):
            if (b - a) / RATE > longer_than_s:
                out[i] = -1.0
                out[i, skill] = margin - 1.0
        return out

    return scores_of


def test_a_segment_lasts_about_as_long_as_the_skill_it_is_named():
    labels = _labels((3.5, 8.5, 7.0), (0, 1, 2))
    config = SegmentConfig(method="score", min_size_s=2.0, segment_penalty=1.0)
    scores_of = _squeezed(labels, 4, 15.0, 3)  # skill 3 (templates of 8 s) takes the whole 19 s surely
    assert segment_by_scores(len(labels), RATE, config, scores_of) == ([], [3])
    timed = SegmentConfig(
        method="score",
        min_size_s=2.0,
        max_size_s=16.0,
        segment_penalty=1.0,
        skill_duration_s=(3.0, 7.5, 7.5, 8.0),
        skill_duration_factor=(2.0, 1.5),
    )
    changes, found = segment_by_scores(len(labels), RATE, timed, scores_of)
    assert changes == [350, 1200] and found == [0, 1, 2]
    # one skill drawn slowly stays one segment: 1.4x its templates, and 1.9x (the whole
    # demonstration, within max_size_s, has no neighbour to swallow)
    for seconds in (10.5, 14.0):
        slow = _labels((seconds,), (1,))
        assert segment_by_scores(len(slow), RATE, timed, _toy_scores(slow, 4, noise=0.02)) == ([], [1])


def test_only_spans_some_skill_could_last_are_classified():
    labels = _labels((3.5, 8.5, 7.0), (0, 1, 2))
    timed = SegmentConfig(
        method="score",
        min_size_s=2.0,
        max_size_s=16.0,
        segment_penalty=1.0,
        skill_duration_s=(3.0, 7.5, 7.5, 8.0),
        skill_duration_factor=(2.0, 1.5),
    )
    toy, asked = _squeezed(labels, 4, 15.0, 3), []

    def scores_of(spans):
        asked.extend(spans)
        return toy(spans)

    assert segment_by_scores(len(labels), RATE, timed, scores_of) == ([350, 1200], [0, 1, 2])  # as without the bound
    _, spans = score_grid(len(labels), RATE, timed)
    # at most 1.5 x the longest skill's 8 s (the shortest's 3 s / 2 is below min_size_s); the whole is always asked
    some_skill = {(a, b) for a, b in spans if (b - a) / RATE <= 8.0 * 1.5}
    assert set(asked) == some_skill | {(0, len(labels))} and len(asked) < len(spans)


def test_nothing_plausible_leaves_the_demonstration_whole():
    labels = _labels((16.0,), (1,))  # twice as slow as skill 1's templates, longer than max_size_s: nothing fits
    timed = SegmentConfig(
        method="score",
        min_size_s=2.0,
        max_size_s=10.0,
        segment_penalty=1.0,
        skill_duration_s=(3.0, 7.5, 7.5),
        skill_duration_factor=(2.0, 1.5),
    )
    assert segment_by_scores(len(labels), RATE, timed, _toy_scores(labels, 3, noise=0.02)) == ([], [1])


def test_duration_plausible():
    config = SegmentConfig(method="score", skill_duration_s=(2.0, 8.0), skill_duration_factor=(2.0, 1.5))
    spans = [(0, 100), (0, 300), (0, 350), (0, 300), (0, 1200), (0, 1300)]
    assert duration_plausible(spans, [0, 0, 0, 1, 1, 1], RATE, config).tolist() == [
        True,
        True,
        False,
        False,
        True,
        False,
    ]
    assert duration_plausible(spans, [0] * 6, RATE, SegmentConfig(method="score")) is None


def test_score_needs_a_classifier():
    with pytest.raises(SegmentError, match="needs a classifier"):
        segment(np.arange(1000) / RATE, np.random.default_rng(0).normal(size=(1000, 3)), SegmentConfig(method="score"))


def _library(durations, length=50):
    rows = []
    for i, d in enumerate(durations):
        s = np.linspace(0, 1, length)
        rows.append(
            {"template_id": f"t{i}", "skill": f"s{i % 3}", "duration_s": d, "x": s * (i + 1), "y": s**2, "z": 0 * s}
        )
    return pd.DataFrame(rows)


def _recognizer(margin):
    """A stand-in whose classifier puts every series ``margin`` above the next skill."""
    classifier = SimpleNamespace(
        kept_features=lambda X: X,
        decision_from_kept=lambda X: np.tile([margin, 0.0, -1.0], (len(X), 1)),
        classes_=np.array(["s0", "s1", "s2"]),
    )
    return SimpleNamespace(classifier=classifier)


def test_the_calibration_follows_the_library():
    short = segmentation_calibration(_library([2.5, 3.0, 7.0, 8.0]), _recognizer(2.0))
    long = segmentation_calibration(_library([5.0, 6.0, 9.0, 10.0]), _recognizer(2.0))
    assert short.min_size_s == pytest.approx(MIN_SIZE_FRACTION * 2.5) and short.min_size_s < 2.5
    assert long.min_size_s > short.min_size_s and long.max_size_s > short.max_size_s
    assert long.segment_penalty > short.segment_penalty
    surer = segmentation_calibration(_library([2.5, 3.0, 7.0, 8.0]), _recognizer(4.0))
    assert surer.segment_penalty == pytest.approx(2 * short.segment_penalty, rel=1e-3)  # on the classifier's scale
    config = calibrate_segmentation(_library([2.5, 3.0, 7.0, 8.0]), _recognizer(2.0))
    assert config.method == "score" and config.min_size_s == short.min_size_s
    with pytest.raises(ValueError, match="durations"):
        segmentation_calibration(_library([0.0, 3.0]), _recognizer(2.0))


def test_each_skills_duration_is_calibrated_in_the_classifiers_order():
    calibration = segmentation_calibration(_library([2.5, 3.0, 7.0, 8.0]), _recognizer(2.0))  # s0: 2.5 and 8.0
    assert calibration.skill_duration_s == (5.25, 3.0, 7.0)
    stored = SegmentCalibration(**{k: list(v) if isinstance(v, tuple) else v for k, v in calibration.to_dict().items()})
    config = stored.config()  # as a model's manifest gives it back (JSON lists)
    assert config.skill_duration_s == (5.25, 3.0, 7.0) and isinstance(config.skill_duration_factor, tuple)
    old = {k: v for k, v in calibration.to_dict().items() if k not in ("skill_duration_s", "skill_duration_factor")}
    assert SegmentCalibration(**old).config().skill_duration_s is None  # a model calibrated before: no per-skill bound
    with pytest.raises(ValueError, match="no template"):
        segmentation_calibration(_library([2.5, 3.0]), _recognizer(2.0))
