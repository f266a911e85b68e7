"""The FR3 model: kinematics pinned to the published values, limits, gravity compensation."""

import mujoco
import numpy as np
import pytest

from skillbank.errors import UnreachableError
from skillbank.robot import fr3


def test_home_pose_puts_the_tcp_where_franka_says_pointing_down():
    pose = fr3.forward_kinematics(fr3.Q_HOME)
    np.testing.assert_allclose(pose[:3, 3], [0.3069, 0.0, 0.4869], atol=1e-4)
    np.testing.assert_allclose(pose[:3, 2], [0.0, 0.0, -1.0], atol=1e-9)


def test_mjcf_model_agrees_with_the_dh_tables():
    model = fr3.load_model()
    data = mujoco.MjData(model)
    site = model.site(fr3.TCP_FRAME).id
    rng = np.random.default_rng(0)
    for q in [fr3.Q_HOME, *rng.uniform(fr3.Q_MIN, fr3.Q_MAX, size=(20, 7))]:
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        pose = fr3.forward_kinematics(q)
        np.testing.assert_allclose(data.site_xpos[site], pose[:3, 3], atol=1e-6)
        np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3), pose[:3, :3], atol=1e-6)


def test_model_has_the_urdf_joint_limits_and_torque_limits():
    model = fr3.load_model()
    names = [model.joint(i).name for i in range(model.njnt)]
    assert names == list(fr3.JOINT_NAMES)
    np.testing.assert_allclose(model.jnt_range[:, 0], fr3.Q_MIN)
    np.testing.assert_allclose(model.jnt_range[:, 1], fr3.Q_MAX)
    np.testing.assert_allclose(model.jnt_actfrcrange[:, 1], fr3.TAU_MAX)
    assert model.opt.timestep == pytest.approx(0.001)
    masses = [model.body(f"fr3_link{i}").mass[0] for i in range(8)]
    np.testing.assert_allclose(masses, [2.3966, 2.9275, 2.9355, 2.2449, 2.6156, 2.3271, 1.8170, 0.6271])


def test_gravity_compensated_arm_rests_where_the_hand_holds_it():
    from skillbank.sim.teaching import teach

    start = fr3.forward_kinematics(fr3.Q_HOME)[:3, 3]
    log = teach(np.tile(start, (1500, 1)))  # 1.5 s with the hand held still
    drift = np.linalg.norm(log.tcp_position - start, axis=1)
    assert drift.max() < 1e-3
    assert np.abs(log.wrench[:, :3]).max() < 2.0  # the hand hardly pushes: gravity is compensated


def test_inverse_kinematics_round_trip_and_unreachable_target():
    for target in ([0.5, 0.1, 0.25], [0.4, -0.2, 0.15], [0.6, 0.0, 0.35]):
        q = fr3.inverse_kinematics(target)
        np.testing.assert_allclose(fr3.forward_kinematics(q)[:3, 3], target, atol=5e-4)
        assert fr3.within_limits(q).all()
    with pytest.raises(UnreachableError, match="out of the FR3's reach"):
        fr3.inverse_kinematics([1.2, 0.0, 0.2])


def test_samples_beyond_the_joint_limits_are_counted():
    from skillbank.recordings.state import RobotStateLog

    q = np.tile(fr3.Q_HOME, (5, 1))
    q[1, 3] = fr3.Q_MAX[3] + 0.01  # joint 4 past its upper limit
    q[3, 0] = fr3.Q_MIN[0] - 0.2
    log = RobotStateLog(t=np.arange(5) * 1e-3, tcp_position=np.zeros((5, 3)), q=q)
    assert log.joint_limit_violations() == 2
    assert RobotStateLog(t=np.zeros(1), tcp_position=np.zeros((1, 3))).joint_limit_violations() == 0
