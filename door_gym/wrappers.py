"""Wrappers for learning on door_gym: residual RL on top of a base policy, flat observations.

* :class:`ResidualWrapper`: the agent learns a correction ``a_agent`` of a base policy's action
  (default: the classical pipeline, ``policies.classical.ClassicalPolicy(controller="c2")``):
  ``mode="additive"``: the env receives ``clip(a_base + scale * a_agent, -1, 1)`` (10 values);
  ``mode="speed"``: one value, a speed factor on the whole base action,
  ``clip(k(a_agent) * a_base, -1, 1)`` (:func:`speed_factor`), i.e. the agent can slow the
  pipeline down (or speed it up a little) along the path the pipeline chose, never change it.
* :class:`FlatObservation`: the same flat observation without a base policy (RL from scratch).
* :class:`DepthImageObservation`: depth image + proprioception for SB3's ``MultiInputPolicy``.

A trained agent on raw env observations (the model plus its base policy) is
``door_gym_lab.train_residual.ResidualAgent``, next to its training.

Flat observation layout (``flat=True``): the env observation's keys in ``door_gym.layout.OBS_KEYS``
order (41 values), then, when enabled, ``base_action`` (10) and ``base_direction`` (3), each
optionally divided by a fixed per-key scale (``obs_scale``, see :data:`DEFAULT_OBS_SCALE`) so that
an MLP sees values of order one. All wrappers are picklable (``copy.deepcopy``, ``SubprocVecEnv``).
"""

from __future__ import annotations

import math
import pickle
from typing import Any, Mapping

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from door_gym.layout import OBS_KEYS, split_flat

#: Sizes of the extra observation entries (``prev_wrench``: the wrench of the previous step, so
#: that an MLP sees the force's rate of change; at an episode's first step the first
#: observation's own wrench, so that the change starts at zero).
EXTRA_KEYS: tuple[tuple[str, int], ...] = (("base_action", 10), ("base_direction", 3), ("prev_wrench", 6))

#: Residual modes (see :class:`ResidualWrapper`).
RESIDUAL_MODES = ("additive", "speed")

#: Default (slowest, fastest) speed factor of ``mode="speed"``.
DEFAULT_SPEED_RANGE = (0.0, 1.25)


def speed_factor(a, scale: float = 1.0, speed_range: tuple[float, float] = DEFAULT_SPEED_RANGE):
    """The speed factor of ``mode="speed"``: k = 1 + scale * g(a) with g piecewise linear,
    g(-1) = lo - 1, g(0) = 0, g(1) = hi - 1 ((lo, hi) = ``speed_range``); a is clipped to [-1, 1].
    A zero action is the base policy (k = 1) at every scale; ``scale`` in [0, 1] shrinks the range
    toward 1 (the residual-scale curriculum)."""
    lo, hi = speed_range
    a = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
    return 1.0 + scale * np.where(a < 0.0, a * (1.0 - lo), a * (hi - 1.0))


def check_speed_range(speed_range) -> tuple[float, float]:
    """``speed_range`` as (lo, hi) floats, checked: 0 <= lo <= 1 <= hi < inf (``ValueError``)."""
    try:
        lo, hi = (float(v) for v in speed_range)
    except (TypeError, ValueError):
        lo = hi = math.nan
    if not (0.0 <= lo <= 1.0 <= hi and math.isfinite(hi)):
        raise ValueError(f"speed_range must be (lo, hi) with 0 <= lo <= 1 <= hi, got {speed_range!r}")
    return lo, hi


def check_decision_steps(decision_steps) -> int:
    """``decision_steps`` as an int >= 1 (``ValueError`` otherwise)."""
    if isinstance(decision_steps, bool) or not isinstance(decision_steps, (int, np.integer)) or decision_steps < 1:
        raise ValueError(f"decision_steps must be an int >= 1 (control steps per agent decision), got {decision_steps!r}")
    return int(decision_steps)


