"""People who differ like people: durations that follow the path, a population of
operators drawn from distributions, pauses at skill boundaries, sizes and speeds that vary
per skill, pinned against the figures of the thesis' real demonstrations (DESIGN.md,
"The method"). Everything is measured on hand motions made here (at 100 Hz: the timing
does not depend on the rate), nothing is read from a stored result."""

import numpy as np
import pytest
from conftest import SMALL_PLAN, write_plan

from skillbank.home import BUNDLED_PLANS
from skillbank.sim.demonstrator import (
    PERSON_SPREAD,
    PROFILES,
    TEMPO_SPREAD,
    draw_person,
    hand_motion,
    power_law_timing,
)
from skillbank.sim.plan import expand, load_plan
from skillbank.sim.skills import SKILLS, skill_strokes

CENTRE = np.array([0.52, 0.0, 0.25])
RATE = 100.0
# everything that makes one demonstration unlike the next, switched off
STILL = dict(
    speed_jitter=0,
    stroke_jitter=0,
    speed_variation=0,
    hesitations_per_skill=0,
    tremor_rms_mm=0,
    wander_rms_mm=0,
    scale_jitter=0,
    rotation_jitter_deg=0,
    tilt_jitter_deg=0,
    placement_jitter_m=0,
)


def motion_of(sequence, profile, seed):
    return hand_motion(list(sequence), CENTRE, profile, np.random.default_rng(seed), rate_hz=RATE)


def span(skill: dict) -> float:
    return skill["end_s"] - skill["start_s"]


def path_speed(motion) -> np.ndarray:
    """Hand speed (m/s), tremor averaged out over 0.1 s."""
    k = int(0.1 * RATE)
    pos = np.column_stack(
        [np.convolve(np.pad(motion.target[:, i], k, mode="edge"), np.ones(k) / k, mode="same")[k:-k] for i in range(3)]
    )
    return np.linalg.norm(np.gradient(pos, 1 / RATE, axis=0), axis=1)


def people(kind: str, n: int, seed: int = 7):
    return [draw_person(PROFILES[kind], f"person_{i}", seed) for i in range(n)]


@pytest.fixture(scope="module")
def thesis():
    specs = expand(load_plan(BUNDLED_PLANS / "thesis.yaml"))
    return [(s, motion_of(s.sequence, s.profile, s.seed)) for s in specs]


def test_a_stroke_is_drawn_at_the_two_thirds_power_law_plus_its_minimum_jerk_ramps():
    line = np.array([[0.0, 0, 0], [0.3, 0, 0]])
    cruise, _, _ = power_law_timing(line, gain=0.2, top_speed=0.15)
    assert cruise == pytest.approx(0.3 / 0.15)  # straight: at top speed
    times = {}
    for r in (0.05, 0.1):
        theta = np.linspace(0, 2 * np.pi, 2000)
        circle = np.column_stack([r * np.cos(theta), r * np.sin(theta), 0 * theta])
        times[r], _, _ = power_law_timing(circle, gain=0.2, top_speed=10.0)
        assert times[r] == pytest.approx(2 * np.pi * r / (0.2 * r ** (1 / 3)), rel=1e-3)  # v = g * curvature^(-1/3)
    # twice the radius: twice the way at 2^(1/3) the speed
    assert times[0.1] / times[0.05] == pytest.approx(2 / 2 ** (1 / 3), rel=1e-3)

    # in a whole demonstration, a skill lasts its strokes' cruise plus one ramp per stroke
    still = PROFILES["expert"].with_overrides(**STILL)
    for skill in ("line_px", "circle_ccw", "updown_z"):
        strokes = skill_strokes(skill)
        expected = sum(power_law_timing(s, still.speed_gain, still.top_speed_m_s)[0] + still.ramp_s for s in strokes)
        assert span(motion_of([(skill, None)], still, 1).skills[0]) == pytest.approx(expected, abs=2 / RATE), skill
    # longer takes longer
    assert (
        span(motion_of([("line_px", 0.3)], still, 1).skills[0])
        > span(motion_of([("line_px", 0.15)], still, 1).skills[0]) + 0.9
    )


