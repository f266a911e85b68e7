"""A task program as one motion of the TCP, checked against the FR3 before anything moves.

The steps of a program (a ``task_programs`` table of one recording) are drawn one after
the other by their skills' movement primitives, each from where the previous one ended,
at the step's size and duration. Where the person flowed from one skill into the next,
the next skill starts while the previous one slows down and their displacements add up
(the superposition of submovements the simulated people use too), so the TCP does not
stop; each step's primitive is lengthened by half of each overlap, so the step's own
duration is kept between the middles of the overlaps, where segmentation cuts. Where the
person stopped, the next skill starts from rest.

The plan is then checked: TCP speed and acceleration within the FR3's documented Cartesian
limits, and inverse kinematics along the path (warm-started, gripper pointing down) within
reach and joint limits, with joint speeds within theirs. A program that fails raises one
ProgramError naming the step, its skill and the reason.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from skillbank.errors import PrimitiveError, ProgramError, UnreachableError
from skillbank.execution.primitives import RATE_HZ, SkillPrimitive
from skillbank.parameters import setting
from skillbank.robot import fr3

STEP_COLUMNS = ("step", "skill", "duration_s", "size_m", *(f"{e}_{c}" for e in ("start", "end") for c in "xyz"))


@dataclass(frozen=True)
class PlannerConfig:
    # a skill's primitive slows to rest over about a second at its end, as its templates did
    # (the simulated people's ramp_s is 1.1 s). Half of that keeps the TCP moving through the
    # boundary; a whole second rounds the corner between two skills far wider than the person
    # did (the distance to the demonstrated path doubles)
    blend_s: float = setting(
        0.5, "how long the next skill starts before the previous one ends where the person flowed", "s"
    )
    max_blend_fraction: float = setting(0.4, "a blend lasts at most this fraction of either step's duration")
    time_scale: float = setting(1.0, "every step's duration times this (below 1: faster than demonstrated)")
    ik_check_s: float = setting(
        0.02, "inverse kinematics every this many seconds along the path (and at every step's end)", "s"
    )
    rate_hz: float = setting(RATE_HZ, "samples of the plan per second", "Hz")

    def __post_init__(self):
        for name in ("time_scale", "ik_check_s", "rate_hz"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"{name} must be a finite number > 0, not {getattr(self, name)}")
        if not (self.blend_s >= 0 and 0 <= self.max_blend_fraction <= 0.5):
            raise ValueError("blend_s must be >= 0 and max_blend_fraction within 0..0.5")


@dataclass(frozen=True)
class PlannedStep:
    """One step as planned: its primitive runs from ``start_s`` to ``end_s`` on the plan's
    clock (overlaps included); the step owns the samples from ``owns_from_s`` on."""

    index: int
    skill: str
    start: np.ndarray
    end: np.ndarray
    size_m: float
    start_s: float
    end_s: float
    owns_from_s: float


@dataclass(frozen=True)
class ProgramPlan:
    """The TCP's planned motion at ``rate_hz``: times ``t`` (n,) s from 0, ``position``,
    ``velocity``, ``acceleration`` (n, 3) in m, m/s, m/s^2 (base frame), the step each
    sample belongs to (``step`` (n,)), and the joint angles (m, 7) rad that reach the path
    at ``check_t`` (m,) s."""

    steps: list[PlannedStep]
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    step: np.ndarray
    check_t: np.ndarray
    joints: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.t[-1])

    @property
    def peak_speed_m_s(self) -> float:
        return float(np.linalg.norm(self.velocity, axis=1).max())

    @property
    def peak_acceleration_m_s2(self) -> float:
        return float(np.linalg.norm(self.acceleration, axis=1).max())


def plan_program(
    program: pd.DataFrame,
    primitives: Mapping[str, SkillPrimitive],
    stops: Sequence[bool] | None = None,
    config: PlannerConfig = PlannerConfig(),
) -> ProgramPlan:
    """The checked plan of one task program (rows of ``task_programs`` of one recording).

    ``stops``: for each boundary between two steps, whether the person came to rest there;
    by default the program's ``stop_after`` column when it has one, else no stop (the
    person flowed). Raises ProgramError naming the step when the program is malformed,
    names a skill without a primitive, or cannot be executed within the FR3's limits.
    """
    rows = _steps(program, primitives)
    stops = _stops(rows, stops)
    steps = _schedule(rows, stops, config)
    _check_ends_in_reach(steps)
    t, position = _superpose(steps, primitives, config.rate_hz)
    half_sample = 0.5 / config.rate_hz
    step = np.searchsorted([s.owns_from_s - half_sample for s in steps], t, side="right") - 1
    # a fault where two steps overlap is the later one's: its motion is the one added
    blamed = np.searchsorted([s.start_s - half_sample for s in steps], t, side="right") - 1
    velocity = np.gradient(position, 1.0 / config.rate_hz, axis=0)
    acceleration = np.gradient(velocity, 1.0 / config.rate_hz, axis=0)
    _check_cartesian_limits(t, velocity, acceleration, blamed, steps)
    check_t, joints = _check_joints(t, position, blamed, steps, config)
    return ProgramPlan(steps, t, position, velocity, acceleration, step, check_t, joints)


def _steps(program: pd.DataFrame, primitives: Mapping[str, SkillPrimitive]) -> list[dict]:
    """The program's rows in step order, each checked: known skill, finite positions,
    positive size and duration."""
    missing = [c for c in STEP_COLUMNS if c not in program.columns]
    if missing:
        raise ProgramError(None, None, f"the program lacks the columns {', '.join(missing)}")
    if program.empty:
        raise ProgramError(None, None, "the program has no step")
    if program["step"].duplicated().any():
        raise ProgramError(None, None, "the program holds more than one recording's steps (a step number repeats)")
    rows = program.sort_values("step").to_dict("records")
    for i, row in enumerate(rows):
        skill = str(row["skill"])
        if skill not in primitives:
            known = ", ".join(sorted(primitives)) or "none"
            raise ProgramError(i, skill, f"no movement primitive for this skill (the library has: {known})")
        values = [row[c] for c in STEP_COLUMNS[2:]]
        if not all(isinstance(v, int | float) and np.isfinite(v) for v in values):
            raise ProgramError(i, skill, "a duration, size or position is missing or not a finite number")
        if not (row["duration_s"] > 0 and row["size_m"] > 0):
            raise ProgramError(i, skill, f"duration {row['duration_s']} s and size {row['size_m']} m must be > 0")
    return rows


def _stops(rows: list[dict], stops: Sequence[bool] | None) -> list[bool]:
    if stops is None:
        stops = [r.get("stop_after") in (True, 1) for r in rows[:-1]]  # a missing value (NaN) is no stop
    stops = [bool(s) for s in stops]
    if len(stops) != len(rows) - 1:
        raise ProgramError(None, None, f"{len(stops)} stops given for {len(rows) - 1} boundaries between steps")
    return stops


def _schedule(rows: list[dict], stops: list[bool], config: PlannerConfig) -> list[PlannedStep]:
    """Each step placed on the plan's clock: the first from the program's start, each next
    one from the previous step's end (its measured start is a sample off), to its own
    measured end; each primitive lengthened by half of each of its overlaps."""
    duration = [float(r["duration_s"]) * config.time_scale for r in rows]
    overlap = [
        0.0 if stop else min(config.blend_s, config.max_blend_fraction * min(a, b))
        for stop, a, b in zip(stops, duration[:-1], duration[1:])
    ]
    before, after = [0.0, *overlap], [*overlap, 0.0]
    position = np.array([rows[0][f"start_{c}"] for c in "xyz"], dtype=float)
    steps, start_s = [], 0.0
    for i, row in enumerate(rows):
        length = duration[i] + 0.5 * (before[i] + after[i])
        end = np.array([row[f"end_{c}"] for c in "xyz"], dtype=float)
        steps.append(
            PlannedStep(
                index=i,
                skill=str(row["skill"]),
                start=position,
                end=end,
                size_m=float(row["size_m"]),
                start_s=start_s,
                end_s=start_s + length,
                owns_from_s=start_s + 0.5 * before[i],
            )
        )
        position = end
        start_s += length - after[i]
    return steps


def _superpose(
    steps: list[PlannedStep], primitives: Mapping[str, SkillPrimitive], rate_hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """Times (n,) and positions (n, 3): the program's start plus every step's displacement
    so far (a step before it starts adds nothing, after it ends all of its own)."""
    n = int(round(steps[-1].end_s * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    position = np.repeat(steps[0].start[None, :], n, axis=0)
    for s in steps:
        try:
            path = primitives[s.skill].rollout(s.start, s.size_m, s.end_s - s.start_s, end=s.end, rate_hz=rate_hz)
        except PrimitiveError as error:
            raise ProgramError(s.index, s.skill, str(error)) from error
        first = int(round(s.start_s * rate_hz))
        last = min(first + len(path), n)
        position[first:last] += path[: last - first] - s.start
        position[last:] += s.end - s.start
    return t, position


def _check_ends_in_reach(steps: list[PlannedStep]) -> None:
    """ProgramError for the first step that ends (or, the first, starts) out of the FR3's
    reach, each point solved on its own, before the path is followed."""
    for s, where, point in [(steps[0], "start", steps[0].start)] + [(s, "end", s.end) for s in steps]:
        try:
            fr3.inverse_kinematics(point)
        except UnreachableError as error:
            raise ProgramError(s.index, s.skill, f"its {where}: {error}", limit="reach") from error


def _check_cartesian_limits(t, velocity, acceleration, blamed, steps: list[PlannedStep]) -> None:
    """ProgramError at the first sample whose TCP speed or acceleration exceeds the FR3's
    documented Cartesian limits."""
    first = []
    for name, values, limit, unit in [
        ("speed", velocity, fr3.TCP_SPEED_MAX, "m/s"),
        ("acceleration", acceleration, fr3.TCP_ACCELERATION_MAX, "m/s^2"),
    ]:
        norm = np.linalg.norm(values, axis=1)
        over = np.flatnonzero(norm > limit)
        if len(over):
            first.append((int(over[0]), name, norm, limit, unit))
    if first:
        k, name, norm, limit, unit = min(first, key=lambda f: f[0])
        s = steps[blamed[k]]
        peak = float(norm[blamed == s.index].max())
        raise ProgramError(
            s.index,
            s.skill,
            f"TCP {name} {norm[k]:.3g} {unit} at t = {t[k]:.3f} s (up to {peak:.3g} {unit} in this step) "
            f"exceeds the FR3's Cartesian {name} limit of {limit:g} {unit}: give the step more time",
            limit=f"tcp_{name}",
        )


def _check_joints(t, position, blamed, steps: list[PlannedStep], config: PlannerConfig):
    """(times (m,) s, joint angles (m, 7) rad) at every ``ik_check_s`` along the path and
    at each step's end, each solved from the previous one; ProgramError where a point is
    out of reach within the joint limits or a joint would move faster than its limit."""
    stride = max(1, int(round(config.ik_check_s * config.rate_hz)))
    ends = [min(int(round(s.end_s * config.rate_hz)), len(t) - 1) for s in steps]
    samples = np.unique(np.concatenate([np.arange(0, len(t), stride), ends, [len(t) - 1]]))
    joints = np.empty((len(samples), 7))
    q = fr3.Q_HOME
    for j, k in enumerate(samples):
        s = steps[blamed[k]]
        try:
            q = fr3.inverse_kinematics(position[k], q_start=q)
        except UnreachableError as error:
            raise ProgramError(s.index, s.skill, f"at t = {t[k]:.3f} s: {error}", limit="reach") from error
        joints[j] = q
        if j:
            speed = np.abs(q - joints[j - 1]) / (t[k] - t[samples[j - 1]])
            worst = int(np.argmax(speed / fr3.DQ_MAX))
            if speed[worst] > fr3.DQ_MAX[worst]:
                raise ProgramError(
                    s.index,
                    s.skill,
                    f"{fr3.JOINT_NAMES[worst]} would turn at {speed[worst]:.3g} rad/s near t = {t[k]:.3f} s, "
                    f"over its limit of {fr3.DQ_MAX[worst]:g} rad/s (a singularity or a change of posture on the path)",
                    limit="joint_speed",
                )
    return t[samples], joints
