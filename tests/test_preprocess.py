"""Preprocessing: relative idle trimming, downsampling from stamps, cubic resampling, SVD."""

import numpy as np
import pytest

from skillbank.learning.preprocess import (
    PreprocessConfig,
    PreprocessError,
    align_svd,
    downsample,
    preprocess,
    resample,
    trim_idle,
)


def _stroke(rate=1000.0, rest=1.0, move=4.0, scale=0.3):
    t = np.arange(int((2 * rest + move) * rate)) / rate
    u = np.clip((t - rest) / move, 0, 1)
    s = u**3 * (10 - 15 * u + 6 * u**2)
    x = np.column_stack([scale * s, 0.5 * scale * s, np.zeros_like(s)])
    return t, x + np.random.default_rng(0).normal(0, 2e-5 * scale / 0.3, x.shape)


def test_trim_finds_the_motion_whatever_the_unit_and_scale():
    t, x = _stroke()
    keep = trim_idle(t, x)
    assert 1.0 <= t[keep.start] <= 1.5 and 4.5 <= t[keep.stop - 1] <= 5.0  # motion: 1 s to 5 s
    in_mm = trim_idle(t, 1000 * x)  # the same motion in millimetres
    assert in_mm == keep


def test_a_twitch_at_rest_is_not_motion():
    t, x = _stroke()
    x[300:360, 0] += 0.003 * np.sin(np.linspace(0, np.pi, 60))  # a 3 mm, 60 ms twitch and back at rest
    assert t[trim_idle(t, x).start] > 0.9


def test_never_moving_is_refused():
    t = np.arange(1000) / 1000
    with pytest.raises(PreprocessError, match="never moves"):
        preprocess(t, np.zeros((1000, 3)))


def test_downsample_uses_the_stamps_not_the_sample_count():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.0008, 0.0012, 5000))  # jittered 1 kHz
    x = np.column_stack([np.sin(t), np.cos(t), t])
    grid, out = downsample(t, x, 100.0)
    np.testing.assert_allclose(np.diff(grid), 0.01)
    np.testing.assert_allclose(out[:, 2], grid, atol=2e-3)
    assert grid[-1] <= t[-1]


def test_preprocess_gives_100_hz_on_the_recordings_clock():
    t, x = _stroke()  # 1 s of rest, 4 s of motion, 1 s of rest
    grid, out = preprocess(t, x, PreprocessConfig())
    assert np.allclose(np.diff(grid), 0.01) and out.shape == (len(grid), 3)
    assert 0.8 < grid[0] < 1.3 and 4.7 < grid[-1] < 5.2  # times in the recording, where the motion is


def test_resample_keeps_ends_and_shape_never_pads():
    series = np.column_stack([np.linspace(0, 1, 300) ** 2, np.sin(np.linspace(0, 3, 300)), np.zeros(300)])
    out = resample(series, 850)
    assert out.shape == (850, 3)
    np.testing.assert_allclose(out[[0, -1]], series[[0, -1]], atol=1e-12)
    np.testing.assert_allclose(out[::85, 1], np.sin(np.linspace(0, 3, 850))[::85], atol=1e-4)
    assert not np.any(np.all(np.diff(out[-20:], axis=0) == 0, axis=1))  # no constant padded tail


def test_svd_alignment_is_rotation_invariant_with_fixed_signs():
    t = np.linspace(0, 2 * np.pi, 400)
    shape = np.column_stack([0.2 * t, 0.05 * np.sin(3 * t), 0.01 * np.cos(t)])
    rng = np.random.default_rng(2)
    a = align_svd(shape)
    for _ in range(5):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        np.testing.assert_allclose(align_svd(shape @ q.T + rng.normal(size=3)), a, atol=1e-9)
    assert np.allclose(a.mean(axis=0), 0) and a[-1, 0] > a[0, 0]  # centred; first axis along the progress