@pytest.fixture(scope="module")
def single_durations():
    """Median duration (s) of each skill at its default size for drawn experts and novices,
    and each person's own durations."""
    out = {}
    for kind in ("expert", "novice"):
        table = np.array(
            [
                [span(motion_of([(skill, None)], person, 100 * i + k).skills[0]) for k, skill in enumerate(SKILLS)]
                for i, person in enumerate(people(kind, 16))
            ]
        )
        out[kind] = table
    return out


def test_single_skills_last_like_the_thesis(single_durations):
    names = list(SKILLS)
    novice = dict(zip(names, np.median(single_durations["novice"], axis=0)))
    expert = dict(zip(names, np.median(single_durations["expert"], axis=0)))
    # the thesis' task: the line ~2.3-4.5 s, up-down ~8-13 s, the circle ~8.4 s
    assert 2.5 <= novice["line_px"] <= 4.5, novice
    assert 8.0 <= novice["updown_z"] <= 13.0, novice
    assert 7.0 <= novice["circle_ccw"] <= 9.0, novice
    assert all(2.0 <= d <= 10.0 for d in novice.values()), novice
    # the thesis' library (an expert): every skill 2-8.5 s once trimmed
    assert all(2.0 <= d <= 8.5 for d in expert.values()), expert
    assert min(expert.values()) < 4.0 and max(expert.values()) > 7.0  # a span, not one duration
    # everyone takes longer over four up-down strokes than over a line
    for kind, table in single_durations.items():
        assert (table[:, names.index("line_px")] < table[:, names.index("updown_z")]).all(), kind


def test_task_a_is_cut_where_the_thesis_people_cut_it(thesis):
    tasks = [m for s, m in thesis if s.label == "task_a"]
    assert len(tasks) == 15
    cuts, parts, total = [], [], []
    for m in tasks:
        start, end = m.skills[0]["start_s"], m.skills[-1]["end_s"]
        cuts.append([(b - start) / (end - start) for b in m.boundaries_s])
        parts.append([span(s) for s in m.skills])
        total.append(end - start)
    cuts, parts = np.array(cuts), np.array(parts)
    first, second = cuts.mean(axis=0)
    assert 0.11 <= first <= 0.21 and 0.54 <= second <= 0.71, (first, second)  # thesis: ~11-21 % and ~54-71 %
    line, updown, circle = np.median(parts, axis=0)
    assert 2.3 <= line <= 4.5 and 8.0 <= updown <= 13.0 and 7.0 <= circle <= 10.0, (line, updown, circle)
    assert 18.0 <= np.median(total) <= 25.0  # thesis: 21.6 s
    assert (parts[:, 0] < parts[:, 1]).all()  # the line is the short one, every time
    assert np.ptp(cuts[:, 0]) > 0.03 and np.ptp(cuts[:, 1]) > 0.05  # and not at one place


def _components(values: np.ndarray) -> tuple[float, float]:
    """Between-person and within-person variance of values (people, repeats): one-way
    analysis of variance, the between part corrected for the noise in each mean."""
    within = values.var(axis=1, ddof=1).mean()
    return values.mean(axis=1).var(ddof=1) - within / values.shape[1], within


