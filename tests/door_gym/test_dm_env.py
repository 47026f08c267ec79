"""The dm_env adapter: dm_env's own conformance mixin, specs, seeding, LAST-step discounts, errors."""

import gymnasium as gym
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import StepType, specs, test_utils
from gymnasium import spaces

import door_gym
from door_gym.dm_env_adapter import DmEnvAdapter, make_dm_env

DRAWER = door_gym.FAMILY_TO_ID["drawer"]
SLIDING_LID = door_gym.FAMILY_TO_ID["sliding_lid"]


# ------------------------------------------------- dm_env.test_utils.EnvironmentTestMixin, unmodified
class _SmallRandomActions:
    """Overrides the mixin's documented hook: 40 small random actions. With ``max_episode_steps=6``
    episodes end by truncation inside the sequence (the mixin's default action, all -1, ends them
    by termination within a few steps), so the contract around LAST -> FIRST is checked too."""

    def make_action_sequence(self):
        spec = self.environment.action_spec()
        rng = np.random.default_rng(0)
        for _ in range(40):
            yield (0.1 * rng.uniform(spec.minimum, spec.maximum)).astype(spec.dtype)


class DrawerDmEnvTest(_SmallRandomActions, test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return make_dm_env(DRAWER, seed=0, max_episode_steps=6)


class DrawerFlatObsDmEnvTest(_SmallRandomActions, test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return make_dm_env(DRAWER, seed=1, max_episode_steps=6, flat_obs=True)


class SlidingLidDmEnvTest(_SmallRandomActions, test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return make_dm_env(SLIDING_LID, seed=2, max_episode_steps=6)


class DrawerEEModeDmEnvTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """The ee action mode, with the mixin's own default actions (uniform over the action spec);
    ``max_episode_time=0.3`` s: episodes end by the env's own truncation inside the sequence."""

    def make_object_under_test(self):
        return make_dm_env(DRAWER, seed=3, action_mode="ee_velocity", max_episode_time=0.3)


# ------------------------------------------------------------------------------------ plain tests
def small_actions(n, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-0.05, 0.05, 10).astype(np.float32) for _ in range(n)]


def test_specs_match_spaces_and_observations():
    env = make_dm_env(DRAWER, seed=0)
    space = env.gym_env.observation_space
    obs_spec = env.observation_spec()
    assert isinstance(obs_spec, dict) and obs_spec.keys() == space.spaces.keys()
    for key, spec in obs_spec.items():
        assert spec.shape == space[key].shape and spec.dtype == np.float32
    # finite Box -> BoundedArray with the Box's bounds, unbounded Box -> Array
    assert isinstance(obs_spec["arm_qpos"], specs.BoundedArray)
    np.testing.assert_array_equal(obs_spec["arm_qpos"].minimum, space["arm_qpos"].low)
    assert type(obs_spec["arm_qvel"]) is specs.Array
    assert env.action_spec() == specs.BoundedArray((10,), np.float32, -1.0, 1.0)
    assert env.reward_spec() == specs.Array((), np.float64)
    assert env.discount_spec() == specs.BoundedArray((), np.float64, 0.0, 1.0)

    ts = env.reset()
    for action in small_actions(5):
        for key, spec in obs_spec.items():
            value = ts.observation[key]
            assert isinstance(value, np.ndarray) and value.dtype == spec.dtype and value.shape == spec.shape
            spec.validate(value)
        ts = env.step(action)
    env.reward_spec().validate(ts.reward)
    env.discount_spec().validate(ts.discount)
    env.close()

    flat = make_dm_env(SLIDING_LID, seed=0, flat_obs=True)
    spec = flat.observation_spec()
    assert isinstance(spec, specs.BoundedArray)  # partly bounded: +-inf kept in the other entries
    assert spec.shape == (41,) and spec.dtype == np.float32
    ts = flat.reset()
    assert ts.observation.dtype == np.float32
    spec.validate(ts.observation)
    spec.validate(flat.step(small_actions(1)[0]).observation)
    flat.close()


def rollout(env, actions):
    out = []
    ts = env.reset()
    out.append((ts.step_type, ts.observation, ts.reward))
    for action in actions:
        ts = env.step(action)
        out.append((ts.step_type, ts.observation, ts.reward))
    return out


def test_same_seed_same_episodes_other_seed_differs():
    # max_episode_steps=7: 20 steps span three episodes, all fixed by the construction seed.
    a = rollout(make_dm_env(DRAWER, seed=5, max_episode_steps=7), small_actions(20))
    b = rollout(make_dm_env(DRAWER, seed=5, max_episode_steps=7), small_actions(20))
    assert [t for t, _, _ in a].count(StepType.FIRST) == 3
    for (ta, oa, ra), (tb, ob, rb) in zip(a, b, strict=True):
        assert ta == tb and ra == rb
        assert oa.keys() == ob.keys()
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key])
    c = rollout(make_dm_env(DRAWER, seed=6, max_episode_steps=7), small_actions(20))
    assert not np.array_equal(a[0][1]["arm_qpos"], c[0][1]["arm_qpos"])


def test_truncation_discount_one_then_new_episode():
    env = make_dm_env(DRAWER, seed=0, max_episode_steps=3)
    ts = env.reset()
    assert ts.first() and ts.reward is None and ts.discount is None
    assert env.last_info["grasp_contacts"] == 2
    types = [env.step(a) for a in small_actions(3)]
    assert [t.step_type for t in types] == [StepType.MID, StepType.MID, StepType.LAST]
    assert [t.discount for t in types] == [1.0, 1.0, 1.0]
    assert not env.last_info["is_success"] and env.last_info["failure_reason"] is None
    ts = env.step(small_actions(1)[0])  # step after LAST: action ignored, new episode
    assert ts.first() and ts.reward is None
    assert env.step(small_actions(1)[0]).mid()
    env.close()


def test_termination_discount_zero():
    env = make_dm_env(SLIDING_LID, seed=0)
    env.reset()
    for _ in range(50):  # full-scale actions lose the grasp within a few steps
        ts = env.step(-np.ones(10, np.float32))
        if ts.last():
            break
    assert ts.last() and ts.discount == 0.0 and isinstance(ts.reward, float)
    assert env.last_info["failure_reason"] is not None
    assert env.step(np.zeros(10, np.float32)).first()
    env.close()


class _DiscreteEnv(gym.Env):
    observation_space = spaces.Discrete(3)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return 0, {}

    def step(self, action):
        return 0, 0.0, False, False, {}


def test_unsupported_space_raises_value_error():
    with pytest.raises(ValueError, match=r"unsupported Gymnasium space Discrete\(3\)"):
        DmEnvAdapter(_DiscreteEnv())
    env = _DiscreteEnv()
    env.observation_space = spaces.Dict({"pos": spaces.Box(-1, 1, (2,)), "mode": spaces.MultiBinary(4)})
    with pytest.raises(ValueError, match=r"MultiBinary\(4\).*'observation/mode'"):
        DmEnvAdapter(env)


def test_close_closes_gym_env():
    closed = []

    class _Env(_DiscreteEnv):
        observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

        def close(self):
            closed.append(True)

    with DmEnvAdapter(_Env()) as env:
        assert env.observation_spec() == specs.BoundedArray((2,), np.float32, -1.0, 1.0)
    assert closed == [True]
