"""Learning from depth + proprioception: SB3 PPO with ``MultiInputPolicy`` (a NatureCNN on the wrist
depth image, an MLP on the 41 proprioceptive values), from scratch, in the ee mode (issue 25).

Usage::

    python -m experiments.depth_rl.train --env door_gym/Drawer-v2 --steps 60000 \\
        --out experiments/depth_rl/results/drawer_ppo_depth

The env is ``gym.make(env, action_mode="ee_velocity", perception=("wrist_depth",))`` wrapped in
``door_gym.wrappers.DepthImageObservation`` (``{"state": 41 values / DEFAULT_OBS_SCALE, "depth":
(48, 64, 1) uint8}``), reset from seed ``--train-seed`` (0) once and unseeded after. Validation on
seeds 90000-90009 every ``--eval-freq`` steps, the final score on the **test seeds
100000-100049** (as ``experiments.learnability``; neither training nor validation uses them).
Writes ``progress.csv``, ``monitor.csv``, ``result.json`` (with the command and the code version),
``learning_curve.png`` and ``model.zip``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from experiments.learnability.train import TEST_SEEDS, VALIDATION_SEEDS, code_version, log_validation, plot, score_policy


def make_env(env_id: str, monitor_file: str | None = None):
    import gymnasium as gym

    import door_gym  # noqa: F401
    from door_gym.wrappers import DepthImageObservation

    env = DepthImageObservation(gym.make(env_id, action_mode="ee_velocity", perception=("wrist_depth",)), obs_scale=True)
    if monitor_file:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env, monitor_file, info_keywords=("is_success",))
    return env


class _Deterministic:
    """An SB3 model's deterministic action for the runner."""

    def __init__(self, model) -> None:
        self.model = model

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.model.predict(obs, deterministic=deterministic)


def score(model, env_id: str, seeds) -> dict:
    """Deterministic episodes on ``seeds`` (``experiments.learnability.train.score_policy``)."""
    return score_policy(_Deterministic(model), make_env(env_id), seeds)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="door_gym/Drawer-v2")
    p.add_argument("--steps", type=int, default=60_000)
    p.add_argument("--eval-freq", type=int, default=10_240)
    p.add_argument("--train-seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = "python -m experiments.depth_rl.train " + " ".join(sys.argv[1:] if argv is None else argv)
    venv = DummyVecEnv([lambda: make_env(args.env, str(out / "monitor.csv"))])
    venv.seed(args.train_seed)
    model = PPO("MultiInputPolicy", venv, n_steps=2048, batch_size=256, seed=args.train_seed, verbose=0)
    t0 = time.time()

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            n = self.model.num_timesteps
            if n % args.eval_freq == 0:
                log_validation(out, n, score(self.model, args.env, VALIDATION_SEEDS), t0)
            return True

    model.learn(total_timesteps=args.steps, callback=Progress())
    train_s = time.time() - t0
    model.save(str(out / "model.zip"))
    test = score(model, args.env, TEST_SEEDS)
    result = {"env": args.env, "algo": "ppo", "policy": "MultiInputPolicy", "observation": "wrist_depth + proprioception",
              "steps": int(model.num_timesteps), "fps": round(model.num_timesteps / train_s),
              "test_seeds": [TEST_SEEDS[0], TEST_SEEDS[-1]], "test": test, "command": command,
              "wall_s": round(time.time() - t0), "code_version": code_version()}
    (out / "result.json").write_text(json.dumps(result, indent=2))
    plot(out, f"PPO MultiInputPolicy (depth + proprioception), {args.env} (ee_velocity)")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
