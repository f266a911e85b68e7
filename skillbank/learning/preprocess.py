"""Preprocessing of demonstrations, each step with the thesis' value as its default.

trim_idle    cut the rest at the start and end; the threshold is a fraction of the
             demonstration's own peak speed, so any unit, scale or sampling rate works
             (positions only: sensor channels have no path speed, ``trim_by_speed=False``)
downsample   to a target rate from the time stamps (100 Hz: x10 at 1 kHz), after a
             moving-average low-pass over one output period so nothing aliases; a slower
             recording is interpolated up to it unless ``upsample=False``
resample     cubic interpolation to a fixed length (never padding: padding distorts the
             PPV features of ROCKET)
align_svd    optional rotation invariance: centre, SVD, keep Sigma V^T, signs fixed
Series are arrays (n_samples, n_channels); times in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from skillbank.columns import Column, Columns
from skillbank.errors import SkillbankError
from skillbank.parameters import setting

PREPROCESSED_COLUMNS: Columns = {
    "recording_id": "partition key",
    "t": Column("time on the trajectory's clock: the first row is the first moving sample", "s"),
    **{axis: Column(f"TCP position in fr3_link0, {axis}, resampled at target_rate_hz", "m") for axis in "xyz"},
}


class PreprocessError(SkillbankError):
    """A demonstration cannot be preprocessed (too short, never moves, ...)."""


@dataclass(frozen=True)
class PreprocessConfig:
    idle_speed_fraction: float = setting(
        0.03,
        "idle while slower than this fraction of the demonstration's own peak speed (99th percentile), "
        "so any unit and scale work",
    )
    idle_smoothing_s: float = setting(0.2, "the speed is smoothed over this window before thresholding", "s")
    min_motion_s: float = setting(0.15, "motion must last this long to count (a twitch at rest does not)", "s")
    target_rate_hz: float = setting(
        100.0, "rate after resampling (x10 at 1 kHz); a moving average over one output period comes first", "Hz"
    )
    min_samples: int = setting(20, "a demonstration with fewer samples after preprocessing is refused")
    # Longer is refused before anything is allocated: teaching takes seconds to minutes, and a
    # time column in ms read as s would otherwise ask for 1000x the memory.
    max_duration_s: float = setting(600.0, "a longer demonstration is refused (bounds memory)", "s")
    # Rest is found by path speed, which only positions have: an import of sensor channels
    # (accelerations, rates, forces) records False, and its series are kept whole.
    trim_by_speed: bool = setting(True, "trim the rest at both ends by path speed (positions only)")
    # A recording slower than target_rate_hz is interpolated up to it (positions, as always);
    # False keeps its own rate: interpolation adds length, not information (sensor imports).
    upsample: bool = setting(True, "interpolate a recording slower than target_rate_hz up to it")


def _moving_average(x: np.ndarray, window: int) -> np.ndarray:
    if window <= 1:
        return x
    kernel = np.ones(window) / window
    padded = np.pad(x, ((window // 2, window - 1 - window // 2), (0, 0)), mode="edge")
    return np.column_stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(x.shape[1])])


def speed(t: np.ndarray, x: np.ndarray, smoothing_s: float) -> np.ndarray:
    """Path speed (units of x per second), smoothed over ``smoothing_s``."""
    dt = np.median(np.diff(t))
    smooth = _moving_average(x, max(1, int(round(smoothing_s / dt))))
    return np.linalg.norm(np.gradient(smooth, t, axis=0), axis=1)


def trim_idle(t: np.ndarray, x: np.ndarray, config: PreprocessConfig = PreprocessConfig()) -> slice:
    """The samples from the first to the last moment of motion."""
    # constant up to rounding (a stuck publisher): smoothing would turn it into tiny speeds
    if np.ptp(x, axis=0).max() <= 1e-9 * max(1.0, float(np.abs(x).max())):
        raise PreprocessError("the demonstration never moves (the position is constant)")
    v = speed(t, x, config.idle_smoothing_s)
    peak = np.percentile(v, 99)  # robust to a single spike
    if not np.isfinite(peak) or peak <= 0:
        raise PreprocessError("the demonstration never moves")
    fast = v > config.idle_speed_fraction * peak
    run = max(1, int(round(config.min_motion_s / np.median(np.diff(t)))))
    # sustained[i]: samples i .. i+run-1 are all fast
    sustained = np.convolve(fast.astype(float), np.ones(run), mode="valid") >= run - 0.5
    starts = np.flatnonzero(sustained)
    if len(starts) == 0:
        raise PreprocessError(
            f"the demonstration never moves for {config.min_motion_s:g} s on end ({float(t[-1] - t[0]):.2f} s recorded)"
        )
    return slice(int(starts[0]), int(starts[-1]) + run)


def downsample(t: np.ndarray, x: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Series on a uniform grid at ``rate_hz`` starting at t[0], from the time stamps."""
    dt_in = np.median(np.diff(t))
    window = max(1, int(round(1.0 / (rate_hz * dt_in))))
    smooth = _moving_average(x, window)
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1) / rate_hz
    return grid, np.column_stack([np.interp(grid, t, smooth[:, i]) for i in range(x.shape[1])])


def preprocess(
    t: np.ndarray, x: np.ndarray, config: PreprocessConfig = PreprocessConfig()
) -> tuple[np.ndarray, np.ndarray]:
    """Trim idle start and end (unless ``trim_by_speed`` is off), then downsample: (t,
    series), t on the input's clock (from the first moving sample on), so that a time found
    here is a time in the recording."""
    if len(t) < 4:
        raise PreprocessError(f"only {len(t)} samples")
    duration = float(t[-1] - t[0])
    if not duration <= config.max_duration_s:  # also NaN
        raise PreprocessError(
            f"{duration:.6g} s long, longer than the {config.max_duration_s:g} s a demonstration may last "
            "(time stamps in ms or us read as seconds make it 1,000 or 10^6 times too long)"
        )
    keep = trim_idle(t, x, config) if config.trim_by_speed else slice(None)
    rate = (
        config.target_rate_hz
        if config.upsample
        else min(config.target_rate_hz, 1.0 / float(np.median(np.diff(t[keep]))))
    )
    grid, series = downsample(t[keep], x[keep], rate)
    if len(grid) < config.min_samples:
        raise PreprocessError(f"{len(grid)} samples after preprocessing, fewer than {config.min_samples}")
    return grid, series


def resample(series: np.ndarray, length: int) -> np.ndarray:
    """Cubic interpolation of ``series`` (n, c) to ``length`` samples over the same span."""
    u = np.linspace(0.0, 1.0, len(series))
    return CubicSpline(u, series, axis=0)(np.linspace(0.0, 1.0, length))


def align_svd(series: np.ndarray) -> np.ndarray:
    """Rotation-invariant form (n, c): centred, expressed in its principal axes (Sigma V^T).

    Signs are fixed so each axis points the way the demonstration progresses (positive
    correlation with time; by skewness when that is ~0), so equal shapes in any rotation
    give equal series.
    """
    centred = series - series.mean(axis=0)
    _, sigma, vt = np.linalg.svd(centred.T, full_matrices=False)
    aligned = (sigma[:, None] * vt).T  # (n, c)
    ramp = np.linspace(-1.0, 1.0, len(aligned))
    for i in range(aligned.shape[1]):
        col = aligned[:, i]
        score = col @ ramp
        if abs(score) < 1e-9 * max(1.0, np.abs(col).sum()):
            score = np.sum(col**3)
        if score < 0:
            aligned[:, i] = -col
    return aligned
