"""Session plans: who demonstrates which skill or task how often, with one seed.

A plan is YAML (see ``datasets/plans/thesis.yaml``). ``load_plan`` validates all of it
before anything is simulated, including that every demonstration stays within the FR3's
reach, and raises one PlanError naming the plan file and the field. ``expand`` turns a
valid plan into one RecordingSpec per recording; its seed and start time derive from the
plan's seed and start and the recording's id, so adding a recording changes no other file.
"""

from __future__ import annotations

import hashlib
import json
import re
import zlib
from dataclasses import asdict, dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, ValidationError, field_validator, model_validator

from skillbank.errors import PlanError, UnreachableError
from skillbank.names import KEY_PATTERN
from skillbank.robot import fr3
from skillbank.sim.demonstrator import PROFILES, DemonstratorProfile, draw_person, reach_points
from skillbank.sim.skills import KNOWN_SKILLS, SKILLS

NAME = re.compile(r"^[a-z0-9][a-z0-9_]{0,23}$")
SESSION_SPAN_S = 8 * 3600  # recordings start somewhere in an 8-hour day of the session clock


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Demonstrator(_Strict):
    """One person: a profile's typical person (``profile``) or one drawn from the
    profile's population (``draw``); any other field overrides a profile parameter."""

    model_config = ConfigDict(extra="allow")  # the rest are profile overrides
    profile: str | None = None
    draw: str | None = None

    @field_validator("profile", "draw")
    @classmethod
    def _known(cls, v):
        if v is not None and v not in PROFILES:
            raise ValueError(f"unknown profile {v!r}; known: {', '.join(PROFILES)}")
        return v

    @model_validator(mode="after")
    def _one_kind(self):
        if (self.profile is None) == (self.draw is None):
            raise ValueError("give either profile (its typical person) or draw (a person drawn from its population)")
        return self

    def resolve(self, name: str, seed: int) -> DemonstratorProfile:
        """The person's parameters; a drawn person's come from ``seed`` and ``name`` only."""
        overrides = dict(self.model_extra or {})
        if "name" in overrides:
            raise ValueError("'name' is the demonstrator's key, not a profile parameter")
        if self.profile is not None:
            person = replace(PROFILES[self.profile], name=name)
        else:
            assert self.draw is not None  # _one_kind: a profile or a draw
            person = draw_person(PROFILES[self.draw], name, seed)
        try:
            return person.with_overrides(**overrides)  # the plan's overrides win over the draw
        except KeyError as exc:
            raise ValueError(f"unknown profile parameter(s): {exc.args[0]}") from None


class People(_Strict):
    """``count`` people drawn from one profile, named ``<prefix>_<first>`` onwards; any
    other field overrides a profile parameter for all of them."""

    model_config = ConfigDict(extra="allow")
    draw: str
    count: int = Field(ge=1, le=100)
    first: int = Field(default=1, ge=0)

    @field_validator("draw")
    @classmethod
    def _known(cls, v):
        if v not in PROFILES:
            raise ValueError(f"unknown profile {v!r}; known: {', '.join(PROFILES)}")
        return v

    @model_validator(mode="after")
    def _drawn(self):
        if "profile" in (self.model_extra or {}):
            raise ValueError("a population is drawn: give draw, not profile")
        return self


class RecordingGroup(_Strict):
    demonstrators: list[str] = Field(min_length=1)
    skills: list[str] | Literal["all"] | None = None
    tasks: list[str] | None = None
    repeats: int = Field(ge=1, le=1000)
    role: Literal["library", "demo"] = "demo"
    size_scale: float = Field(default=1.0, gt=0)  # centre of each skill's drawn size, times the plan's size
    speed_scale: float = Field(default=1.0, gt=0)  # times every person's speeds (speed_gain, top_speed_m_s)

    @model_validator(mode="after")
    def _one_kind(self):
        if (self.skills is None) == (self.tasks is None):
            raise ValueError("give either skills or tasks")
        return self


