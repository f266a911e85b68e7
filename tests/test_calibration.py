"""The novelty threshold is calibrated from the library: it follows the library's own
spread, and holds its false-alarm rate on new demonstrations of known skills."""

import numpy as np
import pytest

from skillbank.learning.novelty import NoveltyDetector

SKILLS, TEMPLATES, PER_TEMPLATE, DIM = 5, 2, 60, 6


def _library(rng, template_spread: float):
    """Skills far apart; each template a point of its skill, ``template_spread`` from the
    skill's centre (how differently two demonstrations of one skill come out), and its
    augmentations a unit cloud around the template."""
    centres = rng.normal(0, 40, (SKILLS, DIM))
    features, y, groups = [], [], []
    for s in range(SKILLS):
        for k in range(TEMPLATES):
            template = centres[s] + rng.normal(0, template_spread, DIM)
            features.append(template + rng.normal(0, 1, (PER_TEMPLATE, DIM)))
            y += [s] * PER_TEMPLATE
            groups += [f"{s}-{k}"] * PER_TEMPLATE
    return centres, np.vstack(features), np.array(y), np.array(groups)


def _new_demonstrations(rng, centres, template_spread: float, n: int = 400):
    """Demonstrations of known skills by someone else: another template of each, as drawn."""
    skill = rng.integers(0, SKILLS, n)
    return centres[skill] + rng.normal(0, template_spread, (n, DIM)) + rng.normal(0, 1, (n, DIM))


@pytest.mark.parametrize("rate", [0.05, 0.2])
def test_the_threshold_follows_the_library_and_holds_its_false_alarm_rate(rate):
    rng = np.random.default_rng(3)
    thresholds = {}
    for spread in (0.5, 4.0):  # demonstrations of a skill alike, or far apart, relative to the augmentations
        centres, features, y, groups = _library(rng, spread)
        detector = NoveltyDetector(false_alarm_rate=rate).fit(features, y, groups)
        thresholds[spread] = detector.threshold_
        flagged = detector.is_novel(_new_demonstrations(rng, centres, spread)).mean()
        assert flagged <= 2 * rate + 0.05, (
            spread,
            flagged,
        )  # about the stated rate (scored against two templates: fewer)
        assert (
            detector.calibration_["false_alarm_rate"] == rate
            and detector.calibration_["threshold"] == detector.threshold_
        )
        outside = rng.normal(0, 40, (50, DIM)) + 200.0  # a skill the library lacks
        assert detector.is_novel(outside).mean() > 0.9
        assert (
            min(detector.calibration_["left_out_skill_flagged"].values()) > 0.9
        )  # skills far apart: each left out is found
    assert thresholds[4.0] > thresholds[0.5] * 1.2  # a wider library gets a wider threshold


def test_a_skill_of_one_template_is_calibrated_on_halves_of_it_and_a_given_threshold_is_kept():
    rng = np.random.default_rng(4)
    centres, features, y, groups = _library(rng, 1.0)
    one_each = groups == np.char.add(y.astype(str), "-0")
    detector = NoveltyDetector().fit(features[one_each], y[one_each], groups[one_each])
    assert detector.threshold_ > 1.0 and detector.calibration_["known_scores"] == one_each.sum()
    fixed = NoveltyDetector(threshold=1.7).fit(features, y)
    assert fixed.threshold_ == 1.7 and fixed.calibration_ == {}


def test_leaving_rows_out_scores_as_scikit_learns_lof_fitted_on_the_rows_kept():
    from sklearn.neighbors import LocalOutlierFactor

    from skillbank.learning.novelty import LeaveOutLOF

    rng = np.random.default_rng(5)
    rows = np.vstack([rng.normal(c, 1.0, (80, DIM)) for c in (0.0, 3.0, 9.0)])
    queries = rng.normal(2.0, 3.0, (40, DIM))
    k, most_left_out = 12, 90
    lof = LeaveOutLOF(rows, k, k + most_left_out)
    for left_out in (
        np.arange(80),
        np.arange(80, 170),
        rng.choice(len(rows), 30, replace=False),
        np.array([], dtype=int),
    ):
        kept = np.ones(len(rows), dtype=bool)
        kept[left_out] = False
        expected = -LocalOutlierFactor(n_neighbors=k, novelty=True).fit(rows[kept]).score_samples(queries)
        np.testing.assert_allclose(lof.scores(kept, queries), expected, rtol=1e-9)


def test_copies_of_a_series_count_once():
    """A point with more copies than neighbours has density 1/1e-10 (reach distance 0):
    every score near it would be as large as its distances' rounding makes it."""
    rng = np.random.default_rng(6)
    centres, features, y, groups = _library(rng, 1.0)
    copied = features.copy()
    copied[:40] = copied[0]  # 40 copies of one series of the first template, more than its 30 neighbours
    detector = NoveltyDetector().fit(copied, y, groups)
    assert detector.threshold_ < 100.0, detector.calibration_  # counted 40 times: ~1e10
    distinct = np.r_[0, 40 + np.arange(len(features) - 40)]
    queries = _new_demonstrations(rng, centres, 1.0, 50)
    once = NoveltyDetector(n_neighbors=detector.n_neighbors_, threshold=1.5).fit(copied[distinct], y[distinct])
    np.testing.assert_allclose(detector.score(queries), once.score(queries), rtol=1e-12)
