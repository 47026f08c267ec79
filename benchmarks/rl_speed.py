"""What RL training gets from the env: SB3 PPO's fps and vectorization over worker processes.

Usage: ``python -m benchmarks.rl_speed [--ppo-steps 8192] [--vec-steps 3000] [--rounds 3] [--out benchmarks/results]``.

* **SB3 PPO fps**: PPO (``MlpPolicy``, SB3 defaults, 1 torch thread) from scratch on
  ``door_gym/Drawer-v2`` in the ee mode (``flat_obs=True``), ``--ppo-steps`` env steps; fps = env
  steps / wall time of ``learn`` (rollouts and updates), as SB3's logger reports it.
* **AsyncVectorEnv**: uniform random actions on ``door_gym/AnyMechanism-v2`` (ee mode) in a single
  env and in ``gymnasium.vector.AsyncVectorEnv`` with 2 worker processes; *real transitions* per
  second. With Gymnasium's next-step autoreset, the step after an episode's end only resets that
  sub-env: such reset-only steps are not counted. Measured with the default ``info``, with
  ``step_info="minimal"`` (three keys instead of ~18 to pickle, send and merge every step) and, as
  a bound, with a wrapper that returns an empty ``info``; and with 4 workers on the 2 cores
  (``step_info="minimal"``), for comparison.
* **The host's parallelism**: a pure-Python CPU-bound loop in one process and in two at once
  (``multiprocessing``); what two workers can get from this machine at that moment.
* **Where a vector step's time goes**: the workers time their own ``step``, ``reset`` and the
  time outside them (from the end of one to the start of the next: their side of the pipes and
  the shared memory, and waiting), against the vector step's wall time and a single env's step.

The single env, the vector env and the host's parallelism are measured in turn, ``--rounds``
times (so that the host's drift hits them alike); the tables give each round and the medians
(the ``*_over_single*`` keys of ``rl_speed.json`` are the medians of the rounds' ratios).
Everything runs in one process tree in one run (ratios are meaningful on a noisy machine).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import door_gym  # noqa: F401

VEC_ID = "door_gym/AnyMechanism-v2"
PPO_ID = "door_gym/Drawer-v2"


class _NoInfo(gym.Wrapper):
    """An empty ``info`` from ``step`` and ``reset``: the bound on what a smaller info can give."""

    def step(self, action):
        obs, reward, terminated, truncated, _ = self.env.step(action)
        return obs, reward, terminated, truncated, {}

    def reset(self, **kwargs):
        obs, _ = self.env.reset(**kwargs)
        return obs, {}


def _make(env_id: str, mode: str = "ee_velocity", step_info: str = "full"):
    """``step_info``: "full", "minimal" (``EnvConfig.step_info``) or "none" (:class:`_NoInfo`)."""
    import door_gym  # noqa: F401  (registers the ids in a worker process)

    env = gym.make(env_id, action_mode=mode, flat_obs=True, step_info="minimal" if step_info == "none" else step_info)
    return _NoInfo(env) if step_info == "none" else env


def single_env_rate(env_id: str, steps: int, seed: int = 0, mode: str = "ee_velocity", step_info: str = "full") -> float:
    env = _make(env_id, mode, step_info)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    t = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t)


def async_rate(env_id: str, steps: int, workers: int = 2, seed: int = 0, mode: str = "ee_velocity",
               step_info: str = "full") -> float:
    """Real transitions per second of an ``AsyncVectorEnv`` (reset-only autoreset steps excluded)."""
    from functools import partial

    envs = gym.vector.AsyncVectorEnv([partial(_make, env_id, mode, step_info) for _ in range(workers)])
    rng = np.random.default_rng(seed)
    envs.reset(seed=seed)
    done = np.zeros(workers, dtype=bool)
    real = 0
    t = time.perf_counter()
    while real < steps:
        _, _, term, trunc, _ = envs.step(rng.uniform(-1, 1, envs.action_space.shape))
        real += int(np.sum(~done))  # a sub-env that ended last step only reset now
        done = term | trunc
    wall = time.perf_counter() - t
    envs.close()
    return real / wall


class _CycleClock(gym.Wrapper):
    """Times a worker's own work: seconds in ``step`` and ``reset``, and between them (the worker's
    side of the vector env: writing the observation to shared memory, pickling and sending the
    result, then waiting for and unpickling the next command), reported as
    ``info["cycle_clock"]`` = [step s, steps, reset s, resets, between s]."""

    def __init__(self, env):
        super().__init__(env)
        self.clock = np.zeros(5)
        self._left = None

    def _timed(self, call, slot: int):
        start = time.perf_counter()
        if self._left is not None:
            self.clock[4] += start - self._left
        out = call()
        self._left = time.perf_counter()
        self.clock[slot] += self._left - start
        self.clock[slot + 1] += 1
        return out

    def step(self, action):
        obs, reward, terminated, truncated, info = self._timed(lambda: self.env.step(action), 0)
        return obs, reward, terminated, truncated, {**info, "cycle_clock": self.clock.copy()}

    def reset(self, **kwargs):
        obs, info = self._timed(lambda: self.env.reset(**kwargs), 2)
        return obs, {**info, "cycle_clock": self.clock.copy()}


def _clocked(env_id: str):
    return _CycleClock(_make(env_id, step_info="minimal"))


def async_cycle(env_id: str, steps: int, seed: int = 0) -> dict:
    """Where an ``AsyncVectorEnv`` x2 step's time goes (``step_info="minimal"`` plus the five numbers
    of :class:`_CycleClock`): the vector step's wall time and, counted from the end of the vector
    env's first reset, each worker's time in ``step`` and ``reset`` and outside them per vector step
    (its pipes and shared-memory work, and waiting for the main process and the other worker); and
    a single env's step in this process."""
    from functools import partial

    single = _clocked(env_id)
    rng = np.random.default_rng(seed)
    single.reset(seed=seed)
    for _ in range(steps):
        _, _, term, trunc, _ = single.step(rng.uniform(-1, 1, single.action_space.shape))
        if term or trunc:
            single.reset()
    envs = gym.vector.AsyncVectorEnv([partial(_clocked, env_id) for _ in range(2)])
    _, info = envs.reset(seed=seed)
    start = np.asarray(info["cycle_clock"])  # the first reset, not part of the stepping
    t = time.perf_counter()
    for _ in range(steps):
        _, _, _, _, info = envs.step(rng.uniform(-1, 1, envs.action_space.shape))
    wall = time.perf_counter() - t
    envs.close()
    w = np.asarray(info["cycle_clock"]) - start  # (2, 5), over the ``steps`` vector steps
    return {"vector_step_ms": 1e3 * wall / steps, "single_step_ms": 1e3 * single.clock[0] / single.clock[1],
            "worker_step_ms": (1e3 * w[:, 0] / w[:, 1]).tolist(), "worker_resets": w[:, 3].tolist(),
            "worker_reset_ms": (1e3 * w[:, 2] / np.maximum(w[:, 3], 1)).tolist(),
            "worker_outside_step_ms_per_vector_step": (1e3 * w[:, 4] / steps).tolist()}


