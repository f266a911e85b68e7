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

import hashlib
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path

import numpy as np
import pandas as pd

from skillbank.columns import Column, Columns, content_version
from skillbank.execution.controller import ControllerConfig, Execution, execute
from skillbank.execution.planner import PlannerConfig, ProgramPlan, plan_program
from skillbank.execution.primitives import SkillPrimitive
from skillbank.recordings.bag import write_recording
from skillbank.recordings.catalog import EXECUTION_ROLE
from skillbank.robot import fr3

EXECUTION_SCHEMA = "skillbank.execution/1"
EXECUTIONS_FOLDER = "executions"  # under raw/
# a program of one skill is that skill replayed, not a sequence to execute and read back
TASK_PROGRAM_MIN_STEPS = 2

EXECUTION_COLUMNS: Columns = {
    "recording_id": "the task demonstration the program was confirmed on",
    "skills": "the program's skills in order, comma-separated",
    "executed": "planned and run on the simulated FR3 (false: the planner refused it, see problem)",
    "problem": "why it was not executed (the step and the reason); empty when it was",
    "recording": "the execution's MCAP under the home (raw/executions/...); empty when not executed",
    "duration_s": Column("the planned program's duration", "s"),
    "tracking_rms_mm": Column("RMS distance of the TCP to the planned path", "mm"),
    "tracking_max_mm": Column("largest distance of the TCP to the planned path", "mm"),
    "path_distance_mm": Column("mean distance of the executed TCP path to the demonstrated one (DTW)", "mm"),
    "path_distance_max_mm": Column("largest distance along the same alignment", "mm"),
    "joint_limit_samples": "samples (1 kHz) with a joint beyond its limit",
    "min_joint_margin_rad": Column("smallest distance of any joint to its limit during the execution", "rad"),
    "min_torque_margin": Column("smallest 1 - |torque| / the motor's limit, over joints and samples", "1"),
    "torque_limit_samples": "samples with a motor at its torque limit",
    "read_back": "the skills the models read in the execution recording (segmentation + recognition), comma-separated",
    "same_sequence": "read_back is the program's skills, in order",
    "model_version": "the models that read it back",
    "decision_sha256": "the decision the program was confirmed by",
    "made_from": "hash of what the row was made from (program, library, models, settings): the same is not run again",
}
DTW_POINTS = 200  # each path resampled to this many points before the alignment (the cost is its square)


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


def made_from_hash(program: pd.DataFrame, library_version: str, model_version: str) -> str:
    """What an execution's row depends on, as one hash: the program's content, the library's
    (its primitives), the models that read it back and the planner's and controller's settings."""
    parts = [content_version(program), library_version, model_version, repr(PlannerConfig()), repr(ControllerConfig())]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


def is_task_program(program: pd.DataFrame) -> bool:
    """A sequence of skills to execute: two steps or more (``TASK_PROGRAM_MIN_STEPS``)."""
    return len(program) >= TASK_PROGRAM_MIN_STEPS


def path_distance(executed: np.ndarray, demonstrated: np.ndarray, points: int = DTW_POINTS) -> tuple[float, float]:
    """(mean, max) distance in m between two TCP paths (n, 3) along their dynamic time
    warping alignment, each resampled to ``points`` samples evenly in time: how far the
    robot went from where the person went, whatever the timing."""
    a, b = (_resampled(np.asarray(p, dtype=float), points) for p in (executed, demonstrated))
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    total = np.full((points + 1, points + 1), np.inf)
    total[0, 0] = 0.0
    for i in range(1, points + 1):
        # from the diagonal or from above, then from the left: row[j] = min(from_before[j],
        # row[j-1] + cost[j]), a running minimum once the row's cumulative cost is taken out
        from_before = np.minimum(total[i - 1, :-1], total[i - 1, 1:]) + cost[i - 1]
        running = np.cumsum(cost[i - 1])
        total[i, 1:] = running + np.minimum.accumulate(from_before - running)
    i, j, along = points, points, []
    while i > 0 and j > 0:  # back along the cheapest path
        along.append(cost[i - 1, j - 1])
        step = int(np.argmin([total[i - 1, j - 1], total[i - 1, j], total[i, j - 1]]))
        i, j = (i - 1, j - 1) if step == 0 else (i - 1, j) if step == 1 else (i, j - 1)
    return float(np.mean(along)), float(np.max(along))


