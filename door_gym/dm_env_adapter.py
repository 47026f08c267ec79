"""A `dm_env <https://github.com/google-deepmind/dm_env>`_ view of door_gym (or any Gymnasium env).

Usage::

    import door_gym
    from door_gym.dm_env_adapter import DmEnvAdapter, make_dm_env

    env = make_dm_env(door_gym.FAMILY_TO_ID["drawer"], seed=0)   # kwargs go to gymnasium.make
    timestep = env.reset()                                      # StepType.FIRST
    while not timestep.last():
        action = policy(timestep.observation)                   # conforms to env.action_spec()
        timestep = env.step(action)
    ground_truth = env.last_info                                 # the gymnasium info dict
    env.close()

    # or wrap an env you built yourself:
    env = DmEnvAdapter(gymnasium.make(door_gym.FAMILY_TO_ID["sliding_lid"], flat_obs=True), seed=0)

Mapping (Gymnasium -> dm_env):

* Spaces -> specs: ``spaces.Box`` -> ``specs.BoundedArray`` with the Box's shape, dtype and bounds,
  or ``specs.Array`` when every bound is infinite (a Box bounded in some entries only keeps
  ``+-inf`` in the others); ``spaces.Dict`` -> a ``dict`` of specs with the same keys (nested
  Dicts recurse). Any other space raises ``ValueError``. For door_gym: the observation spec is a
  dict of float32 specs (one float32 spec of shape ``(41,)`` with ``flat_obs=True``), the action
  spec is ``BoundedArray((10,), float32, -1, 1)``.
* ``reward_spec()``: scalar float64 ``Array``; ``discount_spec()``: scalar float64
  ``BoundedArray`` in ``[0, 1]`` (the ``dm_env.Environment`` defaults).
* ``reset()`` -> ``dm_env.restart(obs)``. The first reset passes the ``seed`` given at
  construction to ``env.reset(seed=...)``; later resets pass no seed, so the env's generator
  continues and a whole sequence of episodes is reproducible from one seed.
* ``step(action)`` -> ``dm_env.termination(reward, obs)`` (discount 0) when ``terminated``,
  else ``dm_env.truncation(reward, obs)`` (discount 1) when ``truncated`` (e.g. the
  ``TimeLimit`` of ``max_episode_steps``), else ``dm_env.transition(reward, obs)`` (discount 1).
  ``terminated`` wins when both are set. Following the dm_env contract, ``step()`` on a fresh
  adapter or after a ``LAST`` timestep ignores ``action`` and starts a new episode (it returns
  the ``FIRST`` timestep of ``reset()``).
* Observations are converted to the spec dtypes (``np.asarray(x, dtype=spec.dtype)``) and the
  reward to ``float``, so they validate against the specs exactly.
* ``last_info``: the info dict of the latest gymnasium ``reset``/``step`` (privileged ground
  truth such as ``is_success``, ``opening_fraction``, ``failure_reason``; not part of the
  observation). ``close()`` closes the wrapped env.
"""

from __future__ import annotations

from typing import Any

import dm_env
import gymnasium as gym
import numpy as np
from dm_env import specs
from gymnasium import spaces

__all__ = ["DmEnvAdapter", "make_dm_env", "space_to_spec"]


def space_to_spec(space: spaces.Space, name: str | None = None):
    """The dm_env spec of a Gymnasium space: ``Box`` -> ``BoundedArray``/``Array``, ``Dict`` -> dict.

    Raises:
        ValueError: for any other space type (the message names the space).
    """
    if isinstance(space, spaces.Box):
        low, high = np.asarray(space.low), np.asarray(space.high)
        if np.isinf(low).all() and np.isinf(high).all():
            return specs.Array(shape=space.shape, dtype=space.dtype, name=name)
        return specs.BoundedArray(shape=space.shape, dtype=space.dtype, minimum=low, maximum=high, name=name)
    if isinstance(space, spaces.Dict):
        return {key: space_to_spec(sub, name=key if name is None else f"{name}/{key}")
                for key, sub in space.spaces.items()}
    where = f" (at {name!r})" if name else ""
    raise ValueError(f"DmEnvAdapter: unsupported Gymnasium space {space!r}{where}; "
                     "only spaces.Box and spaces.Dict (of supported spaces) can be converted to dm_env specs")


