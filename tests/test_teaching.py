"""Kinesthetic teaching: the simulated hand guides the arm along each skill."""

import numpy as np
import pytest

from skillbank.sim.demonstrator import PROFILES, drawn_shape, hand_motion
from skillbank.sim.skills import SKILLS, distance_to_path
from skillbank.sim.teaching import teach

CENTRE = np.array([0.52, 0.0, 0.25])


def smooth_speed(position: np.ndarray, window: int = 100) -> np.ndarray:
    """Hand speed (m/s) at 1 kHz with tremor averaged out over ``window`` samples."""
    kernel = np.ones(window) / window
    padded = np.pad(position, ((window // 2, window - 1 - window // 2), (0, 0)), mode="edge")
    smooth = np.column_stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(3)])
    return np.linalg.norm(np.gradient(smooth, 1e-3, axis=0), axis=1)


def _demonstrate(skill: str, profile: str, seed: int):
    motion = hand_motion([(skill, None)], CENTRE, PROFILES[profile], np.random.default_rng(seed))
    return motion, teach(motion.target)


def _deviation_mm(skill, motion, log) -> np.ndarray:
    """Distance of every TCP sample from the shape the person meant to draw (the skill at
    its drawn size and rotation) at its placement."""
    return 1e3 * distance_to_path(log.tcp_position, drawn_shape(motion.skills[0]) + motion.origin)


@pytest.fixture(scope="module")
def deviations():
    out = {}
    for profile in ("expert", "novice"):
        for i, skill in enumerate(SKILLS):
            motion, log = _demonstrate(skill, profile, seed=100 + i)
            assert log.joint_limit_violations() == 0, (profile, skill)
            assert np.abs(log.wrench[:, :3]).max() <= 50.0 + 1e-9  # the hand's force cap
            d = _deviation_mm(skill, motion, log)
            out[profile, skill] = (np.sqrt((d**2).mean()), d.max())
    return out


@pytest.mark.parametrize("skill", list(SKILLS))
def test_expert_stays_within_a_few_millimetres_of_the_nominal_shape(deviations, skill):
    rms, worst = deviations["expert", skill]
    assert rms < 4.0, f"{skill}: {rms:.2f} mm RMS"
    assert worst < 10.0, f"{skill}: {worst:.2f} mm at worst"


def test_novices_are_measurably_less_precise(deviations):
    expert = np.mean([deviations["expert", s][0] for s in SKILLS])
    novice = np.mean([deviations["novice", s][0] for s in SKILLS])
    assert novice > 2.0 * expert, (expert, novice)


def test_single_skill_lasts_like_the_thesis_with_rest_at_both_ends():
    motion, log = _demonstrate("line_py", "expert", seed=1)
    speed = smooth_speed(log.tcp_position)
    start, end = motion.skills[0]["start_s"], motion.skills[0]["end_s"]
    assert 2.0 <= end - start <= 4.5  # a 0.3 m line: a few seconds, as the thesis' lines
    assert 0.8 <= start <= 1.3 and 0.8 <= motion.duration_s - end <= 1.3
    assert speed[: int(0.7e3 * start)].max() < 0.01  # at rest: tremor only
    assert speed.max() > 0.05


def test_expert_stops_at_corners_but_tasks_flow_through_skill_boundaries():
    def speed_near(motion, log, t):
        i = int(t * 1e3)
        return smooth_speed(log.tcp_position)[i - 100 : i + 100].min()

    seq = [("line_px", 0.18), ("updown_z", 0.15), ("circle_ccw", 0.13)]
    flowing = PROFILES["novice"].with_overrides(pause_probability=0.0)  # pauses: tests/test_people.py
    motion = hand_motion(seq, CENTRE, flowing, np.random.default_rng(5))
    log = teach(motion.target)
    assert [s["skill"] for s in motion.skills] == ["line_px", "updown_z", "circle_ccw"]
    assert all(a["end_s"] == b["start_s"] for a, b in zip(motion.skills, motion.skills[1:]))
    speed = smooth_speed(log.tcp_position)
    moving = np.median(speed[int(motion.skills[0]["start_s"] * 1e3) : int(motion.skills[-1]["end_s"] * 1e3)])
    for boundary in motion.boundaries_s:
        assert speed_near(motion, log, boundary) > 0.2 * moving  # no stop between skills

    # an expert's Z: strokes are placed back to back, the hand comes to rest at each corner
    z = hand_motion([("z_mirrored", None)], CENTRE, PROFILES["expert"], np.random.default_rng(2))
    path = z.target - z.origin
    corner = drawn_shape(z.skills[0])[1]  # the first corner, where the expert meant it
    at_corner = np.argmin(np.linalg.norm(path - corner, axis=1))
    speed = smooth_speed(z.target)
    assert speed[at_corner - 150 : at_corner + 150].min() < 0.03 * speed.max()


def test_same_seed_same_motion_other_seed_other_motion():
    a = hand_motion([("s_shape", None)], CENTRE, PROFILES["novice"], np.random.default_rng(9))
    b = hand_motion([("s_shape", None)], CENTRE, PROFILES["novice"], np.random.default_rng(9))
    c = hand_motion([("s_shape", None)], CENTRE, PROFILES["novice"], np.random.default_rng(10))
    np.testing.assert_array_equal(a.target, b.target)
    assert a.target.shape != c.target.shape or not np.array_equal(a.target, c.target)
    np.testing.assert_array_equal(teach(a.target).tcp_position, teach(b.target).tcp_position)
