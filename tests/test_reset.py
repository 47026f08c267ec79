"""Reset placement: the joint-limit-aware IK, checked against dm_control's IK where limits are idle."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.utils import inverse_kinematics  # noqa: E402

from door_gym.config import EnvConfig  # noqa: E402
from door_gym.model.mechanisms import nominal_params  # noqa: E402
from door_gym.model.robot import ARM_JOINTS, PANDA_Q_MAX, PANDA_Q_MIN  # noqa: E402
from door_gym.model.scene import SceneIndices, build_scene  # noqa: E402
from door_gym.reset import grasp_reference, grasp_rotation, projected_ik  # noqa: E402


def _scene():
    model, mech = build_scene(EnvConfig().robot, nominal_params("drawer"), np.zeros(3), 0.0)
    return model, mech, SceneIndices.from_model(model, mech)


def test_projected_ik_reaches_the_same_pose_as_dm_control():
    model, mech, idx = _scene()
    r = idx.robot
    physics = dm_mujoco.Physics.from_model(dm_mujoco.wrapper.MjModel(model))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    p_h = data.site_xpos[idx.handle_site].copy()
    r_h = data.site_xmat[idx.handle_site].reshape(3, 3).copy()
    target_rot = grasp_rotation(grasp_reference(r_h, np.array([1.0, 0.0, 0.0])), np.radians(30), False)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, target_rot.flatten())
    seed = np.array([0.0, 0.2, 0.0, -2.3, -1.8, 1.9, -0.6])
    for d in (data, physics.data.ptr):
        d.qpos[:] = model.qpos0
        d.qpos[r.base_qpos] = [p_h[0] + 0.75, p_h[1], np.pi]
        d.qpos[r.arm_qpos] = seed
    res = inverse_kinematics.qpos_from_site_pose(physics, "grasp_site", target_pos=p_h, target_quat=quat,
                                                 joint_names=list(ARM_JOINTS), tol=1e-12, max_steps=200)
    assert res.success
    wide = (PANDA_Q_MIN - 10.0, PANDA_Q_MAX + 10.0)  # limits far away: the same problem as dm_control's
    assert projected_ik(model, data, idx, p_h, target_rot, *wide, max_steps=200)
    for q in (res.qpos[r.arm_qpos], data.qpos[r.arm_qpos]):
        check = mujoco.MjData(model)
        check.qpos[:] = data.qpos
        check.qpos[r.arm_qpos] = q
        mujoco.mj_kinematics(model, check)
        np.testing.assert_allclose(check.site_xpos[r.grasp_site], p_h, atol=1e-5)
        np.testing.assert_allclose(check.site_xmat[r.grasp_site].reshape(3, 3), target_rot, atol=1e-4)


def test_projected_ik_respects_the_joint_limits():
    model, mech, idx = _scene()
    r = idx.robot
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    p_h = data.site_xpos[idx.handle_site].copy()
    r_h = data.site_xmat[idx.handle_site].reshape(3, 3).copy()
    lo, hi = PANDA_Q_MIN + 0.1, PANDA_Q_MAX - 0.1
    rng = np.random.default_rng(0)
    solved = 0
    for _ in range(10):
        data.qpos[:] = model.qpos0
        data.qpos[r.base_qpos] = [p_h[0] + 0.75, p_h[1], np.pi]
        data.qpos[r.arm_qpos] = rng.uniform(lo, hi)
        ok = projected_ik(model, data, idx, p_h, grasp_rotation(r_h, 0.0, False), lo, hi)
        q = data.qpos[r.arm_qpos]
        assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)
        solved += ok
    assert solved >= 1
