"""Seeded evaluation and the training callbacks: periodic evaluation (``eval.csv``, best model),
the residual-scale curriculum, checkpoints, the progress bar; the warm-up budget check."""

from __future__ import annotations

import csv
import time
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np

try:
    from stable_baselines3.common.callbacks import BaseCallback
except ImportError as err:  # pragma: no cover
    raise ImportError("door_gym_lab.train_residual needs stable-baselines3 and torch") from err

from door_gym_lab.train_residual.config import TrainConfig


class _PredictOnly:
    """An SB3 model on the wrapped observation: ``predict`` only (the runner calls no ``reset``)."""

    def __init__(self, model) -> None:
        self.model = model

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.model.predict(obs, deterministic=deterministic)


class _RawAgent:
    """A raw-observation agent: ``reset`` (when it has one) and ``predict``; no wall map, as before."""

    def __init__(self, agent) -> None:
        self.agent = agent

    def reset(self) -> None:
        if hasattr(self.agent, "reset"):
            self.agent.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.agent.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


def evaluate(model_or_agent, env: gym.Env, seeds, deterministic: bool = True, raw: bool = False) -> dict[str, Any]:
    """Run one episode per seed through :func:`door_gym_lab.episode.play_episode`;
    ``model_or_agent.predict`` gets the wrapped observation, or the raw one with ``raw=True`` (then
    ``reset()`` is called per episode). Returns success rate, returns, lengths, families and the
    outcomes (``failures``: the runner's vocabulary, "success" included)."""
    from door_gym_lab.episode import play_episode

    policy = _RawAgent(model_or_agent) if raw else _PredictOnly(model_or_agent)
    successes, returns, lengths, families, failures, peak_forces = [], [], [], [], [], []
    for s in seeds:
        out = play_episode(env, policy, int(s), deterministic=deterministic, reset_attempts=1, action_dtype=None)
        successes.append(out.success)
        returns.append(out.episode_return)
        lengths.append(out.steps)
        families.append(out.final_info.get("family"))
        failures.append(out.outcome)
        peak_forces.append(float(out.final_info.get("peak_force", np.nan)))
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
    ``train_freq`` env steps (per env); ``cfg`` resolved."""
    a = cfg.algorithm
    return int(a.learning_starts) + int(round(a.critic_warmup * a.train_freq * cfg.run.n_envs / a.gradient_steps))


def check_budget(cfg: TrainConfig) -> None:
    """Warn when an off-policy run ends before its actor starts to learn (``run.steps`` at or below
    :func:`warmup_end_step`): such a run trains nothing and its model is its untrained start."""
    a, steps = cfg.algorithm, cfg.run.steps
    if a.algo == "ppo":
        return
    end = warmup_end_step(cfg)
    if steps <= end:
        import warnings

        msg = (f"steps={steps} ends before the actor trains: learning_starts={a.learning_starts} plus "
               f"critic_warmup={a.critic_warmup} gradient steps end at env step {end}; the saved model will be "
               f"its untrained start (raise run.steps or lower algorithm.learning_starts / algorithm.critic_warmup)")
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

