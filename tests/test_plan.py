"""Session plans: the default plan reproduces the thesis data set; bad plans fail clearly."""

import re
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest
from conftest import SMALL_PLAN, write_plan

from skillbank.errors import PlanError
from skillbank.home import BUNDLED_PLANS
from skillbank.sim.demonstrator import PROFILES, hand_motion
from skillbank.sim.plan import expand, load_plan


def test_default_plan_is_the_thesis_data_set():
    specs = expand(load_plan(BUNDLED_PLANS / "thesis.yaml"))
    kinds = Counter((s.role, s.kind, s.profile.name == "expert") for s in specs)
    assert kinds[("library", "skill", True)] == 22  # 11 skills x 2 by the expert
    assert kinds[("demo", "skill", False)] == 44  # 11 skills x 2 x 2 non-experts
    assert kinds[("demo", "task", False)] == 30  # 2 tasks x 5 x 3 people
    tasks = Counter(tuple(s for s, _ in spec.sequence) for spec in specs if spec.kind == "task")
    assert tasks == {("line_px", "updown_z", "circle_ccw"): 15, ("s_shape", "updown_z", "z_mirrored"): 15}
    assert len({s.recording_id for s in specs}) == len(specs)
    assert len({s.start_ns for s in specs}) == len(specs)


def test_recordings_last_like_the_thesis_with_rest_at_both_ends():
    specs = expand(load_plan(BUNDLED_PLANS / "thesis.yaml"))
    library = [s for s in specs if s.role == "library"]
    tasks = [s for s in specs if s.kind == "task"][::3]
    motions = {
        id(s): hand_motion(list(s.sequence), np.array(s.centre), s.profile, np.random.default_rng(s.seed), rate_hz=100)
        for s in library + tasks
    }
    for s in library:  # the thesis' library skills last 2-8.5 s once their rests are trimmed
        m = motions[id(s)]
        assert 2.0 <= m.skills[0]["end_s"] - m.skills[0]["start_s"] <= 10.0, s.recording_id
        assert 0.5 <= m.skills[0]["start_s"] <= 2.0 and 0.5 <= m.duration_s - m.skills[-1]["end_s"] <= 2.0, (
            s.recording_id
        )
    # the thesis' first task demonstration: 21.6 s
    assert (
        18.0
        <= np.median([motions[id(s)].skills[-1]["end_s"] - motions[id(s)].skills[0]["start_s"] for s in tasks])
        <= 28.0
    )


def test_recording_seeds_do_not_depend_on_the_order_of_the_plan(tmp_path):
    a = {s.recording_id: s.seed.entropy for s in expand(load_plan(write_plan(tmp_path)))}
    reordered = (
        SMALL_PLAN.replace("  - {demonstrators: [novice], skills: [circle_ccw], repeats: 1}\n", "")
        + "  - {demonstrators: [novice], skills: [circle_ccw], repeats: 1}\n"
    )
    b = {s.recording_id: s.seed.entropy for s in expand(load_plan(write_plan(tmp_path, reordered, "b.yaml")))}
    assert a.keys() == b.keys()
    assert all(
        np.array_equal(np.random.SeedSequence(a[k]).generate_state(4), np.random.SeedSequence(b[k]).generate_state(4))
        for k in a
    )