def test_people_differ_more_than_their_own_repeats():
    skills = ["line_px", "updown_z", "circle_ccw"]
    durations = np.zeros((len(skills), 16, 4))
    sizes = np.zeros_like(durations)
    for i, person in enumerate(people("novice", 16, seed=3)):
        for k, skill in enumerate(skills):
            for r in range(4):
                m = motion_of([(skill, None)], person, [i, k, r])
                s = m.skills[0]
                durations[k, i, r] = np.log(span(s))
                drawn = m.target[int(s["start_s"] * RATE) : int(s["end_s"] * RATE)]
                sizes[k, i, r] = np.log(np.linalg.norm(np.ptp(drawn, axis=0)))  # the extent drawn, measured
    d_between, d_within = np.mean([_components(d) for d in durations], axis=0)
    s_between, s_within = np.mean([_components(s) for s in sizes], axis=0)
    assert d_between > 1.5 * d_within > 1.5 * 0.03**2, (
        d_between,
        d_within,
    )  # a person's tempo, and repeats that differ
    assert s_between > 2 * s_within > 2 * 0.03**2, (s_between, s_within)  # a person's size habit

    # an expert's repeats differ too, less than a novice's
    expert = PROFILES["expert"]
    repeats = [motion_of([("circle_ccw", None)], expert, seed).skills[0] for seed in range(24)]
    assert 0.03 < np.std(np.log([span(s) for s in repeats]), ddof=1) < np.sqrt(d_within)


def test_a_drawn_population_is_deterministic_and_each_person_independent(tmp_path):
    novice = PROFILES["novice"]
    assert draw_person(novice, "op_1", 5) == draw_person(novice, "op_1", 5)
    assert draw_person(novice, "op_1", 5) != draw_person(novice, "op_2", 5)
    assert draw_person(novice, "op_1", 5) != draw_person(novice, "op_1", 6)

    three = (
        SMALL_PLAN.replace("tasks:\n", "population:\n  op: {draw: novice, count: 3}\ntasks:\n")
        + "  - {demonstrators: [op_1, op_2, op_3], skills: [line_px], repeats: 1}\n"
    )
    more = three.replace("count: 3}", "count: 5}").replace(
        "  novice: {profile: novice}\n", "  novice: {profile: novice}\n  zed: {draw: novice}\n"
    )
    a, b = load_plan(write_plan(tmp_path, three, "a.yaml")), load_plan(write_plan(tmp_path, more, "b.yaml"))
    assert [a.person(f"op_{i}") for i in (1, 2, 3)] == [
        b.person(f"op_{i}") for i in (1, 2, 3)
    ]  # adding people changes no one
    assert {s.recording_id: s.sha256 for s in expand(a)}.items() <= {
        s.recording_id: s.sha256 for s in expand(b)
    }.items()
    reseeded = load_plan(write_plan(tmp_path, three.replace("seed: 11", "seed: 12"), "c.yaml"))
    assert reseeded.person("op_1") != a.person("op_1")

    # the stated distributions: log-normal around the profile, cut at 2 s.d.
    crowd = [draw_person(novice, f"p{i}", 1) for i in range(400)]
    for key, tempo in (("speed_gain", TEMPO_SPREAD), ("size_bias", 0.0), ("tremor_rms_mm", 0.0)):
        spread = np.hypot(PERSON_SPREAD[key], tempo)  # a person's speeds: their own spread and their tempo's
        logs = np.log([getattr(p, key) / getattr(novice, key) for p in crowd])
        assert abs(np.median(logs)) < 0.25 * spread, key
        assert 0.85 * spread < np.std(logs) < 1.05 * spread, key  # a normal cut at 2 s.d. keeps most of its s.d.
        assert np.abs(logs).max() <= 2 * (PERSON_SPREAD[key] + tempo) + 1e-9, key


def _stops(motion, window_s: float = 0.1) -> list[bool]:
    """For each boundary: does the (noise-free) hand stop there?"""
    speed = path_speed(motion)
    moving = np.median(speed[int(motion.skills[0]["start_s"] * RATE) : int(motion.skills[-1]["end_s"] * RATE)])
    w = int(window_s * RATE)
    return [speed[int(b * RATE) - w : int(b * RATE) + w].min() < 0.02 * moving for b in motion.boundaries_s]


