"""experiments/residual_timed: the training task's per-family deadlines, the constant-rule grid
and the constant rule as a runner policy."""

import json

import gymnasium as gym
import numpy as np
import pytest

import door_gym  # noqa: F401  (registers the ids)
from door_gym.registration import FAMILY_TO_ID
from door_gym_lab.bench.suites import TIMED_BUDGETS, tuning_and_training_seeds
from experiments.residual_timed.env import TIMED_ANY_MAKE_ID, FamilyTimeBudget, budget_steps


def _steps_to_truncation(env, seed):
    obs, info = env.reset(seed=seed)
    zero = np.zeros(env.action_space.shape, np.float32)
    for t in range(1, 1000):
        obs, _, term, trunc, step_info = env.step(zero)
        if term or trunc:
            return t, term, info
    raise AssertionError("no truncation in 1000 steps")


def test_timed_any_mechanism_truncates_at_the_drawn_familys_budget_like_its_own_id():
    env = gym.make(TIMED_ANY_MAKE_ID)
    seen = set()
    for seed in range(6):
        steps, term, info = _steps_to_truncation(env, seed)
        family = info["family"]
        seen.add(family)
        assert info["time_budget_s"] == TIMED_BUDGETS[family] and not term
        assert steps == budget_steps(TIMED_BUDGETS[family], env.unwrapped.dt)
        own = gym.make(FAMILY_TO_ID[family], max_episode_time=TIMED_BUDGETS[family])
        assert _steps_to_truncation(own, seed)[0] == steps  # the family's id with the suite's budget
    assert len(seen) >= 2


def test_family_time_budget_refuses_bad_budgets():
    from door_gym.env import DoorEnv

    with pytest.raises(ValueError, match="positive seconds"):
        FamilyTimeBudget(DoorEnv(family="drawer"), {"drawer": -1.0})
    with pytest.raises(ValueError, match="shorter than the longest budget"):
        FamilyTimeBudget(DoorEnv(family="drawer", max_episode_time=2.0), {"drawer": 4.5})
    env = FamilyTimeBudget(DoorEnv(family="drawer"), {"room_door": 5.0})
    with pytest.raises(ValueError, match="no time budget for family 'drawer'"):
        env.reset(seed=0)
    assert budget_steps(4.5, 0.05) == 90 and budget_steps(4.51, 0.05) == 91 and budget_steps(0.01, 0.05) == 1


def test_the_grid_runs_on_reserved_tuning_seeds_with_the_suites_conditions():
    from experiments.residual_timed.constant_grid import best_factor, grid_tasks

    tasks = grid_tasks("timed", (1.0, 1.5), 3)
    assert len(tasks) == 2 * 6 * 3
    assert {t.seed for t in tasks} <= tuning_and_training_seeds()
    for t in tasks:
        fam = t.family
        assert t.env_id == FAMILY_TO_ID[fam] and json.loads(t.env_kwargs) == {"max_episode_time": TIMED_BUDGETS[fam]}
    strict = grid_tasks("strict", (0.8,), 1)
    assert all(json.loads(t.env_kwargs) == {"max_force": 60.0} for t in strict)
    assert best_factor({0.8: 10, 1.2: 12, 1.4: 12, 1.6: 11}) == 1.2  # ties: the one closer to 1


def test_the_constant_rule_at_k_1_is_the_classical_default_on_the_suite():
    from door_gym_lab.bench.run import run_bench
    from experiments.residual_timed.constant_grid import constant_spec

    a = run_bench(constant_spec(1.0), "timed", episodes=1, workers=1, progress=False)
    b = run_bench("classical:c2", "timed", episodes=1, workers=1, progress=False)
    strip = [{k: e[k] for k in ("env_id", "seed", "outcome", "steps", "peak_force")} for e in a["episodes"]]
    assert strip == [{k: e[k] for k in ("env_id", "seed", "outcome", "steps", "peak_force")} for e in b["episodes"]]
    assert a["policy"]["spec"] == 'experiments.residual_timed.rules:constant_speed{"factor": 1.0}'
    fast = run_bench(constant_spec(1.5), "timed", episodes=1, workers=1, progress=False)
    assert [e["steps"] for e in fast["episodes"]] != [e["steps"] for e in a["episodes"]]
