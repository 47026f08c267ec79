"""ClassicalPolicy.for_env: the env's action mode and joint action_scale."""

import gymnasium as gym
import numpy as np
import pytest

import door_gym  # noqa: F401
from policies import ClassicalPolicy


def test_the_classical_policy_refuses_an_ee_mode_env():
    with pytest.raises(ValueError, match="action_mode"):
        ClassicalPolicy.for_env(gym.make("door_gym/Drawer-v2", action_mode="ee_velocity"))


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
