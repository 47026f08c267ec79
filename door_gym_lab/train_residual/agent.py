"""A trained agent for the evaluation runner: :class:`ResidualAgent` (the SB3 model plus its base
policy as one SB3-style policy on raw env observations) and :func:`load_agent` (a run directory or
model ``.zip`` -> agent; ``python -m scripts.evaluate --policy door_gym_lab.train_residual:load_agent
--policy-arg PATH``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from door_gym.wrappers import (DEFAULT_SPEED_RANGE, _as_dict, _check_mode, _checked_scale, _direction,
                               _ObservationBuilder, check_decision_steps, default_base_policy, speed_factor)
from door_gym_lab.train_residual.config import resolve_config


class ResidualAgent:
    """A trained agent as one SB3-style policy on raw door_gym observations.

    ``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)`` accepts
    a single or a batched observation (``Dict`` or flat); with ``residual=True`` it runs the base
    policy, builds the agent's observation exactly as :class:`door_gym.wrappers.ResidualWrapper` does and returns
    its env action (``mode`` and ``speed_range`` as there); with ``residual=False`` (a
    from-scratch agent) it returns the model's action on the :class:`door_gym.wrappers.FlatObservation` observation.
    With ``decision_steps`` d > 1 the model is asked at an episode's first call and every d-th call
    after it, and its action is held in between (per env when batched), as in the wrapper; the
    base policy runs on every call. ``episode_start`` (or ``reset()``) restarts the count.
    """

    def __init__(self, model, residual: bool = True, base_policy=None, scale: float | np.ndarray = 0.1,
                 include_base_action: bool = True, include_direction: bool = True, obs_scale=None,
                 mode: str = "additive", speed_range: tuple[float, float] = DEFAULT_SPEED_RANGE,
                 include_prev_wrench: bool = False, decision_steps: int = 1) -> None:
        self.model = model
        self.decision_steps = check_decision_steps(decision_steps)
        self._held = None  # the model's action held between decisions, and the calls since it
        self._since = None
        self.last_residual = None
        self.residual = bool(residual)
        self.mode = mode
        self.speed_range = _check_mode(mode, speed_range)
        self.base_policy = (base_policy if base_policy is not None else default_base_policy()) if residual else None
        self.scale = _checked_scale(scale, mode if residual else "additive")
        self._builder = _ObservationBuilder(include_base_action and residual, include_direction and residual, obs_scale,
                                            include_prev_wrench and residual)
        self._prev_wrench = None

    def reset(self) -> None:
        self._prev_wrench = None
        self._held = self._since = None
        if self.base_policy is not None and hasattr(self.base_policy, "reset"):
            self.base_policy.reset()

    def set_wall_map(self, wall_map, env_index: int = 0) -> None:
        """Hand the env's ``info["wall_map"]`` to the base policy (nothing from scratch)."""
        if self.base_policy is not None and hasattr(self.base_policy, "set_wall_map"):
            self.base_policy.set_wall_map(wall_map, env_index)

    @property
    def diagnostics(self):
        """The base policy's diagnostics of the last step (None from scratch)."""
        return getattr(self.base_policy, "diagnostics", None) if self.base_policy is not None else None

    def _previous_wrench(self, wrench: np.ndarray, episode_start) -> np.ndarray:
        """The previous step's wrench per env (the current one at an episode start); remembers this one."""
        prev = self._prev_wrench
        if prev is None or prev.shape != wrench.shape:
            prev = wrench.copy()
        else:
            prev = prev.copy()
            if episode_start is not None:
                starts = np.asarray(episode_start, bool).reshape(-1)
                if wrench.ndim == 1:
                    if starts[0]:
                        prev = wrench.copy()
                else:
                    prev[starts] = wrench[starts]
        self._prev_wrench = wrench.copy()
        return prev

    def _due(self, n: int, episode_start) -> np.ndarray:
        """(n,) bool: where a decision is due (an episode start, no held action yet, or
        ``decision_steps`` calls since the last one)."""
        if self._held is None or self._held.shape[0] != n:
            return np.ones(n, bool)
        due = self._since >= self.decision_steps
        if episode_start is not None:
            due = due | np.broadcast_to(np.asarray(episode_start, bool).reshape(-1), (n,))
        return due

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        d = _as_dict(observation)
        batched = d["arm_qpos"].ndim == 2
        if not self.residual:
            action, _ = self.model.predict(self._builder.flat(d), deterministic=deterministic)
            return np.asarray(action, np.float32), state
        base, _ = self.base_policy.predict(observation, state=None, episode_start=episode_start, deterministic=True)
        base = np.clip(np.asarray(base, dtype=np.float32), -1.0, 1.0)
        if batched:
            direction = np.stack([_direction(self.base_policy, i) for i in range(base.shape[0])])
        else:
            direction = _direction(self.base_policy)
        prev = self._previous_wrench(d["wrench_ee"], episode_start) if self._builder.include_prev_wrench else None
        if self.decision_steps == 1:
            residual, _ = self.model.predict(self._builder.flat(d, base, direction, prev), deterministic=deterministic)
            residual = np.asarray(residual, np.float64)
        else:  # the model is asked only where a decision is due; its action is held in between
            n = base.shape[0] if batched else 1
            due = self._due(n, episode_start)
            if due.any():
                new, _ = self.model.predict(self._builder.flat(d, base, direction, prev), deterministic=deterministic)
                new = np.asarray(new, np.float64).reshape(n, -1)
                if self._held is None or self._held.shape != new.shape:
                    self._held, self._since = new.copy(), np.zeros(n, int)
                self._held[due], self._since[due] = new[due], 0
            self._since += 1
            residual = self._held.copy() if batched else self._held[0].copy()
        self.last_residual = residual  # the model's action used for this call (held or new)
        if self.mode == "speed":
            k = speed_factor(residual[..., :1], self.scale[0], self.speed_range)  # (1,) or (n, 1)
            action = np.clip(k * base.astype(np.float64), -1.0, 1.0)
        else:
            action = np.clip(base.astype(np.float64) + self.scale * residual, -1.0, 1.0)
        return action.astype(np.float32), state


