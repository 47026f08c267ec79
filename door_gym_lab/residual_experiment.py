"""Residual SAC vs the classical base policy alone vs SAC from scratch, several training seeds each.

Usage::

    python -m scripts.residual_experiment                 # full run (see docs/residual_rl.md for its wall time)
    python -m scripts.residual_experiment --steps 2000 --seeds 0 --test-episodes 4 --eval-episodes 2 \\
        --out /tmp/rx --doc /tmp/rx/residual_rl.md --json /tmp/rx/residual_rl.json \\
        --plot /tmp/rx/curves.png                         # smoke test

What it does (all numbers in the report are computed here):

1. evaluates the base policy (``ClassicalPolicy.for_env(env, controller="c2")``: bound to the env's
   control period and force limit) on the ``--test-episodes`` seeded test episodes (seeds
   ``--test-seed`` ...) and on the periodic-evaluation episodes;
2. trains residual SAC and SAC from scratch for every seed of ``--seeds``
   (``door_gym_lab.train_residual.train``, same env steps, network and update ratio), ``--workers``
   runs at a time, with periodic seeded evaluations;
3. evaluates every final agent through ``door_gym_lab.train_residual.load_agent`` (raw env
   observations, as the evaluation runner does) on the same test episodes;
4. plots the learning curves (``--plot``), writes the results block of ``--doc`` (between
   ``<!-- BEGIN RESULTS -->`` and ``<!-- END RESULTS -->``; ``--block NAME`` for another block), the
   headline numbers to ``--json`` and everything to ``OUT/results.json``.

With ``--base-brake f_stop,width,lead`` (speed mode) the residual's base policy is the classical
pipeline inside the hand-written ``door_gym_lab.force_brake.ForceBrake``; the braked base alone is
then evaluated on the same test episodes too, and the report says, by a paired sign test, whether
learning changed the rule's result. ``--reuse`` tests finished runs of the same configuration again
instead of training them.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import door_gym  # noqa: F401
from policies.classical import ClassicalPolicy
from door_gym.registration import GENTLE_ID_V1 as GENTLE_ID  # the residual runs' results are on v1
from door_gym_lab.train_residual import evaluate, load_agent, make_vec_env, train, wrap_env, resolve_config

BEGIN, END = "<!-- BEGIN RESULTS -->", "<!-- END RESULTS -->"


def markers(block: str = "RESULTS") -> tuple[str, str]:
    """The ``--doc`` comment lines around the generated block named ``block``."""
    if not block.replace("_", "").isalnum():
        raise ValueError(f"--block must be letters, digits and '_', got {block!r}")
    return f"<!-- BEGIN {block} -->", f"<!-- END {block} -->"


class _BasePolicyAgent:
    """The base policy as a raw-observation agent (reset + predict), bound to ``env``; inside a
    :class:`door_gym_lab.force_brake.ForceBrake` of ``brake`` (f_stop, width, lead[, k_min]) if given,
    or times a constant speed factor ``factor`` (:class:`door_gym_lab.force_brake.ConstantSpeed`)."""

    def __init__(self, env, brake: tuple = (), factor: float | None = None) -> None:
        self.policy = ClassicalPolicy.for_env(env, controller="c2")
        if brake:
            from door_gym_lab.force_brake import ForceBrake

            self.policy = ForceBrake(self.policy, *brake)
        if factor is not None:
            from door_gym_lab.force_brake import ConstantSpeed

            self.policy = ConstantSpeed(self.policy, factor)

    def reset(self) -> None:
        self.policy.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.policy.predict(obs, state, episode_start, deterministic)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def moving_success(monitor_dir: Path, window: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Training episodes: (cumulative env steps, moving-average success) from the Monitor CSVs."""
    rows = []
    for f in sorted(Path(monitor_dir).glob("*.monitor.csv")):
        with open(f) as fh:
            fh.readline()  # JSON header
            rows += [(float(r["t"]), int(r["l"]), r["is_success"] in ("True", "1", "1.0"))
                     for r in csv.DictReader(fh)]
    if not rows:
        return np.zeros(0), np.zeros(0)
    rows.sort()
    steps = np.cumsum([r[1] for r in rows])
    succ = np.array([float(r[2]) for r in rows])
    c = np.concatenate([[0.0], np.cumsum(succ)])
    idx = np.arange(1, len(succ) + 1)
    ma = (c[idx] - c[np.maximum(idx - window, 0)]) / np.minimum(idx, window)
    return steps, ma


def summarize(res: dict[str, Any]) -> dict[str, Any]:
    fam = defaultdict(list)
    for f, s in zip(res["families"], res["successes"]):
        fam[f].append(s)
    k, n = int(sum(res["successes"])), len(res["successes"])
    return {"success_rate": k / n, "k": k, "n": n, "ci95": wilson(k, n), "mean_return": res["mean_return"],
            "mean_length": float(np.mean(res["lengths"])),
            "per_family": {f: [int(sum(v)), len(v)] for f, v in sorted(fam.items())},
            "failures": dict(Counter(res["failures"])), "successes": [bool(x) for x in res["successes"]],
            "families": list(res["families"]), "peak_forces": [float(x) for x in res.get("peak_forces", [])]}