def _cpu_work(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i
    return total


def host_parallelism(n: int = 2_000_000) -> float:
    """Two CPU-bound Python processes at once against one: the speed-up (2.0 on two free cores)."""
    import multiprocessing as mp

    t = time.perf_counter()
    _cpu_work(n)
    one = time.perf_counter() - t
    with mp.Pool(2) as pool:
        t = time.perf_counter()
        pool.map(_cpu_work, [n, n])
        two = time.perf_counter() - t
    return 2 * one / two


def ppo_fps(steps: int, seed: int = 0) -> float:
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    model = PPO("MlpPolicy", _make(PPO_ID), seed=seed, verbose=0, n_steps=2048)
    t = time.perf_counter()
    model.learn(total_timesteps=steps)
    return model.num_timesteps / (time.perf_counter() - t)


STEP_INFOS = {"full": "full (default)", "minimal": "minimal", "none": "none (a wrapper returning {}: the bound)"}


def vector_rounds(rounds: int, steps: int) -> list[dict]:
    """Per round: single env and AsyncVectorEnv x2 rates for each ``step_info``, then the host's
    two-process speed-up."""
    out = []
    for r in range(rounds):
        row = {}
        for info in STEP_INFOS:
            single = single_env_rate(VEC_ID, steps, seed=r, step_info=info)
            vec = async_rate(VEC_ID, steps, seed=r, step_info=info)
            row[info] = {"single": single, "async2": vec, "ratio": vec / single}
        # more workers than cores: each vector step's wait is shared by more transitions
        vec4 = async_rate(VEC_ID, steps, workers=4, seed=r, step_info="minimal")
        row["minimal_4_workers"] = {"single": row["minimal"]["single"], "async2": vec4,
                                    "ratio": vec4 / row["minimal"]["single"]}
        row["host_two_process_speedup"] = host_parallelism()
        print(f"round {r + 1}/{rounds}: " + ", ".join(f"{k} {row[k]['ratio']:.2f}x" for k in STEP_INFOS)
              + f"; host {row['host_two_process_speedup']:.2f}x", flush=True)
        out.append(row)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ppo-steps", type=int, default=8192)
    ap.add_argument("--vec-steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3, help="single/vector/host measurements in turn, this many times")
    ap.add_argument("--out", default="benchmarks/results")
    args = ap.parse_args(argv)
    if args.rounds < 1:
        raise SystemExit("--rounds must be >= 1")
    rounds = vector_rounds(args.rounds, args.vec_steps)
    cycle = async_cycle(VEC_ID, args.vec_steps)
    fps = ppo_fps(args.ppo_steps)

    def med(info: str, key: str) -> float:
        return float(np.median([r[info][key] for r in rounds]))

    parallel = float(np.median([r["host_two_process_speedup"] for r in rounds]))
    row = {"single_env_steps_per_s": med("full", "single"), "async2_real_transitions_per_s": med("full", "async2"),
           "async2_over_single": med("full", "ratio"),
           "single_env_steps_per_s_minimal_info": med("minimal", "single"),
           "async2_real_transitions_per_s_minimal_info": med("minimal", "async2"),
           "async2_over_single_minimal_info": med("minimal", "ratio"),
           "single_env_steps_per_s_no_info": med("none", "single"), "async2_real_transitions_per_s_no_info": med("none", "async2"),
           "async2_over_single_no_info": med("none", "ratio"), "host_two_process_speedup": parallel,
           "async4_over_single_minimal_info": med("minimal_4_workers", "ratio"),
           "ppo_fps_drawer_ee": fps, "ppo_steps": args.ppo_steps, "vec_steps": args.vec_steps, "rounds": rounds,
           "async_cycle": cycle}
    meta = {"machine": platform.processor() or platform.machine(), "date": time.strftime("%Y-%m-%d %H:%M"),
            "command": " ".join(["python -m benchmarks.rl_speed", *(sys.argv[1:] if argv is None else argv)])}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "rl_speed.json").write_text(json.dumps({"meta": meta, "row": row}, indent=2))
    md = [f"Measured {meta['date']}, `{meta['command']}` ({args.rounds} rounds, {args.vec_steps} real transitions "
          f"each; medians over the rounds)", "",
          "| step_info | single env, uniform random ee [steps/s] | AsyncVectorEnv (2 workers unless said), real transitions/s | ratio | ratio per round |",
          "|---|---|---|---|---|"]
    md += [f"| {label} | {med(k, 'single'):.0f} | {med(k, 'async2'):.0f} | {med(k, 'ratio'):.2f} | "
           + ", ".join(f"{r[k]['ratio']:.2f}" for r in rounds) + " |"
           for k, label in {**STEP_INFOS, "minimal_4_workers": "minimal, 4 workers (not the target's 2)"}.items()]
    md += ["", "Two CPU-bound Python processes against one on this host, in the same rounds: "
           + ", ".join(f"{r['host_two_process_speedup']:.2f}x" for r in rounds) + f" (median {parallel:.2f}x).",
           "", f"Where an AsyncVectorEnv x2 step's time goes (`step_info=\"minimal\"`, {args.vec_steps} vector steps, "
           "timed inside the workers): a vector step "
           f"{cycle['vector_step_ms']:.2f} ms; in it each worker's step "
           + " / ".join(f"{x:.2f}" for x in cycle["worker_step_ms"]) + " ms (a single env's step in this process: "
           f"{cycle['single_step_ms']:.2f} ms), its resets "
           + " / ".join(f"{int(n)} x {x:.2f} ms" for n, x in zip(cycle["worker_resets"], cycle["worker_reset_ms"]))
           + ", and its time outside step and reset per vector step (its pipes and shared memory, and waiting "
           "for the main process and the other worker) "
           + " / ".join(f"{x:.2f}" for x in cycle["worker_outside_step_ms_per_vector_step"]) + " ms.",
           "", f"SB3 PPO on {PPO_ID} (ee mode, {args.ppo_steps} steps): {fps:.0f} fps."]
    (out / "rl_speed.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
