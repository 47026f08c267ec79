"""RobotKinematics.update computes only part of MuJoCo's forward pass: check it gives the very
values of the full mj_fwdPosition + mj_fwdVelocity (pose, Jacobian, bias torques, and the lazily
completed mass matrix and gravity torques)."""

import mujoco
import numpy as np

from door_gym.model.kinematics import RobotKinematics
from door_gym.model.robot import PANDA_Q_MAX, PANDA_Q_MIN


def _full(kin, q, qdot):
    """The same quantities from a fresh MjData with the complete forward pass."""
    m, r = kin.model, kin.idx
    d = mujoco.MjData(m)
    d.qpos[r.arm_qpos] = q
    if qdot is not None:
        d.qvel[r.arm_dof] = qdot
    mujoco.mj_fwdPosition(m, d)
    mujoco.mj_fwdVelocity(m, d)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jp, jr, r.grasp_site)
    mass = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, mass)
    dof = r.arm_dof
    return {
        "ee_pos": d.site_xpos[r.grasp_site].copy(),
        "ee_rot": d.site_xmat[r.grasp_site].reshape(3, 3).copy(),
        "jacobian": np.vstack([jp[:, dof], jr[:, dof]]),
        "bias_torque": d.qfrc_bias[dof].copy(),
        "gravity_torque": d.qfrc_gravcomp[dof].copy(),
        "mass_matrix": mass[np.ix_(dof, dof)],
    }


def test_partial_forward_pass_gives_the_full_pass_values():
    kin = RobotKinematics()
    rng = np.random.default_rng(0)
    for trial in range(30):
        q = rng.uniform(PANDA_Q_MIN, PANDA_Q_MAX)
        qdot = None if trial % 3 == 0 else rng.normal(size=7)
        expected = _full(kin, q, qdot)
        kin.update(q, qdot)
        np.testing.assert_array_equal(kin.ee_pos, expected["ee_pos"])
        np.testing.assert_array_equal(kin.ee_rot, expected["ee_rot"])
        np.testing.assert_array_equal(kin.jacobian(), expected["jacobian"])
        np.testing.assert_array_equal(kin.bias_torque(), expected["bias_torque"])
        if trial % 2 == 0:  # the lazily completed terms, in either order
            np.testing.assert_array_equal(kin.mass_matrix(), expected["mass_matrix"])
            np.testing.assert_array_equal(kin.gravity_torque(), expected["gravity_torque"])
        else:
            np.testing.assert_array_equal(kin.gravity_torque(), expected["gravity_torque"])
            np.testing.assert_array_equal(kin.mass_matrix(), expected["mass_matrix"])
        # the completion leaves the fast-path values as they were
        np.testing.assert_array_equal(kin.bias_torque(), expected["bias_torque"])
        np.testing.assert_array_equal(kin.jacobian(), expected["jacobian"])


def test_returned_arrays_are_copies():
    kin = RobotKinematics()
    kin.update(np.zeros(7) + 0.1)
    pos, rot, jac, bias = kin.ee_pos, kin.ee_rot, kin.jacobian(), kin.bias_torque()
    kin.update(np.full(7, -0.3), np.ones(7))
    kin.jacobian()
    for a, b in ((pos, kin.ee_pos), (rot, kin.ee_rot), (jac, kin.jacobian()), (bias, kin.bias_torque())):
        assert not np.shares_memory(a, b) and not np.array_equal(a, b)