def plot(curves: dict[str, list[dict[str, Any]]], base_eval_rate: float, base_test_rate: float, path: Path,
         title: str, xlabel: str = "env steps") -> None:
    """Left: periodic evaluation success per training seed; right: training-episode moving average."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for k, (name, runs) in enumerate(curves.items()):
        colors = {name: ("tab:blue", "tab:orange")[k % 2]}
        for j, c in enumerate(runs):
            lab = name if j == 0 else None
            axes[0].plot(c["eval_t"], c["eval_success"], "o-", color=colors.get(name), alpha=0.75, label=lab, ms=3)
            if len(c["train_t"]):
                axes[1].plot(c["train_t"], c["train_ma"], color=colors.get(name), alpha=0.75, label=lab)
    for ax in axes:
        ax.axhline(base_eval_rate if ax is axes[0] else base_test_rate, color="k", ls="--",
                   label="base policy (c2)")
        ax.set_xlabel(xlabel)
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate")
    axes[0].set_title("periodic evaluation (fixed seeds), one line per training seed", fontsize=9)
    axes[1].set_title("training episodes (moving average of 50)", fontsize=9)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def seed_interval(values: list[float], level: float = 0.95) -> tuple[float, float, float]:
    """(mean, lo, hi): Student-t interval of the mean over training seeds (no width for one seed)."""
    v = np.asarray(values, dtype=float)
    m = float(v.mean())
    if len(v) < 2:
        return m, m, m
    from scipy.stats import t

    h = float(t.ppf(0.5 + level / 2, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v)))
    return m, max(0.0, m - h), min(1.0, m + h)


def paired_counts(runs: list[dict[str, Any]], reference: dict[str, Any]) -> tuple[list[tuple[int, int]], float]:
    """Per run (episodes the run wins and ``reference`` loses, the reverse) on the same test
    episodes, and the two-sided sign-test p-value of the pooled counts (the runs share the test
    episodes, so pooling overstates the evidence somewhat; 1.0 without discordant episodes)."""
    from scipy.stats import binomtest

    counts = []
    for sm in runs:
        pairs = list(zip(sm["successes"], reference["successes"]))
        counts.append((sum(x and not y for x, y in pairs), sum(y and not x for x, y in pairs)))
    g, l = sum(c[0] for c in counts), sum(c[1] for c in counts)
    return counts, (1.0 if g + l == 0 else float(binomtest(g, g + l, 0.5).pvalue))


def _finished_run(out: Path, cfg: dict[str, Any]) -> bool:
    """Whether ``out`` holds a finished training run (``train_time.json``, both models) of exactly
    ``cfg`` (the saved, resolved configuration equals this one's)."""
    try:
        with open(out / "config.json") as fh:
            saved = json.load(fh)
        if not ((out / "train_time.json").exists() and (out / "model.zip").exists() and (out / "best_model.zip").exists()):
            return False
        # both through TrainConfig, so that a field added later (with its behaviour-preserving default)
        # does not make an older run of the same configuration unusable
        have = json.loads(json.dumps(resolve_config(saved).to_dict(), default=str))
        wanted = json.loads(json.dumps(resolve_config(cfg).to_dict(), default=str))
        return have == wanted
    except (OSError, ValueError, KeyError):
        return False


def _train_and_test(job: dict[str, Any]) -> dict[str, Any]:
    """One training run and its test evaluation (a process-pool job)."""
    import torch as th

    th.set_num_threads(1)
    out = Path(job["out"])
    reused = job.get("reuse", False) and _finished_run(out, job["cfg"])
    if reused:  # trained before by the same configuration (deterministic): test it again
        with open(out / "train_time.json") as fh:
            train_s = float(json.load(fh)["wall_s"])
    else:
        t0 = time.perf_counter()
        train(job["cfg"], out)
        train_s = time.perf_counter() - t0
    agent = load_agent(out / ("best_model.zip" if job["select"] == "best" else "model.zip"))
    env = gym.make(job["cfg"]["env_id"], **job["cfg"].get("env_kwargs", {}))
    t0 = time.perf_counter()
    summary = summarize(evaluate(agent, env, job["test_seeds"], raw=True))
    env.close()
    summary["train_wall_s"] = train_s
    summary["reused"] = bool(reused)
    summary["test_wall_s"] = time.perf_counter() - t0
    with open(out / "eval.csv") as fh:
        ev = list(csv.DictReader(fh))
    tt, ma = moving_success(out / "monitor")
    summary["train_episodes"] = int(len(tt))
    summary["curve"] = {"eval_t": [float(r["timesteps"]) for r in ev],
                        "eval_success": [float(r["success_rate"]) for r in ev],
                        "train_t": [float(x) for x in tt], "train_ma": [float(x) for x in ma]}
    return summary


def fmt_rate(s: dict[str, Any]) -> str:
    lo, hi = s["ci95"]
    return f"{s['success_rate']:.2f} ({s['k']}/{s['n']}; 95% CI {lo:.2f}-{hi:.2f})"


def code_version() -> str:
    """``<commit>`` plus the locally modified files under door_gym/, policies/ and door_gym_lab/ (the code measured)."""
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        st = subprocess.run(["git", "status", "--porcelain", "--", "door_gym", "policies", "door_gym_lab"], capture_output=True,
                            text=True, check=True).stdout.split("\n")
        dirty = [ln[3:] for ln in st if ln.strip()]
        return f"commit `{head}`" + (f" with local changes in {', '.join(f'`{d}`' for d in dirty)}" if dirty else "")
    except Exception:  # noqa: BLE001 - not a git checkout
        return "unknown code version"


def write_doc(doc: Path, block: str, name: str = "RESULTS") -> None:
    begin, end = markers(name)
    text = doc.read_text() if doc.exists() else f"# Residual RL\n\n{begin}\n{end}\n"
    if begin not in text or end not in text:
        text = text.rstrip() + f"\n\n## Results\n\n{begin}\n{end}\n"
    pre, rest = text.split(begin, 1)
    _, post = rest.split(end, 1)
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(pre + begin + "\n" + block.strip() + "\n" + end + post)


def _per_family(summaries: list[dict[str, Any]]) -> dict[str, list[int]]:
    """family -> [successes, episodes] pooled over runs."""
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for sm in summaries:
        for f, (k, n) in sm["per_family"].items():
            out[f][0] += k
            out[f][1] += n
    return dict(out)


def _force_stats(summaries: list[dict[str, Any]]) -> dict[str, str]:
    """family -> "median / p95" of the per-episode peak |F| [N], pooled over runs."""
    per: dict[str, list[float]] = defaultdict(list)
    for sm in summaries:
        for f, v in zip(sm["families"], sm["peak_forces"]):
            if np.isfinite(v):
                per[f].append(v)
                per["all"].append(v)
    return {f: f"{np.median(v):.0f} / {np.percentile(v, 95):.0f}" for f, v in per.items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m scripts.residual_experiment", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default=GENTLE_ID)
    p.add_argument("--env-kwargs", default="{}",
                   help="JSON dict of gym.make overrides for every env of the experiment, e.g. '{\"max_force\": 60}'")
    p.add_argument("--steps", type=int, default=40_000, help="env steps per training run")
    p.add_argument("--scratch-steps", type=int, default=None,
                   help="env steps per from-scratch run (default: --steps; the report says when they differ)")
    p.add_argument("--reuse", action="store_true",
                   help="test, without training again, the runs under --out that finished with the same configuration")
    p.add_argument("--seeds", default="0,1,2", help="training seeds (one run per agent and seed)")
    p.add_argument("--workers", type=int, default=2, help="training runs at a time (processes)")
    p.add_argument("--test-episodes", type=int, default=100)
    p.add_argument("--test-seed", type=int, default=10_000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--eval-freq", type=int, default=10_000)
    p.add_argument("--eval-seed", type=int, default=100_000)
    p.add_argument("--algo", choices=("sac", "td3", "ppo"), default="sac")
    p.add_argument("--n-steps", type=int, default=1024, help="PPO: rollout length (agent steps) per update")
    p.add_argument("--n-epochs", type=int, default=10, help="PPO: epochs per rollout")
    p.add_argument("--ppo-batch-size", type=int, default=64, help="PPO: minibatch size")
    p.add_argument("--init-std", type=float, default=0.1, help="SAC/PPO residual agent: initial policy std")
    p.add_argument("--lr", type=float, default=3e-4, help="learning rate (actor and critic)")
    p.add_argument("--gamma", type=float, default=0.99, help="discount per agent step (both agents)")
    p.add_argument("--select", choices=("best", "final"), default="best",
                   help="test the best periodic-evaluation model (validation seeds, disjoint from the test seeds) "
                        "or the final one")
    p.add_argument("--scale", type=float, default=0.05)
    p.add_argument("--residual-penalty", type=float, default=0.5, help="reward - w * mean(residual action^2)")
    p.add_argument("--residual-mode", choices=("additive", "speed"), default="additive",
                   help="additive: a correction of the 10 action entries; speed: one speed factor on the base action")
    p.add_argument("--speed-range", default="0.0,1.25", help="slowest,fastest speed factor of --residual-mode speed")
    p.add_argument("--prev-wrench-obs", action="store_true", help="the residual agent also observes the previous wrench")
    p.add_argument("--peak-force-penalty", type=float, default=0.0,
                   help="reward shaping (both agents): - w per new peak force above half the env's limit")
    p.add_argument("--timeout-penalty", type=float, default=0.0,
                   help="reward shaping (both agents): - w when an episode times out without success (0: off)")
    p.add_argument("--action-noise", type=float, default=0.1, help="TD3 Gaussian exploration noise std (both agents)")
    p.add_argument("--zero-reg", type=float, default=0.0,
                   help="TD3, residual agent: actor loss -alpha Q/mean|Q| + mean(pi^2) (regularised toward the base policy; 0: off)")
    p.add_argument("--n-step", type=int, default=1, help="n-step returns (both agents)")
    p.add_argument("--net-arch", default="256,256")
    p.add_argument("--batch-size", type=int, default=128)
    p.add_argument("--train-freq", type=int, default=2)
    p.add_argument("--gradient-steps", type=int, default=1)
    p.add_argument("--critic-warmup", type=int, default=5000)
    p.add_argument("--critic-layer-norm", action="store_true", help="LayerNorm in the critic (SAC/TD3; both agents)")
    p.add_argument("--scale-ramp", type=int, default=0,
                   help="residual-scale curriculum: env steps over which the scale grows from 0 (residual agent only)")
    p.add_argument("--out", default="results/residual/experiment")
    p.add_argument("--doc", default="docs/residual_rl.md")
    p.add_argument("--block", default="RESULTS",
                   help="name of the generated block of --doc (between <!-- BEGIN NAME --> and <!-- END NAME -->)")
    p.add_argument("--base-brake", default="",
                   help="f_stop,width,lead[,k_min]: the residual's base policy inside the hand-written force brake "
                        "(door_gym_lab.force_brake.ForceBrake), so the residual starts at that rule; the report adds "
                        "the braked base alone (default: none)")
    p.add_argument("--decision-steps", type=int, default=1,
                   help="residual agent: control steps per decision (its action is held over them; --steps, "
                        "--eval-freq and --learning-starts then count its decisions)")
    p.add_argument("--learning-starts", type=int, default=1000, help="SAC/TD3 learning_starts (both agents)")
    p.add_argument("--constant-speed", type=float, default=None,
                   help="also test the base policy times this constant speed factor (not learned; "
                        "door_gym_lab.force_brake.ConstantSpeed) as a column of the report")
    p.add_argument("--json", default="docs/residual_rl.json")
    p.add_argument("--plot", default="docs/img/residual_learning_curves.png")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    seeds = [int(x) for x in a.seeds.split(",") if x.strip()]
    if not seeds:
        raise ValueError("--seeds: give at least one training seed, e.g. 0,1,2")
    if a.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {a.workers}")
    markers(a.block)
    brake = ()
    if a.base_brake.strip():
        from door_gym_lab.force_brake import ForceBrake

        brake = ForceBrake.parse_rule(a.base_brake)
        if a.residual_mode != "speed":
            raise ValueError("--base-brake is a speed rule: use it with --residual-mode speed")
    t_start = time.perf_counter()
    version = code_version()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        env_kwargs = json.loads(a.env_kwargs)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--env-kwargs must be a JSON object such as '{{\"max_force\": 60}}', got {a.env_kwargs!r} ({exc})") from None
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"--env-kwargs must be a JSON object, got {a.env_kwargs!r}")
    common = dict(env_id=a.env, env_kwargs=env_kwargs, algo=a.algo, learning_rate=a.lr, scale=a.scale, net_arch=[int(x) for x in a.net_arch.split(",")],
                  batch_size=a.batch_size, train_freq=a.train_freq, gradient_steps=a.gradient_steps,
                  eval_freq=a.eval_freq, eval_episodes=a.eval_episodes, eval_seed=a.eval_seed,
                  checkpoint_freq=max(a.steps // 4, 1000), progress=False, threads=1, steps=a.steps,
                  critic_layer_norm=a.critic_layer_norm, peak_force_penalty=a.peak_force_penalty,
                  action_noise=a.action_noise, n_step=a.n_step, learning_starts=a.learning_starts, gamma=a.gamma,
                  timeout_penalty=a.timeout_penalty, n_steps=a.n_steps, n_epochs=a.n_epochs,
                  ppo_batch_size=a.ppo_batch_size, init_std=a.init_std)
    speed_range = tuple(float(x) for x in a.speed_range.split(","))

    # 1. base policy
    test_seeds = list(range(a.test_seed, a.test_seed + a.test_episodes))
    eval_seeds = range(a.eval_seed, a.eval_seed + a.eval_episodes)
    raw_env = gym.make(a.env, **env_kwargs)
    f_lim = float(raw_env.unwrapped.config.safety.max_force)
    control_dt = float(raw_env.unwrapped.config.sim.control_dt)
    base = _BasePolicyAgent(raw_env)
    t0 = time.perf_counter()
    base_test = summarize(evaluate(base, raw_env, test_seeds, raw=True))
    base_eval = summarize(evaluate(base, raw_env, eval_seeds, raw=True))
    prior_test = None
    if brake:
        prior_test = summarize(evaluate(_BasePolicyAgent(raw_env, brake), raw_env, test_seeds, raw=True))
    const_test = None
    if a.constant_speed is not None:
        const_test = summarize(evaluate(_BasePolicyAgent(raw_env, factor=a.constant_speed), raw_env, test_seeds, raw=True))
    raw_env.close()
    print(f"base policy: test {fmt_rate(base_test)}, eval {base_eval['success_rate']:.2f} "
          f"({time.perf_counter() - t0:.0f} s)" + (f"; braked base policy: test {fmt_rate(prior_test)}" if brake else ""),
          flush=True)

    # 2.-3. training runs and their tests
    A = a.algo.upper()
    agents = {f"residual {A}": (f"residual_{a.algo}", True), f"{A} from scratch": (f"scratch_{a.algo}", False)}
    jobs = []
    for name, (sub, residual) in agents.items():
        for sd in seeds:
            cfg = {**common, "residual": residual, "seed": sd, "residual_penalty": a.residual_penalty if residual else 0.0,
                   "critic_warmup": a.critic_warmup if residual else 0, "zero_init": residual,
                   "scale_ramp": a.scale_ramp if residual else 0}
            if not residual and a.scratch_steps is not None:
                cfg.update(steps=a.scratch_steps, checkpoint_freq=max(a.scratch_steps // 4, 1000))
            if residual:
                cfg.update(residual_mode=a.residual_mode, speed_range=speed_range,
                           include_prev_wrench=a.prev_wrench_obs, zero_reg=a.zero_reg, base_brake=brake,
                           decision_steps=a.decision_steps)
            jobs.append({"name": name, "seed": sd, "cfg": cfg, "out": str(out / f"{sub}_seed{sd}"),
                         "test_seeds": test_seeds, "select": a.select, "reuse": a.reuse})
    results: dict[str, list[dict[str, Any]]] = {name: [None] * len(seeds) for name in agents}
    from concurrent.futures import ProcessPoolExecutor, as_completed
    import multiprocessing as mp

    from tqdm.auto import tqdm

    t_train = time.perf_counter()
    with ProcessPoolExecutor(max_workers=min(a.workers, len(jobs)), mp_context=mp.get_context("spawn")) as ex:
        futs = {ex.submit(_train_and_test, j): j for j in jobs}
        bar = tqdm(total=len(jobs), desc="training runs", unit="run", file=sys.stderr, disable=a.no_progress)
        for f in as_completed(futs):
            j = futs[f]
            sm = f.result()
            results[j["name"]][seeds.index(j["seed"])] = sm
            bar.update()
            print(f"{j['name']} seed {j['seed']}: test {fmt_rate(sm)} (train {sm['train_wall_s'] / 60:.1f} min)",
                  flush=True)
        bar.close()
    train_wall_min = (time.perf_counter() - t_train) / 60

    # 4. plot, JSON and report
    curves = {name: [sm["curve"] for sm in runs] for name, runs in results.items()}
    plot(curves, base_eval["success_rate"], base_test["success_rate"], Path(a.plot),
         f"{a.env}: residual {A} vs base policy vs {A} from scratch ({a.steps} env steps per run)" if a.decision_steps == 1
         else (f"{a.env}: residual {A} ({a.steps} decisions of {a.decision_steps} control steps) vs base policy "
               f"vs {A} from scratch"),
         xlabel="env steps" if a.decision_steps == 1 else "agent steps (residual: decisions; from scratch: env steps)")
    total_min = (time.perf_counter() - t_start) / 60
    res_runs, scr_runs = results[f"residual {A}"], results[f"{A} from scratch"]
    res_rates = [sm["success_rate"] for sm in res_runs]
    scr_rates = [sm["success_rate"] for sm in scr_runs]
    res_m, res_lo, res_hi = seed_interval(res_rates)
    scr_m, scr_lo, scr_hi = seed_interval(scr_rates)
    base_fail = 1.0 - base_test["success_rate"]
    res_fail = 1.0 - res_m
    halved = res_fail <= 0.5 * base_fail + 1e-9  # a tie counts (failure rates are ratios of counts)
    headline = {
        "env_id": a.env, "test_episodes": a.test_episodes, "test_seeds": [a.test_seed, a.test_seed + a.test_episodes - 1],
        "training_seeds": seeds, "steps_per_run": a.steps,
        "scratch_steps_per_run": a.steps if a.scratch_steps is None else a.scratch_steps,
        "base": {"success": base_test["success_rate"], "ci95_wilson": list(base_test["ci95"])},
        "residual": {"success": res_rates, "success_mean": res_m, "ci95_seeds": [res_lo, res_hi],
                     "train_episodes": [sm.get("train_episodes") for sm in res_runs]},
        "scratch": {"success": scr_rates, "success_mean": scr_m, "ci95_seeds": [scr_lo, scr_hi],
                    "train_episodes": [sm.get("train_episodes") for sm in scr_runs]},
        "failure_rate": {"base": base_fail, "residual_mean": res_fail},
        "residual_halves_base_failures": bool(halved),
        **({"braked_base": {"success": prior_test["success_rate"], "ci95_wilson": list(prior_test["ci95"]),
                            "rule": list(brake)}} if brake else {}),
        **({"constant_speed": {"success": const_test["success_rate"], "ci95_wilson": list(const_test["ci95"]),
                               "factor": a.constant_speed}} if const_test is not None else {}),
        "decision_steps": a.decision_steps,
        "total_minutes": total_min,
    }

    def seed_row(name: str, runs: list[dict[str, Any]], m: float, lo: float, hi: float) -> str:
        per = ", ".join(f"{sm['success_rate']:.2f}" for sm in runs)
        return (f"| {name} | **{m:.3f}** (95% t-interval over seeds {lo:.3f}-{hi:.3f}) | {per} | "
                f"{np.mean([sm['mean_return'] for sm in runs]):.2f} | {np.mean([sm['mean_length'] for sm in runs]):.0f} |")

    # table columns: base [, braked base], residual, scratch
    col_runs = ([[base_test]] + ([[prior_test]] if brake else []) + ([[const_test]] if const_test is not None else [])
                + [res_runs, scr_runs])
    col_head = ("| base |" + (" braked base |" if brake else "")
                + (f" base x {a.constant_speed:g} |" if const_test is not None else "") + f" residual {A} | {A} from scratch |")
    col_rule = "|---|" + "---|" * len(col_runs)
    fams = [_per_family(runs) for runs in col_runs]
    families = sorted(set(fams[0]) | set(fams[-2]))
    fam_rows = "\n".join(f"| {f} | " + " | ".join("{}/{}".format(*d.get(f, [0, 0])) for d in fams) + " |"
                         for f in families)
    frcs = [_force_stats(runs) for runs in col_runs]
    frc_rows = "\n".join(f"| {f} | " + " | ".join(d.get(f, "-") for d in frcs) + " |" for f in families + ["all"])

    def pooled_fail(runs):
        c = Counter()
        for sm in runs:
            c.update(sm["failures"])
        return c

    fails = [pooled_fail(runs) for runs in col_runs]
    fail_rows = "\n".join(f"| {k} | " + " | ".join(str(c.get(k, 0)) for c in fails) + " |"
                          for k in sorted(set().union(*fails)))
    counts_b, p_b = paired_counts(res_runs, base_test)
    headline["paired_vs_base"] = {"gained": sum(c[0] for c in counts_b), "lost": sum(c[1] for c in counts_b),
                                  "sign_test_p": p_b}
    paired = [f"seed {sd}: +{g} / -{l}" for sd, (g, l) in zip(seeds, counts_b)]
    paired_b = (f"pooled +{sum(c[0] for c in counts_b)} / -{sum(c[1] for c in counts_b)}, "
                f"two-sided sign test p = {p_b:.2g}")
    verdict = ("**Target met**: the residual agent's mean failure rate "
               f"{res_fail:.3f} is at most half the base policy's {base_fail:.3f}." if halved else
               f"**Target missed**: the residual agent's mean failure rate {res_fail:.3f} is not at most half the base "
               f"policy's {base_fail:.3f} (half: {0.5 * base_fail:.3f}).")
    prior_row = ""
    if brake:
        prior_row = (f"| base policy in the force brake (the residual's zero action; not learned) | "
                     f"**{prior_test['success_rate']:.3f}** (Wilson 95% {prior_test['ci95'][0]:.3f}-{prior_test['ci95'][1]:.3f}) "
                     f"| - | {prior_test['mean_return']:.2f} | {prior_test['mean_length']:.0f} |\n")
        prior_fail = 1.0 - prior_test["success_rate"]
        counts_p, p_p = paired_counts(res_runs, prior_test)
        g_p, l_p = sum(c[0] for c in counts_p), sum(c[1] for c in counts_p)
        significant = p_p < 0.05
        verdict += (f" Against its own start, the braked base policy (failure rate {prior_fail:.3f}), the learned "
                    f"correction changes the mean failure rate by {res_fail - prior_fail:+.3f}; on the same test episodes "
                    f"it wins {g_p} and loses {l_p} of the rule's (pooled over the seeds, sign test p = {p_p:.2g}): "
                    + (("learning improves on the rule." if g_p > l_p else "learning makes it worse than the rule.")
                       if significant else "**no significant change from learning**.")
                    + (" The halving of the base's failures is the rule's, not learning's."
                       if halved and not (significant and g_p > l_p) else ""))
        headline["paired_vs_braked_base"] = {"gained": g_p, "lost": l_p, "sign_test_p": p_p}
        for i, (g, l) in enumerate(counts_p):
            paired[i] += f" (vs the braked base: +{g} / -{l})"
    if const_test is not None:
        prior_row += (f"| base policy x constant speed factor {a.constant_speed:g} (not learned) | "
                      f"**{const_test['success_rate']:.3f}** (Wilson 95% {const_test['ci95'][0]:.3f}-{const_test['ci95'][1]:.3f}) "
                      f"| - | {const_test['mean_return']:.2f} | {const_test['mean_length']:.0f} |\n")
        counts_c, p_c = paired_counts(res_runs, const_test)
        g_c, l_c = sum(c[0] for c in counts_c), sum(c[1] for c in counts_c)
        verdict += (f" Against the base policy uniformly slowed to {a.constant_speed:g} (failure rate "
                    f"{1.0 - const_test['success_rate']:.3f}) the learned agent wins {g_c} and loses {l_c} test episodes "
                    f"(pooled, sign test p = {p_c:.2g}).")
        headline["paired_vs_constant_speed"] = {"gained": g_c, "lost": l_c, "sign_test_p": p_c}
    img = os.path.relpath(Path(a.plot).resolve(), Path(a.doc).resolve().parent)
    scratch_steps = a.steps if a.scratch_steps is None else a.scratch_steps
    scratch_text = ("" if scratch_steps == a.steps else
                    f"; **{scratch_steps} env steps per from-scratch run** (fewer than the residual runs' "
                    f"{a.steps if a.decision_steps == 1 else f'up to {a.steps * a.decision_steps}'}, "
                    "for wall time: a from-scratch episode ends within a few steps, so nearly every step is a reset)")
    episodes_text = (" Training episodes per run (its Monitor's count, seeds " + ", ".join(map(str, seeds)) + "): "
                     + "; ".join(f"{name} {', '.join(str(sm.get('train_episodes')) for sm in runs)}"
                                 for name, runs in results.items()) + ".")
    reused = [f"{name} seed {sd} ({sm['train_wall_s'] / 60:.0f} min)" for name, runs in results.items()
              for sd, sm in zip(seeds, runs) if sm.get("reused")]
    reuse_text = ("" if not reused else
                  f" Runs trained before by this command with the same configuration and tested again here "
                  f"(`--reuse`; training is deterministic, their training wall time is their own): {', '.join(reused)}.")
    if a.residual_mode == "speed":
        mode_text = (f"**speed mode**: one agent value a, the env receives clip(k(a) x base action, -1, 1) with the "
                     f"speed factor k(0) = 1, k(-1) = {speed_range[0]:g}, k(+1) = {speed_range[1]:g} (times scale {a.scale:g}), "
                     f"reward penalty {a.residual_penalty} x a^2")
        if brake:
            mode_text += ("; **on the braked base policy**: the base action is the classical pipeline's inside the "
                          "hand-written force brake `ForceBrake(f_stop={:g} N, width={:g} N, lead={:g}{})` "
                          "(`door_gym_lab.force_brake`), so the zero residual is that rule and the agent learns a "
                          "correction of it").format(*brake[:3], f", k_min={brake[3]:g}" if len(brake) > 3 else "")
    else:
        mode_text = (f"additive: env action clip(base + {a.scale} x a, -1, 1), a (10,), "
                     f"reward penalty {a.residual_penalty} x mean(a^2)")
    obs_text = "41 + base action 10 + base direction 3" + (" + previous wrench 6" if a.prev_wrench_obs else "")
    noise_text = {"sac": ", entropy auto from 0.1", "td3": f", Gaussian action noise {a.action_noise:g}",
                  "ppo": f", {a.n_steps} agent steps per rollout, {a.n_epochs} epochs, minibatch {a.ppo_batch_size}"}[a.algo]
    if a.n_step > 1:
        noise_text += f", {a.n_step}-step returns"
    reg_text = (f", actor regularised toward the zero residual (actor loss -{a.zero_reg:g} Q/mean|Q| + mean(a^2), "
                f"TD3+BC-style)" if a.zero_reg else "")
    shaping = (f" Reward shaping for both agents: - {a.peak_force_penalty:g} x (rise of the episode's peak force above "
               f"{f_lim / 2:g} N) / {f_lim / 2:g} N (`door_gym.wrappers.PeakForcePenalty`: {a.peak_force_penalty:g} in total "
               f"at the {f_lim:g} N limit)." if a.peak_force_penalty else "")
    if a.timeout_penalty:
        shaping += (f"{'' if shaping else ' Reward shaping for both agents:'} - {a.timeout_penalty:g} when an episode times "
                    f"out without success (`door_gym.wrappers.TimeoutPenalty`; the env charges a failure 5 and a timeout "
                    f"nothing).")
    n_tr = len(res_runs[0]["curve"]["eval_t"]) if res_runs else 0
    offpolicy_text = ("" if a.algo == "ppo" else
                      f", batch {a.batch_size}, {a.gradient_steps} gradient step(s) every {a.train_freq} agent step(s), "
                      f"learning_starts {a.learning_starts}")
    if a.decision_steps > 1:
        steps_text = (f"**{a.steps} agent steps** for the residual agent, each a decision held over "
                      f"{a.decision_steps} control steps ({a.decision_steps * control_dt:g} s; the base policy runs at every "
                      f"one), i.e. up to {a.steps * a.decision_steps} env steps (fewer where an episode ends inside a "
                      f"decision; its step counts below, warm-up and evaluation period included, count decisions)")
    else:
        steps_text = f"**{a.steps} env steps**"
    block = f"""
Generated by `python -m scripts.residual_experiment` on {time.strftime('%Y-%m-%d %H:%M')} (total {total_min:.0f} min
on 2 CPU cores, {a.workers} training runs at a time, torch 1 thread each; training and testing
{train_wall_min:.0f} min; code: {version}). Task `{a.env}`{f' with `gym.make` overrides `{json.dumps(env_kwargs)}`' if env_kwargs else ''}; test: {a.test_episodes} seeded episodes (seeds
{a.test_seed}-{a.test_seed + a.test_episodes - 1}), the same for every agent and seed; training seeds {', '.join(map(str, seeds))};
periodic evaluation during training: {a.eval_episodes} other fixed seeds (from {a.eval_seed}) every {a.eval_freq} steps
({n_tr} points). Headline numbers also in `{a.json}`.{reuse_text}

Each run: {steps_text}, {A} (lr {a.lr:g}, gamma {a.gamma:g} per agent step{noise_text}, MLP {a.net_arch}{offpolicy_text}).{shaping} Residual:
{mode_text}, observation {obs_text}, zero-initialised actor mean{f', initial std {a.init_std:g}' if a.algo in ('sac', 'ppo') else ''}{reg_text},
critic warm-up {a.critic_warmup} {'epochs' if a.algo == 'ppo' else 'gradient steps'} on base-policy transitions{f', residual scale ramped from 0 over {a.scale_ramp} env steps after the warm-up (only full-scale evaluations can be the best model)' if a.scale_ramp else ''}{', LayerNorm in the critic (both agents)' if a.critic_layer_norm else ''}; the base policy is
`ClassicalPolicy.for_env(env, controller="c2")` (bound to the env's {f_lim:g} N limit). From scratch: flat 41-value
observation{'' if a.algo == 'ppo' else f', uniform random actions for the first {a.learning_starts} steps'}{scratch_text}.{episodes_text} Tested model: **{a.select}**
({('the best periodic evaluation on the validation seeds, which are disjoint from the test seeds; ' + ('only evaluations at the full residual scale count (not the zero-residual start)' if a.scale_ramp else 'the zero-residual start counts, so a residual agent that never beats the base there is tested as the base')) if a.select == 'best' else 'the final model'}).

| agent | test success, mean over seeds | per seed | mean return | mean length |
|---|---|---|---|---|
| base policy (classical c2) | **{base_test['success_rate']:.3f}** (Wilson 95% {base_test['ci95'][0]:.3f}-{base_test['ci95'][1]:.3f}) | - | {base_test['mean_return']:.2f} | {base_test['mean_length']:.0f} |
{prior_row}{seed_row(f'residual {A}', res_runs, res_m, res_lo, res_hi)}
{seed_row(f'{A} from scratch', scr_runs, scr_m, scr_lo, scr_hi)}

{verdict} Paired with the base policy on the same test episodes (episodes the residual agent gains / loses):
{'; '.join(paired)}; {paired_b}.

Per family (successes / episodes; residual and scratch pooled over the {len(seeds)} seeds):

| family {col_head}
{col_rule}
{fam_rows}

Peak interaction force |F| per episode [N], median / p95 (the env's limit: {f_lim:g} N):

| family {col_head}
{col_rule}
{frc_rows}

Episode outcomes (pooled):

| outcome {col_head}
{col_rule}
{fail_rows}

![learning curves]({img})
"""
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    with open(a.json, "w") as fh:
        json.dump(headline, fh, indent=1)
        fh.write("\n")
    with open(out / "results.json", "w") as fh:
        json.dump({"headline": headline, "base_policy": base_test, "base_policy_eval_seeds": base_eval,
                   "braked_base_policy": prior_test,
                   "agents": results, "args": vars(a)}, fh, indent=1, default=str)
    write_doc(Path(a.doc), block, a.block)
    print(f"wrote {a.doc}, {a.json}, {a.plot}, {out / 'results.json'} ({total_min:.1f} min)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