def _check_mode(mode: str, speed_range) -> tuple[float, float]:
    if mode not in RESIDUAL_MODES:
        raise ValueError(f"mode must be one of {RESIDUAL_MODES}, got {mode!r}")
    return check_speed_range(speed_range)

#: Typical magnitude of each observation entry, per key (scalar or per element). Dividing by it
#: gives values of order one (wrench: 20 N and 2 N m; torques: 20 N m; gripper opening: 4 cm).
DEFAULT_OBS_SCALE: dict[str, Any] = {
    "arm_qpos": 1.0, "arm_qvel": 1.0, "arm_torque": 20.0, "base_pose": 1.0, "base_velocity": 1.0,
    "ee_pos_base": 1.0, "ee_quat_base": 1.0, "wrench_ee": np.array([20.0, 20.0, 20.0, 2.0, 2.0, 2.0]),
    "gripper_opening": 0.04, "base_action": 1.0, "base_direction": 1.0,
    "prev_wrench": np.array([20.0, 20.0, 20.0, 2.0, 2.0, 2.0]),
}


def _as_dict(obs, batched: bool | None = None) -> dict[str, np.ndarray]:
    """Dict form of a door_gym observation (Dict, or flat 41 values / (n, 41))."""
    if isinstance(obs, Mapping):
        return {k: np.asarray(obs[k], dtype=np.float32) for k, _ in OBS_KEYS}
    return split_flat(np.asarray(obs, dtype=np.float32))


def _scale_vector(obs_scale: Mapping[str, Any] | None, keys: tuple[tuple[str, int], ...]) -> np.ndarray:
    if obs_scale is None:
        return np.ones(sum(n for _, n in keys), np.float32)
    parts = []
    for k, n in keys:
        s = np.broadcast_to(np.asarray(obs_scale.get(k, 1.0), dtype=np.float32), (n,))
        if np.any(s <= 0):
            raise ValueError(f"obs_scale[{k!r}] must be > 0")
        parts.append(s)
    return np.concatenate(parts).astype(np.float32)


def _resolve_obs_scale(obs_scale) -> dict[str, Any] | None:
    if obs_scale is None or obs_scale is False:
        return None
    if obs_scale is True or obs_scale == "default":
        return dict(DEFAULT_OBS_SCALE)
    return dict(obs_scale)


def _direction(policy, index: int = 0) -> np.ndarray:
    """The base policy's direction estimate (EE frame), zeros if it offers none."""
    diag = None
    if index and hasattr(policy, "diagnostics_of"):
        diag = policy.diagnostics_of(index)
    elif hasattr(policy, "diagnostics"):
        diag = policy.diagnostics
    if isinstance(diag, Mapping) and diag.get("direction_ee") is not None:
        d = np.asarray(diag["direction_ee"], dtype=np.float32).reshape(-1)
        if d.shape == (3,) and np.all(np.isfinite(d)):
            return d
    return np.zeros(3, np.float32)


#: The default base policy, as an entry point string (door_gym does not import ``policies``; the
#: string is resolved when a wrapper needs it, the way ``gym.make`` resolves an env's entry point).
DEFAULT_BASE_POLICY = "policies.classical:ClassicalPolicy"


def load_entry_point(spec: str):
    """``"package.module:attribute"`` -> the object."""
    import importlib

    module, _, attr = spec.partition(":")
    if not module or not attr:
        raise ValueError(f"entry point must be 'module:attribute', got {spec!r}")
    return getattr(importlib.import_module(module), attr)


def default_base_policy(env=None):
    """The classical pipeline (c2); bound to ``env`` (its control period and force limit) if given."""
    cls = load_entry_point(DEFAULT_BASE_POLICY)
    return cls.for_env(env, controller="c2") if env is not None else cls(controller="c2")