def test_pauses_fall_at_skill_boundaries_with_the_stated_probability():
    task = [("line_px", 0.2), ("updown_z", 0.16), ("circle_ccw", 0.144)]
    pausing = PROFILES["novice"].with_overrides(**STILL, pause_probability=0.3)
    stops, rests = [], []
    for seed in range(100):
        m = motion_of(task, pausing, seed)
        stops += _stops(m)
        speed = path_speed(m)
        for skill, stopped in zip(m.skills, _stops(m)):
            if stopped:  # the boundary lies inside the rest, which lasts about the pause drawn
                i = int(skill["end_s"] * RATE)
                still = speed < 0.02 * np.median(speed)
                assert still[i]
                lo, hi = i, i
                while still[lo - 1]:
                    lo -= 1
                while still[hi + 1]:
                    hi += 1
                rests.append(((hi - lo) / RATE, skill["pause_after_s"]))
    rate = np.mean(stops)
    assert abs(rate - 0.3) < 3 * np.sqrt(0.3 * 0.7 / len(stops)), rate  # 200 boundaries
    assert rests and all(0.3 <= rest <= drawn + 0.5 for rest, drawn in rests), rests
    flowing = PROFILES["novice"].with_overrides(**STILL, pause_probability=0.0)
    assert not any(stop for seed in range(20) for stop in _stops(motion_of(task, flowing, seed)))


def test_hesitations_stay_inside_skills():
    def near_stops(m) -> int:
        s = m.skills[0]
        a, b = int((s["start_s"] + 0.1 * span(s)) * RATE), int((s["end_s"] - 0.1 * span(s)) * RATE)
        speed = path_speed(m)[a:b]
        slow = np.concatenate([[0], (speed < 0.2 * np.median(speed)).astype(int), [0]])
        runs = np.flatnonzero(np.diff(slow) == -1) - np.flatnonzero(np.diff(slow) == 1)
        return int((runs >= 0.15 * RATE).sum())

    hesitant = PROFILES["novice"].with_overrides(**{**STILL, "hesitations_per_skill": 2.0})
    counts = [near_stops(motion_of([("circle_ccw", None)], hesitant, seed)) for seed in range(30)]
    assert abs(np.mean(counts) - 2.0) < 3 * np.sqrt(2.0 / 30), counts  # Poisson, mean 2 a skill
    steady = PROFILES["novice"].with_overrides(**STILL)
    assert sum(near_stops(motion_of([("circle_ccw", None)], steady, seed)) for seed in range(10)) == 0


def test_sizes_rotations_and_speeds_vary_per_skill_around_the_plan(thesis):
    novice = PROFILES["novice"]
    # single lines: the measured length is the drawn size, drawn around the planned one
    measured, recorded = [], []
    for seed in range(40):
        m = motion_of([("line_px", 0.2)], novice.with_overrides(wander_rms_mm=0, tremor_rms_mm=0), seed)
        measured.append(np.linalg.norm(m.target[-1] - m.target[0]))
        recorded.append(m.skills[0]["size_m"])
    assert np.allclose(measured, recorded, rtol=0.01)
    logs = np.log(np.array(measured) / 0.2)
    assert abs(logs.mean()) < 0.03 and 0.6 * novice.scale_jitter < logs.std() < 1.2 * novice.scale_jitter

    # in the default plan's tasks every skill has its own size, rotation and speed
    for s, m in thesis:
        if s.kind == "task":
            ratios = [k["size_m"] / k["planned_size_m"] for k in m.skills]
            assert [k["planned_size_m"] for k in m.skills] == [size for _, size in s.sequence]
            assert (
                len(set(ratios))
                == len(set(k["speed_factor"] for k in m.skills))
                == len({k["rotation_deg"][0] for k in m.skills})
                == 3
            )
    sizes = np.log([[k["size_m"] / k["planned_size_m"] for k in m.skills] for s, m in thesis if s.kind == "task"])
    assert sizes.std(axis=1).mean() > 0.03  # within one task