BAD_PLANS = {
    "unknown skill": (
        SMALL_PLAN.replace("skills: [line_py,", "skills: [line_pz,"),
        r"recordings\[0\]\.skills\[0\]",
        "unknown skill 'line_pz'",
    ),
    "unknown skill in a task": (
        SMALL_PLAN.replace("flow: [line_px,", "flow: [spiral,"),
        r"tasks\.flow\[0\]",
        "unknown skill 'spiral'",
    ),
    "out of reach": (
        SMALL_PLAN.replace("repeats: 1, role: library}", "repeats: 1, role: library, size_scale: 4}"),
        r"recordings\[0\]",
        "out of the FR3's reach",
    ),
    "missing seed": (SMALL_PLAN.replace("seed: 11\n", ""), r"seed", "Field required"),
    "negative repeats": (
        SMALL_PLAN.replace("skills: [circle_ccw], repeats: 1", "skills: [circle_ccw], repeats: -1"),
        r"recordings\[1\]\.repeats",
        "greater than or equal to 1",
    ),
    "malformed YAML": (SMALL_PLAN.replace("tasks:\n", "tasks: [\n"), "yaml", "malformed YAML"),
    "unknown demonstrator": (
        SMALL_PLAN.replace("demonstrators: [novice], skills", "demonstrators: [nobody], skills"),
        r"recordings\[1\]\.demonstrators\[0\]",
        "unknown demonstrator 'nobody'",
    ),
    "unknown field": (SMALL_PLAN + "speed: fast\n", "speed", "Extra inputs are not permitted"),
    "unknown profile parameter": (
        SMALL_PLAN.replace("{profile: novice}", "{profile: novice, jitter: 2}"),
        "demonstrators.novice",
        "jitter",
    ),
    "range given as a number": (
        SMALL_PLAN.replace("{profile: novice}", "{profile: novice, rest_s: 1.0}"),
        "demonstrators.novice",
        "rest_s: 1.0 is not a range",
    ),
    "negative speed": (
        SMALL_PLAN.replace("{profile: novice}", "{profile: novice, top_speed_m_s: -1}"),
        "demonstrators.novice",
        "top_speed_m_s must be a finite number >= 0",
    ),
    "zero speed": (
        SMALL_PLAN.replace("{profile: novice}", "{profile: novice, speed_gain: 0}"),
        "demonstrators.novice",
        "must be > 0",
    ),
    "pause more likely than certain": (
        SMALL_PLAN.replace("{profile: novice}", "{profile: novice, pause_probability: 2}"),
        "demonstrators.novice",
        "pause_probability must be at most 1",
    ),
    "profile and draw": (
        SMALL_PLAN.replace("{profile: novice}", "{profile: novice, draw: novice}"),
        "demonstrators.novice",
        "give either profile",
    ),
    "unknown population profile": (
        SMALL_PLAN + "population:\n  op: {draw: clumsy, count: 2}\n",
        r"population\.op\.draw",
        "unknown profile 'clumsy'",
    ),
    "population names a person twice": (
        SMALL_PLAN.replace("  novice: {profile: novice}\n", "  novice: {profile: novice}\n  op_2: {profile: novice}\n")
        + "population:\n  op: {draw: novice, count: 2}\n",
        r"population\.op",
        "'op_2' is named twice",
    ),
    "population parameter unknown": (
        SMALL_PLAN + "population:\n  op: {draw: novice, count: 2, jitter: 3}\n",
        r"population\.op",
        "jitter",
    ),
    "nobody": (
        SMALL_PLAN.replace("demonstrators:\n  expert: {profile: expert}\n  novice: {profile: novice}\n", ""),
        "plan",
        "nobody would demonstrate",
    ),
    "zero speed scale": (
        SMALL_PLAN.replace("size_scale: 0.7}", "size_scale: 0.7, speed_scale: 0}"),
        r"recordings\[2\]\.speed_scale",
        "greater than 0",
    ),
    "negative size": (SMALL_PLAN + "sizes_m: {line_py: -0.2}\n", r"sizes_m\.line_py", "greater than 0"),
    "name too long": (SMALL_PLAN.replace("name: small", "name: " + "s" * 25), "name", "at most 24"),
    "id too long": (
        SMALL_PLAN.replace("name: small", "name: " + "s" * 24)
        .replace("flow", "f" * 24)
        .replace("  novice:", "  " + "n" * 20 + ":")
        .replace("[novice]", "[" + "n" * 20 + "]"),
        "recordings",
        "longer than 64",
    ),
}


@pytest.mark.parametrize("case", list(BAD_PLANS))
def test_bad_plan_gets_one_clear_error_naming_plan_and_field(tmp_path, case):
    text, field, problem = BAD_PLANS[case]
    path = write_plan(tmp_path, text)
    with pytest.raises(PlanError) as err:
        load_plan(path)
    assert err.value.plan == str(path)
    assert re.fullmatch(field, err.value.field), err.value.field
    assert problem in err.value.problem
    assert str(path) in str(err.value)