class _ObservationBuilder:
    """Builds the agent's observation from the raw one (+ base action and direction)."""

    def __init__(self, include_base_action: bool, include_direction: bool, obs_scale,
                 include_prev_wrench: bool = False) -> None:
        self.include_base_action = bool(include_base_action)
        self.include_direction = bool(include_direction)
        self.include_prev_wrench = bool(include_prev_wrench)
        self.obs_scale = _resolve_obs_scale(obs_scale)
        on = (self.include_base_action, self.include_direction, self.include_prev_wrench)
        self.extra_keys = tuple(kv for kv, flag in zip(EXTRA_KEYS, on) if flag)
        self.keys = OBS_KEYS + self.extra_keys
        self.size = sum(n for _, n in self.keys)
        self.divisor = _scale_vector(self.obs_scale, self.keys)

    def flat(self, obs, base_action=None, direction=None, prev_wrench=None) -> np.ndarray:
        d = _as_dict(obs)
        parts = [d[k] for k, _ in OBS_KEYS]
        lead = parts[0].shape[:-1]
        if self.include_base_action:
            parts.append(np.broadcast_to(np.asarray(base_action, np.float32), lead + (10,)))
        if self.include_direction:
            parts.append(np.broadcast_to(np.asarray(direction, np.float32), lead + (3,)))
        if self.include_prev_wrench:
            parts.append(np.broadcast_to(np.asarray(prev_wrench, np.float32), lead + (6,)))
        return (np.concatenate(parts, axis=-1) / self.divisor).astype(np.float32)

    def dict(self, obs, base_action=None, direction=None, prev_wrench=None) -> dict[str, np.ndarray]:
        d = _as_dict(obs)
        if self.include_base_action:
            d["base_action"] = np.asarray(base_action, np.float32)
        if self.include_direction:
            d["base_direction"] = np.asarray(direction, np.float32)
        if self.include_prev_wrench:
            d["prev_wrench"] = np.asarray(prev_wrench, np.float32)
        if self.obs_scale is not None:
            d = {k: (v / np.asarray(self.obs_scale.get(k, 1.0), np.float32)).astype(np.float32) for k, v in d.items()}
        return d

    def space(self, env_space: spaces.Space, flat: bool) -> spaces.Space:
        base = env_space
        if isinstance(base, spaces.Box):  # the env already returns flat observations
            base_dict = {}
            i = 0
            for k, n in OBS_KEYS:
                base_dict[k] = spaces.Box(base.low[i:i + n], base.high[i:i + n], dtype=np.float32)
                i += n
            base = spaces.Dict(base_dict)
        boxes = {k: base[k] for k, _ in OBS_KEYS}
        if self.include_base_action:
            boxes["base_action"] = spaces.Box(-1.0, 1.0, (10,), np.float32)
        if self.include_direction:
            boxes["base_direction"] = spaces.Box(-1.0, 1.0, (3,), np.float32)
        if self.include_prev_wrench:
            boxes["prev_wrench"] = base["wrench_ee"]
        if self.obs_scale is not None:
            boxes = {k: spaces.Box((b.low / np.asarray(self.obs_scale.get(k, 1.0))).astype(np.float32),
                                   (b.high / np.asarray(self.obs_scale.get(k, 1.0))).astype(np.float32),
                                   dtype=np.float32) for k, b in boxes.items()}
        if not flat:
            return spaces.Dict(boxes)
        lo = np.concatenate([boxes[k].low for k, _ in self.keys]).astype(np.float32)
        hi = np.concatenate([boxes[k].high for k, _ in self.keys]).astype(np.float32)
        return spaces.Box(lo, hi, dtype=np.float32)


