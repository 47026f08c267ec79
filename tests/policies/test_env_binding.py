"""ClassicalPolicy.for_env: the env's action mode (joint or ee) and joint action_scale."""

import gymnasium as gym
import numpy as np
import pytest

import door_gym  # noqa: F401
from policies import ClassicalPolicy


@pytest.mark.parametrize("twist_frame", ["odometry", "base"])
@pytest.mark.parametrize("controller", ["c1", "c2"])
def test_the_ee_mode_action_is_the_pipelines_ee_velocity_in_the_envs_twist_frame(twist_frame, controller):
    """Step by step on the same observations: the ee-mode action is the joint-mode pipeline's planned
    EE velocity (v_des, or its arm share relative to the base), omega_EE in the base's axes and the
    base velocity, divided by the env's max_* speeds and clipped."""
    joint = gym.make("door_gym/RoomDoor-v3")
    ee = gym.make("door_gym/RoomDoor-v3", action_mode="ee_velocity", twist_frame=twist_frame, max_base_speed=0.2)
    p_joint = ClassicalPolicy.for_env(joint, controller=controller)
    p_ee = ClassicalPolicy.for_env(ee, controller=controller)
    assert p_ee.action_mode == "ee_velocity" and p_ee.action_size == 9 and ee.action_space.shape == (9,)
    cfg = ee.unwrapped.config.ee
    obs, _ = joint.reset(seed=4)
    phases, moved_base = set(), 0.0
    for _ in range(60):
        a_joint, _ = p_joint.predict(obs)
        a_ee, _ = p_ee.predict(obs)  # the same observation: the same plan
        d = p_joint.diagnostics
        r_base_ee = p_ee._kinematics[0].ee_rot
        linear = d["v_des_base"] if twist_frame == "odometry" else d["v_arm_base"]
        want = np.concatenate([linear / cfg.max_linear_speed, r_base_ee @ d["omega_ee"] / cfg.max_angular_speed,
                               d["base_velocity"][:2] / cfg.max_base_speed, [d["base_velocity"][2] / cfg.max_base_yaw_rate]])
        np.testing.assert_allclose(a_ee, np.clip(want, -1, 1), atol=1e-6)
        phases.add(d["phase"])
        moved_base = max(moved_base, float(np.abs(a_ee[6:8]).max()))
        obs, _, term, trunc, _ = joint.step(a_joint)
        if term or trunc:
            break
    assert {"probing", "startup"} <= phases
    assert (moved_base > 0.01) == (controller == "c2")  # c1: the base stays (zero base velocity)


def test_the_ee_mode_refuses_speeds_that_cannot_express_the_pull():
    slow = gym.make("door_gym/Drawer-v3", action_mode="ee_velocity", max_linear_speed=0.05)
    with pytest.raises(ValueError, match="max_linear_speed.*VelocityProfileConfig"):
        ClassicalPolicy.for_env(slow)


def test_the_classical_policy_drives_the_ee_mode():
    env = gym.make("door_gym/Drawer-v3", action_mode="ee_velocity")
    from door_gym_lab.episode import play_episode

    out = play_episode(env, ClassicalPolicy.for_env(env), seed=3)
    assert out.success, out.outcome


def test_the_classical_policy_scales_its_action_to_the_envs_action_scale():
    """The same physical command: at action_scale 0.5 the normalized action is twice as large
    (clipped), step after step of the same episode."""
    full = gym.make("door_gym/Drawer-v2")
    half = gym.make("door_gym/Drawer-v2", action_scale=0.5)
    p_full, p_half = ClassicalPolicy.for_env(full), ClassicalPolicy.for_env(half)
    obs, _ = full.reset(seed=0)
    obs_half, _ = half.reset(seed=0)
    largest = 0.0
    for _ in range(15):
        a_full, _ = p_full.predict(obs)
        a_half, _ = p_half.predict(obs_half)
        np.testing.assert_allclose(a_half, np.clip(2.0 * a_full, -1.0, 1.0), atol=1e-3)
        largest = max(largest, float(np.abs(a_full).max()))
        obs, *_ = full.step(a_full)
        obs_half, *_ = half.step(a_half)
    assert largest > 0.01  # the policy did move
