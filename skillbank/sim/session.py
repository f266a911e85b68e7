"""Run a session plan: simulate each planned recording and write it as ROS 2 MCAP.

Recordings are independent, so they run in worker processes; each one's randomness comes
from its own seed, so the files are byte-identical whatever the number of workers.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from skillbank import __version__
from skillbank.recordings.bag import read_ground_truth, write_recording
from skillbank.sim.demonstrator import hand_motion
from skillbank.sim.plan import RecordingSpec
from skillbank.sim.teaching import teach

GROUND_TRUTH_SCHEMA = "skillbank.ground_truth/1"


@dataclass(frozen=True)
class SimulatedRecording:
    recording_id: str
    path: Path
    duration_s: float
    joint_limit_violations: int
    skipped: bool  # already on disk from the same spec


def recording_path(raw_dir: Path, spec: RecordingSpec) -> Path:
    return Path(raw_dir) / spec.plan / f"{spec.recording_id}.mcap"


_SOURCES = (
    "robot/fr3.py",
    "robot/fr3.xml",
    "sim/skills.py",
    "sim/demonstrator.py",
    "sim/teaching.py",
    "recordings/cdr.py",
    "recordings/ros2.py",
    "recordings/container_writer.py",
    "recordings/bag.py",
)


@lru_cache(maxsize=1)
def simulator_version() -> str:
    """mujoco's version and a hash of the code that makes a recording's bytes, so a change
    to either simulates again what is already on disk."""
    import mujoco

    root = Path(__file__).resolve().parents[1]
    code = hashlib.sha256(b"".join((root / name).read_bytes() for name in _SOURCES)).hexdigest()[:12]
    return f"skillbank {__version__} ({code}), mujoco {mujoco.__version__}"


def fingerprint(spec: RecordingSpec) -> str:
    """What a recording's bytes depend on: its spec and the simulator's versions."""
    return hashlib.sha256(f"{spec.sha256} {simulator_version()}".encode()).hexdigest()


def ground_truth(spec: RecordingSpec, motion, violations: int) -> dict:
    return {
        "schema": GROUND_TRUTH_SCHEMA,
        "recording_id": spec.recording_id,
        "plan": spec.plan,
        "split": spec.split,
        "plan_seed": spec.plan_seed,
        "spec_sha256": fingerprint(spec),
        "demonstrator": spec.demonstrator,
        "profile": asdict(spec.profile),
        "role": spec.role,
        "kind": spec.kind,
        "label": spec.label,
        "skills": motion.skills,
        "origin_m": np.round(motion.origin, 9).tolist(),
        "joint_limit_violations": violations,
        "simulator": simulator_version(),
    }


def simulate_recording(spec: RecordingSpec, raw_dir: Path) -> SimulatedRecording:
    """Simulate one planned recording into ``raw_dir/<plan>/<id>.mcap`` (skipped if current)."""
    path = recording_path(raw_dir, spec)
    if path.exists():
        try:
            known = read_ground_truth(path)
        except Exception:  # an unreadable old file is simply simulated again
            known = {}
        if known.get("spec_sha256") == fingerprint(spec):
            return SimulatedRecording(spec.recording_id, path, 0.0, known.get("joint_limit_violations", 0), True)
    rng = np.random.default_rng(spec.seed)
    motion = hand_motion(list(spec.sequence), np.array(spec.centre), spec.profile, rng)
    log = teach(motion.target)
    violations = log.joint_limit_violations()
    write_recording(path, log, spec.start_ns, ground_truth(spec, motion, violations))
    return SimulatedRecording(spec.recording_id, path, motion.duration_s, violations, False)


def _run(args) -> SimulatedRecording:
    return simulate_recording(*args)


def simulate_plan(
    specs: list[RecordingSpec],
    raw_dir: Path,
    workers: int | None = None,
    on_done: Callable[[SimulatedRecording], None] | None = None,
) -> list[SimulatedRecording]:
    """Simulate every spec; ``workers`` processes (default: one per core)."""
    workers = max(1, min(workers or os.cpu_count() or 1, len(specs)))
    results: dict[str, SimulatedRecording] = {}
    for result in _iterate(specs, raw_dir, workers):
        results[result.recording_id] = result
        if on_done:
            on_done(result)
    return [results[s.recording_id] for s in specs]


def _iterate(specs, raw_dir, workers) -> Iterator[SimulatedRecording]:
    jobs = [(s, Path(raw_dir)) for s in specs]
    if workers == 1:
        yield from map(_run, jobs)
        return
    import multiprocessing

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield from pool.map(_run, jobs, chunksize=1)
