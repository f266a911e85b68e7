"""Movement primitives of the library's skills and the program planner (issue 19): a DMP
reproduces its templates and hits start and end exactly, scales, and a program is
chained and checked against the FR3 before anything moves. Templates are simulated hand
motion (no physics), preprocessed and put in a library as the pipeline does."""

from __future__ import annotations

import zlib

import numpy as np
import pandas as pd
import pytest

from skillbank.errors import PrimitiveError, ProgramError
from skillbank.execution.controller import ControllerConfig
from skillbank.execution.planner import PlannerConfig, plan_program
from skillbank.execution.primitives import (
    ALPHA_Z,
    BETA_Z,
    PrimitiveConfig,
    fit_primitive,
    library_primitives,
    minimum_jerk,
    path_size,
    transformation_response,
)
from skillbank.home import REPO_ROOT
from skillbank.learning.library import LibraryConfig, build_library
from skillbank.learning.preprocess import preprocess
from skillbank.parameters import parameter_table
from skillbank.review.programs import task_program
from skillbank.robot import fr3
from skillbank.sim.demonstrator import PROFILES, hand_motion
from skillbank.sim.skills import distance_to_path, nominal_path, point_along

CENTRE = np.array([0.52, 0.0, 0.25])  # the default plan's workspace centre
SKILLS = ("line_px", "updown_z", "circle_ccw")


def _demonstration(sequence, seed: int):
    rng = np.random.default_rng([seed, zlib.crc32(repr(sequence).encode())])
    motion = hand_motion(sequence, CENTRE, PROFILES["expert"], rng)
    t, xyz = preprocess(np.arange(len(motion.target)) / motion.rate_hz, motion.target)
    return motion, pd.DataFrame({"t": t, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]})


def _library(alignment: str = "centre") -> pd.DataFrame:
    templates, tables = [], {}
    for skill in SKILLS:
        for take in range(2):
            recording = f"{skill}-{take}"
            tables[recording] = _demonstration([(skill, None)], take)[1]
            templates.append({"recording_id": recording, "label": skill, "source": "test", "sha256": recording})
    return build_library(templates, tables, LibraryConfig(alignment=alignment))


@pytest.fixture(scope="module")
def library() -> pd.DataFrame:
    return _library()


@pytest.fixture(scope="module")
def primitives(library):
    return library_primitives(library)


def _path(row) -> np.ndarray:
    return np.column_stack([row.x, row.y, row.z])


def _normalised_rms(path: np.ndarray, reference: np.ndarray) -> float:
    """RMS distance between two paths over the same span (resampled to the reference's
    samples), over the reference's size."""
    u, v = np.linspace(0.0, 1.0, len(reference)), np.linspace(0.0, 1.0, len(path))
    resampled = np.column_stack([np.interp(u, v, path[:, i]) for i in range(3)])
    return float(np.sqrt(np.mean(np.sum((resampled - reference) ** 2, axis=1))) / path_size(reference))


def test_the_transformation_system_is_integrated_exactly():
    # forcing that makes the system follow a minimum-jerk movement exactly (analytic)
    duration, start, goal = 3.0, np.array([0.3, 0.0, 0.4]), np.array([0.5, 0.1, 0.3])
    t = np.arange(3001) / 1000.0
    u = t / duration
    y = start + (goal - start) * minimum_jerk(u)[:, None]
    v = (goal - start) * ((30 * u**2 - 60 * u**3 + 30 * u**4) / duration)[:, None]
    a = (goal - start) * ((60 * u - 180 * u**2 + 120 * u**3) / duration**2)[:, None]
    forcing = duration**2 * a - ALPHA_Z * (BETA_Z * (goal - y) - duration * v)
    assert np.abs(transformation_response(forcing, start, goal, duration, 1e-3) - y).max() < 1e-7
    # no forcing: the critically damped spring, (1 + w t) exp(-w t) with w = alpha_z / (2 tau)
    w = ALPHA_Z / (2 * duration)
    free = goal + (start - goal) * ((1 + w * t) * np.exp(-w * t))[:, None]
    assert np.abs(transformation_response(np.zeros_like(y), start, goal, duration, 1e-3) - free).max() < 1e-12


