"""The episode runner (door_gym_lab/episode.py): its outcome vocabulary (success, the step limit, an env
failure, a policy error, a failed placement), the observers' calls and their order, the reset retry
rule, seeded reproducibility; and the family order of the tables (door_gym_lab/names.py)."""

import gymnasium as gym
import numpy as np
import pytest

from door_gym.env import FAILURE_REASONS as ENV_FAILURE_REASONS
from door_gym.env import DoorEnv
from door_gym.model.mechanisms import FAMILY_SPECS
from door_gym.oracle import OraclePolicy
from door_gym_lab import episode as EP


class _ScriptedEnv(gym.Env):
    """Ends at step ``end_at`` with ``is_success`` or ``failure``, else truncates at ``limit``; its
    reset raises RuntimeError (no placement) for the seeds in ``bad_seeds``."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)

    def __init__(self, end_at=None, failure=None, limit=10, bad_seeds=()):
        self.end_at, self.failure, self.limit, self.bad_seeds = end_at, failure, limit, set(bad_seeds)
        self.reset_seeds, self.closed, self.k = [], False, 0

    def reset(self, *, seed=None, options=None):
        self.reset_seeds.append(seed)
        if seed in self.bad_seeds:
            raise RuntimeError(f"no feasible placement for seed {seed}")
        self.k = 0
        return np.array([0.0, float(seed)]), {"wall_map": {"segments": "w"}, "options": options}

    def step(self, action):
        self.k += 1
        end = self.end_at is not None and self.k >= self.end_at
        info = {"is_success": end and self.failure is None, "failure_reason": self.failure if end else None}
        return np.array([float(self.k), 0.0]), 1.0, end, self.k >= self.limit and not end, info

    def close(self):
        self.closed = True


class _Zero:
    """SB3-style policy: zero actions; records its calls."""

    def __init__(self, fail_at=None, shape=(3,)):
        self.fail_at, self.shape, self.calls, self.n = fail_at, shape, [], 0

    def reset(self):
        self.calls.append("reset")

    def set_wall_map(self, wall_map):
        self.calls.append(("wall_map", wall_map))

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.calls.append(("predict", bool(episode_start[0])))
        self.n += 1
        if self.n == self.fail_at:
            raise ValueError("boom")
        return np.zeros(self.shape), state


class _Log(EP.EpisodeObserver):
    def __init__(self, log):
        self.log = log

    def on_reset(self, env, obs, info):
        self.log.append(("reset", float(obs[1])))

    def on_step(self, env, step):
        self.log.append(("step", step.index, float(step.obs_before[0]), float(step.obs[0])))

    def on_end(self, outcome):
        self.log.append(("end", outcome.outcome))


def test_success_is_success_with_no_failure_reason():
    out = EP.play_episode(_ScriptedEnv(end_at=4), _Zero(), seed=7)
    assert out.outcome == "success" and out.success and out.failure_reason is None
    assert out.steps == 4 and out.terminated and not out.truncated and out.error is None
    assert out.episode_return == 4.0 and out.env_seed == 7 and out.reset_attempts == 1


def test_step_limit_is_not_opened():
    env_limit = EP.play_episode(_ScriptedEnv(limit=6), _Zero(), seed=0)
    assert env_limit.outcome == "not_opened" and env_limit.truncated and env_limit.steps == 6
    runner_limit = EP.play_episode(_ScriptedEnv(limit=100), _Zero(), seed=0, max_steps=3)
    assert runner_limit.outcome == "not_opened" and runner_limit.truncated and runner_limit.steps == 3
    assert runner_limit.failure_reason == "not_opened"


@pytest.mark.parametrize("reason", ENV_FAILURE_REASONS)
def test_env_failure_is_the_env_reason(reason):
    out = EP.play_episode(_ScriptedEnv(end_at=2, failure=reason), _Zero(), seed=0)
    assert out.outcome == reason == out.env_failure_reason and out.terminated and out.steps == 2


def test_a_raising_policy_is_a_policy_error_not_an_exception():
    out = EP.play_episode(_ScriptedEnv(limit=10), _Zero(fail_at=3), seed=0)
    assert out.outcome == "policy_error" and out.error == "ValueError: boom"
    assert out.steps == 2 and not out.terminated and not out.truncated
    wrong_size = EP.play_episode(_ScriptedEnv(limit=10), _Zero(shape=(4,)), seed=0)
    assert wrong_size.outcome == "policy_error" and wrong_size.steps == 0 and "ValueError" in wrong_size.error


def test_failed_placements_retry_with_derived_seeds_then_reset_failed():
    seed = 11
    retry = {EP.reset_seed(seed, k) for k in range(2)}
    env = _ScriptedEnv(end_at=1, bad_seeds=retry)
    out = EP.play_episode(env, _Zero(), seed)
    assert out.success and out.reset_attempts == 3 and out.env_seed == EP.reset_seed(seed, 2)
    assert env.reset_seeds == [EP.reset_seed(seed, k) for k in range(3)] and env.reset_seeds[0] == seed

    made = []

    def make_env():
        made.append(_ScriptedEnv(bad_seeds={EP.reset_seed(seed, k) for k in range(EP.RESET_ATTEMPTS)}))
        return made[-1]

    log = []
    first = make_env()
    out = EP.play_episode(first, _Zero(), seed, (_Log(log),), make_env=make_env, close=True)
    assert out.outcome == "reset_failed" and out.steps == 0 and out.reset_attempts == EP.RESET_ATTEMPTS
    assert "no feasible placement" in out.error and log == [("end", "reset_failed")]
    assert len(made) == EP.RESET_ATTEMPTS and all(e.closed for e in made)  # a fresh env per attempt


def test_observers_and_policy_hooks_are_called_in_order():
    log, pol = [], _Zero()
    env = _ScriptedEnv(end_at=2)
    out = EP.play_episode(env, pol, 5, (_Log(log),), options=lambda env_seed: {"seed_seen": env_seed})
    assert log == [("reset", 5.0), ("step", 0, 0.0, 1.0), ("step", 1, 1.0, 2.0), ("end", "success")]
    assert pol.calls == ["reset", ("wall_map", {"segments": "w"}), ("predict", True), ("predict", False)]
    assert out.reset_info["options"] == {"seed_seen": 5}


def test_act_policies_get_obs_and_info():
    seen = []

    class Act:
        def act(self, obs, info):
            seen.append(sorted(info))
            return np.zeros(3)

    assert EP.play_episode(_ScriptedEnv(end_at=2), Act(), 0).success
    assert seen[0] == ["options", "wall_map"] and seen[1] == ["failure_reason", "is_success"]
    with pytest.raises(TypeError):
        EP.play_episode(_ScriptedEnv(), object(), 0)


def test_bad_arguments_name_the_field():
    with pytest.raises(ValueError, match="reset_attempts"):
        EP.play_episode(_ScriptedEnv(), _Zero(), 0, reset_attempts=0)
    with pytest.raises(ValueError, match="max_steps"):
        EP.play_episode(_ScriptedEnv(), _Zero(), 0, max_steps=-1)


def test_classify_orders_the_reasons():
    assert EP.classify(True) == "success"
    assert EP.classify(True, error="E") == "policy_error"  # a policy error is never a success
    assert EP.classify(False, env_reason="grasp_lost", policy_failure="infeasible_qp") == "infeasible_qp"
    assert EP.classify(False, env_reason="grasp_lost") == "grasp_lost"
    assert EP.classify(False) == "not_opened"
    assert EP.OUTCOMES == {"success", *ENV_FAILURE_REASONS, "infeasible_qp", "not_opened", "policy_error", "reset_failed"}


def test_oracle_opens_a_drawer_reproducibly_on_the_real_env():
    class Trace(EP.EpisodeObserver):
        def __init__(self):
            self.obs = []

        def on_step(self, env, step):
            self.obs.append(np.concatenate([np.ravel(step.obs[k]) for k in sorted(step.obs)]))

    runs = []
    for _ in range(2):
        trace = Trace()
        out = EP.play_episode(DoorEnv(family="drawer"), OraclePolicy(), 2, (trace,), max_steps=200, close=True)
        runs.append((out, np.array(trace.obs)))
    (a, obs_a), (b, obs_b) = runs
    assert a.outcome == b.outcome == "success" and a.steps == b.steps == len(obs_a)
    np.testing.assert_array_equal(obs_a, obs_b)
    short = EP.play_episode(DoorEnv(family="drawer"), OraclePolicy(), 2, max_steps=5, close=True)
    assert short.outcome == "not_opened" and short.steps == 5


def test_family_order_is_the_thesis_order_then_the_other_families():
    from door_gym_lab import evaluate, names, plots

    assert names.FAMILY_ORDER == ("dishwasher", "drawer", "room_door", "sliding_door", "sliding_lid", "cabinet_door")
    assert set(names.FAMILY_ORDER) == set(FAMILY_SPECS) and len(names.FAMILY_ORDER) == len(FAMILY_SPECS)
    assert names.THESIS_FAMILIES == names.FAMILY_ORDER[:5]
    assert evaluate.FAMILY_ORDER is names.FAMILY_ORDER and plots.FAMILY_ORDER is names.FAMILY_ORDER
    assert names.FAMILY_SYMBOL["cabinet_door"] == "m6"