class ResidualWrapper(gym.Wrapper):
    """Residual RL: the agent's action corrects a base policy's action.

    Every step the base policy (anything with an SB3-style ``predict(obs, state, episode_start,
    deterministic)``; default ``ClassicalPolicy(controller="c2")``) is run on the env's raw
    observation, and the env receives

    * ``mode="additive"`` (default): ``clip(a_base + scale * a_agent, -1, 1)``, ``a_agent`` (10,);
    * ``mode="speed"``: ``clip(k * a_base, -1, 1)`` with one agent value and
      ``k = speed_factor(a_agent, scale, speed_range)`` (1 at a zero action; ``speed_range`` (0, 1.25)
      by default: from a full stop to 25 % faster). Every entry of the pipeline's action (arm joint
      velocities, base velocity) is scaled alike, so the hand keeps the pipeline's path and only
      its speed along it changes; in every phase (probing, unlatching, the pull).

    With a zero agent action the wrapped env therefore behaves exactly like the base policy alone.
    The base policy is reset (``reset()`` if it has one) on every ``reset``.

    Args:
        env: a door_gym env (``Dict`` or ``flat_obs=True`` observations).
        base_policy: the base policy (default: the classical pipeline with controller c2).
        scale: residual scale, a float or a (10,) array (per action entry; ``mode="speed"``: a
            float in [0, 1], the fraction of ``speed_range`` the agent reaches).
        include_base_action: add the base action (10) to the agent's observation.
        include_direction: add the base policy's estimate of the unconstrained direction (3, EE
            frame) from ``base_policy.diagnostics["direction_ee"]`` (zeros if unavailable).
        flat: a flat ``Box`` observation (OBS_KEYS order, then the extras) for SB3's ``MlpPolicy``;
            ``False`` gives a ``Dict`` with the extra keys ``base_action`` and ``base_direction``.
        obs_scale: ``None`` (raw values), ``True``/``"default"`` (:data:`DEFAULT_OBS_SCALE`) or a
            dict key -> divisor.
        residual_penalty: reward - residual_penalty * mean(a_agent^2).
        mode: ``"additive"`` or ``"speed"`` (above).
        speed_range: (slowest, fastest) speed factor of ``mode="speed"``, 0 <= lo <= 1 <= hi.
        include_prev_wrench: add the previous step's wrench (6, ``prev_wrench``; the first
            observation's own at an episode start), so that the agent sees the force's rate.
        decision_steps: the agent decides every this many control steps (>= 1): one wrapper
            ``step`` holds the agent's action for ``decision_steps`` env steps (fewer when the
            episode ends first) while the base policy runs on every one of them; the reward is
            their sum and the observation the last one's. 1 (default): one env step per step.

    Observation: see the module doc. Action: ``Box(-1, 1, (10,))`` (additive, the residual before
    ``scale``) or ``Box(-1, 1, (1,))`` (speed).
    Pickling: if the base policy cannot be pickled in its current state (the classical pipeline
    holds QP solver objects after its first step), a copy of it taken at construction is restored
    instead, i.e. an unpickled wrapper's base policy restarts from scratch (call ``reset``).
    ``info`` gains ``base_action`` (the base action sent with this step), ``residual_action``
    (``env_action - base_action`` before clipping: ``scale * a_agent``, or ``(k - 1) a_base``),
    ``env_action`` (what the env received) and, in speed mode, ``speed_factor`` (k); with
    ``decision_steps > 1`` these are the last env step's, and ``info["env_steps"]`` says how many
    env steps the wrapper step ran.
    """

    def __init__(self, env: gym.Env, base_policy=None, scale: float | np.ndarray = 0.1,
                 include_base_action: bool = True, include_direction: bool = True, flat: bool = True,
                 obs_scale=None, residual_penalty: float = 0.0, mode: str = "additive",
                 speed_range: tuple[float, float] = DEFAULT_SPEED_RANGE, include_prev_wrench: bool = False,
                 decision_steps: int = 1) -> None:
        super().__init__(env)
        self.decision_steps = check_decision_steps(decision_steps)
        if not (residual_penalty >= 0 and np.isfinite(residual_penalty)):
            raise ValueError(f"residual_penalty must be a finite number >= 0, got {residual_penalty!r}")
        self.residual_penalty = float(residual_penalty)
        self.mode = mode
        self.speed_range = _check_mode(mode, speed_range)
        self.base_policy = base_policy if base_policy is not None else default_base_policy(env)
        try:
            self._base_policy_blob = pickle.dumps(self.base_policy)
        except Exception:  # noqa: BLE001 - an unpicklable base policy only makes the wrapper unpicklable
            self._base_policy_blob = None
        self.scale = np.zeros(10)
        self.set_scale(scale)
        self.flat = bool(flat)
        self._builder = _ObservationBuilder(include_base_action, include_direction, obs_scale, include_prev_wrench)
        self.observation_space = self._builder.space(env.observation_space, self.flat)
        self.action_space = spaces.Box(-1.0, 1.0, (1 if mode == "speed" else 10,), np.float32)
        self._base_action = np.zeros(10, np.float32)
        self._direction = np.zeros(3, np.float32)
        self._prev_wrench = None
        self._raw_obs = None

    def __getstate__(self):
        state = self.__dict__.copy()
        try:
            pickle.dumps(self.base_policy)
        except Exception:  # noqa: BLE001
            if self._base_policy_blob is None:
                raise
            state["base_policy"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        if self.base_policy is None:
            self.base_policy = pickle.loads(self._base_policy_blob)

    @property
    def include_base_action(self) -> bool:
        return self._builder.include_base_action

    @property
    def include_direction(self) -> bool:
        return self._builder.include_direction

    @property
    def obs_scale(self):
        return self._builder.obs_scale

    @property
    def base_action(self) -> np.ndarray:
        """The base policy's action for the current observation (sent with the next step)."""
        return self._base_action.copy()

    @property
    def raw_observation(self):
        return self._raw_obs

    def _run_base(self, obs, episode_start: bool) -> None:
        action, _ = self.base_policy.predict(obs, state=None, episode_start=np.array([episode_start]),
                                             deterministic=True)
        self._base_action = np.clip(np.asarray(action, dtype=np.float32).reshape(10), -1.0, 1.0)
        self._direction = _direction(self.base_policy)

    @property
    def include_prev_wrench(self) -> bool:
        return self._builder.include_prev_wrench

    def _remember(self, obs):
        """Keep ``obs`` as the raw observation and its wrench for the next step's ``prev_wrench``;
        returns the previous wrench (None without ``include_prev_wrench``)."""
        self._raw_obs = obs
        prev = None
        if self._builder.include_prev_wrench:
            wrench = _as_dict(obs)["wrench_ee"]
            prev = wrench if self._prev_wrench is None else self._prev_wrench
            self._prev_wrench = wrench
        return prev

    def _observation(self, obs):
        prev = self._remember(obs)
        if self.flat:
            return self._builder.flat(obs, self._base_action, self._direction, prev)
        return self._builder.dict(obs, self._base_action, self._direction, prev)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._prev_wrench = None
        if hasattr(self.base_policy, "reset"):
            self.base_policy.reset()
        if hasattr(self.base_policy, "set_wall_map"):  # the walls' map of the ids with walls (else None)
            self.base_policy.set_wall_map(info.get("wall_map"))
        self._run_base(obs, episode_start=True)
        return self._observation(obs), info

    def set_scale(self, scale: float | np.ndarray) -> None:
        """Change the residual scale (a float or a (10,) array, >= 0; speed mode: a float in
        [0, 1]), e.g. for a scale curriculum."""
        self.scale = _checked_scale(scale, self.mode)

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape} (mode {self.mode!r}), got {a.shape}")
        total, n = 0.0, 0
        while True:
            obs, reward, terminated, truncated, info = self._env_step(a)
            total += float(reward)
            n += 1
            if terminated or truncated or n >= self.decision_steps:
                break
            self._remember(obs)  # the previous-wrench memory advances every env step
        if self.decision_steps > 1:
            info["env_steps"] = n
            reward = total
        if self.residual_penalty:
            # keeps the correction small unless it pays: - w * mean(a_agent^2), a_agent in [-1, 1]
            penalty = self.residual_penalty * float(np.mean(np.square(a)))
            reward = float(reward) - penalty
            info["residual_penalty"] = penalty
        return self._observation(obs), reward, terminated, truncated, info

    def _env_step(self, a: np.ndarray):
        """One env step with the agent's action ``a`` on the current base action; runs the base
        policy on the new observation (unless the episode ended)."""
        base = self._base_action.astype(np.float64)
        if self.mode == "speed":
            k = float(speed_factor(a[0], self.scale[0], self.speed_range))
            residual = (k - 1.0) * base
        else:
            residual = self.scale * a
        env_action = np.clip(base + residual, -1.0, 1.0).astype(np.float32)
        obs, reward, terminated, truncated, info = self.env.step(env_action)
        info = dict(info)
        info["base_action"] = base.astype(np.float32)
        info["residual_action"] = residual.astype(np.float32)
        info["env_action"] = env_action
        if self.mode == "speed":
            info["speed_factor"] = k
        if terminated:
            # No bootstrapping from a terminal observation: skip the base policy (its input may be
            # the env's zero observation after a physics failure).
            self._base_action = np.zeros(10, np.float32)
            self._direction = np.zeros(3, np.float32)
        else:
            self._run_base(obs, episode_start=False)
        return obs, reward, terminated, truncated, info