def test_a_primitive_reproduces_a_clean_shape():
    u = np.linspace(0.0, 1.0, 800)
    for skill in ("circle_ccw", "updown_z"):
        shape = point_along(nominal_path(skill, 0.2), minimum_jerk(u))
        primitive = fit_primitive(skill, [shape], [6.0])
        drawn = primitive.rollout(shape[0], path_size(shape), 6.0, end=shape[-1], exact_end=False)
        # the corners of up-down are stops the basis rounds a little
        assert _normalised_rms(drawn, shape) < (0.0005 if skill == "circle_ccw" else 0.005), skill


def test_a_primitive_reproduces_each_template_and_hits_start_and_end(library):
    for row in library.itertuples():
        template = _path(row)
        primitive = fit_primitive(row.skill, [template], [row.duration_s])
        raw = primitive.rollout(template[0], path_size(template), row.duration_s, end=template[-1], exact_end=False)
        drawn = primitive.rollout(template[0], path_size(template), row.duration_s, end=template[-1])
        assert len(drawn) == int(round(row.duration_s * 1000)) + 1  # 1 kHz
        # what is left is the hand's tremor, which the primitive does not learn
        assert _normalised_rms(drawn, template) < 0.01, row.template_id
        assert np.linalg.norm(raw[-1] - template[-1]) < 1e-3 * path_size(template)  # the DMP itself gets there
        np.testing.assert_allclose(drawn[0], template[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(drawn[-1], template[-1], rtol=0, atol=1e-12)
        speed = np.linalg.norm(np.diff(drawn, axis=0), axis=1) * 1000
        assert speed[0] < 1e-3 * speed.max() and speed[-1] < 1e-3 * speed.max()  # from rest, to rest


def test_a_primitive_scales_with_size_and_duration(primitives):
    circle, start = primitives["circle_ccw"], np.array([0.4, 0.1, 0.3])
    small, big = circle.rollout(start, 0.1, 8.0), circle.rollout(start, 0.3, 8.0)
    np.testing.assert_allclose(big - start, 3.0 * (small - start), atol=1e-12)
    assert path_size(big) == pytest.approx(0.3, rel=0.03)
    slow = circle.rollout(start, 0.1, 16.0)
    np.testing.assert_allclose(slow[::2], small, atol=1e-6)  # the same path at half the speed


def test_templates_are_averaged_and_the_average_stays_near_each(library, primitives):
    for skill, primitive in primitives.items():
        assert primitive.n_templates == 2
        for row in library[library["skill"] == skill].itertuples():
            template = _path(row)
            drawn = primitive.rollout(template[0], path_size(template), row.duration_s, end=template[-1])
            assert _normalised_rms(drawn, template) < 0.05, row.template_id


def test_a_library_without_directions_has_no_primitives(library):
    with pytest.raises(PrimitiveError, match="svd"):
        library_primitives(library.assign(alignment="svd"))


@pytest.fixture(scope="module")
def demonstrated_program():
    """The task program of a simulated [line_px, updown_z] demonstration, cut where the
    simulation says the skills meet, and the demonstration's path."""
    motion, table = _demonstration([("line_px", None), ("updown_z", None)], 3)
    boundary = motion.skills[1]["start_s"]
    segments = pd.DataFrame(
        {
            "recording_id": "task",
            "segment": [0, 1],
            "skill": ["line_px", "updown_z"],
            "template": False,
            "start_s": [table["t"].iloc[0], boundary],
            "end_s": [boundary, table["t"].iloc[-1]],
            "reviewer": "test",
            "decision_sha256": "0" * 64,
        }
    )
    xyz = table[["x", "y", "z"]].to_numpy()
    return task_program(segments, table["t"].to_numpy(), xyz), xyz


def test_a_two_skill_program_plans_and_passes_the_checks(demonstrated_program, primitives):
    program, demonstrated = demonstrated_program
    plan = plan_program(program, primitives)
    start, end = program.iloc[0], program.iloc[-1]
    np.testing.assert_allclose(plan.position[0], start[["start_x", "start_y", "start_z"]].to_numpy(float), atol=1e-12)
    np.testing.assert_allclose(plan.position[-1], end[["end_x", "end_y", "end_z"]].to_numpy(float), atol=1e-12)
    assert plan.duration_s == pytest.approx(program["duration_s"].sum(), abs=2e-3)
    assert set(plan.step) == {0, 1} and np.all(np.diff(plan.step) >= 0)
    assert plan.peak_speed_m_s < fr3.TCP_SPEED_MAX and plan.peak_acceleration_m_s2 < fr3.TCP_ACCELERATION_MAX
    # a hand's motion: the primitives have not learnt the 8-12 Hz tremor of their templates,
    # which alone would accelerate by about 1 m/s^2
    assert plan.peak_acceleration_m_s2 < 0.8
    assert fr3.within_limits(plan.joints).all() and len(plan.joints) >= plan.duration_s / 0.02
    reached = np.array([fr3.forward_kinematics(q)[:3, 3] for q in plan.joints[::25]])
    at = np.searchsorted(plan.t, plan.check_t[::25] - 1e-9)
    assert np.abs(reached - plan.position[at]).max() < 1e-3  # the joints reach the path
    # the person flowed from the line into the up-down: the TCP does not stop between them
    speed = np.linalg.norm(plan.velocity, axis=1)
    boundary = plan.steps[1].owns_from_s
    assert speed[np.abs(plan.t - boundary) < 0.05].min() > 0.05 * speed.max()
    # the plan draws the demonstrated path (the corner between the skills rounded a little more)
    distance = distance_to_path(plan.position, demonstrated)
    assert distance.mean() < 0.006 and distance.max() < 0.015


def test_a_stop_between_two_skills_comes_to_rest(demonstrated_program, primitives):
    program, _ = demonstrated_program
    plan = plan_program(program, primitives, stops=[True])
    k = int(round(plan.steps[1].start_s * 1000))
    assert np.linalg.norm(plan.velocity[k]) < 1e-3 * np.linalg.norm(plan.velocity, axis=1).max()


def test_a_program_ending_out_of_reach_is_refused_naming_the_step(demonstrated_program, primitives):
    program, _ = demonstrated_program
    far = program.copy()
    far.loc[far["step"] == 1, "end_x"] += 2.0
    with pytest.raises(ProgramError, match=r"step 1 \(updown_z\).*out of the FR3's reach") as error:
        plan_program(far, primitives)
    assert (error.value.step, error.value.skill, error.value.limit) == (1, "updown_z", "reach")


def test_a_path_leaving_reach_between_its_ends_is_refused(primitives):
    # a circle 1.6 m across starts and ends at a reachable point; half of it is not
    program = pd.DataFrame(
        [
            {"step": 0, "skill": "circle_ccw", "duration_s": 12.0, "size_m": 1.6 * np.sqrt(2)}
            | {f"{e}_{c}": v for e in ("start", "end") for c, v in zip("xyz", (0.3, 0.0, 0.3))}
        ]
    )
    with pytest.raises(ProgramError, match=r"step 0 \(circle_ccw\)") as error:
        plan_program(program, primitives)
    assert error.value.limit in ("reach", "joint_speed")


def test_a_program_too_fast_for_the_robot_is_refused_naming_the_limit(demonstrated_program, primitives):
    program, _ = demonstrated_program
    with pytest.raises(ProgramError, match=r"step 0 \(line_px\).*limit of 9 m/s\^2") as error:
        plan_program(program, primitives, config=PlannerConfig(time_scale=0.05))
    assert error.value.limit == "tcp_acceleration"


def test_a_malformed_program_is_one_clear_error(demonstrated_program, primitives):
    program, _ = demonstrated_program
    with pytest.raises(ProgramError, match=r"step 1 \(figure_eight\): no movement primitive"):
        plan_program(program.assign(skill=["line_px", "figure_eight"]), primitives)
    with pytest.raises(ProgramError, match="^program: the program lacks the columns size_m"):
        plan_program(program.drop(columns="size_m"), primitives)
    with pytest.raises(ProgramError, match=r"step 0 \(line_px\): duration -1"):
        plan_program(program.assign(duration_s=[-1.0, 5.0]), primitives)


def test_the_docs_give_the_settings_as_the_code_defines_them():
    page = (REPO_ROOT / "docs" / "execution.md").read_text()
    for config in (PrimitiveConfig, PlannerConfig, ControllerConfig):
        assert parameter_table(config) in page, config.__name__
