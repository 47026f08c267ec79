"""v3 beside v2 (and robosuite's mobile Door) in one run: the step, the reset, the RL regime.

``python -m benchmarks.v3_speed [--rounds 3] [--steps 600] [--robosuite-python /tmp/rsvenv/bin/python] [--out benchmarks/results/v3]``

For every family id (``Drawer`` ... ``CabinetDoor``, ``AnyMechanism``) at ``-v2`` and ``-v3``, in rounds
that alternate the order of the two versions:

* **step**: the mean time of an env step with small random actions (x0.1, resets excluded), in both
  action modes; the v3/v2 ratio per id and mode (target: <= 0.55);
* **reset**: the median time of ``reset`` over random seeds (target: v3 no slower than v2);
* **RL regime**: uniform random actions over the whole action box, resets included in the time (what
  an RL agent's exploration costs): transitions per second in both modes.

robosuite (in its own virtual environment, it needs mujoco 3.3; ``--robosuite-python``, skipped
without it): ``suite.make("Door", robots="PandaOmron")`` at 20 Hz control, uniform random actions
over its whole action spec, 1000 steps per round (its horizon, so one reset, included; the first reset
after ``make`` loads the model and is not counted, as door_gym's construction is not). The target: v3 (ee mode) >= 15x
robosuite. Writes ``v3_speed.{json,md}`` and ``v3_speed.png`` (steps/s per id) under ``--out``::

    python3 -m venv /tmp/rsvenv && /tmp/rsvenv/bin/pip install robosuite "mujoco>=3.3,<3.4"
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

STEMS = ("Drawer", "SlidingDoor", "SlidingLid", "RoomDoor", "Dishwasher", "CabinetDoor", "AnyMechanism")
MODES = ("joint_velocity", "ee_velocity")
TARGET_STEP_RATIO = 0.55
TARGET_ROBOSUITE = 15.0

ROBOSUITE_RL = r"""
import sys, time, numpy as np
import robosuite as suite
steps = int(sys.argv[1])
env = suite.make("Door", robots="PandaOmron", has_renderer=False, has_offscreen_renderer=False,
                 use_camera_obs=False, control_freq=20)
rng = np.random.default_rng(int(sys.argv[2]))
env.reset()  # the first reset after make loads the model: construction, not counted (as for door_gym)
low, high = env.action_spec
n, resets = 0, 0
t = time.perf_counter()
while n < steps:
    _, _, done, _ = env.step(rng.uniform(low, high))
    n += 1
    if done:  # the horizon (1000 steps): robosuite's episodes have no other end
        env.reset()
        resets += 1
print(n / (time.perf_counter() - t), resets)
"""


def _make(env_id: str, mode: str):
    import gymnasium as gym

    import door_gym  # noqa: F401

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # v2 is "out of date"
        return gym.make(env_id, action_mode=mode)


def step_time(env_id: str, mode: str, steps: int, seed: int) -> float:
    """Mean seconds per ``step`` with small random actions (x0.1), resets excluded."""
    env = _make(env_id, mode)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    shape = env.action_space.shape
    total, n = 0.0, 0
    while n < steps:
        a = rng.uniform(-0.1, 0.1, shape)
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        total += time.perf_counter() - t
        n += 1
        if term or trunc:
            env.reset(seed=int(rng.integers(1 << 30)))
    env.close()
    return total / n


def reset_time(env_id: str, resets: int, seed: int) -> float:
    """Median seconds per ``reset`` over random seeds."""
    env = _make(env_id, "joint_velocity")
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    times = []
    for _ in range(resets):
        s = int(rng.integers(1 << 30))
        t = time.perf_counter()
        env.reset(seed=s)
        times.append(time.perf_counter() - t)
    env.close()
    return float(np.median(times))


def rl_rate(env_id: str, mode: str, steps: int, seed: int) -> dict:
    """Uniform random actions over the whole box, resets included: transitions/s, median episode length."""
    env = _make(env_id, mode)
    rng = np.random.default_rng(seed)
    shape = env.action_space.shape
    lengths, ep, n = [], 0, 0
    t = time.perf_counter()
    env.reset(seed=seed)
    while n < steps:
        _, _, term, trunc, _ = env.step(rng.uniform(-1.0, 1.0, shape))
        n += 1
        ep += 1
        if term or trunc:
            lengths.append(ep)
            ep = 0
            env.reset(seed=int(rng.integers(1 << 30)))
    rate = n / (time.perf_counter() - t)
    env.close()
    return {"steps_per_s": rate, "median_episode": float(np.median(lengths)) if lengths else float(ep)}


def robosuite_rate(python: str, steps: int, seed: int) -> float:
    """robosuite's transitions/s over ``steps`` uniform random steps, its resets (at the 1000-step horizon) included."""
    res = subprocess.run([python, "-c", ROBOSUITE_RL, str(steps), str(seed)], capture_output=True, text=True, check=True)
    return float(res.stdout.strip().splitlines()[-1].split()[0])


