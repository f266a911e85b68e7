"""How a person moves the hand along skills: demonstrator profiles, people drawn from
them, and hand motion.

Timing follows the path. A stroke (one straight piece or one flowing curve) is drawn at
the speed of the two-thirds power law, v = g * curvature^(-1/3) (Lacquaniti, Terzuolo &
Viviani 1983: the hand slows in curves), capped by the person's top speed on straight
pieces. Its duration is the integral of 1/v along it plus the time spent speeding up from
rest and slowing down to rest, both with the minimum-jerk profile (Flash & Hogan 1985), so
a long line takes longer than a short one and a tight curve longer than a wide one.
Strokes are placed in time; overlapping strokes are summed, which rounds a corner the way
a hurried hand does (superposition of submovements). Between two skills of a task a person
sometimes pauses. On top come a monotonic random time warp (speed changes and hesitations
inside skills), slow wander and 8-12 Hz physiological tremor. The result is the target of
the virtual hand in ``teaching``.

A profile is the typical person of one kind of demonstrator; ``draw_person`` samples one
person of that kind, each parameter log-normal around the profile (``PERSON_SPREAD``),
seeded by a seed and the person's name only, so adding a person changes no one else.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from skillbank.sim.skills import KNOWN_SKILLS, point_along, skill_strokes


@dataclass(frozen=True)
class DemonstratorProfile:
    """Parameters of one demonstrator; every one has a unit in its name or doc."""

    name: str
    speed_gain: float = 0.2  # g of the two-thirds power law v = g * curvature^(-1/3), m^(2/3)/s
    top_speed_m_s: float = 0.15  # cruise speed on straight pieces (the power law's cap), m/s
    ramp_s: float = 1.1  # time to speed up from rest to cruise (as long to slow down), minimum jerk, s
    speed_jitter: float = 0.03  # s.d. of log speed of one skill (all its timing), between skills and demonstrations
    stroke_jitter: float = 0.05  # relative s.d. of each stroke's duration
    rest_s: tuple[float, float] = (0.9, 1.2)  # rest before and after, uniform range
    corner_overlap: float = (
        0.0  # fraction of a stroke's slowing-down overlapping the next one's speeding-up (0: a stop)
    )
    flow_overlap: float = 0.9  # the same between two skills of a task (when no pause)
    pause_probability: float = 0.0  # chance of a pause (a stop) between two skills of a task
    pause_s: tuple[float, float] = (0.4, 1.2)  # seconds at rest in such a pause (range)
    speed_variation: float = 0.1  # s.d. of log speed of the time warp (speed changes)
    hesitations_per_skill: float = 0.0  # mean number of near-stops inside a skill
    hesitation_s: tuple[float, float] = (0.3, 0.6)  # seconds nearly still, per hesitation (range)
    tremor_rms_mm: float = 0.3  # 8-12 Hz tremor, per axis
    wander_rms_mm: float = 0.8  # slow (< 0.5 Hz) drift of the hand, per axis
    size_bias: float = 1.0  # the person's habit: drawn size over the plan's size (factor)
    scale_jitter: float = 0.02  # s.d. of log drawn size of one skill around size_bias x the plan's size
    rotation_jitter_deg: float = 0.8  # s.d. of the drawn shape's rotation about z
    tilt_jitter_deg: float = 0.3  # s.d. of its tilt out of the drawing plane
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
        if min(self.speed_gain, self.top_speed_m_s, self.size_bias) <= 0:
            raise ValueError("speed_gain, top_speed_m_s and size_bias must be > 0")
        if not (self.corner_overlap < 1 and self.flow_overlap < 1):
            raise ValueError("corner_overlap and flow_overlap must be < 1")
        if self.pause_probability > 1:
            raise ValueError(f"pause_probability must be at most 1, not {self.pause_probability}")

    def with_overrides(self, **overrides) -> DemonstratorProfile:
        """A copy with some parameters changed; KeyError for unknown ones, ValueError for bad values."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise KeyError(", ".join(unknown))
        coerced: dict[str, Any] = {}  # each field's own type
        for key, value in overrides.items():
            try:
                coerced[key] = (
                    tuple(float(v) for v in value)
                    if isinstance(getattr(self, key), tuple)
                    else type(getattr(self, key))(value)
                )
            except (TypeError, ValueError):
                kind = "range [low, high]" if isinstance(getattr(self, key), tuple) else "number"
                raise ValueError(f"{key}: {value!r} is not a {kind}") from None
        return replace(self, **coerced)


