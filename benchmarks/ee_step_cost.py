"""Where the ee step's cost above the physics goes: one process, variants interleaved.

Usage: ``python -m benchmarks.ee_step_cost [--id door_gym/RoomDoorKnob-v2] [--steps 3000] [--rounds 4]
[--out benchmarks/results/v2]``.

The ee step's time over the time of its own ``mj_step`` calls (the "ceiling/env ee" of
``benchmarks.env_speed``, measured by its ``timed_random_steps``: small random actions, resets
excluded) and the step's time outside ``mj_step`` [us], for variants run in turn ``--rounds``
times (so that the host's drift hits all of them alike): the default env; ``step_info="minimal"``;
and instruments that show one piece's share by replacing it (they change what the env returns,
so they are measurements only): the info's manipulability replaced by 0.0, the info replaced by
a constant dict, the observation replaced by a constant, the ee controller skipped (the arm holds
its last setpoint). Reports each variant's median over the rounds.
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
from benchmarks.env_speed import timed_random_steps


def step_over_physics(env_id: str, steps: int, seed: int = 0, patch=None, **kwargs) -> tuple[float, float]:
    """(time in ``env.step`` over the time in its ``mj_step`` calls, the step's time outside
    ``mj_step`` [us]); resets excluded, the measurement of ``benchmarks.env_speed``. ``patch(env)``
    may replace a piece of the env (an instrument) after its first reset."""
    env = gym.make(env_id, action_mode="ee_velocity", **kwargs).unwrapped
    env.reset(seed=seed)
    if patch is not None:
        patch(env)
    env_steps_per_s, physics_steps_per_s = timed_random_steps(env, steps, np.random.default_rng(seed), seed)
    return physics_steps_per_s / env_steps_per_s, 1e6 / env_steps_per_s - 1e6 / physics_steps_per_s


def _constant_info(env) -> None:
    info = env._info(None, False, None)
    env._info = lambda *args, **kwargs: info


def _constant_observation(env) -> None:
    obs = env._observation()
    env._observation = lambda: obs


class _Hold:
    """An action mode that leaves the actuators' setpoints as they are."""

    def __init__(self, size: int) -> None:
        self.size = size

    def apply(self, env, action) -> None:
        pass


def _skip_controller(env) -> None:
    env._action = _Hold(env._action.size)


def _no_manipulability(env) -> None:
    env.manipulability = lambda: 0.0


#: name: (EnvConfig overrides, instrument patch or None)
VARIANTS = {
    "default": ({}, None),
    "step_info minimal": ({"step_info": "minimal"}, None),
    "info without its manipulability (instrument)": ({}, _no_manipulability),
    "info a constant (instrument)": ({}, _constant_info),
    "observation a constant (instrument)": ({}, _constant_observation),
    "ee controller skipped (instrument)": ({}, _skip_controller),
}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--id", default="door_gym/RoomDoorKnob-v2")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--out", default="benchmarks/results/v2")
    args = ap.parse_args(argv)
    ratios: dict[str, list[float]] = {name: [] for name in VARIANTS}
    python_us: dict[str, list[float]] = {name: [] for name in VARIANTS}
    for _ in range(args.rounds):
        for name, (kwargs, patch) in VARIANTS.items():
            ratio, us = step_over_physics(args.id, args.steps, patch=patch, **kwargs)
            ratios[name].append(ratio)
            python_us[name].append(us)
    command = " ".join(["python -m benchmarks.ee_step_cost", *(sys.argv[1:] if argv is None else argv)])
    rows = {name: {"median": float(np.median(ratios[name])), "rounds": ratios[name],
                   "outside_mj_step_us_median": float(np.median(python_us[name])), "outside_mj_step_us": python_us[name]}
            for name in VARIANTS}
    md = [f"Measured {time.strftime('%Y-%m-%d %H:%M')}, `{command}` ({args.id}, {args.steps} steps a round, "
          f"{args.rounds} rounds interleaved)", "",
          "| variant | ee step / its physics, median | rounds | the step outside mj_step [us], median |", "|---|---|---|---|"]
    md += [f"| {name} | {r['median']:.3f} | {', '.join(f'{x:.3f}' for x in r['rounds'])} | {r['outside_mj_step_us_median']:.0f} |"
           for name, r in rows.items()]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "ee_step_cost.json").write_text(json.dumps({"id": args.id, "steps": args.steps, "rows": rows}, indent=2))
    (out / "ee_step_cost.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
