"""Env speed benchmark: env steps/s (random actions, oracle) beside the raw physics ceiling, reset
time and its ratio to a step, the ee step also with ``step_info="minimal"``, and what RL sees: uniform random actions *including* resets, in both
action modes, with the episodes' median length, and the cost per step of each perception sensor
(``door_gym.perception``: lidar, wrist depth, RGB; ``--sensor-steps 0`` skips them).

Usage: ``python -m benchmarks.env_speed [--steps 3000] [--resets 100] [--out benchmarks/results]``;
``--ids door_gym/RoomDoorWall-v2,...`` measures registered ids instead of the families
(``DoorEnv(family=...)``); ``--ids all`` every registered v2 id.
Everything is measured in one run, so the ratios are meaningful on a noisy machine. The ceiling is
the same compiled model stepped with ``mj_step(model, data, nstep=n_substeps)`` only.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: the rgb sensor's offscreen context
import platform
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

import door_gym  # noqa: F401
from door_gym.env import DoorEnv
from door_gym.oracle import OraclePolicy


def uniform_random_with_resets(family: str, env_id: str | None, mode: str, steps: int, seed: int = 0) -> dict:
    """Uniform random actions in [-1, 1] (what an RL agent explores with), resets included in the
    time: env steps per second of wall time, and the median episode length [steps]."""

    env = gym.make(env_id, action_mode=mode) if env_id is not None else gym.make(
        door_gym.FAMILY_TO_ID[family], action_mode=mode)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    lengths, n, ep = [], 0, 0
    t = time.perf_counter()
    while n < steps:
        _, _, term, trunc, _ = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
        n += 1
        ep += 1
        if term or trunc:
            lengths.append(ep)
            ep = 0
            env.reset(seed=int(rng.integers(1 << 30)))
    wall = time.perf_counter() - t
    return {"steps_per_s": n / wall, "median_episode": float(np.median(lengths)) if lengths else float(ep),
            "episodes": len(lengths)}


def timed_random_steps(env, steps: int, rng: np.random.Generator, seed: int) -> tuple[float, float]:
    """(env steps/s, raw mj_step steps/s) over ``steps`` small random actions (x0.1), resets excluded."""
    import door_gym.env as env_module

    physics_time = [0.0]
    real_step = mujoco.mj_step

    def timed_step(m, d, nstep=1):
        t = time.perf_counter()
        real_step(m, d, nstep=nstep)
        physics_time[0] += time.perf_counter() - t

    env.reset(seed=seed)
    step_time, n = 0.0, 0
    shape = env.action_space.shape
    env_module.mujoco.mj_step = timed_step
    try:
        while n < steps:
            a = rng.uniform(-0.1, 0.1, shape)
            t = time.perf_counter()
            _, _, term, trunc, _ = env.step(a)
            step_time += time.perf_counter() - t
            n += 1
            if term or trunc:
                t_reset = physics_time[0]
                env.reset(seed=int(rng.integers(1 << 30)))
                physics_time[0] = t_reset  # reset's settling is not part of the step timing
    finally:
        env_module.mujoco.mj_step = real_step
    return n / step_time, n / physics_time[0]


def bench_family(family: str, steps: int, resets: int, seed: int = 0, env_id: str | None = None,
                 uniform_steps: int = 3000) -> dict:
    """One row: ``DoorEnv(family=family)``, or the registered ``env_id`` (then ``family`` is its name)."""
    if env_id is not None:
        env = gym.make(env_id).unwrapped
    else:
        env = gym.make(door_gym.FAMILY_TO_ID[family]).unwrapped
    rng = np.random.default_rng(seed)
    # Reset time.
    reset_times = []
    for i in range(resets):
        t = time.perf_counter()
        env.reset(seed=seed + i)
        reset_times.append(time.perf_counter() - t)
    # Random actions (small, so that episodes last; resets excluded from the timing). The physics
    # inside env.step is timed too (mj_step wrapped), so the ceiling is measured on the very same
    # states, model and substeps.
    random_sps, raw_sps = timed_random_steps(env, steps, rng, seed)
    ee_env = gym.make(env_id or door_gym.FAMILY_TO_ID[family], action_mode="ee_velocity").unwrapped
    random_sps_ee, raw_sps_ee = timed_random_steps(ee_env, steps, rng, seed)
    ee_min = gym.make(env_id or door_gym.FAMILY_TO_ID[family], action_mode="ee_velocity", step_info="minimal").unwrapped
    random_sps_ee_min, raw_sps_ee_min = timed_random_steps(ee_min, steps, rng, seed)
    # Oracle: env.step time and oracle+env time.
    oracle = OraclePolicy()
    obs, info = env.reset(seed=seed)
    oracle.reset()
    env_time, total_time, n = 0.0, 0.0, 0
    while n < steps:
        t0 = time.perf_counter()
        a = oracle.act(obs, info)
        t1 = time.perf_counter()
        obs, _, term, trunc, info = env.step(a)
        t2 = time.perf_counter()
        env_time += t2 - t1
        total_time += t2 - t0
        n += 1
        if term or trunc or n % 150 == 0:
            obs, info = env.reset(seed=int(rng.integers(1 << 30)))
            oracle.reset()
    nsub = env.config.sim.n_substeps
    uniform = {mode: uniform_random_with_resets(family, env_id, mode, uniform_steps, seed)
               for mode in ("joint_velocity", "ee_velocity")} if uniform_steps else {}
    step_ms = 1e3 / random_sps
    return {
        **{f"uniform_{k}_{m}": v for m, row in uniform.items() for k, v in row.items()},
        "reset_over_step": float(np.median(reset_times)) * 1e3 / step_ms,
        "random_steps_per_s_ee": random_sps_ee,
        "step_cost_vs_ceiling_ee": raw_sps_ee / random_sps_ee,
        "step_cost_vs_ceiling_ee_minimal_info": raw_sps_ee_min / random_sps_ee_min,
        "family": family,
        "random_steps_per_s": random_sps,
        "oracle_env_steps_per_s": n / env_time,
        "oracle_total_steps_per_s": n / total_time,
        "raw_ceiling_steps_per_s": raw_sps,
        "step_cost_vs_ceiling": raw_sps / random_sps,
        "reset_ms_median": 1e3 * float(np.median(reset_times)),
        "reset_ms_p95": 1e3 * float(np.percentile(reset_times, 95)),
        "n_substeps": nsub,
    }


def sensor_costs(env_id: str, steps: int = 200, rgb_frames: int = 20, seed: int = 0) -> dict:
    """Milliseconds per call (median) of each perception sensor (``door_gym.perception``) on the
    states of a random-action rollout of ``env_id``, and the env step without sensors in the same
    run: ``lidar`` (2 x 271 rays), ``wrist_depth`` (64 x 48 rays), ``rgb`` (both cameras, 128 x 96,
    OpenGL by ``MUJOCO_GL``)."""
    env = gym.make(env_id, perception=("lidar", "wrist_depth", "rgb")).unwrapped
    quiet = gym.make(env_id).unwrapped
    rng = np.random.default_rng(seed)
    times: dict[str, list[float]] = {"lidar": [], "wrist_depth": [], "rgb": [], "step": []}
    env.reset(seed=seed)
    quiet.reset(seed=seed)
    sensors = dict(zip(("lidar", "wrist_depth", "rgb"), env._perception))
    for i in range(steps):
        a = rng.uniform(-0.05, 0.05, env.action_space.shape)
        t = time.perf_counter()
        _, _, term, trunc, _ = quiet.step(a)
        times["step"].append(time.perf_counter() - t)
        if term or trunc:
            quiet.reset(seed=seed + i + 1)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset(seed=seed + i + 1)
        for name in ("lidar", "wrist_depth") + (("rgb",) if i < rgb_frames else ()):
            t = time.perf_counter()
            sensors[name].observe(env)
            times[name].append(time.perf_counter() - t)
    env.close()
    return {f"sensor_ms_{k}": 1e3 * float(np.median(v)) for k, v in times.items()}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--resets", type=int, default=100)
    parser.add_argument("--uniform-steps", type=int, default=3000,
                        help="uniform-random steps (resets included) per action mode; 0 skips them")
    parser.add_argument("--families", default=",".join(door_gym.FAMILIES))
    parser.add_argument("--ids", default="", help="comma-separated registered ids to measure instead of --families; 'all': every v2 id")
    parser.add_argument("--out", default="benchmarks/results")
    parser.add_argument("--sensor-steps", type=int, default=200,
                        help="steps on which each perception sensor is timed (0 skips the sensor columns)")
    args = parser.parse_args(argv)
    rows = []
    if args.ids == "all":
        from gymnasium.envs.registration import registry

        names = sorted(i for i in registry if i.startswith("door_gym/") and i.endswith(f"-{door_gym.registration.VERSION}"))
    else:
        names = args.ids.split(",") if args.ids else args.families.split(",")
    for fam in names:
        row = bench_family(fam, args.steps, args.resets, env_id=fam if args.ids else None, uniform_steps=args.uniform_steps)
        if args.sensor_steps:
            row.update(sensor_costs(fam if args.ids else door_gym.FAMILY_TO_ID[fam], args.sensor_steps))
        rows.append(row)
        print(f"{fam:30s} random {row['random_steps_per_s']:6.0f}/s ceiling/env {row['step_cost_vs_ceiling']:.2f}"
              f"  reset median {row['reset_ms_median']:.2f} ms p95 {row['reset_ms_p95']:.2f} ms ({row['reset_over_step']:.1f} steps)"
              + (f"  uniform+resets joint {row['uniform_steps_per_s_joint_velocity']:.0f}/s (median ep {row['uniform_median_episode_joint_velocity']:.0f})"
                 f" ee {row['uniform_steps_per_s_ee_velocity']:.0f}/s (median ep {row['uniform_median_episode_ee_velocity']:.0f})"
                 if args.uniform_steps else "")
              + (f"  sensors [ms] lidar {row['sensor_ms_lidar']:.2f} depth {row['sensor_ms_wrist_depth']:.2f} "
                 f"rgb {row['sensor_ms_rgb']:.1f} (step {row['sensor_ms_step']:.2f})" if args.sensor_steps else ""), flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
            "mujoco": mujoco.__version__, "date": time.strftime("%Y-%m-%d %H:%M"), "MUJOCO_GL": os.environ.get("MUJOCO_GL")}
    (out / "env_speed.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    lines = [f"| {'id' if args.ids else 'family'} | random steps/s | oracle env steps/s | raw ceiling steps/s | ceiling/env "
             "| reset median [ms] | reset p95 [ms] | reset / step | uniform+resets joint [steps/s] | median episode joint "
             "| uniform+resets ee [steps/s] | median episode ee | random ee steps/s | ceiling/env ee "
             "| ceiling/env ee, step_info minimal | lidar [ms] | wrist depth 64x48 [ms] | rgb 2 x 128x96 [ms] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        u = (f"{r['uniform_steps_per_s_joint_velocity']:.0f} | {r['uniform_median_episode_joint_velocity']:.0f} | "
             f"{r['uniform_steps_per_s_ee_velocity']:.0f} | {r['uniform_median_episode_ee_velocity']:.0f}"
             if args.uniform_steps else "- | - | - | -")
        lines.append(f"| {r['family']} | {r['random_steps_per_s']:.0f} | {r['oracle_env_steps_per_s']:.0f} | "
                     f"{r['raw_ceiling_steps_per_s']:.0f} | {r['step_cost_vs_ceiling']:.2f} | {r['reset_ms_median']:.2f} | "
                     f"{r['reset_ms_p95']:.2f} | {r['reset_over_step']:.1f} | {u} | {r['random_steps_per_s_ee']:.0f} | "
                     f"{r['step_cost_vs_ceiling_ee']:.2f} | {r['step_cost_vs_ceiling_ee_minimal_info']:.2f} | "
                     + (f"{r['sensor_ms_lidar']:.2f} | {r['sensor_ms_wrist_depth']:.2f} | {r['sensor_ms_rgb']:.1f} |"
                        if "sensor_ms_lidar" in r else "- | - | - |"))
    command = " ".join(["python -m benchmarks.env_speed", *(sys.argv[1:] if argv is None else argv)])
    (out / "env_speed.md").write_text(f"Measured {meta['date']}, mujoco {meta['mujoco']}, MUJOCO_GL={meta['MUJOCO_GL']}, `{command}`\n\n" + "\n".join(lines) + "\n")
    print(f"wrote {out / 'env_speed.json'} and {out / 'env_speed.md'}")


if __name__ == "__main__":
    main()
