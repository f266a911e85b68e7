"""The robot state of one recording as arrays, SI units, base frame ``fr3_link0``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillbank.robot import fr3


@dataclass
class RobotStateLog:
    """What the arm reports at each sample.

    t (n,) s from the first sample; q, dq, tau (n, 7) rad, rad/s, N m (measured joint
    torque); tcp_position (n, 3) m and tcp_orientation (n, 4) quaternion x, y, z, w of
    ``fr3_hand_tcp``; wrench (n, 6) force N then torque N m at the TCP in the base
    frame. A recording that lacks a topic has None for its fields.
    """

    t: np.ndarray
    tcp_position: np.ndarray
    tcp_orientation: np.ndarray | None = None
    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    tau: np.ndarray | None = None
    wrench: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.t)

    def joint_limit_violations(self) -> int:
        """Number of samples with any joint beyond the URDF limits (0 without joints)."""
        return 0 if self.q is None else int((~fr3.within_limits(self.q)).sum())