def measure(rounds: int, steps: int, resets: int, rl_steps: int, robosuite_python: str | None,
            robosuite_steps: int) -> dict:
    data: dict = {"step": {}, "reset": {}, "rl": {}, "robosuite": []}
    for r in range(rounds):
        order = ("v2", "v3") if r % 2 == 0 else ("v3", "v2")
        for stem in STEMS:
            for v in order:
                env_id = f"door_gym/{stem}-{v}"
                for mode in MODES:
                    data["step"].setdefault(env_id, {}).setdefault(mode, []).append(step_time(env_id, mode, steps, r))
                    data["rl"].setdefault(env_id, {}).setdefault(mode, []).append(rl_rate(env_id, mode, rl_steps, r))
                data["reset"].setdefault(env_id, []).append(reset_time(env_id, resets, r))
            print(f"round {r} {stem}: step v2/v3 joint "
                  f"{1e3 * data['step'][f'door_gym/{stem}-v2']['joint_velocity'][-1]:.2f} / "
                  f"{1e3 * data['step'][f'door_gym/{stem}-v3']['joint_velocity'][-1]:.2f} ms", flush=True)
        if robosuite_python:
            data["robosuite"].append(robosuite_rate(robosuite_python, robosuite_steps, r))
            print(f"round {r}: robosuite Door {data['robosuite'][-1]:.1f} steps/s", flush=True)
    return data


def summarize(data: dict) -> dict:
    rows = []
    rs = float(np.median(data["robosuite"])) if data["robosuite"] else None
    for stem in STEMS:
        v2, v3 = f"door_gym/{stem}-v2", f"door_gym/{stem}-v3"
        row = {"stem": stem}
        for mode in MODES:
            s2, s3 = np.array(data["step"][v2][mode]), np.array(data["step"][v3][mode])
            row[f"step_ms_v2_{mode}"] = 1e3 * float(np.median(s2))
            row[f"step_ms_v3_{mode}"] = 1e3 * float(np.median(s3))
            row[f"step_ratio_{mode}"] = float(np.median(s3 / s2))  # per round, then the median
            for v, env_id in (("v2", v2), ("v3", v3)):
                row[f"rl_{v}_{mode}"] = float(np.median([x["steps_per_s"] for x in data["rl"][env_id][mode]]))
                row[f"rl_episode_{v}_{mode}"] = float(np.median([x["median_episode"] for x in data["rl"][env_id][mode]]))
            if rs:
                row[f"vs_robosuite_v3_{mode}"] = row[f"rl_v3_{mode}"] / rs
                row[f"vs_robosuite_v2_{mode}"] = row[f"rl_v2_{mode}"] / rs
        row["reset_ms_v2"] = 1e3 * float(np.median(data["reset"][v2]))
        row["reset_ms_v3"] = 1e3 * float(np.median(data["reset"][v3]))
        row["reset_ratio"] = float(np.median(np.array(data["reset"][v3]) / np.array(data["reset"][v2])))
        rows.append(row)
    return {"rows": rows, "robosuite_steps_per_s": rs}


