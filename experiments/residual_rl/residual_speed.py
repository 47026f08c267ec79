"""What a trained speed residual does: its speed factor per episode and family.

``python -m experiments.residual_rl.residual_speed RUN [--episodes 30] [--seed 100000]``

RUN is a run directory or model ``.zip`` of ``python -m scripts.train_residual --set
env.residual_mode=speed`` (loaded with :func:`door_gym_lab.train_residual.load_agent`, on the run's own task). Every
seeded episode is played deterministically; the speed factor k of every control step is recorded
(``door_gym.wrappers.speed_factor`` of the model action the agent used, held or new). Prints one
line per episode (family, outcome, length, mean / min / max k) and the mean k per family and
outcome. The default seeds are the training runs' validation seeds.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from typing import Any

import numpy as np


class _SpeedFactors:
    """Observer: the speed factor k the agent applied at every step (from ``agent.last_residual``)."""

    def __init__(self, agent, speed_factor) -> None:
        self.agent, self.speed_factor, self.k = agent, speed_factor, []

    def on_reset(self, env, obs, info) -> None:
        pass

    def on_step(self, env, step) -> None:
        a = self.agent
        self.k.append(float(np.asarray(self.speed_factor(a.last_residual.reshape(-1)[0], a.scale[0], a.speed_range))))

    def on_end(self, outcome) -> None:
        pass


def speed_factors(path: str, seeds) -> list[dict[str, Any]]:
    """One record per seed: family, outcome, length and the per-step speed factors."""
    import gymnasium as gym

    from door_gym.wrappers import speed_factor
    from door_gym_lab.episode import play_episode
    from door_gym_lab.train_residual import load_agent

    agent = load_agent(path)
    if agent.mode != "speed":
        raise ValueError(f"{path} is not a speed residual (residual_mode {agent.mode!r})")
    env = gym.make(agent.config.env.env_id, **agent.config.env.env_kwargs)
    records = []
    for seed in seeds:
        ks = _SpeedFactors(agent, speed_factor)
        out = play_episode(env, agent, int(seed), (ks,), reset_attempts=1, action_dtype=None)
        records.append({"seed": int(seed), "family": out.final_info["family"], "outcome": out.outcome,
                        "length": out.steps, "k": ks.k})
    env.close()
    return records


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.residual_rl.residual_speed", description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="run directory or model .zip of a speed residual")
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--seed", type=int, default=100_000, help="first seed (default: the validation seeds)")
    a = p.parse_args(argv)
    if a.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {a.episodes}")
    recs = speed_factors(a.run, range(a.seed, a.seed + a.episodes))
    print(f"`python -m experiments.residual_rl.residual_speed {a.run}`, seeds {a.seed}-{a.seed + a.episodes - 1}\n")
    print("| seed | family | outcome | length | k mean | k min | k max |")
    print("|---|---|---|---|---|---|---|")
    by_family, by_outcome = defaultdict(list), defaultdict(list)
    for r in recs:
        k = np.asarray(r["k"])
        print(f"| {r['seed']} | {r['family']} | {r['outcome']} | {r['length']} | {k.mean():.2f} | {k.min():.2f} | {k.max():.2f} |")
        by_family[r["family"]].append(k.mean())
        by_outcome[r["outcome"]].append(k.mean())
    wins = sum(r["outcome"] == "success" for r in recs)
    print(f"\nsuccess {wins}/{len(recs)}; mean k per episode, averaged: "
          + ", ".join(f"{f} {np.mean(v):.2f}" for f, v in sorted(by_family.items()))
          + "; by outcome: " + ", ".join(f"{o} {np.mean(v):.2f} ({len(v)})" for o, v in sorted(by_outcome.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
