"""A confirmed task program executed and recorded: planned from the library's primitives,
run on the simulated FR3 (``controller``), and written as a ROS 2 MCAP like a teaching
session, into ``raw/executions/``, where the recordings sensor picks it up and the
pipeline ingests, preprocesses and segments it like any other recording.

The recording's ground truth names what it executes (``program_of``: the demonstration
the program was confirmed on, ``decision_sha256``), its role ``execution`` (never a
template, never scored as a demonstration: it has no session plan), the planned steps as
``skills`` (each from where it owns the plan, as segmentation is scored), and the
planner's and controller's settings. Its clock starts at the demonstration's first stamp,
so executing the same program again writes the same bytes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd

from skillbank.execution.controller import ControllerConfig, Execution, execute
from skillbank.execution.planner import PlannerConfig, ProgramPlan, plan_program
from skillbank.execution.primitives import SkillPrimitive
from skillbank.recordings.bag import write_recording
from skillbank.recordings.catalog import EXECUTION_ROLE
from skillbank.robot import fr3

EXECUTION_SCHEMA = "skillbank.execution/1"
EXECUTIONS_FOLDER = "executions"  # under raw/


@dataclass(frozen=True)
class ExecutedProgram:
    recording_id: str  # the demonstration the program was confirmed on
    program: pd.DataFrame
    plan: ProgramPlan
    execution: Execution

    def summary(self) -> dict:
        """What the execution achieved, in SI units and mm for the tracking."""
        error = self.execution.tracking_error
        q = self.execution.log.q
        assert q is not None
        return {
            "recording_id": self.recording_id,
            "skills": [s.skill for s in self.plan.steps],
            "duration_s": round(self.plan.duration_s, 3),
            "tracking_rms_mm": float(1000 * np.sqrt(np.mean(error**2))),
            "tracking_max_mm": float(1000 * error.max()),
            "peak_speed_m_s": self.plan.peak_speed_m_s,
            "joint_limit_violations": int((~fr3.within_limits(q)).sum()),
            "min_torque_margin": float(self.execution.torque_margin.min()),
            "samples_at_torque_limit": self.execution.samples_at_torque_limit,
            "decision_sha256": str(self.program.get("decision_sha256", pd.Series([""])).iloc[0]),
        }


def execute_program(
    recording_id: str,
    program: pd.DataFrame,
    primitives: Mapping[str, SkillPrimitive],
    planner: PlannerConfig = PlannerConfig(),
    controller: ControllerConfig = ControllerConfig(),
) -> ExecutedProgram:
    """Plan ``program`` (ProgramError naming the step when it cannot be executed: then
    nothing has moved) and run it on the simulated FR3."""
    plan = plan_program(program, primitives, config=planner)
    return ExecutedProgram(recording_id, program, plan, execute(plan, controller))


def execution_path(raw: Path, recording_id: str) -> Path:
    """Where the execution of ``recording_id``'s program is recorded."""
    return Path(raw) / EXECUTIONS_FOLDER / f"{recording_id}-executed.mcap"


def ground_truth(
    executed: ExecutedProgram, source: Mapping, planner: PlannerConfig, controller: ControllerConfig
) -> dict:
    """The metadata of an execution recording. ``source``: the demonstration's catalogue
    row (its split and label are the execution's)."""
    steps = executed.plan.steps
    ends = [s.owns_from_s for s in steps[1:]] + [executed.plan.duration_s]
    return {
        "schema": EXECUTION_SCHEMA,
        "role": EXECUTION_ROLE,
        "kind": "task",
        "label": str(source.get("label") or ""),
        "split": str(source.get("split") or "dev"),
        "program_of": executed.recording_id,
        "decision_sha256": executed.summary()["decision_sha256"],
        "skills": [
            {"skill": s.skill, "start_s": round(s.owns_from_s, 6), "end_s": round(e, 6)} for s, e in zip(steps, ends)
        ],
        "planner": asdict(planner),
        "controller": asdict(controller),
        "joint_limit_violations": executed.summary()["joint_limit_violations"],
    }


def write_execution(
    path: Path,
    executed: ExecutedProgram,
    source: Mapping,
    planner: PlannerConfig = PlannerConfig(),
    controller: ControllerConfig = ControllerConfig(),
) -> Path:
    """The execution as one MCAP at ``path`` (atomically), stamped from the demonstration's
    start (``source["start_time"]``; the epoch when it has none)."""
    start = source.get("start_time")
    start_ns = int(pd.Timestamp(start).value) if isinstance(start, datetime) and pd.notna(start) else 0
    truth = ground_truth(executed, source, planner, controller)
    return write_recording(path, executed.execution.log, start_ns, truth)
