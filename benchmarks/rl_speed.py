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
* **Pinned workers**: the same AsyncVectorEnv x2 with ``door_gym.vector.pinned_worker`` (each
  worker on its own CPU), for each ``step_info``; and SB3's ``SubprocVecEnv`` x2 (what SB3's
  ``make_vec_env(..., vec_env_cls=SubprocVecEnv)`` builds; it resets a sub-env within the step
  that ended it, so every step is two real transitions), with ``step_info="minimal"``, its env
  factories plain and calling ``door_gym.vector.pin_to_cpu(rank)``.
* **Where a vector step's time goes**: the workers time their own ``step``, ``reset`` and the
  time outside them (from the end of one to the start of the next: their side of the pipes and
  the shared memory, and waiting), against the vector step's wall time and a single env's step;
  and how long after the main process starts sending the actions each worker starts its step;
  with Gymnasium's worker and with the pinned one.
* **A step after idling**: a single env's step (``step_info="minimal"``, the process pinned to
  one CPU like a pinned worker) back to back, after a ``time.sleep`` of ``IDLE_S`` (what a vector
  worker does between its steps: it sleeps in its pipe) and after a busy wait of the same length.

The single env, the vector env and the host's parallelism are measured in turn, ``--rounds``
times (so that the host's drift hits them alike); the tables give each round and the medians
(the ``*_over_single*`` keys of ``rl_speed.json`` are the medians of the rounds' ratios).
Everything runs in one process tree in one run (ratios are meaningful on a noisy machine).
"""

from __future__ import annotations

import argparse
import json
import os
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
               step_info: str = "full", pinned: bool = False) -> float:
    """Real transitions per second of an ``AsyncVectorEnv`` (reset-only autoreset steps excluded);
    ``pinned``: with ``door_gym.vector.pinned_worker``."""
    from functools import partial

    from door_gym.vector import pinned_worker

    envs = gym.vector.AsyncVectorEnv([partial(_make, env_id, mode, step_info) for _ in range(workers)],
                                     worker=pinned_worker if pinned else None)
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


def _current_cpu() -> int:
    """The CPU the calling thread runs on now (glibc's ``sched_getcpu``), -1 where unknown."""
    global _SCHED_GETCPU
    if _SCHED_GETCPU is None:
        try:
            import ctypes

            _SCHED_GETCPU = ctypes.CDLL(None).sched_getcpu
        except (OSError, AttributeError):
            _SCHED_GETCPU = lambda: -1  # noqa: E731
    return int(_SCHED_GETCPU())


_SCHED_GETCPU = None


class _CycleClock(gym.Wrapper):
    """Times a worker's own work: seconds in ``step`` and ``reset``, and between them (the worker's
    side of the vector env: writing the observation to shared memory, pickling and sending the
    result, then waiting for and unpickling the next command), reported as
    ``info["cycle_clock"]`` = [step s, steps, reset s, resets, between s, this call's start on the
    system's ``CLOCK_MONOTONIC`` (comparable across processes), the CPU it started on (-1 where
    unknown)]."""

    def __init__(self, env):
        super().__init__(env)
        self.clock = np.zeros(7)
        self._left = None

    def _timed(self, call, slot: int):
        start = time.perf_counter()
        if self._left is not None:
            self.clock[4] += start - self._left
        self.clock[5] = time.clock_gettime(time.CLOCK_MONOTONIC)
        self.clock[6] = _current_cpu()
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


def async_cycle(env_id: str, steps: int, seed: int = 0, pinned: bool = False) -> dict:
    """Where an ``AsyncVectorEnv`` x2 step's time goes (``step_info="minimal"`` plus the numbers of
    :class:`_CycleClock`; ``pinned``: with ``door_gym.vector.pinned_worker``): the vector step's wall
    time and, counted from the end of the vector env's first reset, each worker's time in ``step``
    and ``reset`` and outside them per vector step (its pipes and shared-memory work, and waiting
    for the main process and the other worker), the mean time from the main process's sending the
    actions to each worker's start of its step, the share of vector steps on which both workers
    started on the same CPU; and a single env's step in this process."""
    from functools import partial

    from door_gym.vector import pinned_worker

    single = _clocked(env_id)
    rng = np.random.default_rng(seed)
    single.reset(seed=seed)
    for _ in range(steps):
        _, _, term, trunc, _ = single.step(rng.uniform(-1, 1, single.action_space.shape))
        if term or trunc:
            single.reset()
    envs = gym.vector.AsyncVectorEnv([partial(_clocked, env_id) for _ in range(2)],
                                     worker=pinned_worker if pinned else None)
    _, info = envs.reset(seed=seed)
    start = np.asarray(info["cycle_clock"])  # the first reset, not part of the stepping
    lag = np.zeros(2)
    same_cpu = 0
    t = time.perf_counter()
    for _ in range(steps):
        action = rng.uniform(-1, 1, envs.action_space.shape)
        sent = time.clock_gettime(time.CLOCK_MONOTONIC)
        _, _, _, _, info = envs.step(action)
        clock = np.asarray(info["cycle_clock"])
        lag += clock[:, 5] - sent
        same_cpu += int(clock[0, 6] == clock[1, 6] >= 0)
    wall = time.perf_counter() - t
    envs.close()
    w = np.asarray(info["cycle_clock"]) - start  # (2, 7), over the ``steps`` vector steps (columns 0-4)
    return {"vector_step_ms": 1e3 * wall / steps, "single_step_ms": 1e3 * single.clock[0] / single.clock[1],
            "worker_step_ms": (1e3 * w[:, 0] / w[:, 1]).tolist(), "worker_resets": w[:, 3].tolist(),
            "worker_reset_ms": (1e3 * w[:, 2] / np.maximum(w[:, 3], 1)).tolist(),
            "worker_outside_step_ms_per_vector_step": (1e3 * w[:, 4] / steps).tolist(),
            "send_to_worker_start_ms": (1e3 * lag / steps).tolist(), "share_started_on_one_cpu": same_cpu / steps}


IDLE_S = 6e-4
"""The pause between steps of :func:`step_after_idle` [s], about a pinned worker's time outside its step."""


def step_after_idle(env_id: str, steps: int, seed: int = 0, rounds: int = 2) -> dict:
    """A single env's step time [ms] (``step_info="minimal"``, uniform random ee actions, the
    step alone timed, this process pinned to one CPU meanwhile, as a pinned worker is): back to
    back, after ``time.sleep(IDLE_S)``, after a busy wait of ``IDLE_S``; ``rounds`` times in turn
    (lists, one value a round)."""
    from door_gym.vector import pin_to_cpu, set_process_affinity

    env = _make(env_id, step_info="minimal")
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)

    def timed(pause: str) -> float:
        total = 0.0
        for _ in range(steps):
            action = rng.uniform(-1, 1, env.action_space.shape)
            if pause == "sleep":
                time.sleep(IDLE_S)
            elif pause == "busy":
                until = time.perf_counter() + IDLE_S
                while time.perf_counter() < until:
                    pass
            start = time.perf_counter()
            _, _, term, trunc, _ = env.step(action)
            total += time.perf_counter() - start
            if term or trunc:
                env.reset()
        return 1e3 * total / steps

    out = {"back_to_back": [], "after_sleep": [], "after_busy_wait": []}
    allowed = sorted(os.sched_getaffinity(0))
    pin_to_cpu(0)
    try:
        for _ in range(rounds):
            for key, pause in (("back_to_back", ""), ("after_sleep", "sleep"), ("after_busy_wait", "busy")):
                out[key].append(timed(pause))
    finally:
        set_process_affinity(allowed)
    return out


def _make_sb3_worker_env(env_id: str, rank: int, pinned: bool):
    """An env factory for SB3's ``SubprocVecEnv`` (runs in the worker process)."""
    if pinned:
        from door_gym.vector import pin_to_cpu

        pin_to_cpu(rank)
    return _make(env_id, step_info="minimal")


def sb3_subproc_rate(env_id: str, steps: int, seed: int = 0, pinned: bool = False) -> float:
    """Real transitions per second of SB3's ``SubprocVecEnv`` with 2 workers (``step_info="minimal"``,
    uniform random ee actions); ``pinned``: each factory pins its worker (``pin_to_cpu(rank)``)."""
    from functools import partial

    from stable_baselines3.common.vec_env import SubprocVecEnv

    envs = SubprocVecEnv([partial(_make_sb3_worker_env, env_id, rank, pinned) for rank in range(2)])
    try:
        envs.seed(seed)
        envs.reset()
        rng = np.random.default_rng(seed)
        n = max(1, steps // 2)
        t = time.perf_counter()
        for _ in range(n):
            envs.step(rng.uniform(-1, 1, (2, *envs.action_space.shape)))
        return 2 * n / (time.perf_counter() - t)
    finally:
        envs.close()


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
            # the two workers in turn, which first alternating by round
            order = (False, True) if r % 2 == 0 else (True, False)
            rates = {p: async_rate(VEC_ID, steps, seed=r, step_info=info, pinned=p) for p in order}
            vec, pinned = rates[False], rates[True]
            row[info] = {"single": single, "async2": vec, "ratio": vec / single}
            row[f"{info}_pinned"] = {"single": single, "async2": pinned, "ratio": pinned / single}
        order = (False, True) if r % 2 == 0 else (True, False)
        sb3 = {p: sb3_subproc_rate(VEC_ID, steps, seed=r, pinned=p) for p in order}
        for p, key in ((False, "sb3_subproc"), (True, "sb3_subproc_pinned")):
            row[key] = {"single": row["minimal"]["single"], "async2": sb3[p], "ratio": sb3[p] / row["minimal"]["single"]}
        # more workers than cores: each vector step's wait is shared by more transitions
        vec4 = async_rate(VEC_ID, steps, workers=4, seed=r, step_info="minimal")
        row["minimal_4_workers"] = {"single": row["minimal"]["single"], "async2": vec4,
                                    "ratio": vec4 / row["minimal"]["single"]}
        row["host_two_process_speedup"] = host_parallelism()
        print(f"round {r + 1}/{rounds}: " + ", ".join(f"{k} {row[k]['ratio']:.2f}x (pinned {row[k + '_pinned']['ratio']:.2f}x)"
                                                     for k in STEP_INFOS)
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
    cycles = {"gymnasium": async_cycle(VEC_ID, args.vec_steps), "pinned": async_cycle(VEC_ID, args.vec_steps, pinned=True)}
    idle = step_after_idle(VEC_ID, args.vec_steps // 2)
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
           "sb3_subproc2_over_single_minimal_info": med("sb3_subproc", "ratio"),
           "sb3_subproc2_pinned_over_single_minimal_info": med("sb3_subproc_pinned", "ratio"),
           **{f"async2_pinned_over_single{suffix}": med(f"{k}_pinned", "ratio")
              for k, suffix in (("full", ""), ("minimal", "_minimal_info"), ("none", "_no_info"))},
           "ppo_fps_drawer_ee": fps, "ppo_steps": args.ppo_steps, "vec_steps": args.vec_steps, "rounds": rounds,
           "async_cycle": cycles["gymnasium"], "async_cycle_pinned": cycles["pinned"], "step_after_idle_ms": idle}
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
           for k, label in {**{key: value for info, text in STEP_INFOS.items()
                               for key, value in ((info, text), (f"{info}_pinned", f"{text}, pinned workers"))},
                            "minimal_4_workers": "minimal, 4 workers (not the target's 2)",
                            "sb3_subproc": "minimal, SB3 SubprocVecEnv (not AsyncVectorEnv)",
                            "sb3_subproc_pinned": "minimal, SB3 SubprocVecEnv, pinned workers"}.items()]
    md += ["", "Two CPU-bound Python processes against one on this host, in the same rounds: "
           + ", ".join(f"{r['host_two_process_speedup']:.2f}x" for r in rounds) + f" (median {parallel:.2f}x).",
           "", f"Where an AsyncVectorEnv x2 step's time goes (`step_info=\"minimal\"`, {args.vec_steps} vector steps, "
           "timed inside the workers):", ""]
    for name, cycle in (("Gymnasium's worker", cycles["gymnasium"]), ("pinned workers (`door_gym.vector.pinned_worker`)", cycles["pinned"])):
        md += [f"- {name}: a vector step {cycle['vector_step_ms']:.2f} ms; in it each worker's step "
               + " / ".join(f"{x:.2f}" for x in cycle["worker_step_ms"]) + " ms (a single env's step in this process: "
               f"{cycle['single_step_ms']:.2f} ms), its resets "
               + " / ".join(f"{int(n)} x {x:.2f} ms" for n, x in zip(cycle["worker_resets"], cycle["worker_reset_ms"]))
               + ", its time outside step and reset per vector step (its pipes and shared memory, and waiting "
               "for the main process and the other worker) "
               + " / ".join(f"{x:.2f}" for x in cycle["worker_outside_step_ms_per_vector_step"]) + " ms; the workers "
               "started their steps " + " / ".join(f"{x:.2f}" for x in cycle["send_to_worker_start_ms"])
               + " ms after the main process began sending the actions (worker 0 is sent its action first), and "
               f"both started on the same CPU on {100 * cycle['share_started_on_one_cpu']:.0f} % of the vector steps."]
    md += ["", f"A single env's step (`step_info=\"minimal\"`, {args.vec_steps // 2} steps each, in turn) back to back: "
           + ", ".join(f"{x:.2f}" for x in idle["back_to_back"]) + f" ms; after a {1e3 * IDLE_S:.1f} ms `time.sleep`: "
           + ", ".join(f"{x:.2f}" for x in idle["after_sleep"]) + " ms; after a busy wait as long: "
           + ", ".join(f"{x:.2f}" for x in idle["after_busy_wait"]) + " ms.",
           "", f"SB3 PPO on {PPO_ID} (ee mode, {args.ppo_steps} steps): {fps:.0f} fps."]
    (out / "rl_speed.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