def _checked_scale(scale, mode: str) -> np.ndarray:
    """The residual scale as a (10,) array (checked)."""
    if mode == "speed" and np.ndim(scale) != 0:
        raise ValueError(f"scale must be a float in [0, 1] with mode='speed', got {scale!r}")
    value = np.broadcast_to(np.asarray(scale, dtype=np.float64), (10,)).copy()
    if not np.all(np.isfinite(value)) or np.any(value < 0):
        raise ValueError(f"scale must be finite and >= 0, got {scale}")
    if mode == "speed" and value[0] > 1.0:
        raise ValueError(f"scale must be in [0, 1] with mode='speed' (the fraction of speed_range), got {scale}")
    return value


class PeakForcePenalty(gym.Wrapper):
    """Reward shaping toward the env's force limit (both residual and from-scratch agents):
    ``reward -= weight * (max(P_t, F0) - max(P_{t-1}, F0)) / (F_max - F0)`` with ``P_t`` the
    episode's peak interaction force so far (``info["peak_force"]``), ``F_max`` the env's limit
    (``SafetyConfig.max_force``) and ``F0 = start_fraction * F_max``. Only a new peak above F0
    costs, so over an episode the terms sum to ``weight * (max(P, F0) - F0) / (F_max - F0)``:
    ``weight`` at the limit, where the episode fails (``excessive_force``). It turns the rare
    failure into a signal on every episode that comes near the limit. ``info["peak_force_penalty"]``
    holds the step's term."""

    def __init__(self, env: gym.Env, weight: float, start_fraction: float = 0.5) -> None:
        super().__init__(env)
        if not (weight >= 0 and np.isfinite(weight)):
            raise ValueError(f"weight must be a finite number >= 0, got {weight!r}")
        if not 0.0 <= start_fraction < 1.0:
            raise ValueError(f"start_fraction must lie in [0, 1), got {start_fraction!r}")
        safety = getattr(getattr(env.unwrapped, "config", None), "safety", None)
        f_max = float(getattr(safety, "max_force", np.inf))
        if not np.isfinite(f_max) or f_max <= 0:
            raise ValueError("PeakForcePenalty needs an env with a finite force limit (config.safety.max_force)")
        self.weight, self.f_max = float(weight), f_max
        self.f0 = float(start_fraction) * f_max
        self._peak = self.f0

    def reset(self, **kwargs):
        self._peak = self.f0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        peak = max(self.f0, float(info.get("peak_force", 0.0)))
        penalty = self.weight * (peak - self._peak) / (self.f_max - self.f0)
        self._peak = peak
        info = dict(info)
        info["peak_force_penalty"] = penalty
        return obs, float(reward) - penalty, terminated, truncated, info


