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
from skillbank.sim.demonstrator import hand_motion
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


def test_durations_are_like_the_thesis():
    specs = expand(load_plan(BUNDLED_PLANS / "thesis.yaml"))
    single = [s for s in specs if s.kind == "skill"][::7]
    tasks = [s for s in specs if s.kind == "task"][::5]
    d_single = [hand_motion(list(s.sequence), np.array(s.centre), s.profile, np.random.default_rng(s.seed)).duration_s for s in single]
    d_task = [hand_motion(list(s.sequence), np.array(s.centre), s.profile, np.random.default_rng(s.seed)).duration_s for s in tasks]
    assert 7.5 <= np.median(d_single) <= 9.5  # about 8-9 s with a rest at both ends
    assert 17.0 <= np.median(d_task) <= 23.0  # about 20 s


def test_recording_seeds_do_not_depend_on_the_order_of_the_plan(tmp_path):
    a = {s.recording_id: s.seed.entropy for s in expand(load_plan(write_plan(tmp_path)))}
    reordered = SMALL_PLAN.replace(
        "  - {demonstrators: [novice], skills: [circle_ccw], repeats: 1}\n", ""
    ) + "  - {demonstrators: [novice], skills: [circle_ccw], repeats: 1}\n"
    b = {s.recording_id: s.seed.entropy for s in expand(load_plan(write_plan(tmp_path, reordered, "b.yaml")))}
    assert a.keys() == b.keys()
    assert all(np.array_equal(np.random.SeedSequence(a[k]).generate_state(4), np.random.SeedSequence(b[k]).generate_state(4)) for k in a)


BAD_PLANS = {
    "unknown skill": (SMALL_PLAN.replace("skills: [line_py,", "skills: [line_pz,"), r"recordings\[0\]\.skills\[0\]", "unknown skill 'line_pz'"),
    "unknown skill in a task": (SMALL_PLAN.replace("flow: [line_px,", "flow: [spiral,"), r"tasks\.flow\[0\]", "unknown skill 'spiral'"),
    "out of reach": (SMALL_PLAN.replace("repeats: 1, role: library}", "repeats: 1, role: library, size_scale: 4}"), r"recordings\[0\]", "out of the FR3's reach"),
    "missing seed": (SMALL_PLAN.replace("seed: 11\n", ""), r"seed", "Field required"),
    "negative repeats": (SMALL_PLAN.replace("skills: [circle_ccw], repeats: 1", "skills: [circle_ccw], repeats: -1"), r"recordings\[1\]\.repeats", "greater than or equal to 1"),
    "malformed YAML": (SMALL_PLAN.replace("tasks:\n", "tasks: [\n"), "yaml", "malformed YAML"),
    "unknown demonstrator": (SMALL_PLAN.replace("demonstrators: [novice], skills", "demonstrators: [nobody], skills"), r"recordings\[1\]\.demonstrators\[0\]", "unknown demonstrator 'nobody'"),
    "unknown field": (SMALL_PLAN + "speed: fast\n", "speed", "Extra inputs are not permitted"),
    "unknown profile parameter": (SMALL_PLAN.replace("{profile: novice}", "{profile: novice, jitter: 2}"), "demonstrators.novice", "jitter"),
    "range given as a number": (SMALL_PLAN.replace("{profile: novice}", "{profile: novice, rest_s: 1.0}"), "demonstrators.novice", "rest_s: 1.0 is not a range"),
    "negative duration": (SMALL_PLAN.replace("{profile: novice}", "{profile: novice, motion_duration_s: -1}"), "demonstrators.novice", "motion_duration_s must be a finite number >= 0"),
    "negative size": (SMALL_PLAN + "sizes_m: {line_py: -0.2}\n", r"sizes_m\.line_py", "greater than 0"),
    "name too long": (SMALL_PLAN.replace("name: small", "name: " + "s" * 25), "name", "at most 24"),
    "id too long": (SMALL_PLAN.replace("name: small", "name: " + "s" * 24).replace("flow", "f" * 24).replace("  novice:", "  " + "n" * 20 + ":").replace("[novice]", "[" + "n" * 20 + "]"), "recordings", "longer than 64"),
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
    proc = subprocess.run([sys.executable, "-m", "pipelines.cli", "simulate", "--plan", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert str(path) in proc.stderr and "recordings[0]" in proc.stderr and "reach" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not home.raw.exists()


def test_the_walkthrough_plan_brings_a_motion_the_library_lacks():
    specs = expand(load_plan(BUNDLED_PLANS / "new_motion.yaml"))
    assert [tuple(s for s, _ in spec.sequence) for spec in specs] == [("line_px", "figure_eight"), ("figure_eight",),
                                                                      ("figure_eight",)]
    thesis = {s.recording_id for s in expand(load_plan(BUNDLED_PLANS / "thesis.yaml"))}
    assert not thesis & {s.recording_id for s in specs}  # both simulate into one home
