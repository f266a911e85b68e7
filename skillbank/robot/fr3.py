"""The Franka Research 3: published kinematics and limits, forward/inverse kinematics.

Kinematics follow the modified (Craig) DH convention of Franka's FCI documentation:
T_i = RotX(alpha) TransX(a) RotZ(theta) TransZ(d). All lengths in metres, angles in
radians, in the base frame ``fr3_link0`` (x forward, z up). The MuJoCo model in
``fr3.xml`` is authored from the same tables; the tests pin one against the other.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from skillbank.errors import UnreachableError

MODEL_PATH = Path(__file__).with_name("fr3.xml")

JOINT_NAMES = tuple(f"fr3_joint{i}" for i in range(1, 8))
BASE_FRAME = "fr3_link0"
TCP_FRAME = "fr3_hand_tcp"

# (a, d, alpha) per joint, then the flange; theta is the joint angle.
DH = np.array(
    [
        [0.0, 0.333, 0.0],
        [0.0, 0.0, -np.pi / 2],
        [0.0, 0.316, np.pi / 2],
        [0.0825, 0.0, np.pi / 2],
        [-0.0825, 0.384, -np.pi / 2],
        [0.0, 0.0, np.pi / 2],
        [0.088, 0.0, np.pi / 2],
    ]
)
FLANGE_D = 0.107
HAND_YAW = -np.pi / 4  # the Franka Hand sits rotated about the flange z axis
TCP_OFFSET = 0.1034  # TCP along the hand's z axis

# franka_description's URDF limits: the more conservative of the two published sets.
Q_MIN = np.array([-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159])
Q_MAX = np.array([2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159])
DQ_MAX = np.array([2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26])
TAU_MAX = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
# Franka's documented Cartesian limits of the end effector (FCI documentation, robot and
# interface specifications: translation 3.0 m/s and 9 m/s^2, rotation 2.5 rad/s).
TCP_SPEED_MAX = 3.0  # m/s
TCP_ACCELERATION_MAX = 9.0  # m/s^2
TCP_ANGULAR_SPEED_MAX = 2.5  # rad/s

Q_HOME = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])


def _dh_transform(a: float, d: float, ca: float, sa: float, theta: float) -> np.ndarray:
    """A joint's modified-DH transform; ``ca``, ``sa``: cos and sin of its alpha."""
    ct, st = np.cos(theta), np.sin(theta)
    t = np.zeros((4, 4))
    t[0] = ct, -st, 0.0, a
    t[1] = st * ca, ct * ca, -sa, -d * sa
    t[2] = st * sa, ct * sa, ca, d * ca
    t[3, 3] = 1.0
    return t


# each joint's a, d and cos and sin of alpha, computed once (the IK evaluates frames thousands of times)
_DH_CONSTANTS = [(a, d, np.cos(alpha), np.sin(alpha)) for a, d, alpha in DH]


def _tcp_in_link7() -> np.ndarray:
    cy, sy = np.cos(HAND_YAW), np.sin(HAND_YAW)
    t = np.eye(4)
    t[:3, :3] = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]]
    t[2, 3] = FLANGE_D + TCP_OFFSET
    return t


_TCP_IN_LINK7 = _tcp_in_link7()


def joint_frames(q: np.ndarray) -> list[np.ndarray]:
    """Frames of joints 1..7 (the z axis is the joint axis) and the TCP, base frame."""
    frames, t = [], np.eye(4)
    for (a, d, ca, sa), theta in zip(_DH_CONSTANTS, q):
        t = t @ _dh_transform(a, d, ca, sa, theta)
        frames.append(t)
    frames.append(t @ _TCP_IN_LINK7)
    return frames


def forward_kinematics(q: np.ndarray) -> np.ndarray:
    """4x4 pose of the TCP (``fr3_hand_tcp``) in the base frame for joint angles q (7,)."""
    return joint_frames(np.asarray(q, dtype=float))[-1]


