"""Segmentation building blocks on signals the tests make: our fast pieces give ruptures'
answers, and short or idle input gets a clear answer."""

import numpy as np
import pytest
import ruptures as rpt

from skillbank.segmentation.change_points import (
    KernelCost,
    KernelSegmenter,
    SegmentConfig,
    SegmentError,
    binseg,
    choose_n_changes,
    kernel_matrix,
    optimal_costs,
    pelt,
    pelt_reference,
    rbf_gamma,
    segment,
    standardise,
)


def _piecewise(seed=0, lengths=(260, 340, 300), n_channels=3):
    """Piecewise-constant means with noise: a signal with known change points."""
    rng = np.random.default_rng(seed)
    means = np.array([[0, 0, 0], [3, -2, 1], [-2, 3, -1], [2, 2, 3], [-3, -1, 2]])[
        rng.permutation(5)[: len(lengths)], :n_channels
    ]
    signal = np.vstack([m + rng.normal(0, 0.5, (n, n_channels)) for m, n in zip(means, lengths)])
    return standardise(signal), list(np.cumsum(lengths)[:-1])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernelcpd_pelt_gives_ruptures_pelt_change_points(seed):
    signal, truth = _piecewise(seed, lengths=(120, 150, 130))
    gamma = rbf_gamma(signal)
    for pen in (5.0, 20.0, 40.0):
        assert pelt(signal, pen, 40, gamma) == pelt_reference(signal, pen, 40, gamma)
    assert pelt(signal, 20.0, 40, gamma) == truth


@pytest.mark.parametrize("seed, n_changes, min_size", [(0, 2, 50), (1, 3, 40), (2, 1, 100), (3, 4, 30)])
def test_binseg_gives_ruptures_binseg_change_points(seed, n_changes, min_size):
    signal, _ = _piecewise(seed, lengths=(150, 120, 170, 90))
    gamma = rbf_gamma(signal)
    expected = (
        rpt.Binseg(model="rbf", min_size=min_size, jump=1, params={"gamma": gamma})
        .fit(signal)
        .predict(n_bkps=n_changes)[:-1]
    )
    assert binseg(signal, n_changes, min_size, gamma) == expected