def markdown(summary: dict, meta: dict) -> str:
    rs = summary["robosuite_steps_per_s"]
    L = [f"Measured {meta['date']} on {meta['host']}, `{meta['command']}` (medians over {meta['rounds']} rounds that "
         f"alternate v2 and v3; ratios per round, then their median).", "",
         "| id | step v2 → v3, joint [ms] | ratio | step v2 → v3, ee [ms] | ratio | reset v2 → v3 [ms] | ratio | "
         "RL regime v2 → v3, joint [steps/s] | RL regime v2 → v3, ee [steps/s] | v3 / robosuite, joint / ee |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    for r in summary["rows"]:
        vs = "-" if rs is None else f"{r['vs_robosuite_v3_joint_velocity']:.1f}x / {r['vs_robosuite_v3_ee_velocity']:.1f}x"
        L.append(f"| `{r['stem']}` | {r['step_ms_v2_joint_velocity']:.2f} → {r['step_ms_v3_joint_velocity']:.2f} | "
                 f"{r['step_ratio_joint_velocity']:.2f} | {r['step_ms_v2_ee_velocity']:.2f} → {r['step_ms_v3_ee_velocity']:.2f} | "
                 f"{r['step_ratio_ee_velocity']:.2f} | {r['reset_ms_v2']:.2f} → {r['reset_ms_v3']:.2f} | {r['reset_ratio']:.2f} | "
                 f"{r['rl_v2_joint_velocity']:.0f} → {r['rl_v3_joint_velocity']:.0f} | "
                 f"{r['rl_v2_ee_velocity']:.0f} → {r['rl_v3_ee_velocity']:.0f} | {vs} |")
    rows = summary["rows"]
    L += ["", f"robosuite `Door` (PandaOmron, 20 Hz, uniform random actions over its whole action spec, resets "
          f"included): {'not measured' if rs is None else f'{rs:.1f} steps/s'}.", "",
          "Targets: v3 step <= " + f"{TARGET_STEP_RATIO}x v2 in both modes: joint "
          f"{sum(r['step_ratio_joint_velocity'] <= TARGET_STEP_RATIO for r in rows)}/{len(rows)} ids, ee "
          f"{sum(r['step_ratio_ee_velocity'] <= TARGET_STEP_RATIO for r in rows)}/{len(rows)}; reset no slower "
          f"(ratio <= 1.05): {sum(r['reset_ratio'] <= 1.05 for r in rows)}/{len(rows)}"
          + ("" if rs is None else f"; v3 >= {TARGET_ROBOSUITE:.0f}x robosuite in the RL regime: ee "
             f"{sum(r['vs_robosuite_v3_ee_velocity'] >= TARGET_ROBOSUITE for r in rows)}/{len(rows)}, joint "
             f"{sum(r['vs_robosuite_v3_joint_velocity'] >= TARGET_ROBOSUITE for r in rows)}/{len(rows)}") + "."]
    return "\n".join(L) + "\n"


def figure(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summary["rows"]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2), sharey=True)
    for ax, mode in zip(axes, MODES):
        ax.bar(x - 0.2, [r[f"rl_v2_{mode}"] for r in rows], 0.4, label="v2 (2 ms)")
        ax.bar(x + 0.2, [r[f"rl_v3_{mode}"] for r in rows], 0.4, label="v3 (5 ms)")
        if summary["robosuite_steps_per_s"]:
            ax.axhline(summary["robosuite_steps_per_s"], color="k", ls="--", lw=1, label="robosuite Door (PandaOmron)")
        ax.set_xticks(x)
        ax.set_xticklabels([r["stem"] for r in rows], rotation=30, ha="right")
        ax.set_title(f"{mode}: uniform random actions, resets included")
        ax.set_yscale("log")
    axes[0].set_ylabel("transitions / s (one core)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.v3_speed", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--steps", type=int, default=600, help="steps per id, mode and round for the step time")
    p.add_argument("--resets", type=int, default=60)
    p.add_argument("--rl-steps", type=int, default=1500)
    p.add_argument("--robosuite-python", default=None)
    p.add_argument("--robosuite-steps", type=int, default=1000, help="robosuite steps per round (its horizon: 1000)")
    p.add_argument("--out", default="benchmarks/results/v3")
    args = p.parse_args(argv)
    for name in ("rounds", "steps", "resets", "rl_steps", "robosuite_steps"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name.replace('_', '-')} must be >= 1")
    if args.robosuite_python and not Path(args.robosuite_python).exists():
        raise SystemExit(f"--robosuite-python: {args.robosuite_python} does not exist")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = measure(args.rounds, args.steps, args.resets, args.rl_steps, args.robosuite_python, args.robosuite_steps)
    summary = summarize(data)
    meta = {"date": time.strftime("%Y-%m-%d %H:%M"), "host": f"{platform.machine()}, {platform.python_version()}",
            "rounds": args.rounds, "command": "python -m benchmarks.v3_speed " + " ".join(argv if argv is not None else sys.argv[1:])}
    (out / "v3_speed.json").write_text(json.dumps({"meta": meta, "summary": summary, "raw": data}, indent=1))
    (out / "v3_speed.md").write_text(markdown(summary, meta))
    figure(summary, out / "v3_speed.png")
    print(markdown(summary, meta))
    return 0


if __name__ == "__main__":
    sys.exit(main())
