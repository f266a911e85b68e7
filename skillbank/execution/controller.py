"""A checked plan executed on the simulated FR3: Cartesian impedance at the TCP, 1 kHz, in
the same MJCF as teaching, recorded as the arm's state like a teaching session.

The controller lives in the model, so the whole execution is one ``mujoco.rollout`` in C
(a controller evaluated in Python at every step costs more than the physics):

- **Cartesian impedance through the Jacobian.** The virtual hand's three translational
  and three rotational actuators (site transmission on ``fr3_hand_tcp``, relative to the
  world-aligned ``hand_ref`` and the gripper-down ``grip_ref``) apply J^T (K (x_d - x) -
  D x') at every physics step; for execution their gains are the controller's and their
  force is no longer capped at a hand's. Their control is the planned position shifted by
  D/K times the planned velocity, which turns the spring-damper into one toward a moving
  target, K (x_d - x) + D (x'_d - x').
- **Feedforward**: the torque the plan needs beyond gravity (compensated by the model, as
  in teaching), J^T Lambda a_d for its acceleration plus the joints' viscous damping and
  Coulomb friction at the planned joint speeds, computed at the planner's inverse
  kinematics and sent through the arm's seven motors. Without it the joints' friction
  holds the TCP back against the spring by millimetres, the same order as the issue's
  bound. It is computed from the model's own friction: on a real arm it is an estimate.
- **Posture**: a weak joint spring toward the planner's inverse kinematics (moving with it),
  so the redundant arm keeps the posture whose reach and joint limits were checked; at the
  planned posture it pushes nothing.
- **Torques within the motors' limits**: every joint's actuators together (impedance,
  posture, feedforward, gravity compensation) are clamped by the joint's
  ``actuatorfrcrange``, the FR3's torque limits; what was recorded is that clamped torque,
  and samples at a limit are counted.
"""

from __future__ import annotations

import threading
from dataclasses import asdict, dataclass

import numpy as np

from skillbank.execution.planner import ProgramPlan
from skillbank.parameters import setting
from skillbank.recordings.state import RobotStateLog
from skillbank.robot import fr3
from skillbank.sim import teaching

TRANSLATION = ("hand_x", "hand_y", "hand_z")
ROTATION = ("grip_rx", "grip_ry", "grip_rz")
FRICTION_SPEED = 0.01  # rad/s: the Coulomb friction fed forward is smoothed below this joint speed
AT_LIMIT = 1e-6  # N m: a torque this close to the motor's limit was clamped


@dataclass(frozen=True)
class ControllerConfig:
    stiffness: float = setting(3000.0, "translational stiffness of the Cartesian impedance at the TCP", "N/m")
    damping_ratio: float = setting(
        1.0, "translational damping relative to critical, for the TCP's inertia at the model's reference posture"
    )
    rotational_stiffness: float = setting(150.0, "rotational stiffness holding the gripper pointing down", "N m/rad")
    rotational_damping: float = setting(5.5, "rotational damping", "N m s/rad")
    posture_stiffness: float = setting(5.0, "joint stiffness toward the planner's inverse kinematics", "N m/rad")

    def __post_init__(self):
        for name, value in asdict(self).items():
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, not {value}")


@dataclass(frozen=True)
class Execution:
    """What the arm did: ``log`` (the recording's state, from the plan's first sample) and
    the plan's position at each of its samples; torques at a motor limit counted."""

    log: RobotStateLog
    planned: np.ndarray  # (n, 3) m
    samples_at_torque_limit: int

    @property
    def tracking_error(self) -> np.ndarray:
        """(n,) m: distance from the TCP to where the plan had it."""
        return np.linalg.norm(self.log.tcp_position - self.planned, axis=1)

    @property
    def torque_margin(self) -> np.ndarray:
        """(7,): 1 - the largest |torque| / the motor's limit, per joint."""
        assert self.log.tau is not None
        return 1.0 - np.abs(self.log.tau).max(axis=0) / fr3.TAU_MAX


_local = threading.local()


