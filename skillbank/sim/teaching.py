"""Kinesthetic teaching: the gravity-compensated FR3 pulled along by a virtual hand.

The whole demonstration is one ``mujoco.rollout`` call: full physics at 1 kHz in C, with
the hand's Cartesian spring-damper living in the model as force-capped position
actuators (see fr3.xml). The hand's target enters as their control, shifted ahead by
D/K times the target velocity, which turns K (x* - x) - D x' into the spring-damper
toward a moving target, K (x* - x) + D (v* - x').
"""

from __future__ import annotations

import threading

import numpy as np

from skillbank.recordings.state import RobotStateLog
from skillbank.robot import fr3

_HAND = ("hand_x", "hand_y", "hand_z")
_local = threading.local()


def _model_and_data():
    # one compiled model per thread: compiling costs more than a short rollout
    if not hasattr(_local, "model"):
        import mujoco

        _local.model = fr3.load_model()
        _local.data = mujoco.MjData(_local.model)
    return _local.model, _local.data


def hand_controls(target: np.ndarray, model) -> np.ndarray:
    """Actuator controls (n, nu) that drag the TCP toward ``target`` (n, 3) m."""
    dt = model.opt.timestep
    ctrl = np.zeros((len(target), model.nu))
    ids = [model.actuator(name).id for name in _HAND]
    kp, kv = model.actuator_gainprm[ids[0], 0], -model.actuator_biasprm[ids[0], 2]
    velocity = np.gradient(target, dt, axis=0) if len(target) > 1 else np.zeros_like(target)
    ctrl[:, ids] = target + (kv / kp) * velocity
    return ctrl


def initial_state(model, data, q0: np.ndarray) -> np.ndarray:
    import mujoco

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    mujoco.mj_resetData(model, data)
    data.qpos[:] = q0
    mujoco.mj_forward(model, data)
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return state


SETTLE_S = 0.3  # simulated before the recording starts: the arm comes to rest in the hand


def teach(target: np.ndarray) -> RobotStateLog:
    """Simulate hand-guiding the TCP along ``target`` (n, 3) m sampled at the physics rate.

    The arm starts in the joint configuration that puts the TCP at the first target point,
    gripper pointing down, and is held there for SETTLE_S before the first logged sample,
    so a recording never begins with the simulation's start-up transient.
    """
    from mujoco import rollout

    model, data = _model_and_data()
    settle = int(round(SETTLE_S / model.opt.timestep))
    q0 = fr3.inverse_kinematics(target[0], q_start=fr3.Q_HOME)
    state0 = initial_state(model, data, q0)
    held = np.vstack([np.repeat(target[:1], settle, axis=0), target])
    _, sensors = rollout.rollout(model, data, state0, hand_controls(held, model)[None])
    return state_log(sensors[0, settle:], model.opt.timestep, data.site("grip_ref").xmat.reshape(3, 3))


def state_log(sensors: np.ndarray, timestep: float, grip: np.ndarray | None = None) -> RobotStateLog:
    """The arm's state from the model's sensors (n, n_sensordata), in the order fr3.xml
    declares them. With ``grip`` (the rotation of grip_ref), the wrench is the hand's force
    and torque on the TCP (teaching), the torque brought into the base frame; without, zero
    (nobody touches the arm)."""
    s = sensors
    wxyz = s[:, 3:7]
    applied = np.zeros((len(s), 6)) if grip is None else np.column_stack([s[:, 28:31], s[:, 31:34] @ grip.T])
    return RobotStateLog(
        t=np.arange(len(s)) * timestep,
        q=s[:, 7:14].copy(),
        dq=s[:, 14:21].copy(),
        tau=s[:, 21:28].copy(),
        tcp_position=s[:, 0:3].copy(),
        tcp_orientation=np.column_stack([wxyz[:, 1:], wxyz[:, :1]]),
        wrench=applied,
    )
