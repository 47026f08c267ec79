"""door_gym.vector: AsyncVectorEnv workers pinned to CPUs, the same episodes as Gymnasium's worker."""

import os
from functools import partial

import gymnasium as gym
import numpy as np
import pytest

import door_gym  # noqa: F401
from door_gym.vector import pin_to_cpu, pinned_worker

CAN_PIN = hasattr(os, "sched_setaffinity")


class _Affinity(gym.Wrapper):
    """Reports the CPUs its process may run on (read through ``AsyncVectorEnv.get_attr``)."""

    @property
    def affinity(self):
        return sorted(os.sched_getaffinity(0))


def _make():
    return _Affinity(gym.make("door_gym/AnyMechanism-v2", action_mode="ee_velocity", flat_obs=True))


def _rollout(worker, steps: int = 40):
    envs = gym.vector.AsyncVectorEnv([_make, _make], worker=worker)
    try:
        rng = np.random.default_rng(0)
        out = [envs.reset(seed=[3, 4])]
        for _ in range(steps):
            out.append(envs.step(rng.uniform(-1, 1, envs.action_space.shape)))
        return out, envs.get_attr("affinity")
    finally:
        envs.close()


def _assert_same_info(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], dict):
            _assert_same_info(a[key], b[key])
        else:
            np.testing.assert_array_equal(a[key], b[key])


def test_pinned_workers_give_the_episodes_of_gymnasiums_worker():
    pinned, _ = _rollout(pinned_worker)
    plain, _ = _rollout(None)
    ended = 0
    for a, b in zip(pinned, plain):
        for x, y in zip(a[:-1], b[:-1]):  # observations, rewards, terminated, truncated
            np.testing.assert_array_equal(x, y)
        _assert_same_info(a[-1], b[-1])
        if len(a) == 5:
            ended += int(np.sum(a[2] | a[3]))
    assert ended > 0  # the comparison went through an autoreset


@pytest.mark.skipif(not CAN_PIN, reason="no os.sched_setaffinity on this platform")
def test_each_pinned_worker_runs_on_one_cpu_of_the_parents():
    allowed = sorted(os.sched_getaffinity(0))
    _, affinity = _rollout(pinned_worker, steps=1)
    assert [len(a) for a in affinity] == [1, 1]
    assert [a[0] for a in affinity] == [allowed[i % len(allowed)] for i in range(2)]
    _, unpinned = _rollout(None, steps=1)
    assert list(unpinned) == [allowed, allowed]


@pytest.mark.skipif(not CAN_PIN, reason="no os.sched_setaffinity on this platform")
def test_pin_to_cpu_wraps_around_the_allowed_cpus():
    allowed = sorted(os.sched_getaffinity(0))
    try:
        assert pin_to_cpu(len(allowed) + 1) == allowed[1 % len(allowed)]
        assert sorted(os.sched_getaffinity(0)) == [allowed[1 % len(allowed)]]
    finally:
        os.sched_setaffinity(0, allowed)


@pytest.mark.parametrize("index", [-1, 1.0, True, "0"])
def test_pin_to_cpu_rejects_a_bad_index(index):
    with pytest.raises(ValueError, match="index"):
        pin_to_cpu(index)


def test_make_vec_takes_the_pinned_worker():
    envs = gym.make_vec("door_gym/Drawer-v2", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"worker": pinned_worker}, action_mode="ee_velocity", flat_obs=True,
                        step_info="minimal")
    try:
        obs, _ = envs.reset(seed=0)
        obs, reward, *_ = envs.step(np.zeros(envs.action_space.shape))
        assert obs.shape == (2, envs.single_observation_space.shape[0]) and reward.shape == (2,)
    finally:
        envs.close()


def test_a_partial_env_fn_pickles_into_pinned_workers_under_spawn():
    envs = gym.vector.AsyncVectorEnv([partial(gym.make, "door_gym/Drawer-v2", step_info="minimal")] * 2,
                                     worker=pinned_worker, context="spawn")
    try:
        envs.reset(seed=1)
        _, reward, *_ = envs.step(np.zeros(envs.action_space.shape))
        assert np.all(np.isfinite(reward))
    finally:
        envs.close()
