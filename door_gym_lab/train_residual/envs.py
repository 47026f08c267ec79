"""The environments as the agent sees them: the raw door_gym env wrapped per ``cfg.env`` (residual
on the base policy, or the flat observation from scratch), the base policy, the vectorized envs."""

from __future__ import annotations

import os
from typing import Callable

import gymnasium as gym

import door_gym  # noqa: F401  (registers the env ids)
from door_gym.wrappers import FlatObservation, PeakForcePenalty, ResidualWrapper, TimeoutPenalty
from door_gym_lab.train_residual.config import TrainConfig


def wrap_env(env: gym.Env, cfg: TrainConfig) -> gym.Env:
    """Wrap a raw door_gym env as the agent sees it (residual or from scratch)."""
    e = cfg.env
    if e.peak_force_penalty:
        env = PeakForcePenalty(env, e.peak_force_penalty)
    if e.timeout_penalty:
        env = TimeoutPenalty(env, e.timeout_penalty)
    if e.residual:
        return ResidualWrapper(env, base_policy=make_base_policy(cfg, env), scale=e.scale,
                               include_base_action=e.include_base_action,
                               include_direction=e.include_direction, flat=True,
                               obs_scale=e.obs_scale, residual_penalty=e.residual_penalty,
                               mode=e.residual_mode, speed_range=e.speed_range,
                               include_prev_wrench=e.include_prev_wrench, decision_steps=e.decision_steps)
    return FlatObservation(env, obs_scale=e.obs_scale)


def make_base_policy(cfg: TrainConfig, env: gym.Env | None = None):
    """The base policy bound to the task (its control period and force limit): to ``env``, or to a
    throw-away instance of ``cfg.env.env_id`` when none is given (e.g. for a loaded agent); inside
    the hand-written force brake of ``cfg.env.base_brake`` and times the constant speed factor
    ``cfg.env.base_speed`` where they are set (``ConstantSpeed(ForceBrake(base))`` with both)."""
    from policies.classical import ClassicalPolicy

    e = cfg.env
    if env is not None:
        base = ClassicalPolicy.for_env(env, controller=e.base_controller)
    else:
        tmp = gym.make(e.env_id, **e.env_kwargs)
        try:
            base = ClassicalPolicy.for_env(tmp, controller=e.base_controller)
        finally:
            tmp.close()
    if e.base_brake:
        from door_gym_lab.train_residual.speed_rules import ForceBrake

        base = ForceBrake(base, *e.base_brake)
    if e.base_speed != 1.0:
        from door_gym_lab.train_residual.speed_rules import ConstantSpeed

        base = ConstantSpeed(base, e.base_speed)
    return base


def make_env_fn(cfg: TrainConfig, rank: int, monitor_dir: str | None) -> Callable[[], gym.Env]:
    def _init() -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        env = gym.make(cfg.env.env_id, **cfg.env.env_kwargs)
        env = wrap_env(env, cfg)
        if monitor_dir is not None:
            os.makedirs(monitor_dir, exist_ok=True)
            env = Monitor(env, os.path.join(monitor_dir, f"env{rank}"), info_keywords=("is_success",))
        env.reset(seed=cfg.run.seed + 1000 * rank)
        env.action_space.seed(cfg.run.seed + 1000 * rank)
        return env

    return _init


def make_vec_env(cfg: TrainConfig, monitor_dir: str | None):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [make_env_fn(cfg, i, monitor_dir) for i in range(cfg.run.n_envs)]
    if cfg.run.n_envs == 1:
        return DummyVecEnv(fns)
    return SubprocVecEnv(fns)
