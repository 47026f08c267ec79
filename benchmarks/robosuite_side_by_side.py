"""door_gym beside robosuite's mobile Door, in one run: random-action env steps/s, resets excluded.

robosuite lives in its own virtual environment (it needs mujoco 3.3, door_gym is tested with 4.0)::

    python3 -m venv /tmp/rsvenv && /tmp/rsvenv/bin/pip install robosuite "mujoco>=3.3,<3.4"
    python -m benchmarks.robosuite_side_by_side --robosuite-python /tmp/rsvenv/bin/python

robosuite: ``suite.make("Door", robots="PandaOmron")`` (a Panda on Omron's mobile base, its default
whole-body controller, 20 Hz control like door_gym's 0.05 s), uniform random actions x0.1.
door_gym: ``door_gym/RoomDoor-v2`` (joint mode, random actions x0.1 as ``benchmarks.env_speed``).
Both step ``--steps`` times per round; rounds alternate (``--rounds``), the medians are compared.
Writes ``robosuite_side_by_side.{json,md}`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from pathlib import Path

import numpy as np

ROBOSUITE_SNIPPET = r"""
import sys, time, numpy as np
import robosuite as suite
steps = int(sys.argv[1])
env = suite.make("Door", robots="PandaOmron", has_renderer=False, has_offscreen_renderer=False,
                 use_camera_obs=False, control_freq=20)
env.reset()
low, high = env.action_spec
rng = np.random.default_rng(0)
total = 0.0
for i in range(steps):
    a = rng.uniform(low, high) * 0.1
    t = time.perf_counter()
    _, _, done, _ = env.step(a)
    total += time.perf_counter() - t
    if done:
        env.reset()
print(steps / total)
"""


def door_gym_rate(env_id: str, steps: int, seed: int = 0) -> float:
    import gymnasium as gym

    import door_gym  # noqa: F401

    env = gym.make(env_id).unwrapped
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    total = 0.0
    for _ in range(steps):
        a = rng.uniform(-0.1, 0.1, 10)
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        total += time.perf_counter() - t
        if term or trunc:
            env.reset(seed=int(rng.integers(1 << 30)))
    return steps / total


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robosuite-python", required=True, help="python of a venv with robosuite installed")
    ap.add_argument("--env-id", default="door_gym/RoomDoor-v2")
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default="benchmarks/results")
    args = ap.parse_args(argv)
    ours, theirs = [], []
    for r in range(args.rounds):
        ours.append(door_gym_rate(args.env_id, 3 * args.steps, seed=r))
        res = subprocess.run([args.robosuite_python, "-c", ROBOSUITE_SNIPPET, str(args.steps)],
                             capture_output=True, text=True, check=True)
        theirs.append(float(res.stdout.strip().splitlines()[-1]))
        print(f"round {r}: door_gym {ours[-1]:.0f} steps/s, robosuite Door {theirs[-1]:.1f} steps/s", flush=True)
    row = {"door_gym_env": args.env_id, "door_gym_steps_per_s": float(np.median(ours)),
           "robosuite_steps_per_s": float(np.median(theirs)), "ratio": float(np.median(ours) / np.median(theirs)),
           "rounds": args.rounds, "steps": args.steps}
    meta = {"date": time.strftime("%Y-%m-%d %H:%M"),
            "command": f"python -m benchmarks.robosuite_side_by_side --robosuite-python {args.robosuite_python}"}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "robosuite_side_by_side.json").write_text(json.dumps({"meta": meta, "row": row, "door_gym": ours, "robosuite": theirs}, indent=2))
    md = (f"Measured {meta['date']}, `{meta['command']}` (medians of {args.rounds} alternating rounds, resets excluded)\n\n"
          f"| {args.env_id} [steps/s] | robosuite Door, PandaOmron [steps/s] | ratio |\n|---|---|---|\n"
          f"| {row['door_gym_steps_per_s']:.0f} | {row['robosuite_steps_per_s']:.1f} | {row['ratio']:.1f}x |\n")
    (out / "robosuite_side_by_side.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()