def test_prefix_sum_costs_are_ruptures_costs():
    signal, _ = _piecewise(4, lengths=(80, 90))
    gamma = rbf_gamma(signal)
    reference = rpt.costs.CostRbf(gamma=gamma).fit(signal)
    cost = KernelCost(signal, gamma)
    for a, b in [(0, 170), (10, 50), (79, 81), (100, 170)]:
        assert cost(a, b) == pytest.approx(reference.error(a, b), rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(kernel_matrix(signal, gamma), reference.gram)


def test_one_segmenter_answers_each_config_as_segment_alone():
    signal, _ = _piecewise(7, lengths=(300, 250, 350))
    t = np.arange(len(signal)) / 100.0
    segmenter = KernelSegmenter(t, signal)
    # binseg's cached splits and the shared kernel give each count what a fresh run gives, in any order
    for config in (
        SegmentConfig(method="binseg", n_changes=3),
        SegmentConfig(method="binseg", n_changes=1),
        SegmentConfig(method="binseg", n_changes=None),
        SegmentConfig(penalty_s=1.0),
        SegmentConfig(method="binseg", n_changes=2, min_size_s=1.0),
    ):
        assert segmenter.segment(config) == segment(t, signal, config)


def test_the_elbow_finds_the_number_of_changes():
    signal, truth = _piecewise(5, lengths=(200, 260, 240))
    costs = optimal_costs(signal, 6, 60, rbf_gamma(signal))
    assert np.all(np.diff(costs[:4]) < 0)
    assert choose_n_changes(costs) == len(truth)
    assert choose_n_changes(np.array([10.0, 10.0, 10.0])) == 0  # nothing gained by cutting


def test_segment_works_in_seconds_at_any_rate_and_length():
    signal, truth = _piecewise(6, lengths=(300, 400, 300))
    for step in (1, 5):  # 100 Hz and 20 Hz
        t = np.arange(0, len(signal), step) / 100.0 + 3.0  # on the recording's clock
        expected = [3.0 + c / 100.0 for c in truth]
        for config in (SegmentConfig(method="binseg", n_changes=2, min_size_s=1.0), SegmentConfig(min_size_s=1.0)):
            out = segment(t, signal[::step], config)
            assert out.change_points_s == pytest.approx(expected, abs=0.06)
            assert out.min_size == 100 // step
    longer, truth = _piecewise(7, lengths=(300, 400, 300, 350, 250))  # more of the same: the same penalty still cuts
    assert (
        list(
            segment(np.arange(len(longer)) / 100.0, longer, SegmentConfig(min_size_s=1.0, penalty_s=1.4)).change_points
        )
        == truth
    )


def test_short_idle_and_broken_demonstrations_get_clear_answers():
    t = np.arange(150) / 100.0
    xyz = np.random.default_rng(0).normal(size=(150, 3))
    assert segment(t, xyz).change_points == ()  # shorter than two 2 s segments: one skill
    idle = np.zeros((1000, 3))
    assert segment(np.arange(1000) / 100.0, idle).change_points == ()  # nothing moves: nothing to cut
    with pytest.raises(SegmentError, match="NaN"):
        bad = np.random.default_rng(1).normal(size=(1000, 3))
        bad[500] = np.nan
        segment(np.arange(1000) / 100.0, bad)
    with pytest.raises(SegmentError, match="nothing to segment"):
        segment(np.zeros(1), np.zeros((1, 3)))
    with pytest.raises(SegmentError, match="9 change points do not fit in 1000 samples"):
        segment(np.arange(1000) / 100.0, xyz.repeat(7, axis=0)[:1000], SegmentConfig(method="binseg", n_changes=9))
    with pytest.raises(SegmentError, match="method must be"):
        segment(np.arange(1000) / 100.0, xyz.repeat(7, axis=0)[:1000], SegmentConfig(method="window"))


def test_boundaries_are_scored_one_to_one_within_the_tolerance():
    from skillbank.segmentation.change_points import score_boundaries

    exact = score_boundaries([5.0, 10.0], [5.0, 10.0])
    assert exact.f1 == 1.0 and exact.mean_abs_error_s == 0.0 and exact.count_right
    assert (exact.n_predicted, exact.n_true) == (2, 2)
    extra = score_boundaries([4.6, 5.2, 10.5], [5.0, 10.0])  # two near one truth: only one counts
    assert (extra.matched, extra.precision, extra.recall) == (2, 2 / 3, 1.0) and not extra.count_right
    assert extra.mean_abs_error_s == pytest.approx((0.2 + 0.5) / 2)
    far = score_boundaries([2.0], [5.0, 10.0], tolerance_s=1.0)
    assert far.matched == 0 and far.f1 == 0.0
    assert score_boundaries([], []).f1 == 1.0  # a single skill left uncut is right
    assert score_boundaries([3.0], []).precision == 0.0


def test_the_online_baseline_cuts_where_the_answer_changes():
    from skillbank.segmentation.change_points import online_segment

    lengths = (400, 500, 300)
    xyz = np.vstack([np.full((n, 3), level, dtype=float) for level, n in zip((0.0, 1.0, 2.0), lengths)])
    t = np.arange(len(xyz)) / 100.0

    def classify(window):  # a window is a skill while it holds one level; a mix is "new"
        levels = np.unique(window[:, 0])
        return f"level {levels[0]:.0f}", len(levels) > 1

    changes = online_segment(t, xyz, classify, min_size_s=1.0, step_s=0.5)
    assert changes == [400, 900]  # each a whole step before the answer changed
    assert online_segment(t[:300], xyz[:300], classify, min_size_s=1.0) == []  # one skill: no cut


def test_neighbours_named_alike_become_one_segment():
    from skillbank.segmentation.change_points import merge_same_skill

    names = {
        (0, 100): "a",
        (100, 200): "a",
        (0, 200): "a",
        (200, 300): "b",
        (300, 400): "b",
        (200, 400): "b",
        (400, 500): "a",
        (0, 400): "x",
    }
    assert merge_same_skill([100, 200, 300, 400], 500, lambda a, b: names[a, b]) == [200, 400]
    # a merged segment is named afresh: here the pair is "c", its left neighbour too, so all three join
    names = {(0, 10): "c", (10, 20): "a", (20, 30): "a", (10, 30): "c", (0, 30): "c"}
    assert merge_same_skill([10, 20], 30, lambda a, b: names[a, b]) == []
    assert merge_same_skill([], 30, lambda a, b: "c") == []


def test_refinement_moves_a_change_point_to_where_both_sides_score_best():
    from skillbank.segmentation.change_points import refine_by_score

    def best_scores(spans):  # a segment that crosses the true boundary (230) is recognised worse
        return [-1.0 if a < 230 < b else 0.0 for a, b in spans]

    assert refine_by_score([200], 500, 50, reach=50, step=10, best_scores=best_scores) == [230]
    assert refine_by_score([200], 500, 50, reach=20, step=10, best_scores=best_scores) == [200]  # out of reach: stays
    assert refine_by_score([200, 300], 500, 50, reach=50, step=10, best_scores=best_scores) == [230, 300]
    assert refine_by_score([200, 270], 500, 50, reach=50, step=10, best_scores=best_scores) == [
        200,
        270,
    ]  # 230 leaves < 50