# The speeds and ramps are set so that skills at their default sizes last as long as the
# thesis' real ones (tests/test_people.py pins them to its figures): the strokes of a
# kinesthetic demonstration are slow, and each costs a ramp, so four short up-down strokes
# take about three times as long as one line.
PROFILES: dict[str, DemonstratorProfile] = {
    # smooth and consistent: stops cleanly at corners, small tremor and wander, a bit faster
    "expert": DemonstratorProfile(name="expert"),
    # a non-expert: slower, more drift, changes of speed, hesitation and pauses, tremor,
    # rounder corners, less consistent in size, rotation and speed
    "novice": DemonstratorProfile(
        name="novice",
        speed_gain=0.2,
        top_speed_m_s=0.135,
        ramp_s=1.55,
        speed_jitter=0.05,
        stroke_jitter=0.07,
        rest_s=(0.6, 1.5),
        corner_overlap=0.35,
        flow_overlap=0.9,
        pause_probability=0.3,
        pause_s=(0.4, 1.2),
        speed_variation=0.25,
        hesitations_per_skill=0.4,
        tremor_rms_mm=0.8,
        wander_rms_mm=4.0,
        scale_jitter=0.06,
        rotation_jitter_deg=5.0,
        tilt_jitter_deg=3.0,
        placement_jitter_m=0.02,
    ),
}


# How much people of one kind differ from its typical person: s.d. of the log of each
# parameter between people (a range's two ends move together). A person's tempo is one
# more factor common to their speeds (speed_gain and top_speed_m_s times it, ramp_s over
# it): a slow person is slow on straight pieces, in curves and in speeding up, so people
# differ in duration more than one person's repeats do. Where a demonstration is placed is
# the session's, not the person's, so it does not vary.
TEMPO_SPREAD = 0.15
PERSON_SPREAD: dict[str, float] = {
    "speed_gain": 0.1,
    "top_speed_m_s": 0.1,
    "ramp_s": 0.1,
    "speed_jitter": 0.25,
    "stroke_jitter": 0.25,
    "rest_s": 0.2,
    "corner_overlap": 0.3,
    "flow_overlap": 0.1,
    "pause_probability": 0.4,
    "pause_s": 0.3,
    "speed_variation": 0.3,
    "hesitations_per_skill": 0.4,
    "hesitation_s": 0.3,
    "tremor_rms_mm": 0.3,
    "wander_rms_mm": 0.3,
    "size_bias": 0.12,
    "scale_jitter": 0.25,
    "rotation_jitter_deg": 0.25,
    "tilt_jitter_deg": 0.25,
}
_TEMPO_POWER = {"speed_gain": 1, "top_speed_m_s": 1, "ramp_s": -1}
_AT_MOST = {"corner_overlap": 0.95, "flow_overlap": 0.95, "pause_probability": 1.0}


def person_seed(seed: int, name: str) -> np.random.SeedSequence:
    """The seed of person ``name``: from a seed and the name only, not the rest of the plan."""
    return np.random.SeedSequence([seed, zlib.crc32(f"person:{name}".encode())])


