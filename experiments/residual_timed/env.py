"""The training task of the timed experiment: a family drawn per episode, truncated at that family's
``timed``-suite budget (``door_gym_lab.bench.suites.TIMED_BUDGETS``).

The ``timed`` suite scores a policy on the six family ids, each with its own ``max_episode_time``;
an agent trained for it needs the same deadlines on one env. ``door_gym_exp/TimedAnyMechanism-v0``
is ``door_gym/AnyMechanism-v2`` (the same mechanism sampler, a family per episode) whose episode is
truncated after ``ceil(budget / control_dt)`` steps of the drawn family, the step at which the
family's own id truncates with that ``max_episode_time`` (``DoorEnv``'s rule). Use it by id,
``gym.make("experiments.residual_timed.env:door_gym_exp/TimedAnyMechanism-v0")`` (the module is
imported first and registers it), which is the form a training configuration's ``env_id`` takes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import gymnasium as gym
from gymnasium.envs.registration import register, registry

from door_gym_lab.bench.suites import TIMED_BUDGETS

TIMED_ANY_ID = "door_gym_exp/TimedAnyMechanism-v0"
#: ``gym.make`` form that imports this module first (a training config's ``env_id``).
TIMED_ANY_MAKE_ID = f"experiments.residual_timed.env:{TIMED_ANY_ID}"


def budget_steps(budget_s: float, control_dt: float) -> int:
    """Control steps of a ``budget_s`` time limit: ``DoorEnv``'s ``ceil(T / dt)`` (at least 1)."""
    return max(1, int(math.ceil(budget_s / control_dt - 1e-9)))


class FamilyTimeBudget(gym.Wrapper):
    """Truncate each episode after the drawn family's time budget (``budgets``: family -> seconds);
    ``info["time_budget_s"]`` names it. The wrapped env's own limit must not be shorter."""

    def __init__(self, env: gym.Env, budgets: Mapping[str, float] = TIMED_BUDGETS) -> None:
        super().__init__(env)
        bad = {f: t for f, t in budgets.items() if not (isinstance(t, (int, float)) and math.isfinite(t) and t > 0)}
        if bad:
            raise ValueError(f"budgets must map families to positive seconds, got {bad}")
        own = env.unwrapped.max_episode_time
        if own is not None and own < max(budgets.values()):
            raise ValueError(f"the env's own time limit {own} s is shorter than the longest budget {max(budgets.values())} s")
        self.budgets = dict(budgets)
        self._limit = self._t = 0
        self._budget = math.nan

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        family = info["family"]
        if family not in self.budgets:
            raise ValueError(f"no time budget for family {family!r}; budgets: {sorted(self.budgets)}")
        self._budget = float(self.budgets[family])
        self._limit, self._t = budget_steps(self._budget, self.env.unwrapped.dt), 0
        return obs, {**info, "time_budget_s": self._budget}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._t += 1
        if not terminated and self._t >= self._limit:
            truncated = True
        return obs, reward, terminated, truncated, {**info, "time_budget_s": self._budget}


def timed_any_mechanism(**overrides) -> gym.Env:
    """``FamilyTimeBudget(DoorEnv(family="any", max_episode_time=20 s, **overrides))``."""
    from door_gym.env import DoorEnv

    overrides = {"max_episode_time": 20.0, **overrides}
    return FamilyTimeBudget(DoorEnv(family="any", **overrides))


if TIMED_ANY_ID not in registry:
    register(id=TIMED_ANY_ID, entry_point="experiments.residual_timed.env:timed_any_mechanism")
