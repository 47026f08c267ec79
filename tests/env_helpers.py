"""Helpers shared by the env tests (seeded rollouts, deep equality of observations and infos)."""

import numpy as np


def rollout(env, seed, n=30, action_seed=0):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = [(obs, 0.0, info)]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(rng.uniform(-0.05, 0.05, 10))
        out.append((obs, r, info))
        if term or trunc:
            break
    return out


def assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            assert_same(a[k], b[k])
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            assert_same(x, y)
    else:
        assert a == b


def check_random_action_health(env, seed, steps):
    """Violent random actions (safety limits off in ``env``): finite rewards and observations, no
    physics failure and no MuJoCo warning; resets on episode end."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 10))
        assert np.isfinite(r) and all(np.all(np.isfinite(v)) for v in obs.values())
        assert info["failure_reason"] != "physics_unstable"
        assert all(w.number == 0 for w in env.data.warning), [w.number for w in env.data.warning]
        if term or trunc:
            env.reset(seed=int(rng.integers(1 << 30)))


def run_oracle(env, seed=0):
    """The privileged oracle from ``reset(seed)`` until the env ends the episode (its own time
    limit at the latest), through the project's episode runner; returns the last info."""
    from door_gym.oracle import OraclePolicy
    from door_gym_lab.episode import play_episode

    return play_episode(env, OraclePolicy(), seed).final_info