def _convert(value: Any, spec):
    """``value`` cast to the dtypes of ``spec`` (a spec or a dict of specs), same structure."""
    if isinstance(spec, dict):
        return {key: _convert(value[key], sub) for key, sub in spec.items()}
    return np.asarray(value, dtype=spec.dtype)


class DmEnvAdapter(dm_env.Environment):
    """Wraps a Gymnasium env as a ``dm_env.Environment`` (see the module docstring for the mapping).

    Args:
        env: the Gymnasium env, e.g. ``gymnasium.make(door_gym.FAMILY_TO_ID["drawer"])``. The
            adapter owns it: ``close()`` closes it.
        seed: seed of the first ``reset()`` (later resets continue the env's generator);
            ``None``: unseeded.

    Attributes:
        gym_env: the wrapped Gymnasium env.
        last_info: the info dict of the latest gymnasium ``reset``/``step`` (``None`` before the
            first reset).

    Raises:
        ValueError: if the observation or action space is not a Box or a Dict of Boxes.
    """

    def __init__(self, env: gym.Env, seed: int | None = None) -> None:
        self.gym_env = env
        self._seed = seed
        self._seeded = False
        self._observation_spec = space_to_spec(env.observation_space, name="observation")
        self._action_spec = space_to_spec(env.action_space, name="action")
        self._reward_spec = specs.Array(shape=(), dtype=np.float64, name="reward")
        self._discount_spec = specs.BoundedArray(shape=(), dtype=np.float64, minimum=0.0, maximum=1.0,
                                                 name="discount")
        self.last_info: dict[str, Any] | None = None
        self._needs_reset = True  # fresh, or the last timestep was LAST

    # ----------------------------------------------------------------- dm_env API
    def reset(self) -> dm_env.TimeStep:
        """Starts an episode; returns a ``FIRST`` timestep (no reward, no discount)."""
        if self._seeded:
            obs, info = self.gym_env.reset()
        else:
            obs, info = self.gym_env.reset(seed=self._seed)
            self._seeded = True
        self.last_info = info
        self._needs_reset = False
        return dm_env.restart(_convert(obs, self._observation_spec))

    def step(self, action) -> dm_env.TimeStep:
        """Applies ``action``; on a fresh adapter or after ``LAST``, ignores it and resets instead."""
        if self._needs_reset:
            return self.reset()
        obs, reward, terminated, truncated, info = self.gym_env.step(action)
        self.last_info = info
        obs = _convert(obs, self._observation_spec)
        reward = float(reward)
        if terminated:
            self._needs_reset = True
            return dm_env.termination(reward, obs)
        if truncated:
            self._needs_reset = True
            return dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    def observation_spec(self):
        return self._observation_spec

    def action_spec(self):
        return self._action_spec

    def reward_spec(self):
        return self._reward_spec

    def discount_spec(self):
        return self._discount_spec

    def close(self) -> None:
        self.gym_env.close()


def make_dm_env(env_id: str, seed: int | None = None, **kwargs) -> DmEnvAdapter:
    """``DmEnvAdapter(gymnasium.make(env_id, **kwargs), seed)``.

    ``kwargs`` are those of ``gymnasium.make``: ``max_episode_steps=``, and for door_gym the
    config overrides (``flat_obs=True``, ...; see :class:`door_gym.EnvConfig`). The door_gym ids
    are registered: importing this module runs ``door_gym/__init__.py`` first.
    """
    return DmEnvAdapter(gym.make(env_id, **kwargs), seed=seed)