def test_simulate_writes_nothing_for_a_bad_plan(home, tmp_path):
    text, _, _ = BAD_PLANS["out of reach"]
    path = write_plan(tmp_path, text, "bad.yaml")
    proc = subprocess.run(
        [sys.executable, "-m", "pipelines.app.cli", "simulate", "--plan", str(path)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert str(path) in proc.stderr and "recordings[0]" in proc.stderr and "reach" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not home.raw.exists()


def test_the_walkthrough_plan_brings_a_motion_the_library_lacks():
    specs = expand(load_plan(BUNDLED_PLANS / "new_motion.yaml"))
    assert [tuple(s for s, _ in spec.sequence) for spec in specs] == [
        ("line_px", "figure_eight"),
        ("figure_eight",),
        ("figure_eight",),
    ]
    thesis = {s.recording_id for s in expand(load_plan(BUNDLED_PLANS / "thesis.yaml"))}
    assert not thesis & {s.recording_id for s in specs}  # both simulate into one home

    # operator_1 of the walkthrough is the thesis session's operator_1, drawn with its seed
    assert specs[0].profile == next(
        s.profile for s in expand(load_plan(BUNDLED_PLANS / "thesis.yaml")) if s.demonstrator == "operator_1"
    )


PEOPLE_PLAN = (
    SMALL_PLAN.replace(
        "  novice: {profile: novice}\n",
        """\
  novice: {profile: novice}
  solo: {draw: novice, wander_rms_mm: 5}
population:
  op: {draw: novice, count: 3, first: 4, tremor_rms_mm: 2.0}
""",
    )
    + "  - {demonstrators: [op_4, op_5, op_6, solo], skills: [line_px], repeats: 1, speed_scale: 1.5}\n"
)


def test_people_are_drawn_from_a_profile_and_the_plan_overrides_win(tmp_path):
    plan = load_plan(write_plan(tmp_path, PEOPLE_PLAN))
    assert list(plan.people()) == ["expert", "novice", "solo", "op_4", "op_5", "op_6"]
    typical = PROFILES["novice"]
    assert plan.person("novice") == typical.with_overrides(name="novice")  # profile: the typical person
    drawn = [plan.person(n) for n in ("solo", "op_4", "op_5", "op_6")]
    assert len({(p.speed_gain, p.ramp_s, p.size_bias) for p in drawn}) == 4  # everyone their own
    assert all(p.speed_gain != typical.speed_gain and p.size_bias != typical.size_bias for p in drawn)
    assert [p.tremor_rms_mm for p in drawn[1:]] == [2.0, 2.0, 2.0] and drawn[0].wander_rms_mm == 5.0


def test_speed_scale_makes_a_group_faster_and_size_scale_centres_its_sizes(tmp_path):
    plan = load_plan(write_plan(tmp_path, PEOPLE_PLAN))
    spec = next(s for s in expand(plan) if s.demonstrator == "op_4")
    person = plan.person("op_4")
    assert spec.profile.speed_gain == pytest.approx(1.5 * person.speed_gain)
    assert spec.profile.top_speed_m_s == pytest.approx(1.5 * person.top_speed_m_s)
    fast = hand_motion(
        list(spec.sequence), np.array(spec.centre), spec.profile, np.random.default_rng(1), rate_hz=100
    ).skills[0]
    usual = hand_motion(
        list(spec.sequence), np.array(spec.centre), person, np.random.default_rng(1), rate_hz=100
    ).skills[0]
    assert fast["end_s"] - fast["start_s"] < 0.8 * (usual["end_s"] - usual["start_s"])
    task = next(s for s in expand(plan) if s.kind == "task")
    assert [size for _, size in task.sequence] == pytest.approx([0.7 * 0.25, 0.7 * 0.20, 0.7 * 0.18])


def test_the_heldout_plan_is_the_thesis_data_set_by_other_people_at_other_sizes_and_speeds():
    thesis, heldout = (load_plan(BUNDLED_PLANS / f"{name}.yaml") for name in ("thesis", "heldout"))
    a, b = expand(thesis), expand(heldout)
    assert heldout.seed != thesis.seed and heldout.tasks == thesis.tasks
    assert Counter((s.role, s.kind, s.label) for s in a) == Counter((s.role, s.kind, s.label) for s in b)
    assert not set(thesis.people()) & set(heldout.people())  # other people
    assert not {s.recording_id for s in a} & {s.recording_id for s in b}
    assert [g.size_scale for g in thesis.recordings] != [g.size_scale for g in heldout.recordings]
    assert [g.speed_scale for g in thesis.recordings] != [g.speed_scale for g in heldout.recordings]
    # drawn from the same population: the same profiles behind the people
    kinds = [{p.draw or p.profile for p in plan.people().values()} for plan in (thesis, heldout)]
    assert kinds[0] == kinds[1] == {"expert", "novice"}
