"""Where the ee step's cost above the physics goes: one process, variants interleaved.

Usage: ``python -m benchmarks.ee_step_cost [--id door_gym/RoomDoorKnob-v2] [--steps 3000] [--rounds 4]
[--out benchmarks/results/v2]``.

The ee step's time over the time of its own ``mj_step`` calls (the "ceiling/env ee" of
``benchmarks.env_speed``, measured by its ``timed_random_steps``: small random actions, resets excluded), for three variants run in
turn ``--rounds`` times (so that the host's drift hits all of them alike): the default env; the
same with the info's manipulability replaced by 0.0 (an instrument only: it shows that term's
share); ``step_info="minimal"``. Reports each variant's median over the rounds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import door_gym  # noqa: F401
import door_gym.env as env_module
from benchmarks.env_speed import timed_random_steps


def step_over_physics(env_id: str, steps: int, seed: int = 0, **kwargs) -> float:
    """Time in ``env.step`` over the time in its ``mj_step`` calls (resets excluded; the measurement
    of ``benchmarks.env_speed``)."""
    env = gym.make(env_id, action_mode="ee_velocity", **kwargs).unwrapped
    env_steps_per_s, physics_steps_per_s = timed_random_steps(env, steps, np.random.default_rng(seed), seed)
    return physics_steps_per_s / env_steps_per_s


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--id", default="door_gym/RoomDoorKnob-v2")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--out", default="benchmarks/results/v2")
    args = ap.parse_args(argv)
    manipulability = env_module.DoorEnv.manipulability
    variants = {"default": {}, "info without its manipulability (instrument)": {}, "step_info minimal": {"step_info": "minimal"}}
    ratios: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.rounds):
        for name, kwargs in variants.items():
            if name.startswith("info without"):
                env_module.DoorEnv.manipulability = lambda self: 0.0
            try:
                ratios[name].append(step_over_physics(args.id, args.steps, **kwargs))
            finally:
                env_module.DoorEnv.manipulability = manipulability
    command = " ".join(["python -m benchmarks.ee_step_cost", *(sys.argv[1:] if argv is None else argv)])
    rows = {name: {"median": float(np.median(v)), "rounds": v} for name, v in ratios.items()}
    md = [f"Measured {time.strftime('%Y-%m-%d %H:%M')}, `{command}` ({args.id}, {args.steps} steps a round, "
          f"{args.rounds} rounds interleaved)", "", "| variant | ee step / its physics, median | rounds |", "|---|---|---|"]
    md += [f"| {name} | {r['median']:.3f} | {', '.join(f'{x:.3f}' for x in r['rounds'])} |" for name, r in rows.items()]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "ee_step_cost.json").write_text(json.dumps({"id": args.id, "steps": args.steps, "rows": rows}, indent=2))
    (out / "ee_step_cost.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