class Plan(_Strict):
    name: str
    description: str = ""
    seed: int = Field(ge=0)
    # dev: every parameter may be chosen on it; heldout: only ever tested on (its recordings
    # never become templates), so the figures on it are earned (DESIGN.md, "How results are earned")
    split: Literal["dev", "heldout"] = "dev"
    people_seed: int | None = Field(default=None, ge=0)  # seed of the drawn people (default: seed)
    start_time: datetime = datetime(2026, 1, 5, 9, 0, tzinfo=UTC)
    workspace_centre_m: tuple[float, float, float] = (0.52, 0.0, 0.25)
    sizes_m: dict[str, PositiveFloat] = {}
    demonstrators: dict[str, Demonstrator] = {}
    population: dict[str, People] = {}  # name prefix -> people drawn from one profile
    tasks: dict[str, list[str]] = {}
    recordings: list[RecordingGroup] = Field(min_length=1)

    @field_validator("name")
    @classmethod
    def _name(cls, v):
        if not NAME.match(v):
            raise ValueError("must be lower-case letters, digits and _, at most 24 characters")
        return v

    @field_validator("start_time")
    @classmethod
    def _utc(cls, v: datetime):
        return v if v.tzinfo else v.replace(tzinfo=UTC)  # a session clock without a zone is UTC

    @model_validator(mode="after")
    def _someone(self):
        if not self.demonstrators and not self.population:
            raise ValueError("give demonstrators or a population: nobody would demonstrate")
        return self

    def people(self) -> dict[str, Demonstrator]:
        """Every demonstrator by name: those named under ``demonstrators``, then those of
        ``population``; ValueError(prefix, problem) if a name comes twice."""
        people = dict(self.demonstrators)
        for prefix, group in self.population.items():
            for n in range(group.first, group.first + group.count):
                name = f"{prefix}_{n}"
                if name in people:
                    raise ValueError(prefix, f"{name!r} is named twice (under demonstrators, or by another population)")
                people[name] = Demonstrator(draw=group.draw, **(group.model_extra or {}))
        return people

    def person(self, name: str) -> DemonstratorProfile:
        """The parameters of demonstrator ``name``."""
        seed = self.seed if self.people_seed is None else self.people_seed
        return self.people()[name].resolve(name, seed)


