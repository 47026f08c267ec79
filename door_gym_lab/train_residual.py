"""Train a residual RL agent (or an agent from scratch) on a door_gym task with Stable-Baselines3.

Usage (``python -m scripts.train_residual --help`` lists every option)::

    # residual SAC on top of the classical pipeline (c2), hard task distribution
    python -m scripts.train_residual --env door_gym/HardAnyMechanism-v1 --steps 100000 --out results/residual/sac
    # the same budget from scratch (plain flat observation, the agent's action goes to the env)
    python -m scripts.train_residual --residual off --out results/residual/sac_scratch
    # TD3 / PPO, 2 envs in subprocesses, resume from the last checkpoint
    python -m scripts.train_residual --algo td3 --n-envs 2 --out results/residual/td3
    python -m scripts.train_residual --out results/residual/sac --resume

Residual tricks (on by default, see ``docs/residual_rl.md``):

* ``--zero-init``: the actor's mean output layer (SAC/TD3 ``actor.mu``, PPO ``action_net``) gets
  zero weights and bias, so the untrained agent's residual is zero (the agent starts as the base
  policy); SAC's ``log_std`` layer starts at ``--init-std`` (PPO: ``log_std_init``).
* ``--critic-warmup N``: the first N gradient steps (PPO: epochs) update only the critic; the
  actor (and SAC's entropy coefficient) stay exactly fixed (their learning rate is 0 / no gradient).
* ``--policy-warmup``: during ``learning_starts`` the off-policy agent collects with its own
  (zero-mean) policy instead of uniform random actions, i.e. with the base policy plus small noise.

Outputs under ``--out``: ``config.json``, ``model.zip`` (final), ``best_model.zip`` (best periodic
evaluation), ``checkpoints/`` (``model_<steps>.zip``, ``last.zip`` + replay buffer), ``eval.csv``
and ``evaluations.npz`` (periodic seeded evaluations: success rate, return), ``monitor/``
(training episodes), ``tb/`` (TensorBoard: ``tensorboard --logdir OUT/tb``).

Evaluate a trained agent with the evaluation runner (it calls ``load_agent(PATH)``; PATH is the
run directory or a model ``.zip`` in it)::

    python -m scripts.evaluate --policy door_gym_lab.train_residual:load_agent --policy-arg results/residual/sac
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np

import door_gym  # noqa: F401  (registers the env ids)
from door_gym.wrappers import (RESIDUAL_MODES, FlatObservation, PeakForcePenalty, ResidualAgent, ResidualWrapper, TimeoutPenalty,
                               check_decision_steps, check_speed_range)

try:
    import torch as th
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
    from stable_baselines3.common.policies import ContinuousCritic
    from stable_baselines3.common.preprocessing import get_action_dim
    from stable_baselines3.common.torch_layers import create_mlp
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy
except ImportError as err:  # pragma: no cover
    raise ImportError("door_gym_lab.train_residual needs stable-baselines3 and torch") from err


# --------------------------------------------------------------------------------------------------
# Algorithms with the residual tricks
# --------------------------------------------------------------------------------------------------
class _OffPolicyWarmupMixin:
    """Critic warm-up and policy warm-up for SB3's off-policy algorithms.

    ``critic_warmup``: while ``_n_updates < critic_warmup`` the actor's optimizer (and SAC's
    entropy-coefficient optimizer) run with learning rate 0, so only the critic learns; Adam with
    lr 0 leaves the parameters bit-for-bit unchanged. ``policy_warmup``: before ``learning_starts``
    act with the policy (not uniformly at random).
    """

    critic_warmup: int = 0
    policy_warmup: bool = False

    @property
    def actor_frozen(self) -> bool:
        return self._n_updates < self.critic_warmup

    def _update_learning_rate(self, optimizers) -> None:
        super()._update_learning_rate(optimizers)
        if self.actor_frozen:
            frozen = [self.actor.optimizer]
            if getattr(self, "ent_coef_optimizer", None) is not None:
                frozen.append(self.ent_coef_optimizer)
            for opt in frozen:
                for group in opt.param_groups:
                    group["lr"] = 0.0
        self.logger.record("train/actor_frozen", float(self.actor_frozen))

    def _sample_action(self, learning_starts, action_noise=None, n_envs=1):
        if self.policy_warmup:
            learning_starts = 0
        return super()._sample_action(learning_starts, action_noise, n_envs)


class ResidualSAC(_OffPolicyWarmupMixin, SAC):
    def __init__(self, *args, critic_warmup: int = 0, policy_warmup: bool = False, **kwargs):
        self.critic_warmup, self.policy_warmup = int(critic_warmup), bool(policy_warmup)
        super().__init__(*args, **kwargs)


class ResidualTD3(_OffPolicyWarmupMixin, TD3):
    """TD3 with the residual tricks and, with ``zero_reg`` alpha > 0, the actor regularised toward
    the zero residual (the base policy) in its own loss, TD3+BC-style (Fujimoto & Gu 2021, with
    the base policy's zero action in place of the dataset action):
    ``actor_loss = -alpha * Q(s, pi(s)) / mean|Q| + mean(pi(s)^2)``. The residual moves away from
    zero only as far as the critic's normalised gain pays for it, instead of following the critic
    wherever it extrapolates. ``zero_reg = 0``: SB3's TD3 actor loss, unchanged."""

    def __init__(self, *args, critic_warmup: int = 0, policy_warmup: bool = False, zero_reg: float = 0.0, **kwargs):
        self.critic_warmup, self.policy_warmup = int(critic_warmup), bool(policy_warmup)
        self.zero_reg = float(zero_reg)
        super().__init__(*args, **kwargs)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        if self.zero_reg <= 0.0:
            return super().train(gradient_steps, batch_size)
        # SB3 2.9's TD3.train with the regularised actor loss (the critic update is SB3's)
        from stable_baselines3.common.utils import polyak_update
        from torch.nn import functional as F

        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_losses, critic_losses, magnitudes = [], [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = data.discounts if data.discounts is not None else self.gamma
            with th.no_grad():
                noise = data.actions.clone().data.normal_(0, self.target_policy_noise)
                noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
                next_actions = (self.actor_target(data.next_observations) + noise).clamp(-1, 1)
                next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                next_q, _ = th.min(next_q, dim=1, keepdim=True)
                target_q = data.rewards + (1 - data.dones) * discounts * next_q
            current_q = self.critic(data.observations, data.actions)
            critic_loss = sum(F.mse_loss(q, target_q) for q in current_q)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            if self._n_updates % self.policy_delay == 0:
                pi = self.actor(data.observations)
                q = self.critic.q1_forward(data.observations, pi)
                scale = self.zero_reg / q.abs().mean().detach().clamp_min(1e-6)
                actor_loss = -scale * q.mean() + (pi ** 2).mean()
                actor_losses.append(actor_loss.item())
                magnitudes.append(float(pi.abs().mean().item()))
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
            self.logger.record("train/residual_magnitude", np.mean(magnitudes))
        self.logger.record("train/critic_loss", np.mean(critic_losses))


class ResidualPPO(PPO):
    """PPO whose first ``critic_warmup`` epochs (``_n_updates``) train only the value function:
    the actor's parameters get no gradient (``requires_grad=False``), so Adam skips them."""

    def __init__(self, *args, critic_warmup: int = 0, **kwargs):
        self.critic_warmup = int(critic_warmup)
        super().__init__(*args, **kwargs)

    @property
    def actor_frozen(self) -> bool:
        return self._n_updates < self.critic_warmup

    def _actor_parameters(self) -> list:
        p = self.policy
        params = list(p.mlp_extractor.policy_net.parameters()) + list(p.action_net.parameters())
        if isinstance(getattr(p, "log_std", None), th.nn.Parameter):
            params.append(p.log_std)
        if not p.share_features_extractor:
            params += list(p.pi_features_extractor.parameters())
        return params

    def train(self) -> None:
        frozen = self.actor_frozen
        params = self._actor_parameters() if frozen else []
        for q in params:
            q.requires_grad_(False)
        try:
            self.logger.record("train/actor_frozen", float(frozen))
            super().train()
        finally:
            for q in params:
                q.requires_grad_(True)


ALGOS: dict[str, type] = {"sac": ResidualSAC, "td3": ResidualTD3, "ppo": ResidualPPO}


class LayerNormCritic(ContinuousCritic):
    """SB3's twin Q critic with a LayerNorm after every hidden linear layer (before the
    activation): the normalisation that residual-RL and high-update-ratio off-policy work uses to
    keep the critic's values from blowing up on the few, large-reward transitions."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        features_dim = kwargs.get("features_dim", args[4] if len(args) > 4 else None)
        net_arch = kwargs.get("net_arch", args[2] if len(args) > 2 else None)
        activation_fn = kwargs.get("activation_fn", th.nn.ReLU)
        action_dim = get_action_dim(self.action_space)
        self.q_networks = []
        for idx in range(self.n_critics):
            q_net = th.nn.Sequential(*create_mlp(features_dim + action_dim, 1, list(net_arch), activation_fn,
                                                 post_linear_modules=[th.nn.LayerNorm]))
            self.add_module(f"qf{idx}", q_net)  # replaces the plain MLP registered under the same name
            self.q_networks.append(q_net)


class LayerNormSACPolicy(SACPolicy):
    """SAC's MlpPolicy with :class:`LayerNormCritic` (``TrainConfig.critic_layer_norm``)."""

    def make_critic(self, features_extractor=None) -> ContinuousCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return LayerNormCritic(**critic_kwargs).to(self.device)


class LayerNormTD3Policy(TD3Policy):
    """TD3's MlpPolicy with :class:`LayerNormCritic` (``TrainConfig.critic_layer_norm``)."""

    def make_critic(self, features_extractor=None) -> ContinuousCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return LayerNormCritic(**critic_kwargs).to(self.device)


def zero_init_actor(model, init_std: float | None = None) -> None:
    """Zero the actor's mean output layer (SAC/TD3 ``actor.mu``, PPO ``action_net``) so that the
    untrained agent outputs a zero residual; for SAC also set the initial std to ``init_std``."""
    with th.no_grad():
        if isinstance(model, PPO):
            layer = model.policy.action_net
            layer.weight.zero_()
            layer.bias.zero_()
            if init_std is not None:
                model.policy.log_std.fill_(float(np.log(init_std)))
            return
        mu = model.actor.mu
        layer = mu if isinstance(mu, th.nn.Linear) else [m for m in mu.modules() if isinstance(m, th.nn.Linear)][-1]
        layer.weight.zero_()
        layer.bias.zero_()
        if isinstance(model, SAC) and init_std is not None and isinstance(model.actor.log_std, th.nn.Linear):
            model.actor.log_std.weight.zero_()
            model.actor.log_std.bias.fill_(float(np.log(init_std)))
        if isinstance(model, TD3):
            model.actor_target.load_state_dict(model.actor.state_dict())


# --------------------------------------------------------------------------------------------------
# Environments
# --------------------------------------------------------------------------------------------------
def wrap_env(env: gym.Env, cfg: TrainConfig) -> gym.Env:
    """Wrap a raw door_gym env as the agent sees it (residual or from scratch)."""
    if cfg.peak_force_penalty:
        env = PeakForcePenalty(env, cfg.peak_force_penalty)
    if cfg.timeout_penalty:
        env = TimeoutPenalty(env, cfg.timeout_penalty)
    if cfg.residual:
        return ResidualWrapper(env, base_policy=make_base_policy(cfg, env), scale=cfg.scale,
                               include_base_action=cfg.include_base_action,
                               include_direction=cfg.include_direction, flat=True,
                               obs_scale=cfg.obs_scale, residual_penalty=cfg.residual_penalty,
                               mode=cfg.residual_mode, speed_range=cfg.speed_range,
                               include_prev_wrench=cfg.include_prev_wrench, decision_steps=cfg.decision_steps)
    return FlatObservation(env, obs_scale=cfg.obs_scale)


def make_base_policy(cfg: TrainConfig, env: gym.Env | None = None):
    """The base policy bound to the task (its control period and force limit): to ``env``, or to a
    throw-away instance of ``cfg.env_id`` when none is given (e.g. for a loaded agent); inside the
    hand-written force brake of ``cfg.base_brake`` when that is set."""
    from policies.classical import ClassicalPolicy

    if env is not None:
        base = ClassicalPolicy.for_env(env, controller=cfg.base_controller)
    else:
        tmp = gym.make(cfg.env_id, **cfg.env_kwargs)
        try:
            base = ClassicalPolicy.for_env(tmp, controller=cfg.base_controller)
        finally:
            tmp.close()
    if cfg.base_brake:
        from door_gym_lab.force_brake import ForceBrake

        return ForceBrake(base, *cfg.base_brake)
    return base


def make_env_fn(cfg: TrainConfig, rank: int, monitor_dir: str | None) -> Callable[[], gym.Env]:
    def _init() -> gym.Env:
        env = gym.make(cfg.env_id, **cfg.env_kwargs)
        env = wrap_env(env, cfg)
        if monitor_dir is not None:
            os.makedirs(monitor_dir, exist_ok=True)
            env = Monitor(env, os.path.join(monitor_dir, f"env{rank}"), info_keywords=("is_success",))
        env.reset(seed=cfg.seed + 1000 * rank)
        env.action_space.seed(cfg.seed + 1000 * rank)
        return env

    return _init


def make_vec_env(cfg: TrainConfig, monitor_dir: str | None):
    fns = [make_env_fn(cfg, i, monitor_dir) for i in range(cfg.n_envs)]
    if cfg.n_envs == 1:
        return DummyVecEnv(fns)
    return SubprocVecEnv(fns)


# --------------------------------------------------------------------------------------------------
# Callbacks
# --------------------------------------------------------------------------------------------------
def evaluate(model_or_agent, env: gym.Env, seeds, deterministic: bool = True, raw: bool = False) -> dict[str, Any]:
    """Run one episode per seed; ``model_or_agent.predict`` gets the wrapped observation, or the raw
    one with ``raw=True`` (then ``reset()`` is called per episode). Returns success rate, returns,
    lengths, families and failure reasons."""
    successes, returns, lengths, families, failures, peak_forces = [], [], [], [], [], []
    for s in seeds:
        obs, info = env.reset(seed=int(s))
        if raw and hasattr(model_or_agent, "reset"):
            model_or_agent.reset()
        done, ret, n, start = False, 0.0, 0, True
        while not done:
            if raw:
                action, _ = model_or_agent.predict(obs, state=None, episode_start=np.array([start]), deterministic=deterministic)
            else:
                action, _ = model_or_agent.predict(obs, deterministic=deterministic)
            start = False
            obs, r, terminated, truncated, info = env.step(action)
            ret += float(r)
            n += 1
            done = terminated or truncated
        successes.append(bool(info.get("is_success", False)))
        returns.append(ret)
        lengths.append(n)
        families.append(info.get("family"))
        failures.append(info.get("failure_reason") or ("ok" if successes[-1] else "timeout"))
        peak_forces.append(float(info.get("peak_force", np.nan)))
    return {"success_rate": float(np.mean(successes)), "successes": successes, "returns": returns,
            "mean_return": float(np.mean(returns)), "lengths": lengths, "families": families, "failures": failures,
            "peak_forces": peak_forces}


class SeededEvalCallback(BaseCallback):
    """Every ``eval_freq`` env steps (and at the start), evaluate the deterministic agent on a
    fixed list of seeded episodes; log ``eval/success_rate`` (from ``info["is_success"]``) and
    ``eval/mean_reward`` to TensorBoard, append to ``eval.csv``/``evaluations.npz`` and keep
    ``best_model.zip`` (highest success rate, then return). ``on_eval(row)``, if given, gets each
    evaluation's row (timesteps, success_rate, mean_reward, mean_length, wall_s) after it is saved
    (the Ray Tune sweep reports them)."""

    def __init__(self, eval_env: gym.Env, seeds, eval_freq: int, out_dir: Path, verbose: int = 1,
                 on_eval: Callable[[dict[str, float]], None] | None = None) -> None:
        super().__init__(verbose)
        self.eval_env, self.seeds, self.eval_freq, self.out_dir = eval_env, list(seeds), int(eval_freq), Path(out_dir)
        self.on_eval = on_eval
        #: evaluations before this many env steps never become the best model (a scale curriculum's ramp)
        self.min_best_timesteps = 0
        self.history: list[dict[str, Any]] = []
        self.best = (-np.inf, -np.inf)
        self._last = None
        csv_path = self.out_dir / "eval.csv"
        if csv_path.exists():  # resumed run
            with open(csv_path) as f:
                for row in csv.DictReader(f):
                    self.history.append({k: float(v) for k, v in row.items()})
            if self.history:
                self.best = max((h["success_rate"], h["mean_reward"]) for h in self.history)
                self._last = int(self.history[-1]["timesteps"])

    def _run(self) -> None:
        t0 = time.perf_counter()
        res = evaluate(self.model, self.eval_env, self.seeds, deterministic=True)
        row = {"timesteps": float(self.num_timesteps), "success_rate": res["success_rate"],
               "mean_reward": res["mean_return"], "mean_length": float(np.mean(res["lengths"])),
               "wall_s": time.perf_counter() - t0}
        self.history.append(row)
        self._last = self.num_timesteps
        self.logger.record("eval/success_rate", row["success_rate"])
        self.logger.record("eval/mean_reward", row["mean_reward"])
        self.logger.record("eval/mean_ep_length", row["mean_length"])
        with open(self.out_dir / "eval.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(row))
            w.writeheader()
            w.writerows(self.history)
        np.savez(self.out_dir / "evaluations.npz", timesteps=[h["timesteps"] for h in self.history],
                 success_rate=[h["success_rate"] for h in self.history],
                 mean_reward=[h["mean_reward"] for h in self.history])
        key = (row["success_rate"], row["mean_reward"])
        if key > self.best and self.num_timesteps >= self.min_best_timesteps:
            self.best = key
            self.model.save(self.out_dir / "best_model.zip")
        if self.verbose:
            print(f"[eval] t={self.num_timesteps} success={row['success_rate']:.2f} return={row['mean_reward']:.2f} "
                  f"({row['wall_s']:.0f} s)", flush=True)
        if self.on_eval is not None:
            self.on_eval(dict(row))

    def _on_training_start(self) -> None:
        if self._last is None:
            self._run()

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.num_timesteps - (self._last or 0) >= self.eval_freq:
            self._run()
        return True

    def _on_training_end(self) -> None:
        if self._last != self.num_timesteps:
            self._run()


def warmup_end_step(cfg: TrainConfig) -> int:
    """The env step at which an off-policy agent's critic warm-up ends and its actor starts to
    learn: ``learning_starts`` plus ``critic_warmup`` gradient steps at ``gradient_steps`` per
    ``train_freq`` env steps (per env)."""
    return int(cfg.learning_starts) + int(round(cfg.critic_warmup * cfg.train_freq * cfg.n_envs / cfg.gradient_steps))


def check_budget(cfg: TrainConfig) -> None:
    """Warn when an off-policy run ends before its actor starts to learn (``steps`` at or below
    :func:`warmup_end_step`): such a run trains nothing and its model is its untrained start."""
    if cfg.algo == "ppo":
        return
    end = warmup_end_step(cfg)
    if cfg.steps <= end:
        import warnings

        msg = (f"steps={cfg.steps} ends before the actor trains: learning_starts={cfg.learning_starts} plus "
               f"critic_warmup={cfg.critic_warmup} gradient steps end at env step {end}; the saved model will be "
               f"its untrained start (raise --steps or lower --learning-starts / --critic-warmup)")
        warnings.warn(msg, UserWarning, stacklevel=3)
        print(f"WARNING: {msg}", flush=True)


class ScaleCurriculum(BaseCallback):
    """Residual-scale curriculum: scale(t) = scale * clip((t - start) / ramp, 0, 1) on every training
    env (``ResidualWrapper.set_scale``) and on the evaluation env, t the env steps so far."""

    def __init__(self, scale: float, start: int, ramp: int, eval_env: gym.Env) -> None:
        super().__init__(0)
        self.scale, self.start, self.ramp, self.eval_env = float(scale), int(start), int(ramp), eval_env
        self.current = None

    def value(self, t: int) -> float:
        return self.scale * min(1.0, max(0.0, (t - self.start) / self.ramp))

    @property
    def full_from(self) -> int:
        """The first env step at which the scale is full."""
        return self.start + self.ramp

    def _apply(self) -> None:
        v = self.value(self.num_timesteps)
        if v != self.current:
            self.current = v
            self.training_env.env_method("set_scale", v)
            self.eval_env.get_wrapper_attr("set_scale")(v)
            self.logger.record("train/residual_scale", v)

    def _on_training_start(self) -> None:
        self._apply()

    def _on_step(self) -> bool:
        self._apply()
        return True


class CheckpointSaver(BaseCallback):
    """Every ``save_freq`` env steps save ``checkpoints/model_<steps>.zip`` and ``checkpoints/last.zip``
    (+ ``last_replay_buffer.pkl`` for off-policy algorithms, overwritten)."""

    def __init__(self, save_freq: int, out_dir: Path, replay_buffer: bool = True) -> None:
        super().__init__(0)
        self.save_freq, self.dir, self.replay_buffer = int(save_freq), Path(out_dir) / "checkpoints", replay_buffer
        self._last = 0

    def _on_training_start(self) -> None:
        self._last = self.num_timesteps

    def save(self) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        self.model.save(self.dir / f"model_{self.num_timesteps}.zip")
        self.model.save(self.dir / "last.zip")
        if self.replay_buffer and hasattr(self.model, "save_replay_buffer"):
            self.model.save_replay_buffer(self.dir / "last_replay_buffer.pkl")

    def _on_step(self) -> bool:
        if self.save_freq > 0 and self.num_timesteps - self._last >= self.save_freq:
            self._last = self.num_timesteps
            self.save()
        return True


class TqdmProgress(BaseCallback):
    """A tqdm progress bar (SB3's own needs ``rich``)."""

    def __init__(self, total: int) -> None:
        super().__init__(0)
        self.total = int(total)
        self.bar = None

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, initial=self.num_timesteps, unit="step", dynamic_ncols=True, mininterval=2.0)

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.num_timesteps - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


# --------------------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrainConfig:
    """One residual-RL (or from-scratch) training run. ``None`` fields take defaults that depend on
    ``residual`` (:meth:`resolved`). Unknown keys in :meth:`from_dict` raise ``ValueError``."""

    env_id: str = "door_gym/HardAnyMechanism-v1"
    env_kwargs: dict = field(default_factory=dict)
    """``gym.make`` overrides."""
    algo: str = "sac"
    """"sac", "td3" or "ppo"."""
    residual: bool = True
    """True: learn a correction on the base policy; False: RL from scratch."""
    scale: float = 0.05
    """Residual scale: env action = clip(base + scale * agent) (``residual_mode`` "additive"), or the
    fraction of ``speed_range`` the agent reaches (``"speed"``, in (0, 1])."""
    residual_mode: str = "additive"
    """"additive" (a correction of the 10 action entries) or "speed" (one value: a speed factor on
    the whole base action, ``door_gym.wrappers.speed_factor``)."""
    speed_range: tuple = (0.0, 1.25)
    """(slowest, fastest) speed factor of the "speed" mode."""
    include_prev_wrench: bool = False
    """Observe the previous step's wrench too (the force's rate of change)."""
    decision_steps: int = 1
    """Residual runs: control steps per agent decision (``ResidualWrapper(decision_steps=...)``:
    the agent's action is held over them while the base policy runs every step). With d > 1 every
    step count of this config (``steps``, ``learning_starts``, ``eval_freq``, ``checkpoint_freq``,
    ``scale_ramp``) counts agent decisions, i.e. up to d control steps each."""
    base_brake: tuple = ()
    """(f_stop [N], width [N], lead[, k_min]) of a hand-written force brake around the base policy
    (:class:`door_gym_lab.force_brake.ForceBrake`): the residual's zero action is then the braked
    pipeline, so the agent starts at the rule and learns a correction of it; () off."""
    residual_penalty: float = 0.0
    """Reward term - residual_penalty * mean(agent_action^2) (residual runs only)."""
    peak_force_penalty: float = 0.0
    """Reward shaping (both agents): - w per new peak force above half the env's limit, w in total
    at the limit (``door_gym.wrappers.PeakForcePenalty``; 0: off)."""
    timeout_penalty: float = 0.0
    """Reward shaping (both agents): - this on a step where the episode times out without success
    (``door_gym.wrappers.TimeoutPenalty``; the env's failure weight, 5, ranks timeouts with
    failures; 0: off)."""
    include_base_action: bool = True
    include_direction: bool = True
    obs_scale: Any = "default"
    """"default" (fixed per-key scales), None (raw) or a mapping key -> scale."""
    base_controller: str = "c2"
    steps: int = 100_000
    """Total env steps over all envs."""
    n_envs: int = 1
    seed: int = 0
    net_arch: tuple = (256, 256)
    learning_rate: float = 3e-4
    gamma: float = 0.99
    batch_size: int = 256
    buffer_size: int = 300_000
    learning_starts: int | None = None
    """None: 1000."""
    train_freq: int = 1
    gradient_steps: int = 1
    tau: float = 0.005
    ent_coef: Any = "auto_0.1"
    target_entropy: Any = "auto"
    zero_init: bool | None = None
    """Zero residual head at start; None: on for residual runs, off from scratch."""
    init_std: float | None = 0.1
    critic_warmup: int | None = None
    """Critic-only gradient steps (PPO: epochs) first; None: 5000 residual, 0 from scratch."""
    policy_warmup: bool | None = None
    """Collect with the policy before learning_starts; None: on for residual runs."""
    n_steps: int = 1024
    n_epochs: int = 10
    ppo_batch_size: int = 64
    action_noise: float = 0.1
    critic_layer_norm: bool = False
    """SAC/TD3: a LayerNorm after every hidden layer of the critic (:class:`LayerNormCritic`)."""
    zero_reg: float = 0.0
    """TD3: alpha of the actor's regularisation toward the zero residual, actor loss
    -alpha Q / mean|Q| + mean(pi^2) (:class:`ResidualTD3`; 0: SB3's actor loss)."""
    n_step: int = 1
    """SAC/TD3: n-step returns (SB3's ``NStepReplayBuffer``; 1: one-step)."""
    scale_ramp: int = 0
    """Residual-scale curriculum [env steps]: the scale grows linearly from 0 to ``scale`` over this
    many env steps from the end of the critic warm-up (:func:`warmup_end_step`; 0: the full scale
    from the start). Evaluations follow the training scale; only those at the full scale can become
    ``best_model.zip``."""
    eval_freq: int = 10_000
    eval_episodes: int = 10
    eval_seed: int = 100_000
    checkpoint_freq: int = 25_000
    device: str = "cpu"
    threads: int = 1
    progress: bool = True
    verbose: int = 0

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"TrainConfig.algo must be one of {sorted(ALGOS)}, got {self.algo!r}")
        for name in ("steps", "n_envs", "batch_size", "buffer_size", "train_freq", "gradient_steps", "n_steps",
                     "n_epochs", "ppo_batch_size", "eval_episodes", "threads"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"TrainConfig.{name} must be an int >= 1, got {v!r}")
        if isinstance(self.scale_ramp, bool) or not isinstance(self.scale_ramp, int) or self.scale_ramp < 0:
            raise ValueError(f"TrainConfig.scale_ramp must be an int >= 0, got {self.scale_ramp!r}")
        if self.scale_ramp and not self.residual:
            raise ValueError("TrainConfig.scale_ramp needs residual=True (a from-scratch agent has no residual scale)")
        if not (isinstance(self.timeout_penalty, (int, float)) and self.timeout_penalty >= 0
                and math.isfinite(self.timeout_penalty)):
            raise ValueError(f"TrainConfig.timeout_penalty must be a finite number >= 0, got {self.timeout_penalty!r}")
        if not (self.zero_reg >= 0 and math.isfinite(self.zero_reg)):
            raise ValueError(f"TrainConfig.zero_reg must be a finite number >= 0, got {self.zero_reg!r}")
        if self.zero_reg and self.algo != "td3":
            raise ValueError("TrainConfig.zero_reg is implemented for TD3 (algo='td3')")
        if isinstance(self.n_step, bool) or not isinstance(self.n_step, int) or self.n_step < 1:
            raise ValueError(f"TrainConfig.n_step must be an int >= 1, got {self.n_step!r}")
        if self.n_step > 1 and self.algo == "ppo":
            raise ValueError("TrainConfig.n_step is for SAC/TD3 (PPO uses GAE)")
        if self.critic_layer_norm and self.algo == "ppo":
            raise ValueError("TrainConfig.critic_layer_norm is for SAC/TD3 (PPO has no Q critic)")
        for name in ("scale", "learning_rate"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise ValueError(f"TrainConfig.{name} must be a number > 0, got {v!r}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"TrainConfig.gamma must lie in (0, 1], got {self.gamma!r}")
        if self.residual_mode not in RESIDUAL_MODES:
            raise ValueError(f"TrainConfig.residual_mode must be one of {RESIDUAL_MODES}, got {self.residual_mode!r}")
        if self.residual_mode == "speed" and self.scale > 1.0:
            raise ValueError(f"TrainConfig.scale must be in (0, 1] with residual_mode 'speed', got {self.scale!r}")
        try:
            sr = check_speed_range(self.speed_range)
        except ValueError as exc:
            raise ValueError(f"TrainConfig.{exc}") from None
        object.__setattr__(self, "speed_range", sr)
        try:
            object.__setattr__(self, "decision_steps", check_decision_steps(self.decision_steps))
        except ValueError as exc:
            raise ValueError(f"TrainConfig.{exc}") from None
        if self.decision_steps > 1 and not self.residual:
            raise ValueError("TrainConfig.decision_steps needs residual=True (it holds the residual's action)")
        if self.base_brake:
            from door_gym_lab.force_brake import ForceBrake

            if not self.residual:
                raise ValueError("TrainConfig.base_brake needs residual=True (it wraps the residual's base policy)")
            try:
                brake = ForceBrake.parse_rule(self.base_brake)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"TrainConfig.base_brake: {exc}") from None
            object.__setattr__(self, "base_brake", brake)
        else:
            object.__setattr__(self, "base_brake", ())
        if not isinstance(self.env_kwargs, Mapping):
            raise ValueError(f"TrainConfig.env_kwargs must be a dict, got {type(self.env_kwargs).__name__}")
        object.__setattr__(self, "net_arch", tuple(int(x) for x in self.net_arch))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "TrainConfig":
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown training configuration field(s) {unknown}")
        return cls(**dict(d))

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["net_arch"] = list(self.net_arch)
        d["speed_range"] = list(self.speed_range)
        d["base_brake"] = list(self.base_brake)
        return d

    def resolved(self) -> "TrainConfig":
        """The ``None`` fields filled with their residual-dependent defaults."""
        res = self.residual
        return dataclasses.replace(
            self,
            learning_starts=1000 if self.learning_starts is None else self.learning_starts,
            critic_warmup=(5000 if res else 0) if self.critic_warmup is None else self.critic_warmup,
            policy_warmup=bool(res) if self.policy_warmup is None else self.policy_warmup,
            zero_init=bool(res) if self.zero_init is None else self.zero_init)


def as_train_config(cfg: "TrainConfig | Mapping[str, Any]") -> TrainConfig:
    return cfg if isinstance(cfg, TrainConfig) else TrainConfig.from_dict(cfg)


def resolve_config(cfg: "TrainConfig | Mapping[str, Any]") -> TrainConfig:
    """``TrainConfig`` (from a config or a dict of its fields) with the defaults resolved."""
    return as_train_config(cfg).resolved()


#: The defaults as a dict (CLI help).
DEFAULTS: dict[str, Any] = TrainConfig().to_dict()


def _tensorboard_dir(tb_dir: str | None) -> str | None:
    """TensorBoard logging needs the ``tensorboard`` package (the ``rl`` extra); without it, warn
    and train without TensorBoard logs instead of failing."""
    if tb_dir is None:
        return None
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        print("tensorboard is not installed (pip install -e '.[rl]'): training without TensorBoard logs")
        return None
    return tb_dir


def build_model(cfg: TrainConfig, env, tb_dir: str | None):
    tb_dir = _tensorboard_dir(tb_dir)
    algo = cfg.algo
    cls = ALGOS[algo]
    common = dict(learning_rate=cfg.learning_rate, gamma=cfg.gamma, seed=cfg.seed, device=cfg.device,
                  tensorboard_log=tb_dir, verbose=cfg.verbose, policy_kwargs=dict(net_arch=list(cfg.net_arch)))
    if algo in ("sac", "td3"):
        off = dict(buffer_size=cfg.buffer_size, learning_starts=cfg.learning_starts, batch_size=cfg.batch_size,
                   tau=cfg.tau, train_freq=cfg.train_freq, gradient_steps=cfg.gradient_steps,
                   critic_warmup=cfg.critic_warmup, policy_warmup=cfg.policy_warmup)
        if cfg.n_step > 1:  # n-step returns (SB3's NStepReplayBuffer)
            from stable_baselines3.common.buffers import NStepReplayBuffer

            off.update(replay_buffer_class=NStepReplayBuffer,
                       replay_buffer_kwargs=dict(n_steps=cfg.n_step, gamma=cfg.gamma))
        if algo == "sac":
            te = cfg.target_entropy
            return cls(LayerNormSACPolicy if cfg.critic_layer_norm else "MlpPolicy", env, ent_coef=cfg.ent_coef,
                       target_entropy=te if te == "auto" else float(te), **off, **common)
        n_act = int(np.prod(env.action_space.shape))
        noise = NormalActionNoise(np.zeros(n_act), cfg.action_noise * np.ones(n_act)) if cfg.action_noise > 0 else None
        return cls(LayerNormTD3Policy if cfg.critic_layer_norm else "MlpPolicy", env, action_noise=noise,
                   zero_reg=cfg.zero_reg, **off, **common)
    pk = common.pop("policy_kwargs")
    pk["net_arch"] = dict(pi=list(cfg.net_arch), vf=list(cfg.net_arch))
    if cfg.zero_init and cfg.init_std is not None:
        pk["log_std_init"] = float(np.log(cfg.init_std))
    return cls("MlpPolicy", env, n_steps=cfg.n_steps, n_epochs=cfg.n_epochs, batch_size=cfg.ppo_batch_size,
               critic_warmup=cfg.critic_warmup, policy_kwargs=pk, **common)


def train(cfg: TrainConfig, out: str | Path, resume: str | bool | None = None,
          on_eval: Callable[[dict[str, float]], None] | None = None) -> Any:
    """Train per ``cfg`` (a :class:`TrainConfig`, or a dict of its fields) into ``out``; returns the
    model. ``on_eval(row)`` gets every periodic evaluation (see :class:`SeededEvalCallback`)."""
    cfg = resolve_config(cfg)
    check_budget(cfg)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    th.set_num_threads(int(cfg.threads))
    saved = cfg.to_dict()
    with open(out / "config.json", "w") as f:
        json.dump(saved, f, indent=2, default=str)
    env = make_vec_env(cfg, str(out / "monitor"))
    eval_env = wrap_env(gym.make(cfg.env_id, **cfg.env_kwargs), cfg)
    tb_dir = str(out / "tb")
    ckpt = None
    if resume:
        ckpt = Path(resume) if isinstance(resume, (str, Path)) and str(resume) not in ("True", "auto") else out / "checkpoints" / "last.zip"
        if not ckpt.exists():
            raise FileNotFoundError(f"--resume: no checkpoint at {ckpt}")
    if ckpt is not None:
        model = ALGOS[cfg.algo].load(ckpt, env=env, device=cfg.device, tensorboard_log=_tensorboard_dir(tb_dir))
        rb = ckpt.parent / "last_replay_buffer.pkl"
        if hasattr(model, "load_replay_buffer") and rb.exists():
            model.load_replay_buffer(rb)
        print(f"resumed from {ckpt} at {model.num_timesteps} steps", flush=True)
    else:
        model = build_model(cfg, env, tb_dir)
        if cfg.zero_init:
            zero_init_actor(model, cfg.init_std)
    remaining = int(cfg.steps) - int(model.num_timesteps)
    saver = CheckpointSaver(cfg.checkpoint_freq, out)
    evaluator = SeededEvalCallback(eval_env, range(cfg.eval_seed, cfg.eval_seed + cfg.eval_episodes),
                                   cfg.eval_freq, out, verbose=1, on_eval=on_eval)
    callbacks = [saver]
    if cfg.scale_ramp:  # before the evaluator: each evaluation sees the scale of its step
        curriculum = ScaleCurriculum(cfg.scale, warmup_end_step(cfg), cfg.scale_ramp, eval_env)
        evaluator.min_best_timesteps = curriculum.full_from
        callbacks.insert(0, curriculum)
    callbacks.insert(len(callbacks) - 1, evaluator)
    if cfg.progress:
        callbacks.append(TqdmProgress(cfg.steps))
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=ckpt is None,
                    tb_log_name=cfg.algo + ("_residual" if cfg.residual else "_scratch"), progress_bar=False)
    wall = time.perf_counter() - t0
    model.save(out / "model.zip")
    saver.model = model
    saver.save()
    with open(out / "train_time.json", "w") as f:
        json.dump({"wall_s": wall, "timesteps": int(model.num_timesteps), "n_updates": int(getattr(model, "_n_updates", 0))}, f)
    env.close()
    return model


# --------------------------------------------------------------------------------------------------
# Loading a trained agent for the evaluation runner
# --------------------------------------------------------------------------------------------------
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
    --policy-arg PATH``."""
    model_path, saved = _find(Path(path))
    cfg = resolve_config(saved)
    model = ALGOS[cfg.algo].load(model_path, device=device)
    base = make_base_policy(cfg) if cfg.residual else None
    agent = ResidualAgent(model, residual=cfg.residual, base_policy=base, scale=cfg.scale,
                          include_base_action=cfg.include_base_action, include_direction=cfg.include_direction,
                          obs_scale=cfg.obs_scale, mode=cfg.residual_mode, speed_range=cfg.speed_range,
                          include_prev_wrench=cfg.include_prev_wrench, decision_steps=cfg.decision_steps)
    agent.config = cfg
    agent.model_path = str(model_path)
    return agent


# --------------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------------
def _onoff(v: str) -> bool:
    if v.lower() in ("on", "true", "1", "yes"):
        return True
    if v.lower() in ("off", "false", "0", "no"):
        return False
    raise argparse.ArgumentTypeError(f"expected on/off, got {v!r}")


def parse_args(argv=None) -> tuple[TrainConfig, str, Any, bool]:
    """(config, output directory, --resume value, whether --steps was given)."""
    d = DEFAULTS
    p = argparse.ArgumentParser(prog="python -m scripts.train_residual", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--env", dest="env_id", default=d["env_id"], help="gymnasium id")
    p.add_argument("--env-kwargs", default="{}", help="JSON dict of gym.make overrides, e.g. '{\"randomization\": 0.5}'")
    p.add_argument("--algo", choices=list(ALGOS), default=d["algo"])
    p.add_argument("--residual", type=_onoff, default=True, metavar="{on,off}",
                   help="on: residual on the base policy; off: RL from scratch (default: on)")
    p.add_argument("--scale", type=float, default=d["scale"], help="residual scale (env action = clip(base + scale * agent))")
    p.add_argument("--residual-mode", choices=list(RESIDUAL_MODES), default=d["residual_mode"],
                   help="additive: a correction of the 10 action entries; speed: one speed factor on the whole base action")
    p.add_argument("--speed-range", default=",".join(str(v) for v in d["speed_range"]),
                   help="slowest,fastest speed factor of --residual-mode speed")
    p.add_argument("--prev-wrench-obs", dest="include_prev_wrench", action="store_true",
                   help="observe the previous step's wrench too (the force's rate of change)")
    p.add_argument("--base-brake", default="",
                   help="f_stop,width,lead[,k_min]: the base policy inside door_gym_lab.force_brake.ForceBrake "
                        "(the residual starts at that rule; default: none)")
    p.add_argument("--decision-steps", type=int, default=d["decision_steps"],
                   help="control steps per agent decision (the residual is held over them; with d > 1 every "
                        "step count below counts decisions)")
    p.add_argument("--residual-penalty", type=float, default=d["residual_penalty"],
                   help="reward - w * mean(agent action^2) (residual runs)")
    p.add_argument("--peak-force-penalty", type=float, default=d["peak_force_penalty"],
                   help="reward shaping (both agents): - w per new peak force above half the env's limit (w in total at the limit)")
    p.add_argument("--timeout-penalty", type=float, default=d["timeout_penalty"],
                   help="reward shaping (both agents): - this when an episode times out without success (0: off)")
    p.add_argument("--base-controller", default=d["base_controller"], help="ClassicalPolicy controller of the base policy")
    p.add_argument("--no-base-action-obs", dest="include_base_action", action="store_false", help="do not observe the base action")
    p.add_argument("--no-direction-obs", dest="include_direction", action="store_false", help="do not observe the base direction estimate")
    p.add_argument("--raw-obs", dest="obs_scale", action="store_const", const=None, default=d["obs_scale"],
                   help="no fixed per-key observation scaling")
    p.add_argument("--steps", type=int, default=None, help=f"total env steps, all envs (default {d['steps']}; with --resume: the original run's)")
    p.add_argument("--n-envs", type=int, default=d["n_envs"], help="parallel envs (SubprocVecEnv if > 1)")
    p.add_argument("--seed", type=int, default=d["seed"])
    p.add_argument("--net-arch", default="256,256", help="hidden layer sizes (actor and critic)")
    p.add_argument("--lr", dest="learning_rate", type=float, default=d["learning_rate"])
    p.add_argument("--gamma", type=float, default=d["gamma"])
    p.add_argument("--batch-size", type=int, default=d["batch_size"], help="SAC/TD3 batch size")
    p.add_argument("--buffer-size", type=int, default=d["buffer_size"])
    p.add_argument("--learning-starts", type=int, default=None, help="default 1000")
    p.add_argument("--train-freq", type=int, default=d["train_freq"], help="SAC/TD3: train every N env steps (per env)")
    p.add_argument("--gradient-steps", type=int, default=d["gradient_steps"], help="SAC/TD3: gradient steps per training")
    p.add_argument("--ent-coef", default=d["ent_coef"], help="SAC entropy coefficient ('auto_<init>' or a number)")
    p.add_argument("--target-entropy", default=d["target_entropy"])
    p.add_argument("--action-noise", type=float, default=d["action_noise"], help="TD3 Gaussian exploration noise std")
    p.add_argument("--n-steps", type=int, default=d["n_steps"], help="PPO rollout length per env")
    p.add_argument("--n-epochs", type=int, default=d["n_epochs"], help="PPO epochs per rollout")
    p.add_argument("--ppo-batch-size", type=int, default=d["ppo_batch_size"])
    p.add_argument("--zero-init", type=_onoff, default=None, metavar="{on,off}",
                   help="zero residual at start (default: on with --residual on, off with --residual off)")
    p.add_argument("--init-std", type=float, default=d["init_std"], help="initial policy std with --zero-init (SAC, PPO)")
    p.add_argument("--critic-warmup", type=int, default=None,
                   help="critic-only gradient steps (PPO: epochs) before the actor moves (default: 5000 residual, 0 scratch)")
    p.add_argument("--policy-warmup", type=_onoff, default=None, metavar="{on,off}",
                   help="collect with the policy, not uniform noise, before learning_starts (default: on residual)")
    p.add_argument("--critic-layer-norm", action="store_true", help="SAC/TD3: LayerNorm after every hidden layer of the critic")
    p.add_argument("--zero-reg", type=float, default=d["zero_reg"],
                   help="TD3: actor loss -alpha Q/mean|Q| + mean(pi^2), regularised toward the zero residual (0: off)")
    p.add_argument("--n-step", type=int, default=d["n_step"], help="SAC/TD3: n-step returns")
    p.add_argument("--scale-ramp", type=int, default=d["scale_ramp"],
                   help="residual-scale curriculum: env steps over which the scale grows from 0 after the critic warm-up")
    p.add_argument("--eval-freq", type=int, default=d["eval_freq"], help="env steps between evaluations (0: only at start/end)")
    p.add_argument("--eval-episodes", type=int, default=d["eval_episodes"])
    p.add_argument("--eval-seed", type=int, default=d["eval_seed"], help="first seed of the fixed evaluation episodes")
    p.add_argument("--checkpoint-freq", type=int, default=d["checkpoint_freq"])
    p.add_argument("--threads", type=int, default=d["threads"], help="torch CPU threads")
    p.add_argument("--device", default=d["device"])
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.add_argument("--verbose", type=int, default=d["verbose"])
    p.add_argument("--out", default=None, help="output directory (default results/residual/<env>_<algo>_<residual|scratch>_s<seed>)")
    p.add_argument("--resume", nargs="?", const="auto", default=None,
                   help="resume from OUT/checkpoints/last.zip (or the given checkpoint) with its replay buffer")
    a = p.parse_args(argv)
    fields = {k: v for k, v in vars(a).items() if k not in ("out", "resume", "env_kwargs", "net_arch", "speed_range", "base_brake")}
    fields["base_brake"] = tuple(float(x) for x in a.base_brake.split(",")) if a.base_brake.strip() else ()
    fields["speed_range"] = tuple(float(x) for x in a.speed_range.split(","))
    fields["env_kwargs"] = json.loads(a.env_kwargs)
    fields["net_arch"] = tuple(int(x) for x in a.net_arch.split(",") if x)
    try:
        fields["ent_coef"] = float(a.ent_coef)
    except ValueError:
        fields["ent_coef"] = a.ent_coef
    steps_given = a.steps is not None
    fields["steps"] = a.steps if steps_given else d["steps"]
    out = a.out or f"results/residual/{a.env_id.split('/')[-1]}_{a.algo}_{'residual' if a.residual else 'scratch'}_s{a.seed}"
    return TrainConfig.from_dict(fields), out, a.resume, steps_given


def main(argv=None) -> int:
    cfg, out, resume, steps_given = parse_args(argv)
    if resume:
        cfg_path = Path(out) / "config.json"
        if cfg_path.exists():  # keep the original run's settings (the step budget may be raised)
            with open(cfg_path) as f:
                old = TrainConfig.from_dict(json.load(f))
            cfg = dataclasses.replace(old, steps=cfg.steps if steps_given else old.steps, progress=cfg.progress)
    model = train(cfg, out, resume=resume)
    print(f"saved {out}/model.zip after {model.num_timesteps} steps", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
