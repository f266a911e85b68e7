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
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, ValidationError, field_validator, model_validator

from skillbank.errors import PlanError, UnreachableError
from skillbank.recordings.registry import KEY_PATTERN
from skillbank.sim import fr3
from skillbank.sim.demonstrator import PROFILES, DemonstratorProfile, reach_points
from skillbank.sim.skills import KNOWN_SKILLS, SKILLS

NAME = re.compile(r"^[a-z0-9][a-z0-9_]{0,23}$")
SESSION_SPAN_S = 8 * 3600  # recordings start somewhere in an 8-hour day of the session clock


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Demonstrator(_Strict):
    model_config = ConfigDict(extra="allow")  # the rest are profile overrides
    profile: str

    @field_validator("profile")
    @classmethod
    def _known(cls, v):
        if v not in PROFILES:
            raise ValueError(f"unknown profile {v!r}; known: {', '.join(PROFILES)}")
        return v

    def resolve(self, name: str) -> DemonstratorProfile:
        overrides = dict(self.model_extra or {})
        if "name" in overrides:
            raise ValueError("'name' is the demonstrator's key, not a profile parameter")
        try:
            return PROFILES[self.profile].with_overrides(name=name, **overrides)
        except KeyError as exc:
            raise ValueError(f"unknown profile parameter(s): {exc.args[0]}") from None


class RecordingGroup(_Strict):
    demonstrators: list[str] = Field(min_length=1)
    skills: list[str] | Literal["all"] | None = None
    tasks: list[str] | None = None
    repeats: int = Field(ge=1, le=1000)
    role: Literal["library", "demo"] = "demo"
    size_scale: float = Field(default=1.0, gt=0)

    @model_validator(mode="after")
    def _one_kind(self):
        if (self.skills is None) == (self.tasks is None):
            raise ValueError("give either skills or tasks")
        return self


class Plan(_Strict):
    name: str
    description: str = ""
    seed: int = Field(ge=0)
    start_time: datetime = datetime(2026, 1, 5, 9, 0, tzinfo=timezone.utc)
    workspace_centre_m: tuple[float, float, float] = (0.52, 0.0, 0.25)
    sizes_m: dict[str, PositiveFloat] = {}
    demonstrators: dict[str, Demonstrator] = Field(min_length=1)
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
        return v if v.tzinfo else v.replace(tzinfo=timezone.utc)  # a session clock without a zone is UTC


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
        loc = tuple(p for p in err["loc"] if p not in ("list[str]", "literal['all']", "function-after[_one_kind(), RecordingGroup]"))
        msg = err["msg"].removeprefix("Value error, ")
        raise PlanError(label, _loc(loc), msg) from None
    _check_names(plan, label)
    ids = [s.recording_id for s in expand(plan)]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})[0]
        raise PlanError(label, "recordings", f"recording {dup!r} is planned twice")
    too_long = [i for i in ids if not KEY_PATTERN.match(i)]
    if too_long:
        raise PlanError(label, "recordings", f"recording id {too_long[0]!r} is longer than 64 characters: use shorter names")
    _check_reach(plan, label)
    return plan


