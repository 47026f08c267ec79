"""Learnability of door_gym's ee mode (v2, v3): SB3 SAC (or PPO) from scratch, success on unseen seeds.

Usage (one family per run; checkpoints and logs under ``--out``, resumable with ``--resume``)::

    python -m experiments.learnability.train --env door_gym/Drawer-v2 --algo sac --steps 200000 \\
        --out experiments/learnability/results/drawer_sac

The training env is ``gym.make(env, action_mode="ee_velocity", flat_obs=True)`` with the friction
grasp, reset from seed ``--train-seed`` (0) once and unseeded after (the env's own stream). Every
``--eval-freq`` steps the agent (deterministic actions) is scored on the validation seeds
90000-90009; at the end on the **test seeds 100000-100049**, which neither training nor validation
uses. Observations are normalized by a running mean/std (SB3 ``VecNormalize``, saved beside the
model). Writes ``progress.csv`` (validation), ``monitor.csv`` (training episodes), ``result.json``
(the test score, the command and the code version) and ``learning_curve.png``; ``--evaluate-only``
scores a finished run's model again with the current code (``test_rescored.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from door_gym_lab.bench.run import code_version  # noqa: F401  (re-exported for depth_rl)

VALIDATION_SEEDS = tuple(range(90000, 90010))
TEST_SEEDS = tuple(range(100000, 100050))


def make_env(env_id: str, monitor_file: str | None = None, **kwargs):
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    import door_gym  # noqa: F401

    env = gym.make(env_id, action_mode="ee_velocity", flat_obs=True, **kwargs)
    return Monitor(env, monitor_file, info_keywords=("is_success",)) if monitor_file else env


class _NormalizedPolicy:
    """A trained SB3 model behind its ``VecNormalize`` statistics, on single raw observations."""

    def __init__(self, model, vecnorm) -> None:
        self.model, self.vecnorm = model, vecnorm

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        o = self.vecnorm.normalize_obs(obs[None]) if self.vecnorm is not None else obs[None]
        action, _ = self.model.predict(o, deterministic=deterministic)
        return action[0], state


def score_policy(policy, env, seeds) -> dict:
    """Deterministic episodes of ``policy`` on ``env`` and ``seeds`` (the project's runner,
    ``door_gym_lab.episode``): success rate, mean return, mean length, outcomes of the failed
    episodes (the runner's vocabulary: "not_opened" is the time limit; result files written
    before the runner say "timeout"). Closes ``env``."""
    from door_gym_lab.episode import play_episode

    wins, returns, lengths, reasons = 0, [], [], {}
    for seed in seeds:
        out = play_episode(env, policy, int(seed), reset_attempts=1, action_dtype=None)
        wins += bool(out.success)
        if not out.success:
            reasons[out.outcome] = reasons.get(out.outcome, 0) + 1
        returns.append(out.episode_return)
        lengths.append(out.steps)
    env.close()
    return {"success": wins / len(seeds), "episodes": len(seeds), "mean_return": float(np.mean(returns)),
            "mean_length": float(np.mean(lengths)), "failures": reasons}


def score(model, vecnorm, env_id: str, seeds, **kwargs) -> dict:
    """:func:`score_policy` of a trained model behind its ``VecNormalize`` statistics."""
    return score_policy(_NormalizedPolicy(model, vecnorm), make_env(env_id, **kwargs), seeds)


def plot(out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    mon = out / "monitor.csv"
    if mon.exists():
        df = pd.read_csv(mon, skiprows=1)
        steps = df["l"].cumsum()
        ax[0].plot(steps, df["r"].rolling(50, min_periods=1).mean(), lw=1)
        ax[0].set_xlabel("env steps")
        ax[0].set_ylabel("training return (mean of 50 episodes)")
        ax[1].plot(steps, df["is_success"].astype(float).rolling(50, min_periods=1).mean(), lw=1, label="training (stochastic)")
    prog = out / "progress.csv"
    if prog.exists():
        p = pd.read_csv(prog)
        ax[1].plot(p["steps"], p["success"], "o-", label="validation seeds (deterministic)")
    ax[1].set_xlabel("env steps")
    ax[1].set_ylabel("success rate")
    ax[1].set_ylim(-0.02, 1.02)
    ax[1].legend(loc="lower right", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=110)
    plt.close(fig)


def log_validation(out: Path, steps: int, res: dict, t0: float) -> None:
    """One validation row: appended to ``out/progress.csv`` and printed."""
    first = not (out / "progress.csv").exists()
    with open(out / "progress.csv", "a") as f:
        if first:
            f.write("steps,success,mean_return,mean_length,wall_s\n")
        f.write(f"{steps},{res['success']},{res['mean_return']:.3f},{res['mean_length']:.1f},{time.time() - t0:.0f}\n")
    print(f"{steps:7d} steps  validation success {res['success']:.2f}  return {res['mean_return']:6.2f}  "
          f"length {res['mean_length']:5.1f}  fps {steps / max(1e-9, time.time() - t0):.0f}", flush=True)


def rescore(args) -> None:
    """Score a finished run's model on the test seeds with the code as it is now."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    out = Path(args.out)
    algo = SAC if args.algo == "sac" else PPO
    model = algo.load(str(out / ("checkpoint.zip" if args.checkpoint else "model.zip")))
    vecnorm = VecNormalize.load(str(out / "vecnormalize.pkl"), DummyVecEnv([lambda: make_env(args.env)]))
    vecnorm.training = False
    test = score(model, vecnorm, args.env, TEST_SEEDS)
    result = {"env": args.env, "algo": args.algo, "steps": int(model.num_timesteps), "stopped": bool(args.checkpoint),
              "test_seeds": [TEST_SEEDS[0], TEST_SEEDS[-1]], "test": test,
              "code_version": code_version(), "command": "python -m experiments.learnability.train " + " ".join(sys.argv[1:])}
    (out / "test_rescored.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="door_gym/Drawer-v2")
    p.add_argument("--algo", choices=("sac", "ppo"), default="sac")
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--eval-freq", type=int, default=20_000)
    p.add_argument("--checkpoint-freq", type=int, default=20_000)
    p.add_argument("--train-seed", type=int, default=0)
    p.add_argument("--learning-starts", type=int, default=5000)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--out", required=True)
    p.add_argument("--resume", action="store_true", help="continue from --out's last checkpoint")
    p.add_argument("--evaluate-only", action="store_true",
                   help="score --out's model.zip (or its last checkpoint with --checkpoint) on the test seeds with the "
                        "current code (writes test_rescored.json)")
    p.add_argument("--checkpoint", action="store_true", help="with --evaluate-only: score checkpoint.zip (a stopped run)")
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    if args.evaluate_only:
        return rescore(args)

    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = "python -m experiments.learnability.train " + " ".join(sys.argv[1:] if argv is None else argv)
    venv = DummyVecEnv([lambda: make_env(args.env, str(out / "monitor.csv"))])
    venv.seed(args.train_seed)
    ckpt, norm_file = out / "checkpoint.zip", out / "vecnormalize.pkl"
    algo = SAC if args.algo == "sac" else PPO
    if args.resume and ckpt.exists():
        venv = VecNormalize.load(str(norm_file), venv)
        model = algo.load(str(ckpt), env=venv)
        if args.algo == "sac" and (out / "replay_buffer.pkl").exists():
            model.load_replay_buffer(str(out / "replay_buffer.pkl"))
        print(f"resumed at {model.num_timesteps} steps", flush=True)
    else:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=10.0)
        if args.algo == "sac":
            model = SAC("MlpPolicy", venv, learning_starts=args.learning_starts, seed=args.train_seed, verbose=0)
        else:
            model = PPO("MlpPolicy", venv, n_steps=2048, batch_size=256, seed=args.train_seed, verbose=0)
    t0 = time.time()

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            n = self.model.num_timesteps
            if n % args.eval_freq == 0:
                log_validation(out, n, score(self.model, venv, args.env, VALIDATION_SEEDS), t0)
            if n % args.checkpoint_freq == 0:
                self.model.save(str(ckpt))
                venv.save(str(norm_file))
                if args.algo == "sac":
                    self.model.save_replay_buffer(str(out / "replay_buffer.pkl"))
                plot(out, f"{args.algo.upper()} from scratch, {args.env} (ee_velocity)")
            return True

    remaining = args.steps - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=Progress(), reset_num_timesteps=False)
    model.save(str(out / "model.zip"))
    venv.save(str(norm_file))
    venv.training = False
    test = score(model, venv, args.env, TEST_SEEDS)
    result = {"env": args.env, "algo": args.algo, "steps": int(model.num_timesteps), "test_seeds": [TEST_SEEDS[0], TEST_SEEDS[-1]],
              "test": test, "command": command, "wall_s_this_run": round(time.time() - t0), "code_version": code_version()}
    (out / "result.json").write_text(json.dumps(result, indent=2))
    plot(out, f"{args.algo.upper()} from scratch, {args.env} (ee_velocity)")
    print(json.dumps(result, indent=2))
    if (out / "replay_buffer.pkl").exists():
        os.remove(out / "replay_buffer.pkl")  # large; the model and the normalizer are what is kept


if __name__ == "__main__":
    main()