def draw_person(profile: DemonstratorProfile, name: str, seed: int) -> DemonstratorProfile:
    """One person of ``profile``'s kind, named ``name``: each parameter in PERSON_SPREAD is
    the profile's value times exp(spread * z), z a standard normal cut at JITTER_BOUND,
    and the speeds times the person's tempo exp(TEMPO_SPREAD * z)."""
    rng = np.random.default_rng(person_seed(seed, name))
    tempo = float(np.exp(TEMPO_SPREAD * _bounded_normal(rng)))
    z = _bounded_normal(rng, len(PERSON_SPREAD))  # one draw per parameter, always in this order
    drawn: dict[str, Any] = {}  # each field's own type
    for (key, spread), zi in zip(PERSON_SPREAD.items(), z):
        factor = float(np.exp(spread * zi)) * tempo ** _TEMPO_POWER.get(key, 0)
        value = getattr(profile, key)
        if isinstance(value, tuple):
            drawn[key] = (value[0] * factor, value[1] * factor)
        else:
            drawn[key] = min(value * factor, _AT_MOST.get(key, np.inf))
    return replace(profile, name=name, **drawn)


@dataclass
class HandMotion:
    """Target of the virtual hand at a fixed rate, with its ground truth.

    ``target`` (n, 3) m in the base frame; ``skills`` the skills in order with the true
    time (s, from the first sample) where each starts and ends, the size it was drawn at
    and the planned one (m), its rotation (degrees about z, x, y), its speed factor and
    the pause after it (s, 0 when the hand flowed on).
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


JITTER_BOUND = 2.0  # jitter and people's parameters are normals cut at this many s.d.: nothing extreme


def _bounded_normal(rng: np.random.Generator, size=None):
    return np.clip(rng.standard_normal(size), -JITTER_BOUND, JITTER_BOUND)


def _min_jerk(u: np.ndarray) -> np.ndarray:
    return u**3 * (10 - 15 * u + 6 * u**2)


def _min_jerk_integral(u: np.ndarray) -> np.ndarray:
    """The integral from -inf to u of the minimum-jerk position clipped to 0..1."""
    c = np.clip(u, 0.0, 1.0)
    return np.where(u < 1.0, c**4 * (2.5 - 3.0 * c + c * c), u - 0.5)


def stroke_progress(u: np.ndarray, ramp: float) -> np.ndarray:
    """Fraction (0..1) of a stroke's cruise reached at fraction ``u`` of its duration, when
    a fraction ``ramp`` of the duration is spent speeding up and as much slowing down.

    The speed is a constant cruise convolved with the minimum-jerk speed bell: it rises
    from rest along the minimum-jerk curve, cruises, and falls back the same way; a stroke
    too short to reach cruise (ramp near 1) is one minimum-jerk movement.
    """
    u = np.clip(u, 0.0, 1.0)
    if ramp >= 1.0 - 1e-6:
        return _min_jerk(u)
    return ramp / (1.0 - ramp) * (_min_jerk_integral(u / ramp) - _min_jerk_integral((u - 1.0 + ramp) / ramp))


def power_law_timing(stroke: np.ndarray, gain: float, top_speed: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Seconds of cruise along ``stroke`` at v = min(top_speed, gain * curvature^(-1/3)),
    with the cumulative cruise time and arc length at its points, each as fractions 0..1."""
    d = np.diff(stroke, axis=0)
    seg = np.linalg.norm(d, axis=1)
    kappa = np.zeros(len(seg))  # curvature (1/m) of each segment; a two-point stroke is straight
    if len(stroke) > 2:
        unit = d / np.maximum(seg, 1e-12)[:, None]
        turn = np.arccos(np.clip((unit[:-1] * unit[1:]).sum(axis=1), -1.0, 1.0))
        at_points = turn / np.maximum(0.5 * (seg[:-1] + seg[1:]), 1e-12)  # turning angle per length
        kappa = np.concatenate([at_points[:1], 0.5 * (at_points[:-1] + at_points[1:]), at_points[-1:]])
    # the two-thirds power law (Lacquaniti, Terzuolo & Viviani 1983): the hand slows where
    # the path bends, v ~ curvature^(-1/3); on straight pieces a person's top speed caps it
    speed = np.minimum(top_speed, gain * np.maximum(kappa, 1e-12) ** (-1.0 / 3.0))
    time = np.concatenate([[0.0], np.cumsum(seg / speed)])
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    return float(time[-1]), time / max(time[-1], 1e-12), arc / max(arc[-1], 1e-12)