def _check_names(plan: Plan, label: str) -> None:
    for name, demo in plan.demonstrators.items():
        if not NAME.match(name):
            raise PlanError(label, f"demonstrators.{name}", "names are lower-case letters, digits and _, at most 24 characters")
        try:
            demo.resolve(name)
        except ValueError as exc:
            raise PlanError(label, f"demonstrators.{name}", str(exc)) from None
    for skill in plan.sizes_m:
        if skill not in KNOWN_SKILLS:
            raise PlanError(label, f"sizes_m.{skill}", f"unknown skill; known: {', '.join(KNOWN_SKILLS)}")
    for task, skills in plan.tasks.items():
        if not NAME.match(task):
            raise PlanError(label, f"tasks.{task}", "names are lower-case letters, digits and _, at most 24 characters")
        for i, skill in enumerate(skills):
            if skill not in KNOWN_SKILLS:
                raise PlanError(label, f"tasks.{task}[{i}]", f"unknown skill {skill!r}; known: {', '.join(KNOWN_SKILLS)}")
    for g, group in enumerate(plan.recordings):
        for d, who in enumerate(group.demonstrators):
            if who not in plan.demonstrators:
                raise PlanError(label, f"recordings[{g}].demonstrators[{d}]", f"unknown demonstrator {who!r}")
        for i, skill in enumerate(group.skills if isinstance(group.skills, list) else []):
            if skill not in KNOWN_SKILLS:
                raise PlanError(label, f"recordings[{g}].skills[{i}]", f"unknown skill {skill!r}; known: {', '.join(KNOWN_SKILLS)}")
        for i, task in enumerate(group.tasks or []):
            if task not in plan.tasks:
                raise PlanError(label, f"recordings[{g}].tasks[{i}]", f"unknown task {task!r}; define it under tasks")


def _sequences(plan: Plan, group: RecordingGroup) -> list[tuple[str, str, tuple[tuple[str, float], ...]]]:
    """(kind, label, sequence of (skill, size m)) for each thing the group records."""

    def size(skill: str) -> float:
        return plan.sizes_m.get(skill, KNOWN_SKILLS[skill].default_size) * group.size_scale

    if group.tasks is not None:
        return [("task", t, tuple((s, size(s)) for s in plan.tasks[t])) for t in group.tasks]
    names = list(SKILLS) if group.skills == "all" else group.skills
    return [("skill", s, ((s, size(s)),)) for s in names]


def _check_reach(plan: Plan, label: str) -> None:
    centre = np.array(plan.workspace_centre_m)
    checked = set()
    for g, group in enumerate(plan.recordings):
        for who in group.demonstrators:
            profile = plan.demonstrators[who].resolve(who)
            for kind, name, seq in _sequences(plan, group):
                key = (seq, profile)
                if key in checked:
                    continue
                checked.add(key)
                q = fr3.Q_HOME
                for point in centre + reach_points(list(seq), profile):
                    try:
                        q = fr3.inverse_kinematics(point, q_start=q)
                    except UnreachableError:
                        sizes = ", ".join(f"{s} {v:.2f} m" for s, v in seq)
                        raise PlanError(
                            label,
                            f"recordings[{g}]",
                            f"{kind} {name!r} ({sizes}) by {who} goes out of the FR3's reach around "
                            f"workspace_centre_m {list(plan.workspace_centre_m)}: no joint configuration "
                            f"puts the TCP at {np.round(point, 3).tolist()} m",
                        ) from None


def _start_offset_ns(recording_id: str) -> int:
    # from the id, not the position in the plan: adding a recording changes no other file
    return (zlib.crc32(recording_id.encode()) % (SESSION_SPAN_S * 1000)) * 1_000_000


def expand(plan: Plan) -> list[RecordingSpec]:
    """One spec per recording, in plan order; ids are ``plan-demonstrator-label-NN``."""
    specs: list[RecordingSpec] = []
    start_ns = int(round(plan.start_time.timestamp() * 1e6)) * 1000
    for group in plan.recordings:
        for who in group.demonstrators:
            profile = plan.demonstrators[who].resolve(who)
            for kind, name, seq in _sequences(plan, group):
                for rep in range(1, group.repeats + 1):
                    specs.append(
                        RecordingSpec(
                            recording_id=f"{plan.name}-{who}-{name}-{rep:02d}",
                            plan=plan.name,
                            plan_seed=plan.seed,
                            demonstrator=who,
                            profile=profile,
                            role=group.role,
                            kind=kind,
                            label=name,
                            sequence=seq,
                            centre=tuple(plan.workspace_centre_m),
                            start_ns=start_ns + _start_offset_ns(f"{plan.name}-{who}-{name}-{rep:02d}"),
                        )
                    )
    return specs