def jacobian(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Geometric Jacobian (6, 7) of the TCP (linear rows first) and its pose."""
    frames = joint_frames(np.asarray(q, dtype=float))
    axes = np.array([f[:3, 2] for f in frames[:7]]).T  # (3, 7): the seven cross products at once
    arms = frames[-1][:3, 3, None] - np.array([f[:3, 3] for f in frames[:7]]).T
    jac = np.empty((6, 7))
    # z x (p_tcp - p), written out: np.cross's own arithmetic without its axis handling
    jac[0] = axes[1] * arms[2] - axes[2] * arms[1]
    jac[1] = axes[2] * arms[0] - axes[0] * arms[2]
    jac[2] = axes[0] * arms[1] - axes[1] * arms[0]
    jac[3:] = axes
    return jac, frames[-1]


def _rotation_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Rotation vector (base frame) that turns r into r_target."""
    r_err = r_target @ r.T
    angle = np.arccos(np.clip((np.trace(r_err) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.array([r_err[2, 1] - r_err[1, 2], r_err[0, 2] - r_err[2, 0], r_err[1, 0] - r_err[0, 1]])
    s = np.sin(angle)
    return axis * (0.5 if s < 1e-9 else angle / (2.0 * s))


def _solve_ik(position, rotation, q_start, lo, hi, tol, max_iter) -> tuple[np.ndarray, float]:
    q = np.clip(np.asarray(q_start, dtype=float).copy(), lo, hi)
    err = np.inf
    for _ in range(max_iter):
        jac, pose = jacobian(q)
        e = np.concatenate([position - pose[:3, 3], _rotation_error(rotation, pose[:3, :3])])
        err = np.abs(e).max()
        if err < tol:
            break
        free = np.ones(7, dtype=bool)
        for _ in range(3):  # joints at a limit that the step pushes further are held
            j = jac * free
            dq = j.T @ np.linalg.solve(j @ j.T + 1e-4 * np.eye(6), e)
            held = ((q <= lo + 1e-9) & (dq < 0)) | ((q >= hi - 1e-9) & (dq > 0))
            if not (held & free).any():
                break
            free &= ~held
        q = np.clip(q + np.clip(dq, -0.2, 0.2), lo, hi)
    return q, err


# Seeds tried after the caller's: the home posture and a few with the elbow and wrist
# folded, so targets close to the base are found too. Fixed, so results are reproducible.
_IK_SEEDS = [Q_HOME] + [
    Q_HOME + np.array([0.0, d2, 0.0, d4, 0.0, d6, 0.0])
    for d2, d4, d6 in [(0.5, -0.5, 0.5), (-0.5, 0.8, -0.4), (0.3, 1.2, 0.3), (-0.3, -0.6, 0.6)]
]


@lru_cache(maxsize=1)
def _home_rotation() -> np.ndarray:
    """The TCP's rotation at Q_HOME (gripper pointing down), once."""
    rotation = forward_kinematics(Q_HOME)[:3, :3]
    rotation.flags.writeable = False
    return rotation


def inverse_kinematics(
    position: np.ndarray,
    rotation: np.ndarray | None = None,
    q_start: np.ndarray = Q_HOME,
    tol: float = 5e-4,
    max_iter: int = 300,
    limit_margin: float = 0.05,
) -> np.ndarray:
    """Joint angles that put the TCP at ``position`` (m) with ``rotation`` (3x3, base frame).

    Damped least squares from ``q_start`` (then from a few fixed seeds), with joints kept
    ``limit_margin`` rad inside their limits. The rotation defaults to the home pose's
    (gripper pointing down). Raises UnreachableError when no seed brings the residual
    below ``tol`` (m, and rad for the rotation).
    """
    position = np.asarray(position, dtype=float)
    rotation = _home_rotation() if rotation is None else rotation
    lo, hi = Q_MIN + limit_margin, Q_MAX - limit_margin
    best = np.inf
    for seed in [q_start, *_IK_SEEDS]:
        q, err = _solve_ik(position, rotation, seed, lo, hi, tol, max_iter)
        if err < tol:
            return q
        best = min(best, err)
    raise UnreachableError(
        f"TCP target {np.round(position, 4).tolist()} m is out of the FR3's reach "
        f"(best residual {best:.4f} within the joint limits)"
    )


def within_limits(q: np.ndarray) -> np.ndarray:
    """Boolean mask (n,) of samples q (n, 7) inside the URDF joint limits."""
    q = np.atleast_2d(q)
    return np.all((q >= Q_MIN) & (q <= Q_MAX), axis=1)


@lru_cache(maxsize=1)
def model_xml() -> str:
    return MODEL_PATH.read_text()


def load_model():
    """The MuJoCo model of the FR3 with a virtual hand (see fr3.xml)."""
    import mujoco

    return mujoco.MjModel.from_xml_path(str(MODEL_PATH))