def band_noise(
    n: int, rate_hz: float, low_hz: float, high_hz: float, rms: float, rng: np.random.Generator
) -> np.ndarray:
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


def _rotation(yaw: float, tilt_x: float, tilt_y: float) -> np.ndarray:
    cz, sz, cx, sx, cy, sy = np.cos(yaw), np.sin(yaw), np.cos(tilt_x), np.sin(tilt_x), np.cos(tilt_y), np.sin(tilt_y)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    return rz @ ry @ rx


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


def _draw_skills(sequence: list[tuple[str, float | None]], profile: DemonstratorProfile, rng) -> list[dict]:
    """Each skill as the person draws it this time: its own size, rotation and speed around
    the person's habits, and its strokes at that size and rotation."""
    drawn = []
    for name, size in sequence:
        scale = profile.size_bias * float(np.exp(profile.scale_jitter * _bounded_normal(rng)))
        angles = np.deg2rad(
            [profile.rotation_jitter_deg, profile.tilt_jitter_deg, profile.tilt_jitter_deg]
        ) * _bounded_normal(rng, 3)
        speed = float(np.exp(profile.speed_jitter * _bounded_normal(rng)))
        rot = _rotation(*angles)
        strokes = [s @ rot.T * scale for s in skill_strokes(name, size)]  # relative to their own start
        planned = float(size) if size is not None else KNOWN_SKILLS[name].default_size
        drawn.append(
            {"skill": name, "planned": planned, "scale": scale, "angles": angles, "speed": speed, "strokes": strokes}
        )
    return drawn


def _placed(sequence, centre, profile: DemonstratorProfile, rng) -> tuple[list[dict], np.ndarray, np.ndarray]:
    """The drawn skills, their shape as one polyline (every stroke from where the last one
    ended, relative to the first start) and the origin that centres it, placement jitter
    included. Drawn first from ``rng``, so reach can be checked without the timing."""
    drawn = _draw_skills(sequence, profile, rng)
    pieces, end = [np.zeros((1, 3))], np.zeros(3)
    for skill in drawn:
        for s in skill["strokes"]:
            pieces.append(s[1:] - s[0] + end)
            end = pieces[-1][-1]
    shape = np.vstack(pieces)
    origin = (
        np.asarray(centre, float)
        - (shape.min(axis=0) + shape.max(axis=0)) / 2
        + profile.placement_jitter_m * _bounded_normal(rng, 3)
    )
    return drawn, shape, origin


def hand_motion(
    sequence: list[tuple[str, float | None]],
    centre: np.ndarray,
    profile: DemonstratorProfile,
    rng: np.random.Generator,
    rate_hz: float = 1000.0,
) -> HandMotion:
    """Hand target for demonstrating ``sequence`` (skill name, planned size m) around ``centre``.

    One skill makes a single-skill demonstration; several make a task whose skills flow
    into each other, or now and then (``pause_probability``) come to rest in between.
    """
    drawn, _, origin = _placed(sequence, centre, profile, rng)
    strokes = [s for skill in drawn for s in skill["strokes"]]
    owner = [i for i, skill in enumerate(drawn) for _ in skill["strokes"]]
    timing, durations, ramps, speeding = _stroke_timing(strokes, [drawn[o]["speed"] for o in owner], profile, rng)
    starts, pauses, bounds = _schedule(owner, durations, speeding, profile, rng)

    tau, real_of_tau = _time_warp(bounds, rate_hz, profile, rng)
    path = _path(strokes, timing, starts, durations, ramps, tau)
    rest_before, rest_after = (int(round(rng.uniform(*profile.rest_s) * rate_hz)) for _ in range(2))
    path = np.vstack([np.repeat(path[:1], rest_before, axis=0), path, np.repeat(path[-1:], rest_after, axis=0)])
    real = _real_clock(real_of_tau, rest_before, rate_hz)

    rests = [
        (real(starts[j] + durations[j]), real(starts[j] + durations[j] + pauses[j])) for j in np.flatnonzero(pauses)
    ]
    moving = _moving(len(path), rest_before, rest_after, rests, rate_hz)
    target = origin + path + _hand_noise(moving, rate_hz, profile, rng)
    skills = _skill_entries(drawn, owner, starts, durations, pauses, [round(real(b), 6) for b in bounds], real)
    return HandMotion(rate_hz=rate_hz, target=target, skills=skills, origin=origin)