def _find(path: Path) -> tuple[Path, dict[str, Any]]:
    path = Path(path)
    model_path = path
    if path.is_dir():
        model_path = next((path / n for n in ("model.zip", "best_model.zip", "checkpoints/last.zip") if (path / n).exists()), None)
        if model_path is None:
            raise FileNotFoundError(f"no model.zip, best_model.zip or checkpoints/last.zip in {path}")
    elif not path.exists() and path.with_suffix(".zip").exists():
        model_path = path.with_suffix(".zip")
    for d in (model_path.parent, model_path.parent.parent):
        if (d / "config.json").exists():
            with open(d / "config.json") as f:
                return model_path, json.load(f)
    raise FileNotFoundError(f"no config.json next to {model_path} (or one level up)")



def load_agent(path: str | Path, device: str = "cpu") -> ResidualAgent:
    """A trained agent (run directory or model ``.zip``) with its base policy, as one SB3-style
    policy on **raw** env observations: ``reset()`` and ``predict(obs, state, episode_start,
    deterministic)``. For ``python -m scripts.evaluate --policy door_gym_lab.train_residual:load_agent
    --policy-arg PATH``. The run's ``config.json`` may be sectioned or in the flat layout of runs
    saved before the sections (:meth:`TrainConfig.from_dict`)."""
    from door_gym_lab.train_residual.algorithms import ALGOS
    from door_gym_lab.train_residual.envs import make_base_policy

    model_path, saved = _find(Path(path))
    cfg = resolve_config(saved)
    e = cfg.env
    model = ALGOS[cfg.algorithm.algo].load(model_path, device=device)
    base = make_base_policy(cfg) if e.residual else None
    agent = ResidualAgent(model, residual=e.residual, base_policy=base, scale=e.scale,
                          include_base_action=e.include_base_action, include_direction=e.include_direction,
                          obs_scale=e.obs_scale, mode=e.residual_mode, speed_range=e.speed_range,
                          include_prev_wrench=e.include_prev_wrench, decision_steps=e.decision_steps)
    agent.config = cfg
    agent.model_path = str(model_path)
    return agent