def execution_model(config: ControllerConfig = ControllerConfig()):
    """The teaching MJCF with the hand's actuators turned into the controller and a posture
    actuator per joint (compiled once per thread and configuration)."""
    models = _local.__dict__.setdefault("models", {})
    if config not in models:
        import mujoco

        spec = mujoco.MjSpec.from_string(fr3.model_xml())
        for actuator in spec.actuators:
            if actuator.name in TRANSLATION:
                actuator.set_to_position(kp=config.stiffness, dampratio=config.damping_ratio)
            elif actuator.name in ROTATION:
                actuator.set_to_position(kp=config.rotational_stiffness, kv=config.rotational_damping)
            else:
                continue
            actuator.forcelimited = False  # the joints' torque limits bound it, not a hand's strength
            actuator.ctrllimited = False
        for joint in fr3.JOINT_NAMES:
            posture = spec.add_actuator(name=f"posture_{joint}", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            posture.set_to_position(kp=config.posture_stiffness, dampratio=1.0)
        model = spec.compile()
        models[config] = (model, mujoco.MjData(model))
    return models[config]


def _joint_path(plan: ProgramPlan) -> tuple[np.ndarray, np.ndarray]:
    """The planner's joint angles and their speeds (finite differences), at 1 kHz."""
    speed = np.gradient(plan.joints, plan.check_t, axis=0)
    at = lambda values: np.column_stack([np.interp(plan.t, plan.check_t, v) for v in values.T])  # noqa: E731
    return at(plan.joints), at(speed)


def _feedforward(model, data, plan: ProgramPlan) -> np.ndarray:
    """(n, 7) N m: J^T Lambda a_d plus viscous and Coulomb friction at the planned joint
    speeds, at each inverse-kinematics point of the plan, linear between them."""
    import mujoco

    site = model.site(fr3.TCP_FRAME).id
    jp, jr, M = np.zeros((3, model.nv)), np.zeros((3, model.nv)), np.zeros((model.nv, model.nv))
    speed = np.gradient(plan.joints, plan.check_t, axis=0)
    at = np.searchsorted(plan.t, plan.check_t - 0.5 * (plan.t[1] - plan.t[0]))
    torque = np.empty_like(plan.joints)
    for j, k in enumerate(at):
        data.qpos[:] = plan.joints[j]
        mujoco.mj_forward(model, data)
        mujoco.mj_jacSite(model, data, jp, jr, site)
        mujoco.mj_fullM(model, data, M)
        J = np.vstack([jp, jr])
        inertia = np.linalg.inv(J @ np.linalg.solve(M, J.T))  # Lambda, the TCP's 6 x 6 inertia
        torque[j] = J.T @ (inertia @ np.concatenate([plan.acceleration[k], np.zeros(3)]))
    torque += model.dof_damping * speed + model.dof_frictionloss * np.tanh(speed / FRICTION_SPEED)
    return np.column_stack([np.interp(plan.t, plan.check_t, v) for v in torque.T])


def controls(model, data, plan: ProgramPlan) -> np.ndarray:
    """(n, nu): what each actuator is sent at each sample of the plan."""
    ctrl = np.zeros((len(plan.t), model.nu))
    translation = [model.actuator(name).id for name in TRANSLATION]
    kp, kv = model.actuator_gainprm[translation, 0], -model.actuator_biasprm[translation, 2]
    ctrl[:, translation] = plan.position + (kv / kp) * plan.velocity
    posture = [model.actuator(f"posture_{joint}").id for joint in fr3.JOINT_NAMES]
    q, dq = _joint_path(plan)
    ctrl[:, posture] = q + (-model.actuator_biasprm[posture, 2] / model.actuator_gainprm[posture, 0]) * dq
    motors = [model.actuator(f"{joint}_motor").id for joint in fr3.JOINT_NAMES]
    ctrl[:, motors] = _feedforward(model, data, plan)
    return ctrl  # the rotational actuators hold grip_ref: 0


def execute(plan: ProgramPlan, config: ControllerConfig = ControllerConfig()) -> Execution:
    """Run ``plan`` on the simulated FR3: the arm held still at the plan's first posture for
    ``teaching.SETTLE_S``, then the plan at 1 kHz; the state of every step after the settle
    is the log (no external wrench: nobody touches the arm)."""
    from mujoco import rollout

    model, data = execution_model(config)
    if abs(plan.t[1] - plan.t[0] - model.opt.timestep) > 1e-12:
        raise ValueError(f"the plan's rate must be the physics rate, {1 / model.opt.timestep:g} Hz")
    settle = int(round(teaching.SETTLE_S / model.opt.timestep))
    ctrl = controls(model, data, plan)
    held = np.vstack([np.repeat(ctrl[:1], settle, axis=0), ctrl])
    held[:settle, [model.actuator(f"{j}_motor").id for j in fr3.JOINT_NAMES]] = 0.0  # at rest: no feedforward
    state0 = teaching.initial_state(model, data, plan.joints[0])
    _, sensors = rollout.rollout(model, data, state0, held[None])
    log = teaching.state_log(sensors[0, settle:], model.opt.timestep)
    assert log.tau is not None
    at_limit = int((np.abs(log.tau) >= fr3.TAU_MAX - AT_LIMIT).any(axis=1).sum())
    return Execution(log, plan.position, at_limit)
