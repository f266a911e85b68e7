"""Augmentation: deterministic, regenerable from its row, drift scaled to the series."""

import numpy as np
import pytest

from skillbank.learning.augment import AugmentConfig, augment, augment_template, drift, sample_parameters, time_warp


def _template(n=500):
    u = np.linspace(0, 1, n)
    return np.column_stack([0.2 * np.cos(2 * np.pi * u), 0.2 * np.sin(2 * np.pi * u), 0.001 * u])


def test_every_sample_regenerates_from_its_parameters():
    config = AugmentConfig(per_template=5, seed=3)
    samples = augment_template(_template(), "tpl", config)
    assert len(samples) == 5 and len({p["seed"] for p, _ in samples}) == 5
    for params, series in samples:
        np.testing.assert_array_equal(augment(_template(), params), series)
        assert params == {"sample": params["sample"], **sample_parameters(config, "tpl", params["sample"])}
    other = augment_template(_template(), "tpl", AugmentConfig(per_template=5, seed=4))
    assert not np.array_equal(samples[0][1], other[0][1])


def test_drift_follows_the_series_spread_so_units_do_not_matter():
    params = sample_parameters(AugmentConfig(), "tpl", 0)
    a = augment(_template(), params)
    b = augment(1000 * _template(), params)  # millimetres
    np.testing.assert_allclose(b, 1000 * a, rtol=1e-9, atol=1e-9)
    # the channel the template hardly moves in drifts as much as the others (a hand wobbles
    # across a line too): of the order of drift_scale x the series' spread, not of its own
    flat = a[:, 2] - _template()[:, 2]
    spread = np.sqrt(np.mean(_template().var(axis=0)))
    assert 0.02 * spread < np.abs(flat).max() < 1.0 * spread


def test_time_warp_is_monotonic_with_the_asked_speed_ratio():
    rng = np.random.default_rng(0)
    for changes in (1, 2, 4):
        u = time_warp(1000, changes, 2.0, rng)
        assert u[0] == 0 and u[-1] == 1 and np.all(np.diff(u) > 0)
        speed = np.diff(u)
        assert 1.6 < speed.max() / speed.min() <= 2.0 + 1e-6


@pytest.mark.parametrize("channels, knots, changes", [(1, 3, (0, 4)), (2, 4, (1, 4)), (6, 2, (1, 1)), (3, 7, (2, 5))])
def test_a_template_augmented_at_once_is_each_copy_augmented_alone(channels, knots, changes):
    rng = np.random.default_rng(channels)
    template = np.cumsum(rng.normal(size=(333, channels)), axis=0)
    config = AugmentConfig(
        per_template=17, drift_knots=knots, min_speed_changes=changes[0], max_speed_changes=changes[1]
    )
    for params, series in augment_template(template, "tpl", config, jitter_sd=0.05 * channels):
        np.testing.assert_array_equal(augment(template, params), series)


def _library(jitter_mm: float):
    """A steady circle and a line, and a second circle with a tremor of ``jitter_mm``."""
    import pandas as pd

    u = np.linspace(0, 1, 400)
    circle = _template(400)
    shaky = circle + jitter_mm / 1000 * np.random.default_rng(7).standard_normal(circle.shape)
    line = np.column_stack([0.3 * u, 0 * u, 0 * u])
    return pd.DataFrame(
        [
            {"template_id": tid, "skill": skill, "version": "v", "x": s[:, 0], "y": s[:, 1], "z": s[:, 2]}
            for tid, skill, s in (("c1", "circle", circle), ("c2", "circle", shaky), ("l1", "line", line))
        ]
    )


def test_every_template_gets_the_jitter_its_library_holds():
    from skillbank.learning.augment import library_jitter, template_jitter, training_table, validation_table

    steady = template_jitter(_template(400))
    assert steady < 0.0002  # a steady path's curvature: a fraction of a millimetre in metres
    shaky = _library(3.0)
    level = library_jitter(shaky, ("x", "y", "z"))
    assert level == pytest.approx(0.003, rel=0.15)  # the tremor of the shakiest template, not the mean
    table = training_table(shaky, AugmentConfig(per_template=20))
    assert set(table["jitter_sd"]) == {level}
    line = np.stack(table.loc[table["template_id"] == "l1", "x"].to_list())
    # the steady line's copies shake too, each at its own level up to the library's
    shakes = [template_jitter(np.column_stack([row, 0 * row, 0 * row])) for row in line]
    assert 0.2 * level < np.median(shakes) < level and max(shakes) < 1.1 * level
    assert set(training_table(shaky, AugmentConfig(per_template=2, jitter_scale=0))["jitter_sd"]) == {0.0}
    # SFD's validation replays one template with the training set's level, not that template's own
    assert set(validation_table(shaky, table, ["l1"])["jitter_sd"]) == {level}
    assert library_jitter(_library(0.0), ("x", "y", "z")) < 0.0002  # steady templates: little jitter for all


def test_the_drift_is_the_cubic_spline_through_its_knots():
    from scipy.interpolate import CubicSpline

    values = np.random.default_rng(1).normal(size=(5, 3))
    expected = CubicSpline(np.linspace(0, 1, 5), values, axis=0)(np.linspace(0, 1, 200))
    np.testing.assert_allclose(drift(values, 200), expected, rtol=1e-12, atol=1e-12)
