"""How a person moves the hand along skills: demonstrator profiles and hand motion.

A demonstration is built from minimum-jerk strokes (one per straight piece or flowing
curve) placed in time; overlapping strokes are summed, which rounds a corner the way a
hurried hand does (Flash & Hogan's superposition of submovements). On top of that come a
monotonic random time warp (speed changes and hesitations), slow wander, and 8-12 Hz
physiological tremor. The result is the target of the virtual hand in ``teaching``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from skillbank.sim.skills import point_along, skill_strokes, stroke_length


@dataclass(frozen=True)
class DemonstratorProfile:
    """Parameters of one kind of demonstrator; every one has a unit in its name or doc."""

    name: str
    motion_duration_s: float = 6.3  # time spent moving through one skill
    duration_jitter: float = 0.04  # relative s.d. of that time, between demonstrations
    stroke_exponent: float = 0.7  # a stroke of length L takes time ~ L**0.7
    stroke_jitter: float = 0.15  # relative s.d. of each stroke's duration
    rest_s: tuple[float, float] = (0.9, 1.2)  # rest before and after, uniform range
    corner_overlap: float = 0.0  # fraction of a stroke overlapping the next one (0: full stop)
    flow_overlap: float = 0.35  # the same between two skills of a task (no stop there)
    speed_variation: float = 0.08  # s.d. of log speed of the time warp (speed changes)
    hesitations_per_skill: float = 0.0  # mean number of near-stops inside a skill
    hesitation_s: tuple[float, float] = (0.3, 0.6)  # seconds nearly still, per hesitation (range)
    tremor_rms_mm: float = 0.3  # 8-12 Hz tremor, per axis
    wander_rms_mm: float = 0.8  # slow (< 0.5 Hz) drift of the hand, per axis
    scale_jitter: float = 0.005  # relative s.d. of a skill's drawn size
    rotation_jitter_deg: float = 0.3  # s.d. of the drawn shape's rotation about z
    tilt_jitter_deg: float = 0.2  # s.d. of its tilt out of the drawing plane
    placement_jitter_m: float = 0.01  # s.d. of where the demonstration is placed

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "name":
                continue
            if isinstance(value, tuple):
                if len(value) != 2 or not 0 <= value[0] <= value[1]:
                    raise ValueError(f"{f.name} must be a range [low, high] with 0 <= low <= high, not {list(value)}")
            elif not np.isfinite(value) or value < 0:
                raise ValueError(f"{f.name} must be a finite number >= 0, not {value}")
        if self.motion_duration_s <= 0 or self.stroke_exponent <= 0:
            raise ValueError("motion_duration_s and stroke_exponent must be > 0")
        if not (self.corner_overlap < 1 and self.flow_overlap < 1):
            raise ValueError("corner_overlap and flow_overlap must be < 1")

    def with_overrides(self, **overrides) -> "DemonstratorProfile":
        """A copy with some parameters changed; KeyError for unknown ones, ValueError for bad values."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise KeyError(", ".join(unknown))
        coerced = {}
        for key, value in overrides.items():
            try:
                coerced[key] = tuple(float(v) for v in value) if isinstance(getattr(self, key), tuple) else type(getattr(self, key))(value)
            except (TypeError, ValueError):
                raise ValueError(f"{key}: {value!r} is not a {'range [low, high]' if isinstance(getattr(self, key), tuple) else 'number'}") from None
        return replace(self, **coerced)


PROFILES: dict[str, DemonstratorProfile] = {
    # smooth and consistent: stops cleanly at corners, small tremor and wander
    "expert": DemonstratorProfile(name="expert"),
    # a non-expert: more drift, changes of speed, hesitation, tremor, rounder corners
    "novice": DemonstratorProfile(
        name="novice",
        motion_duration_s=6.5,
        duration_jitter=0.12,
        stroke_jitter=0.25,
        rest_s=(0.6, 1.5),
        corner_overlap=0.25,
        flow_overlap=0.45,
        speed_variation=0.3,
        hesitations_per_skill=1.0,
        tremor_rms_mm=0.8,
        wander_rms_mm=4.0,
        scale_jitter=0.06,
        rotation_jitter_deg=5.0,
        tilt_jitter_deg=3.0,
        placement_jitter_m=0.02,
    ),
}


@dataclass
class HandMotion:
    """Target of the virtual hand at a fixed rate, with its ground truth.

    ``target`` (n, 3) m in the base frame; ``skills`` the skills in order with the true
    time (s, from the first sample) where each starts and ends.
    """

    rate_hz: float
    target: np.ndarray
    skills: list[dict] = field(default_factory=list)
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def duration_s(self) -> float:
        return len(self.target) / self.rate_hz

    @property
    def boundaries_s(self) -> list[float]:
        return [s["start_s"] for s in self.skills[1:]]


