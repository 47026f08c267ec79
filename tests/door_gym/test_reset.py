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


def test_frankik_forward_kinematics_is_our_grasp_site_and_its_ik_takes_the_flange():
    """frankik's frames against ours: fk(q) is the grasp site (TCP) in link0; ik_full takes the
    flange pose, i.e. the TCP pose times TCP_TO_FLANGE, and its solutions reproduce the pose."""
    import frankik

    from door_gym.model.kinematics import RobotKinematics
    from door_gym.model.robot import RobotConfig
    from door_gym.reset import TCP_TO_FLANGE, analytic_ik_candidates

    rk = RobotKinematics()
    mount = np.asarray(RobotConfig().arm_mount)
    rng = np.random.default_rng(0)
    recovered = 0
    for _ in range(10):
        q = rng.uniform(PANDA_Q_MIN, PANDA_Q_MAX)
        rk.update(q)
        tcp = np.eye(4)
        tcp[:3, :3], tcp[:3, 3] = rk.ee_rot, rk.ee_pos - mount
        np.testing.assert_allclose(frankik.fk(q), tcp, atol=1e-12)
        sols = frankik.ik_full(tcp @ TCP_TO_FLANGE, q, float(q[6]))
        good = sols[np.isfinite(sols).all(axis=1)]
        recovered += bool(len(good)) and np.min(np.abs(good - q).max(axis=1)) < 1e-6
        for cand in list(good) + list(analytic_ik_candidates(tcp, PANDA_Q_MIN, PANDA_Q_MAX)[:3]):
            rk.update(cand)
            np.testing.assert_allclose(rk.ee_pos - mount, tcp[:3, 3], atol=1e-8)
            np.testing.assert_allclose(rk.ee_rot, tcp[:3, :3], atol=1e-8)
    # every returned solution reaches the pose; the sampled q itself is among them unless frankik's
    # branch selection (by q_actual) picked others of the same q7
    assert recovered >= 5, recovered


def test_analytic_placement_draws_the_same_mechanism_and_first_base_pose_as_v1():
    """Same seed, both placements: the mechanism and the first try's draws (distance, lateral, yaw,
    misalignment) are the same; the grasp is closed and within the joint margins."""
    from door_gym.env import DoorEnv

    for family in ("drawer", "room_door", "sliding_lid"):
        v1 = DoorEnv(family=family, placement="ik_search", settle_time=0.3, finger_gap=0.003)
        v2 = DoorEnv(family=family)
        for seed in range(4):
            _, i1 = v1.reset(seed=seed)
            _, i2 = v2.reset(seed=seed)
            assert i1["mechanism"] == i2["mechanism"]
            if v1.placement.tries == v2.placement.tries == 1:
                for name in ("distance", "lateral", "yaw_offset", "misalignment"):
                    assert getattr(v1.placement, name) == getattr(v2.placement, name)
            assert i2["grasp_contacts"] == 2
            q = v2.data.qpos[v2._idx.robot.arm_qpos]
            m = v2.config.reset.joint_margin
            assert np.all(q >= PANDA_Q_MIN + m - 1e-3) and np.all(q <= PANDA_Q_MAX - m + 1e-3)


def test_a_reused_structure_gives_the_same_episode_as_a_fresh_env():
    """The MjData reuse across resets of the same structure is invisible: the second episode of an
    env equals the first episode of a fresh env on that seed."""
    from door_gym.env import DoorEnv
    from tests.env_helpers import assert_same, rollout

    env = DoorEnv(family="cabinet_door")
    rollout(env, 10)
    assert_same(rollout(env, 11), rollout(DoorEnv(family="cabinet_door"), 11))