class TimeoutPenalty(gym.Wrapper):
    """Reward shaping that makes a timeout cost what a failure costs (both residual and
    from-scratch agents): ``reward -= penalty`` on the step where the episode is truncated
    without success. The env's reward gives a failure ``-RewardConfig.failure`` (5) but a timeout
    nothing, so an agent that may slow the pipeline down (``mode="speed"``) can trade failures for
    timeouts and win reward while losing success; with ``penalty`` equal to the failure weight the
    return ranks the three outcomes as the success rate does. ``info["timeout_penalty"]`` holds it."""

    def __init__(self, env: gym.Env, penalty: float) -> None:
        super().__init__(env)
        if not (penalty >= 0 and np.isfinite(penalty)):
            raise ValueError(f"timeout penalty must be a finite number >= 0, got {penalty!r}")
        self.penalty = float(penalty)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if truncated and not terminated and not info.get("is_success", False):
            info = dict(info)
            info["timeout_penalty"] = self.penalty
            reward = float(reward) - self.penalty
        return obs, reward, terminated, truncated, info


class FlatObservation(gym.ObservationWrapper):
    """The flat observation of :class:`ResidualWrapper` without base policy and extras (RL from
    scratch): OBS_KEYS order, optionally divided by ``obs_scale``; the agent's action goes to the
    env unchanged."""

    def __init__(self, env: gym.Env, obs_scale=None) -> None:
        super().__init__(env)
        self._builder = _ObservationBuilder(False, False, obs_scale)
        self.observation_space = self._builder.space(env.observation_space, True)

    @property
    def obs_scale(self):
        return self._builder.obs_scale

    def observation(self, observation):
        return self._builder.flat(observation)