def _stroke_timing(
    strokes: list[np.ndarray], speeds: list[float], profile: DemonstratorProfile, rng
) -> tuple[list, np.ndarray, np.ndarray, np.ndarray]:
    """Each stroke's (power-law timing, duration s, fraction of it spent speeding up, time
    s it speeds up and slows down), at its skill's speed (``speeds``, one per stroke)."""
    # each stroke: cruise time along it at the two-thirds power law, plus one ramp of
    # speeding up and slowing down, all at this skill's speed; then the stroke's own jitter
    timing = [power_law_timing(s, profile.speed_gain, profile.top_speed_m_s) for s in strokes]
    speed = np.array(speeds)
    cruise = np.array([t[0] for t in timing]) / speed
    ramp = profile.ramp_s / speed
    jitter = np.exp(profile.stroke_jitter * rng.standard_normal(len(strokes)))
    durations = (cruise + ramp) * jitter
    ramps = ramp / (cruise + ramp)  # fraction of each stroke spent speeding up
    # how long a stroke speeds up (and slows down): the ramp, or all of a short stroke's cruise
    speeding = np.minimum(cruise, ramp) * jitter
    return timing, durations, ramps, speeding


def _schedule(
    owner: list[int], durations: np.ndarray, speeding: np.ndarray, profile: DemonstratorProfile, rng
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """(start s of each stroke, nominal rest s after each, where each skill starts and the
    last ends) on the nominal clock: strokes of one skill overlap at corners, skills flow
    into each other or, now and then, the hand rests between them."""

    def overlap(j: int, fraction: float) -> float:
        # the next stroke starts while this one slows down: a fraction of their mean
        # slowing-down and speeding-up time, never more than half of either stroke
        return min(fraction * 0.5 * (speeding[j - 1] + speeding[j]), 0.5 * durations[j - 1], 0.5 * durations[j])

    starts = np.zeros(len(owner))
    pauses = np.zeros(len(owner))  # nominal rest after each stroke
    bounds = [0.0]
    for j in range(1, len(owner)):
        end = starts[j - 1] + durations[j - 1]
        if owner[j] == owner[j - 1]:
            starts[j] = end - overlap(j, profile.corner_overlap)
        elif rng.uniform() < profile.pause_probability:
            pauses[j - 1] = rng.uniform(*profile.pause_s)  # the hand comes to rest, waits, goes on
            starts[j] = end + pauses[j - 1]
        else:
            starts[j] = end - overlap(j, profile.flow_overlap)
        if owner[j] != owner[j - 1]:
            # a skill ends (and the next starts) in the middle of the overlap of their
            # strokes, or of the pause between them
            bounds.append(0.5 * (starts[j] + end))
    nominal_end = float(np.max(starts + durations))
    bounds.append(nominal_end)
    return starts, pauses, bounds


def _path(strokes, timing, starts: np.ndarray, durations: np.ndarray, ramps: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(len(tau), 3): the hand's path at nominal times ``tau``, every stroke's displacement
    added up as the stroke progresses."""
    path = np.zeros((len(tau), 3))
    for s, (_, time_frac, arc_frac), t0, dur, ramp_fraction in zip(strokes, timing, starts, durations, ramps):
        cruised = stroke_progress((tau - t0) / dur, ramp_fraction)
        path += point_along(s, np.interp(cruised, time_frac, arc_frac)) - s[0]
    return path


def _real_clock(real_of_tau: np.ndarray, rest_before: int, rate_hz: float) -> Callable[[float], float]:
    """Nominal time -> real time s of the recording (the warp is monotonic), the rest before
    the motion included."""
    nominal = np.arange(len(real_of_tau)) / rate_hz

    def real(t: float) -> float:
        return rest_before / rate_hz + float(np.interp(t, nominal, real_of_tau))

    return real


def _moving(n: int, rest_before: int, rest_after: int, rests: list[tuple[float, float]], rate_hz: float) -> np.ndarray:
    """(n,) 1 where the hand moves, 0 at rest: before and after the motion and in each of
    ``rests`` (real start and end s of a pause between two skills)."""
    moving = np.zeros(n)
    moving[rest_before : n - rest_after] = 1.0
    for begin, end in rests:
        moving[int(round(begin * rate_hz)) : int(round(end * rate_hz))] = 0.0
    return moving


def _hand_noise(moving: np.ndarray, rate_hz: float, profile: DemonstratorProfile, rng) -> np.ndarray:
    """(n, 3) tremor and wander of the hand; a hand resting on the robot hardly wanders: full
    wander while ``moving``, a tenth at rest."""
    n = len(moving)
    noise = band_noise(n, rate_hz, 8.0, 12.0, profile.tremor_rms_mm * 1e-3, rng)
    ramp_n = int(0.3 * rate_hz)
    envelope = (
        0.1
        + 0.9 * np.convolve(np.pad(moving, ramp_n, mode="edge"), np.ones(ramp_n) / ramp_n, mode="same")[ramp_n:-ramp_n]
    )
    noise += envelope[:, None] * band_noise(n, rate_hz, 0.0, 0.5, profile.wander_rms_mm * 1e-3, rng)
    return noise


def _skill_entries(
    drawn: list[dict],
    owner: list[int],
    starts: np.ndarray,
    durations: np.ndarray,
    pauses: np.ndarray,
    real_bounds: list[float],
    real: Callable[[float], float],
) -> list[dict]:
    """``HandMotion.skills``: each skill as drawn, where it starts and ends on the real clock
    and how long the hand rested after it."""
    last = [j for j in range(len(owner)) if j == len(owner) - 1 or owner[j + 1] != owner[j]]
    skills = []
    for i, skill in enumerate(drawn):
        j = last[i]
        end = starts[j] + durations[j]
        skills.append(
            {
                "skill": skill["skill"],
                "size_m": round(skill["scale"] * skill["planned"], 6),
                "planned_size_m": skill["planned"],
                "rotation_deg": [round(float(a), 4) for a in np.rad2deg(skill["angles"])],
                "speed_factor": round(skill["speed"], 6),
                "start_s": real_bounds[i],
                "end_s": real_bounds[i + 1],
                "pause_after_s": round(real(end + pauses[j]) - real(end), 6) if pauses[j] else 0.0,
            }
        )
    return skills


def drawn_shape(skill: dict) -> np.ndarray:
    """The path (k, 3) relative to its start that a person meant to draw for one entry of
    ``HandMotion.skills``: the skill at its drawn size and rotation."""
    rot = _rotation(*np.deg2rad(skill["rotation_deg"]))
    return np.vstack(skill_strokes(skill["skill"], skill["size_m"])) @ rot.T


def reach_points(
    sequence: list[tuple[str, float | None]],
    centre: np.ndarray,
    profile: DemonstratorProfile,
    rng: np.random.Generator,
    n: int = 30,
) -> np.ndarray:
    """Points (m, 3) in the base frame where the hand goes in the demonstration that
    ``hand_motion`` makes from the same ``rng``: its shape as drawn (sizes, rotations and
    placement of this demonstration), every corner and ``n`` points along it, pushed
    outward by three times the hand's wander and tremor. Used to check reach before
    anything is simulated."""
    drawn, shape, origin = _placed(sequence, centre, profile, rng)
    corners = np.cumsum([s[-1] - s[0] for skill in drawn for s in skill["strokes"]], axis=0)
    pts = np.vstack([point_along(shape, np.linspace(0.0, 1.0, n)), corners])
    mid = (shape.min(axis=0) + shape.max(axis=0)) / 2
    out = pts - mid
    push = 3e-3 * (profile.wander_rms_mm + profile.tremor_rms_mm)
    return origin + pts + push * out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)