def _resampled(path: np.ndarray, points: int) -> np.ndarray:
    at = np.linspace(0, len(path) - 1, points)
    return np.column_stack([np.interp(at, np.arange(len(path)), path[:, k]) for k in range(path.shape[1])])


def joint_margin(q: np.ndarray) -> float:
    """Smallest distance (rad) of any joint to its limit over samples q (n, 7); negative
    when a joint went beyond it."""
    return float(np.min(np.minimum(q - fr3.Q_MIN, fr3.Q_MAX - q)))


def execution_row(
    executed: ExecutedProgram,
    recording: str,
    demonstrated: np.ndarray,
    read_back: list[str],
    model_version: str,
    made_from: str = "",
) -> dict:
    """The program_executions row of an executed program (``EXECUTION_COLUMNS``):
    ``recording`` the execution's file, ``demonstrated`` the demonstration's TCP path (n, 3) m,
    ``read_back`` the skills the models read in the recording."""
    summary = executed.summary()
    mean, worst = path_distance(executed.execution.log.tcp_position, demonstrated)
    q = executed.execution.log.q
    assert q is not None
    return {
        "recording_id": executed.recording_id,
        "skills": ",".join(summary["skills"]),
        "executed": True,
        "problem": "",
        "recording": recording,
        "duration_s": summary["duration_s"],
        "tracking_rms_mm": summary["tracking_rms_mm"],
        "tracking_max_mm": summary["tracking_max_mm"],
        "path_distance_mm": 1000 * mean,
        "path_distance_max_mm": 1000 * worst,
        "joint_limit_samples": summary["joint_limit_violations"],
        "min_joint_margin_rad": joint_margin(q),
        "min_torque_margin": summary["min_torque_margin"],
        "torque_limit_samples": summary["samples_at_torque_limit"],
        "read_back": ",".join(read_back),
        "same_sequence": list(read_back) == summary["skills"],
        "model_version": model_version,
        "decision_sha256": summary["decision_sha256"],
        "made_from": made_from,
    }


def refused_row(recording_id: str, program: pd.DataFrame, problem: str, made_from: str = "") -> dict:
    """The program_executions row of a program the planner refused: nothing moved or was written."""
    row: dict = {name: np.nan for name in EXECUTION_COLUMNS}
    decision = program["decision_sha256"].iloc[0] if "decision_sha256" in program and len(program) else ""
    skills = ",".join(map(str, program["skill"])) if "skill" in program else ""
    row.update(
        recording_id=recording_id,
        skills=skills,
        executed=False,
        problem=problem,
        recording="",
        joint_limit_samples=0,
        torque_limit_samples=0,
        read_back="",
        same_sequence=False,
        model_version="",
        decision_sha256=str(decision),
        made_from=made_from,
    )
    return row


def execution_table(rows: list[dict]) -> pd.DataFrame:
    """Rows as the program_executions table, its columns in order (none: an empty table)."""
    return pd.DataFrame(rows, columns=list(EXECUTION_COLUMNS))


def read_back(path: Path, recognizer) -> list[str]:
    """The skills ``recognizer`` (skillbank.learning.recognition) reads in the recording at
    ``path``, read as the pipeline reads any recording: its segmentation, then each segment's skill."""
    from skillbank.recordings.trajectory import read_demonstrations

    ((_, t, xyz),), _ = read_demonstrations(path)
    return [s.classification.skill for s in recognizer.segment(t, xyz).segments]