class DepthImageObservation(gym.ObservationWrapper):
    """Depth + proprioception for an image policy (SB3's ``MultiInputPolicy``): a ``Dict`` with
    ``"state"``, the 41 proprioceptive values (``OBS_KEYS`` order, optionally divided by
    ``obs_scale``) as float32, and ``"depth"``, the ``wrist_depth`` image as ``(height, width, 1)``
    uint8, 0-255 over [0, ``depth_range[1]``] (0 = no return), the form SB3 recognizes as an image
    (its ``CombinedExtractor`` runs a NatureCNN on it, 48 x 64 and up). Needs an env with
    ``perception`` including ``"wrist_depth"`` and the ``Dict`` observation; other keys are dropped."""

    def __init__(self, env: gym.Env, obs_scale=None) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or "wrist_depth" not in space.spaces:
            raise ValueError("DepthImageObservation needs a Dict observation with 'wrist_depth' "
                             "(gym.make(id, perception=('wrist_depth',)), flat_obs=False)")
        self._far = float(space["wrist_depth"].high.max())
        h, w = space["wrist_depth"].shape
        self._builder = _ObservationBuilder(False, False, obs_scale)
        self.observation_space = spaces.Dict({
            "state": self._builder.space(spaces.Dict({k: space[k] for k, _ in OBS_KEYS}), True),
            "depth": spaces.Box(0, 255, (h, w, 1), np.uint8),
        })

    def observation(self, observation):
        depth = np.asarray(observation["wrist_depth"], dtype=np.float32)
        img = np.clip(np.rint(depth * (255.0 / self._far)), 0, 255).astype(np.uint8)[..., None]
        return {"state": self._builder.flat(observation), "depth": img}


__all__ = ["ResidualWrapper", "FlatObservation", "DepthImageObservation", "DEFAULT_OBS_SCALE", "EXTRA_KEYS",
           "PeakForcePenalty", "RESIDUAL_MODES", "DEFAULT_SPEED_RANGE", "speed_factor", "check_speed_range", "default_base_policy",
           "check_decision_steps", "TimeoutPenalty"]