@dataclass(frozen=True)
class RecordingSpec:
    """Everything needed to simulate one recording, deterministically."""

    recording_id: str
    plan: str
    plan_seed: int
    demonstrator: str
    profile: DemonstratorProfile
    role: str
    kind: str  # "skill" or "task"
    label: str  # skill name, or task name
    sequence: tuple[tuple[str, float], ...]
    centre: tuple[float, float, float]
    start_ns: int
    split: str = "dev"  # "heldout": a test recording only, never a template, never looked at for a choice

    @property
    def seed(self) -> np.random.SeedSequence:
        return np.random.SeedSequence([self.plan_seed, zlib.crc32(self.recording_id.encode())])

    @property
    def sha256(self) -> str:
        text = json.dumps(asdict(self), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()


def _loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "plan"


def load_plan(path: Path) -> Plan:
    """Read and fully validate the plan at ``path``; raises PlanError(plan, field, problem)."""
    path = Path(path)
    label = str(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except (FileNotFoundError, IsADirectoryError):
        raise PlanError(label, "file", "no such plan file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise PlanError(label, "yaml", f"{where}malformed YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(raw, dict):
        raise PlanError(label, "plan", "must be a mapping of fields")
    try:
        plan = Plan.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = tuple(
            p
            for p in err["loc"]
            if p not in ("list[str]", "literal['all']", "function-after[_one_kind(), RecordingGroup]")
        )
        msg = err["msg"].removeprefix("Value error, ")
        raise PlanError(label, _loc(loc), msg) from None
    _check_names(plan, label)
    ids = [s.recording_id for s in expand(plan)]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})[0]
        raise PlanError(label, "recordings", f"recording {dup!r} is planned twice")
    too_long = [i for i in ids if not KEY_PATTERN.match(i)]
    if too_long:
        raise PlanError(
            label, "recordings", f"recording id {too_long[0]!r} is longer than 64 characters: use shorter names"
        )
    _check_reach(plan, label)
    return plan


def _check_names(plan: Plan, label: str) -> None:
    for prefix in plan.population:
        if not NAME.match(prefix):
            raise PlanError(
                label, f"population.{prefix}", "prefixes are lower-case letters, digits and _, at most 24 characters"
            )
    try:
        people = plan.people()
    except ValueError as exc:
        prefix, problem = exc.args
        raise PlanError(label, f"population.{prefix}", problem) from None
    for name in people:
        where = f"demonstrators.{name}" if name in plan.demonstrators else f"population.{name.rpartition('_')[0]}"
        if not NAME.match(name):
            raise PlanError(
                label, where, f"{name!r}: names are lower-case letters, digits and _, at most 24 characters"
            )
        try:
            plan.person(name)
        except ValueError as exc:
            raise PlanError(label, where, str(exc)) from None
    for skill in plan.sizes_m:
        if skill not in KNOWN_SKILLS:
            raise PlanError(label, f"sizes_m.{skill}", f"unknown skill; known: {', '.join(KNOWN_SKILLS)}")
    for task, skills in plan.tasks.items():
        if not NAME.match(task):
            raise PlanError(label, f"tasks.{task}", "names are lower-case letters, digits and _, at most 24 characters")
        for i, skill in enumerate(skills):
            if skill not in KNOWN_SKILLS:
                raise PlanError(
                    label, f"tasks.{task}[{i}]", f"unknown skill {skill!r}; known: {', '.join(KNOWN_SKILLS)}"
                )
    for g, group in enumerate(plan.recordings):
        for d, who in enumerate(group.demonstrators):
            if who not in people:
                raise PlanError(label, f"recordings[{g}].demonstrators[{d}]", f"unknown demonstrator {who!r}")
        for i, skill in enumerate(group.skills if isinstance(group.skills, list) else []):
            if skill not in KNOWN_SKILLS:
                raise PlanError(
                    label, f"recordings[{g}].skills[{i}]", f"unknown skill {skill!r}; known: {', '.join(KNOWN_SKILLS)}"
                )
        for i, task in enumerate(group.tasks or []):
            if task not in plan.tasks:
                raise PlanError(label, f"recordings[{g}].tasks[{i}]", f"unknown task {task!r}; define it under tasks")


def _sequences(plan: Plan, group: RecordingGroup) -> list[tuple[str, str, tuple[tuple[str, float], ...]]]:
    """(kind, label, sequence of (skill, size m)) for each thing the group records."""

    def size(skill: str) -> float:
        return plan.sizes_m.get(skill, KNOWN_SKILLS[skill].default_size) * group.size_scale

    if group.tasks is not None:
        return [("task", t, tuple((s, size(s)) for s in plan.tasks[t])) for t in group.tasks]
    assert group.skills is not None  # _one_kind: skills or tasks
    names = list(SKILLS) if group.skills == "all" else group.skills
    return [("skill", s, ((s, size(s)),)) for s in names]


def _profile(plan: Plan, group: RecordingGroup, who: str) -> DemonstratorProfile:
    person = plan.person(who)
    if group.speed_scale == 1.0:
        return person
    return replace(
        person, speed_gain=person.speed_gain * group.speed_scale, top_speed_m_s=person.top_speed_m_s * group.speed_scale
    )


def _check_reach(plan: Plan, label: str) -> None:
    """Every planned demonstration, as it will be drawn (its seed gives its sizes, rotations
    and placement), stays where inverse kinematics finds joints within the limits."""
    for g, spec in _specs(plan):
        q = fr3.Q_HOME
        rng = np.random.default_rng(spec.seed)
        for point in reach_points(list(spec.sequence), np.array(spec.centre), spec.profile, rng):
            try:
                q = fr3.inverse_kinematics(point, q_start=q)
            except UnreachableError:
                sizes = ", ".join(f"{s} {v:.2f} m" for s, v in spec.sequence)
                raise PlanError(
                    label,
                    f"recordings[{g}]",
                    f"{spec.kind} {spec.label!r} ({sizes}) by {spec.demonstrator} goes out of the FR3's reach around "
                    f"workspace_centre_m {list(plan.workspace_centre_m)}: no joint configuration "
                    f"puts the TCP at {np.round(point, 3).tolist()} m (in {spec.recording_id})",
                ) from None


def _start_offset_ns(recording_id: str) -> int:
    # from the id, not the position in the plan: adding a recording changes no other file
    return (zlib.crc32(recording_id.encode()) % (SESSION_SPAN_S * 1000)) * 1_000_000


def expand(plan: Plan) -> list[RecordingSpec]:
    """One spec per recording, in plan order; ids are ``plan-demonstrator-label-NN``."""
    return [spec for _, spec in _specs(plan)]


def _specs(plan: Plan):
    """(index of the recording group, spec) for every recording, in plan order."""
    start_ns = int(round(plan.start_time.timestamp() * 1e6)) * 1000
    for g, group in enumerate(plan.recordings):
        for who in group.demonstrators:
            profile = _profile(plan, group, who)
            for kind, name, seq in _sequences(plan, group):
                for rep in range(1, group.repeats + 1):
                    recording_id = f"{plan.name}-{who}-{name}-{rep:02d}"
                    yield (
                        g,
                        RecordingSpec(
                            recording_id=recording_id,
                            plan=plan.name,
                            plan_seed=plan.seed,
                            demonstrator=who,
                            profile=profile,
                            role=group.role,
                            kind=kind,
                            label=name,
                            sequence=seq,
                            centre=plan.workspace_centre_m,
                            start_ns=start_ns + _start_offset_ns(recording_id),
                            split=plan.split,
                        ),
                    )
