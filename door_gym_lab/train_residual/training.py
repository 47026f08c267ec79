"""One training run: :func:`train` (config.json, vectorized envs, model or resumed checkpoint,
callbacks, ``model.learn``, the final model and checkpoint)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import gymnasium as gym
import torch as th
from stable_baselines3.common.callbacks import CallbackList

from door_gym_lab.train_residual.algorithms import ALGOS, _tensorboard_dir, build_model, zero_init_actor
from door_gym_lab.train_residual.callbacks import (CheckpointSaver, ScaleCurriculum, SeededEvalCallback,
                                                   TqdmProgress, check_budget, warmup_end_step)
from door_gym_lab.train_residual.config import TrainConfig, resolve_config
from door_gym_lab.train_residual.envs import make_vec_env, wrap_env


def _checkpoint(out: Path, resume: str | Path | bool | None) -> Path | None:
    """The checkpoint to resume from: ``resume`` itself if it names one, else ``OUT/checkpoints/last.zip``."""
    if not resume:
        return None
    ckpt = Path(resume) if isinstance(resume, (str, Path)) and str(resume) not in ("True", "auto") else out / "checkpoints" / "last.zip"
    if not ckpt.exists():
        raise FileNotFoundError(f"--resume: no checkpoint at {ckpt}")
    return ckpt


def _model(cfg: TrainConfig, env, tb_dir: str, ckpt: Path | None):
    """A new (zero-initialised per ``algorithm.zero_init``) model, or the checkpoint's with its replay buffer."""
    if ckpt is None:
        model = build_model(cfg, env, tb_dir)
        if cfg.algorithm.zero_init:
            zero_init_actor(model, cfg.algorithm.init_std)
        return model
    model = ALGOS[cfg.algorithm.algo].load(ckpt, env=env, device=cfg.run.device, tensorboard_log=_tensorboard_dir(tb_dir))
    rb = ckpt.parent / "last_replay_buffer.pkl"
    if hasattr(model, "load_replay_buffer") and rb.exists():
        model.load_replay_buffer(rb)
    print(f"resumed from {ckpt} at {model.num_timesteps} steps", flush=True)
    return model


def _callbacks(cfg: TrainConfig, out: Path, eval_env: gym.Env,
               on_eval: Callable[[dict[str, float]], None] | None) -> tuple[list, CheckpointSaver]:
    """[scale curriculum,] checkpoint saver, seeded evaluation[, progress bar]; and the saver."""
    r = cfg.run
    saver = CheckpointSaver(r.checkpoint_freq, out)
    evaluator = SeededEvalCallback(eval_env, range(r.eval_seed, r.eval_seed + r.eval_episodes),
                                   r.eval_freq, out, verbose=1, on_eval=on_eval)
    callbacks = [saver]
    if cfg.env.scale_ramp:  # before the evaluator: each evaluation sees the scale of its step
        curriculum = ScaleCurriculum(cfg.env.scale, warmup_end_step(cfg), cfg.env.scale_ramp, eval_env)
        evaluator.min_best_timesteps = curriculum.full_from
        callbacks.insert(0, curriculum)
    callbacks.insert(len(callbacks) - 1, evaluator)
    if r.progress:
        callbacks.append(TqdmProgress(r.steps))
    return callbacks, saver


def train(cfg: "TrainConfig | Mapping[str, Any]", out: str | Path, resume: str | bool | None = None,
          on_eval: Callable[[dict[str, float]], None] | None = None) -> Any:
    """Train per ``cfg`` (a :class:`TrainConfig`, or a dict in :meth:`TrainConfig.from_dict`'s
    layouts) into ``out``; returns the model. ``on_eval(row)`` gets every periodic evaluation (see
    :class:`SeededEvalCallback`)."""
    cfg = resolve_config(cfg)
    check_budget(cfg)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    th.set_num_threads(int(cfg.run.threads))
    with open(out / "config.json", "w") as f:
        json.dump(cfg.to_dict(), f, indent=2, default=str)
    env = make_vec_env(cfg, str(out / "monitor"))
    eval_env = wrap_env(gym.make(cfg.env.env_id, **cfg.env.env_kwargs), cfg)
    ckpt = _checkpoint(out, resume)
    model = _model(cfg, env, str(out / "tb"), ckpt)
    remaining = int(cfg.run.steps) - int(model.num_timesteps)
    callbacks, saver = _callbacks(cfg, out, eval_env, on_eval)
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(remaining, callback=CallbackList(callbacks), reset_num_timesteps=ckpt is None,
                    tb_log_name=cfg.algorithm.algo + ("_residual" if cfg.env.residual else "_scratch"), progress_bar=False)
    wall = time.perf_counter() - t0
    model.save(out / "model.zip")
    saver.model = model
    saver.save()
    with open(out / "train_time.json", "w") as f:
        json.dump({"wall_s": wall, "timesteps": int(model.num_timesteps), "n_updates": int(getattr(model, "_n_updates", 0))}, f)
    env.close()
    return model