JITTER_BOUND = 2.0  # geometric jitter is a normal cut at this many s.d., so reach can be checked


def _bounded_normal(rng: np.random.Generator, size=None):
    return np.clip(rng.standard_normal(size), -JITTER_BOUND, JITTER_BOUND)


def _min_jerk(u: np.ndarray) -> np.ndarray:
    return u**3 * (10 - 15 * u + 6 * u**2)


def _rotation(yaw: float, tilt_x: float, tilt_y: float) -> np.ndarray:
    cz, sz, cx, sx, cy, sy = np.cos(yaw), np.sin(yaw), np.cos(tilt_x), np.sin(tilt_x), np.cos(tilt_y), np.sin(tilt_y)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    return rz @ ry @ rx


def band_noise(n: int, rate_hz: float, low_hz: float, high_hz: float, rms: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian noise (n, 3) limited to [low_hz, high_hz], scaled to ``rms`` per axis."""
    if rms <= 0 or n < 4:
        return np.zeros((n, 3))
    step = int(rate_hz // (20 * high_hz))
    if step > 1:  # slow noise: make it on a coarse grid, 20 samples per period, and interpolate
        coarse = band_noise(n // step + 2, rate_hz / step, low_hz, high_hz, rms, rng)
        x = np.arange(n) / step
        return np.column_stack([np.interp(x, np.arange(len(coarse)), coarse[:, i]) for i in range(3)])
    spectrum = np.fft.rfft(rng.standard_normal((n, 3)), axis=0)
    freq = np.fft.rfftfreq(n, 1.0 / rate_hz)
    spectrum[(freq < max(low_hz, 1e-12)) | (freq > high_hz)] = 0.0  # no DC: noise, not an offset
    noise = np.fft.irfft(spectrum, n=n, axis=0)
    actual = np.sqrt((noise**2).mean(axis=0))
    return noise * (rms / np.where(actual > 0, actual, 1.0))


def _time_warp(bounds: list[float], rate_hz: float, profile: DemonstratorProfile, rng) -> tuple[np.ndarray, np.ndarray]:
    """Nominal motion time reached at each real sample, and the real time of each nominal
    sample. Speed changes are slow log-normal noise; hesitations are near-stops placed
    inside skills (20-80 % of a skill's span), never on a boundary between two skills."""
    n = int(round(bounds[-1] * rate_hz)) + 1
    tau = np.arange(n) / rate_hz
    log_speed = band_noise(n, rate_hz, 0.0, 0.4, profile.speed_variation, rng)[:, 0]
    slowness = np.exp(-log_speed)
    slowness /= slowness.mean()  # speed changes, not a faster demonstration
    for start, end in zip(bounds[:-1], bounds[1:]):
        for _ in range(rng.poisson(profile.hesitations_per_skill)):
            centre = start + rng.uniform(0.2, 0.8) * (end - start)
            width = rng.uniform(*profile.hesitation_s)  # real seconds spent nearly still
            # a narrow bump of slowness whose area is ``width``: ~0.04 s of nominal motion
            # stretched over ``width`` real seconds, a 10-15x slow-down
            sigma = 0.015
            slowness += width / (sigma * np.sqrt(2 * np.pi)) * np.exp(-0.5 * ((tau - centre) / sigma) ** 2)
    real_of_tau = np.concatenate([[0.0], np.cumsum(slowness[1:]) / rate_hz])
    real = np.arange(int(real_of_tau[-1] * rate_hz) + 1) / rate_hz
    return np.interp(real, real_of_tau, tau), real_of_tau


def hand_motion(
    sequence: list[tuple[str, float | None]],
    centre: np.ndarray,
    profile: DemonstratorProfile,
    rng: np.random.Generator,
    rate_hz: float = 1000.0,
) -> HandMotion:
    """Hand target for demonstrating ``sequence`` (skill name, size m) around ``centre``.

    One skill makes a single-skill demonstration; several make a task whose skills flow
    into each other without stopping.
    """
    strokes, owner, overlaps = [], [], []
    for index, (name, size) in enumerate(sequence):
        shape = skill_strokes(name, size)
        scale = 1.0 + profile.scale_jitter * _bounded_normal(rng)
        rot = _rotation(
            np.deg2rad(profile.rotation_jitter_deg) * _bounded_normal(rng),
            np.deg2rad(profile.tilt_jitter_deg) * _bounded_normal(rng),
            np.deg2rad(profile.tilt_jitter_deg) * _bounded_normal(rng),
        )
        for k, s in enumerate(shape):
            strokes.append(s @ rot.T * scale)  # strokes are relative to their own start
            owner.append(index)
            overlaps.append(profile.corner_overlap if k < len(shape) - 1 else profile.flow_overlap)

    # durations: ~ L**0.7 with jitter, each skill normalised to its own motion time
    lengths = np.array([stroke_length(s) for s in strokes])
    weights = np.maximum(lengths, 1e-3) ** profile.stroke_exponent
    weights *= np.exp(profile.stroke_jitter * rng.standard_normal(len(strokes)))
    durations = np.empty(len(strokes))
    owner_arr = np.array(owner)
    overlap_arr = np.array(overlaps)
    for index in range(len(sequence)):
        mine = np.flatnonzero(owner_arr == index)
        motion = profile.motion_duration_s * np.exp(profile.duration_jitter * rng.standard_normal())
        # the skill's span, first stroke start to last stroke end, is its motion time
        span = (weights[mine[:-1]] * (1.0 - overlap_arr[mine[:-1]])).sum() + weights[mine[-1]]
        durations[mine] = motion * weights[mine] / span

    starts = np.zeros(len(strokes))
    for j in range(1, len(strokes)):
        starts[j] = starts[j - 1] + durations[j - 1] * (1.0 - overlaps[j - 1])
    nominal_end = float(np.max(starts + durations))
    # a skill ends (and the next starts) in the middle of the overlap of their strokes
    bounds = [0.0]
    for j in range(1, len(strokes)):
        if owner[j] != owner[j - 1]:
            bounds.append(0.5 * (starts[j] + starts[j - 1] + durations[j - 1]))
    bounds.append(nominal_end)

    tau, real_of_tau = _time_warp(bounds, rate_hz, profile, rng)
    path = np.zeros((len(tau), 3))
    for s, t0, dur in zip(strokes, starts, durations):
        u = _min_jerk(np.clip((tau - t0) / dur, 0.0, 1.0))
        path += point_along(s, u) - s[0]

    rest_before, rest_after = (int(round(rng.uniform(*profile.rest_s) * rate_hz)) for _ in range(2))
    path = np.vstack([np.repeat(path[:1], rest_before, axis=0), path, np.repeat(path[-1:], rest_after, axis=0)])

    lo, hi = path.min(axis=0), path.max(axis=0)
    origin = np.asarray(centre, float) - (lo + hi) / 2 + profile.placement_jitter_m * _bounded_normal(rng, 3)
    n = len(path)
    noise = band_noise(n, rate_hz, 8.0, 12.0, profile.tremor_rms_mm * 1e-3, rng)
    # a hand resting on the robot hardly wanders: full wander while moving, a tenth at rest
    moving = np.zeros(n)
    moving[rest_before : n - rest_after] = 1.0
    ramp = int(0.3 * rate_hz)
    envelope = 0.1 + 0.9 * np.convolve(np.pad(moving, ramp, mode="edge"), np.ones(ramp) / ramp, mode="same")[ramp:-ramp]
    noise += envelope[:, None] * band_noise(n, rate_hz, 0.0, 0.5, profile.wander_rms_mm * 1e-3, rng)
    target = origin + path + noise

    # nominal times of the boundaries -> real times (the warp is monotonic)
    nominal = np.arange(len(real_of_tau)) / rate_hz
    real_bounds = [round(rest_before / rate_hz + float(np.interp(b, nominal, real_of_tau)), 6) for b in bounds]
    skills = [
        {"skill": name, "size_m": float(size) if size is not None else None, "start_s": real_bounds[i], "end_s": real_bounds[i + 1]}
        for i, (name, size) in enumerate(sequence)
    ]
    return HandMotion(rate_hz=rate_hz, target=target, skills=skills, origin=origin)


def reach_points(sequence: list[tuple[str, float | None]], profile: DemonstratorProfile, n: int = 60) -> np.ndarray:
    """Points (n, 3) of the sequence's nominal path relative to its centre, enlarged as far
    as the profile's geometric jitter can take them (scale, rotation, placement, wander):
    everywhere the hand may go. Used to check reach before anything is simulated."""
    pieces, end = [], np.zeros(3)
    for name, size in sequence:
        for s in skill_strokes(name, size):
            pieces.append(s - s[0] + end)
            end = pieces[-1][-1]
    path = np.vstack(pieces)
    path = path - (path.min(axis=0) + path.max(axis=0)) / 2
    b = JITTER_BOUND
    pts = point_along(path, np.linspace(0.0, 1.0, n)) * (1 + b * profile.scale_jitter)
    norm = np.linalg.norm(pts, axis=1, keepdims=True)
    turn = np.deg2rad(b * max(profile.rotation_jitter_deg, profile.tilt_jitter_deg))
    push = b * profile.placement_jitter_m + 3 * profile.wander_rms_mm * 1e-3 + turn * norm
    return pts + push * pts / np.maximum(norm, 1e-9)
