"""Simulation speed: simulated seconds per wall second, skillbank beside its baselines.

One demonstration (an expert's CCW circle, ~8.3 s of teaching at 1 kHz), median of
repeated runs, three ways in one process:
  python-hand   a Python loop: the virtual hand's force computed per step in Python and
                applied as J^T F, then mj_step (the straightforward prototype)
  python-step   a Python loop of mj_step with the hand inside the model as actuators
  rollout       skillbank: the hand inside the model, the whole demonstration in one
                mujoco.rollout call
Then the whole default plan (physics and MCAP writing, all cores) into a temporary home.

    python benchmarks/bench_simulate.py [--repeats 5] [--skip-plan]
"""

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skillbank.home import BUNDLED_PLANS  # noqa: E402
from skillbank.robot import fr3  # noqa: E402
from skillbank.sim.demonstrator import PROFILES, hand_motion  # noqa: E402
from skillbank.sim.plan import expand, load_plan  # noqa: E402
from skillbank.sim.session import simulate_plan  # noqa: E402
from skillbank.sim.teaching import hand_controls, initial_state, teach  # noqa: E402

K, D, F_MAX = 1500.0, 80.0, 50.0


_HANDLESS = fr3.load_model()
_hand = [_HANDLESS.actuator(n).id for n in ("hand_x", "hand_y", "hand_z", "grip_rx", "grip_ry", "grip_rz")]
_HANDLESS.actuator_gainprm[_hand, 0] = 0.0  # the hand leaves the model: Python pushes instead
_HANDLESS.actuator_biasprm[_hand, :] = 0.0
_MODEL = fr3.load_model()


def python_hand(target: np.ndarray) -> np.ndarray:
    model = _HANDLESS
    data = mujoco.MjData(model)
    state = initial_state(model, data, fr3.inverse_kinematics(target[0]))
    mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    site = model.site(fr3.TCP_FRAME).id
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    velocity = np.gradient(target, 1e-3, axis=0)
    out = np.empty_like(target)
    for i in range(len(target)):
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        x, v = data.site_xpos[site], jacp @ data.qvel
        force = np.clip(K * (target[i] - x) + D * (velocity[i] - v), -F_MAX, F_MAX)
        data.qfrc_applied[:] = jacp.T @ force
        mujoco.mj_step(model, data)
        out[i] = data.site_xpos[site]
    return out


def python_step(target: np.ndarray) -> np.ndarray:
    model = _MODEL
    data = mujoco.MjData(model)
    state = initial_state(model, data, fr3.inverse_kinematics(target[0]))
    mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    ctrl = hand_controls(target, model)
    site = model.site(fr3.TCP_FRAME).id
    out = np.empty_like(target)
    for i in range(len(target)):
        data.ctrl[:] = ctrl[i]
        mujoco.mj_step(model, data)
        out[i] = data.site_xpos[site]
    return out


def rollout(target: np.ndarray) -> np.ndarray:
    return teach(target).tcp_position


def median_speed(fn, target, repeats) -> tuple[float, list[float]]:
    fn(target[:500])  # warm up: model compile, thread pool
    seconds = len(target) / 1000.0
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(target)
        walls.append(time.perf_counter() - t0)
    return seconds / statistics.median(walls), walls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--skip-plan", action="store_true")
    args = parser.parse_args()

    motion = hand_motion(
        [("circle_ccw", None)], np.array([0.52, 0.0, 0.25]), PROFILES["expert"], np.random.default_rng(0)
    )
    print(f"one demonstration: circle_ccw, {motion.duration_s:.2f} s at 1 kHz, median of {args.repeats}")
    results = {}
    for name, fn in (("python-hand", python_hand), ("python-step", python_step), ("rollout", rollout)):
        speed, walls = median_speed(fn, motion.target, args.repeats)
        results[name] = speed
        print(f"  {name:12s} {speed:7.1f}x real time   (walls {', '.join(f'{w:.3f}' for w in walls)} s)")
    print(
        f"  rollout / python-hand = {results['rollout'] / results['python-hand']:.2f}x, "
        f"rollout / python-step = {results['rollout'] / results['python-step']:.2f}x"
    )

    if not args.skip_plan:
        specs = expand(load_plan(BUNDLED_PLANS / "thesis.yaml"))
        workers = os.cpu_count() or 1
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            done = simulate_plan(specs, Path(tmp) / "raw", workers=workers)
            wall = time.perf_counter() - t0
            size = sum(r.path.stat().st_size for r in done)
        simulated = sum(r.duration_s for r in done)
        results["plan"] = {
            "recordings": len(done),
            "simulated_s": simulated,
            "wall_s": wall,
            "workers": workers,
            "bytes": size,
        }
        print(
            f"default plan: {len(done)} recordings, {simulated:.0f} s of teaching in {wall:.1f} s wall "
            f"with {workers} workers (physics + MCAP): {simulated / wall:.0f}x real time, "
            f"{simulated / wall / workers:.0f}x per core; {size / 1e6:.0f} MB of MCAP"
        )

    out = Path(__file__).with_name("results")
    out.mkdir(exist_ok=True)
    (out / "simulate.json").write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
