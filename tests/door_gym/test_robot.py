"""The robot model: DH kinematics, limits, wrist sensor, impedance actuation."""

import mujoco
import numpy as np
import pytest

from door_gym.model.kinematics import RobotKinematics
from door_gym.model.robot import (
    PANDA_Q_MAX, PANDA_Q_MIN, PANDA_TCP_OFFSET, RobotConfig, RobotIndices, build_robot_model, dh_forward_kinematics,
)


@pytest.fixture(scope="module")
def robot():
    model = build_robot_model()
    return model, mujoco.MjData(model), RobotIndices.from_model(model)


def test_fk_matches_dh_table(robot):
    model, data, idx = robot
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(PANDA_Q_MIN, PANDA_Q_MAX)
        data.qpos[idx.arm_qpos] = q
        mujoco.mj_kinematics(model, data)
        r0 = data.xmat[idx.link0_body].reshape(3, 3)
        p0 = data.xpos[idx.link0_body]
        t = dh_forward_kinematics(q)
        flange_pos = r0.T @ (data.xpos[idx.hand_body] - p0)
        np.testing.assert_allclose(flange_pos, t[:3, 3], atol=1e-6)
        # Hand z = flange z; TCP 0.1034 m beyond the flange along it.
        rh = r0.T @ data.xmat[idx.hand_body].reshape(3, 3)
        np.testing.assert_allclose(rh[:, 2], t[:3, 2], atol=1e-6)
        tcp = r0.T @ (data.site_xpos[idx.grasp_site] - p0)
        np.testing.assert_allclose(tcp, t[:3, 3] + PANDA_TCP_OFFSET * t[:3, 2], atol=1e-6)


def test_joint_limits_match_datasheet(robot):
    model, _, idx = robot
    rng = model.jnt_range[[model.joint(f"joint{i}").id for i in range(1, 8)]]
    np.testing.assert_allclose(rng[:, 0], PANDA_Q_MIN)
    np.testing.assert_allclose(rng[:, 1], PANDA_Q_MAX)


def test_link_masses_are_the_published_ones(robot):
    model, _, _ = robot
    masses = [model.body_mass[model.body(f"link{i}").id] for i in range(1, 8)]
    np.testing.assert_allclose(masses, [4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522], rtol=1e-5)


def test_jacobian_matches_finite_differences():
    kin = RobotKinematics()
    q = np.array([0.1, -0.5, 0.2, -2.0, 0.1, 1.8, 0.5])
    kin.update(q)
    j = kin.jacobian()
    p0, r0 = kin.ee_pos, kin.ee_rot
    eps = 1e-6
    for i in range(7):
        dq = q.copy()
        dq[i] += eps
        kin.update(dq)
        np.testing.assert_allclose((kin.ee_pos - p0) / eps, j[:3, i], atol=1e-5)
        dr = kin.ee_rot @ r0.T
        omega = np.array([dr[2, 1] - dr[1, 2], dr[0, 2] - dr[2, 0], dr[1, 0] - dr[0, 1]]) / (2 * eps)
        np.testing.assert_allclose(omega, j[3:, i], atol=1e-5)


def test_impedance_holds_pose_under_gravity(robot):
    """Gravity compensation + Kp/Kd: with zero velocity command the arm stays put."""
    model, _, idx = robot
    data = mujoco.MjData(model)
    q = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.7])
    data.qpos[idx.arm_qpos] = q
    data.act[model.actuator_actadr[idx.arm_p_act]] = q
    mujoco.mj_step(model, data, nstep=500)
    np.testing.assert_allclose(data.qpos[idx.arm_qpos], q, atol=2e-3)
    assert all(w.number == 0 for w in data.warning)


def test_velocity_command_is_tracked(robot):
    model, _, idx = robot
    data = mujoco.MjData(model)
    q = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.9, 0.7])
    data.qpos[idx.arm_qpos] = q
    data.act[model.actuator_actadr[idx.arm_p_act]] = q
    qdot = np.array([0.2, -0.1, 0.1, 0.2, -0.2, 0.1, 0.3])
    data.ctrl[idx.arm_p_act] = qdot
    data.ctrl[idx.arm_d_act] = qdot
    mujoco.mj_step(model, data, nstep=250)  # 0.5 s
    np.testing.assert_allclose(data.qvel[idx.arm_dof], qdot, atol=0.02)
    np.testing.assert_allclose(data.qpos[idx.arm_qpos], q + 0.5 * qdot, atol=0.02)


def test_invalid_robot_config():
    with pytest.raises(ValueError, match="grasp_force"):
        RobotConfig(grasp_force=-1.0)
    with pytest.raises(ValueError, match="kp"):
        RobotConfig(kp=(1.0, 2.0))
