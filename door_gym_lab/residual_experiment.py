"""Residual SAC vs the classical base policy alone vs SAC from scratch on the hard task distribution.

Usage::

    python -m scripts.residual_experiment                 # full run (fits ~60 min on 2 CPU cores)
    python -m scripts.residual_experiment --steps 2000 --test-episodes 4 --eval-episodes 2 \\
        --out /tmp/rx --doc /tmp/rx/residual_rl.md --plot /tmp/rx/curves.png   # smoke test

What it does (all numbers in the report are computed here):

1. measures the cost of an env step with the base policy and of a SAC gradient step, and, if the
   planned budget would not fit in ``--fit-minutes``, lowers ``--steps`` (both agents get the same);
2. evaluates the base policy (``ClassicalPolicy(controller="c2")``) on the ``--test-episodes``
   seeded test episodes (seeds ``--test-seed`` ...) and on the periodic-evaluation episodes;
3. trains residual SAC and SAC from scratch (``door_gym_lab.train_residual.train``, one after the
   other, same env steps, same network, same update ratio) with periodic seeded evaluations;
4. evaluates both final agents through ``door_gym_lab.train_residual.load_agent`` (raw env
   observations, as the evaluation runner does) on the same test episodes;
5. plots the learning curves (``--plot``) and writes the results block of ``--doc`` (between
   ``<!-- BEGIN RESULTS -->`` and ``<!-- END RESULTS -->``) and ``OUT/results.json``.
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
from door_gym_lab.train_residual import evaluate, load_agent, make_vec_env, train, wrap_env, resolve_config

BEGIN, END = "<!-- BEGIN RESULTS -->", "<!-- END RESULTS -->"


class _BasePolicyAgent:
    """The base policy as a raw-observation agent (reset + predict)."""

    def __init__(self) -> None:
        self.policy = ClassicalPolicy(controller="c2")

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


def measure_costs(cfg: dict[str, Any], n_steps: int = 300, n_grad: int = 150) -> dict[str, float]:
    """ms per env step (residual wrapper incl. base policy; from scratch) and per SAC gradient step."""
    import torch as th

    from door_gym_lab.train_residual import build_model

    th.set_num_threads(int(cfg["threads"]))
    out = {}
    for name, residual in (("residual", True), ("scratch", False)):
        c = resolve_config({**cfg, "residual": residual, "n_envs": 1})
        env = wrap_env(gym.make(c.env_id, **c.env_kwargs), c)
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        t0 = time.perf_counter()
        for i in range(n_steps):
            a = np.zeros(10, np.float32) if residual else rng.uniform(-0.05, 0.05, 10).astype(np.float32)
            _, _, te, tr, _ = env.step(a)
            if te or tr:
                env.reset(seed=i + 1)
        out[f"env_step_ms_{name}"] = 1000 * (time.perf_counter() - t0) / n_steps
    c = resolve_config({**cfg, "residual": True, "n_envs": 1, "learning_starts": 0, "progress": False})
    venv = make_vec_env(c, None)
    model = build_model(c, venv, None)
    model.learn(max(c.batch_size, 200), progress_bar=False)  # fill the buffer a little
    t0 = time.perf_counter()
    model.train(gradient_steps=n_grad, batch_size=c.batch_size)
    out["grad_step_ms"] = 1000 * (time.perf_counter() - t0) / n_grad
    t0 = time.perf_counter()
    obs = venv.reset()
    for _ in range(200):
        model.predict(obs, deterministic=False)
    out["predict_ms"] = 1000 * (time.perf_counter() - t0) / 200
    venv.close()
    return out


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
            "failures": dict(Counter(res["failures"])), "successes": [bool(x) for x in res["successes"]]}


def plot(curves: dict[str, Any], base_eval_rate: float, base_test_rate: float, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    colors = {"residual SAC": "tab:blue", "SAC from scratch": "tab:orange"}
    for name, c in curves.items():
        axes[0].plot(c["eval_t"], c["eval_success"], "o-", color=colors.get(name), label=name)
        if len(c["train_t"]):
            axes[1].plot(c["train_t"], c["train_ma"], color=colors.get(name), label=name)
    for ax in axes:
        ax.axhline(base_eval_rate if ax is axes[0] else base_test_rate, color="k", ls="--",
                   label="base policy (c2)")
        ax.set_xlabel("env steps")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate")
    axes[0].set_title("periodic evaluation (fixed seeds, deterministic)")
    axes[1].set_title("training episodes (moving average of 50)")
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fmt_rate(s: dict[str, Any]) -> str:
    lo, hi = s["ci95"]
    return f"{s['success_rate']:.2f} ({s['k']}/{s['n']}; 95% CI {lo:.2f}-{hi:.2f})"


def code_version() -> str:
    """``<commit>`` plus the locally modified files under door_gym/ and policies/ (the code measured)."""
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        st = subprocess.run(["git", "status", "--porcelain", "--", "door_gym", "policies"], capture_output=True,
                            text=True, check=True).stdout.split("\n")
        dirty = [ln[3:] for ln in st if ln.strip()]
        return f"commit `{head}`" + (f" with local changes in {', '.join(f'`{d}`' for d in dirty)}" if dirty else "")
    except Exception:  # noqa: BLE001 - not a git checkout
        return "unknown code version"


def write_doc(doc: Path, block: str) -> None:
    text = doc.read_text() if doc.exists() else f"# Residual RL\n\n{BEGIN}\n{END}\n"
    if BEGIN not in text or END not in text:
        text = text.rstrip() + f"\n\n## Results\n\n{BEGIN}\n{END}\n"
    pre, rest = text.split(BEGIN, 1)
    _, post = rest.split(END, 1)
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(pre + BEGIN + "\n" + block.strip() + "\n" + END + post)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m scripts.residual_experiment", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="door_gym/HardAnyMechanism-v1")
    p.add_argument("--steps", type=int, default=100_000, help="env steps per agent (may be lowered to fit --fit-minutes)")
    p.add_argument("--fit-minutes", type=float, default=48.0, help="wall-clock budget of the whole experiment")
    p.add_argument("--test-episodes", type=int, default=50)
    p.add_argument("--test-seed", type=int, default=10_000)
    p.add_argument("--eval-episodes", type=int, default=12)
    p.add_argument("--eval-freq", type=int, default=10_000)
    p.add_argument("--eval-seed", type=int, default=100_000)
    p.add_argument("--scale", type=float, default=0.05)
    p.add_argument("--net-arch", default="256,256")
    p.add_argument("--batch-size", type=int, default=128)
    p.add_argument("--train-freq", type=int, default=2)
    p.add_argument("--gradient-steps", type=int, default=1)
    p.add_argument("--critic-warmup", type=int, default=5000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results/residual/experiment")
    p.add_argument("--doc", default="docs/residual_rl.md")
    p.add_argument("--plot", default="docs/img/residual_learning_curves.png")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    t_start = time.perf_counter()
    version = code_version()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    common = dict(env_id=a.env, algo="sac", scale=a.scale, net_arch=[int(x) for x in a.net_arch.split(",")],
                  batch_size=a.batch_size, train_freq=a.train_freq, gradient_steps=a.gradient_steps,
                  eval_freq=a.eval_freq, eval_episodes=a.eval_episodes, eval_seed=a.eval_seed, seed=a.seed,
                  checkpoint_freq=max(a.steps // 4, 1000), progress=not a.no_progress, threads=1)

    # 1. costs and budget
    costs = measure_costs(common)
    ratio = a.gradient_steps / a.train_freq
    per_step_s = {k: (costs[f"env_step_ms_{k}"] + costs["predict_ms"] + ratio * costs["grad_step_ms"]) / 1000
                  for k in ("residual", "scratch")}
    ep_len_guess = 150
    n_evals = a.steps // max(a.eval_freq, 1) + 2
    eval_s = (n_evals * a.eval_episodes + a.test_episodes) * ep_len_guess * 2 * costs["env_step_ms_residual"] / 1000
    budget_s = a.fit_minutes * 60 - (time.perf_counter() - t_start) - 3 * eval_s
    steps = a.steps
    est = steps * (per_step_s["residual"] + per_step_s["scratch"])
    if est > budget_s:
        steps = max(1000, int(budget_s / (per_step_s["residual"] + per_step_s["scratch"]) // 5000 * 5000) or 1000)
        print(f"budget: {a.steps} steps would take ~{est / 60:.0f} min; lowered to {steps}", flush=True)
    costs.update(est_train_min_per_agent={k: steps * v / 60 for k, v in per_step_s.items()})
    print("costs", json.dumps(costs, indent=1), flush=True)

    # 2. base policy
    test_seeds = range(a.test_seed, a.test_seed + a.test_episodes)
    eval_seeds = range(a.eval_seed, a.eval_seed + a.eval_episodes)
    raw_env = gym.make(a.env)
    base = _BasePolicyAgent()
    t0 = time.perf_counter()
    base_test = summarize(evaluate(base, raw_env, test_seeds, raw=True))
    base_eval = summarize(evaluate(base, raw_env, eval_seeds, raw=True))
    print(f"base policy: test {fmt_rate(base_test)}, eval {base_eval['success_rate']:.2f} "
          f"({time.perf_counter() - t0:.0f} s)", flush=True)

    # 3. training
    runs = {"residual SAC": ("residual_sac", True), "SAC from scratch": ("scratch_sac", False)}
    results: dict[str, Any] = {}
    curves: dict[str, Any] = {}
    for name, (sub, residual) in runs.items():
        cfg = {**common, "residual": residual, "steps": steps,
               "critic_warmup": a.critic_warmup if residual else 0, "zero_init": residual}
        t0 = time.perf_counter()
        train(cfg, out / sub)
        train_s = time.perf_counter() - t0
        # 4. test through load_agent (raw observations, as the evaluation runner)
        agent = load_agent(out / sub / "model.zip")
        t0 = time.perf_counter()
        summary = summarize(evaluate(agent, raw_env, test_seeds, raw=True))
        summary["train_wall_s"] = train_s
        summary["test_wall_s"] = time.perf_counter() - t0
        results[name] = summary
        with open(out / sub / "eval.csv") as fh:
            ev = list(csv.DictReader(fh))
        tt, ma = moving_success(out / sub / "monitor")
        curves[name] = {"eval_t": [float(r["timesteps"]) for r in ev],
                        "eval_success": [float(r["success_rate"]) for r in ev], "train_t": tt, "train_ma": ma}
        results[name]["eval_curve"] = {"timesteps": curves[name]["eval_t"], "success_rate": curves[name]["eval_success"]}
        print(f"{name}: test {fmt_rate(summary)} (train {train_s / 60:.1f} min)", flush=True)

    # 5. plot and report
    plot(curves, base_eval["success_rate"], base_test["success_rate"], Path(a.plot),
         f"{a.env}: residual SAC vs base policy vs SAC from scratch ({steps} env steps each)")
    total_min = (time.perf_counter() - t_start) / 60
    res_s, scr_s = results["residual SAC"], results["SAC from scratch"]
    both = sum(x and y for x, y in zip(res_s["successes"], base_test["successes"]))
    gained = sum(x and not y for x, y in zip(res_s["successes"], base_test["successes"]))
    lost = sum(y and not x for x, y in zip(res_s["successes"], base_test["successes"]))
    json.dump({"env": a.env, "steps": steps, "costs": costs, "base_policy": base_test, "base_policy_eval_seeds": base_eval,
               "agents": results, "total_minutes": total_min, "args": vars(a)},
              open(out / "results.json", "w"), indent=1, default=str)

    families = sorted(set(base_test["per_family"]) | set(res_s["per_family"]))
    fam_rows = "\n".join(
        f"| {f} | " + " | ".join(
            "{}/{}".format(*s["per_family"].get(f, [0, 0])) for s in (base_test, res_s, scr_s)) + " |"
        for f in families)
    fail_rows = "\n".join(
        f"| {k} | " + " | ".join(str(s["failures"].get(k, 0)) for s in (base_test, res_s, scr_s)) + " |"
        for k in sorted(set(base_test["failures"]) | set(res_s["failures"]) | set(scr_s["failures"])))
    delta = res_s["success_rate"] - base_test["success_rate"]
    if gained + lost == 0:
        verdict = "The residual agent succeeds on exactly the same test episodes as the base policy."
    else:
        verdict = (f"Paired over the same {base_test['n']} test episodes, the residual agent turns {gained} of the base "
                   f"policy's failures into successes and {lost} of its successes into failures (net {delta:+.2f}).")
    img = os.path.relpath(Path(a.plot).resolve(), Path(a.doc).resolve().parent)
    block = f"""
Generated by `python -m scripts.residual_experiment` on {time.strftime('%Y-%m-%d %H:%M')} (total {total_min:.0f} min,
2 CPU cores shared with other jobs; torch 1 thread; code: {version}). Task `{a.env}`; test: {a.test_episodes} seeded episodes
(seeds {a.test_seed}-{a.test_seed + a.test_episodes - 1}), the same for every agent; periodic evaluation during
training: {a.eval_episodes} other fixed seeds (from {a.eval_seed}) every {a.eval_freq} steps.

**Budget.** Measured costs: env step with the residual wrapper (env + classical policy)
{costs['env_step_ms_residual']:.2f} ms, env step alone {costs['env_step_ms_scratch']:.2f} ms, SAC predict
{costs['predict_ms']:.2f} ms, SAC gradient step (MLP {a.net_arch}, batch {a.batch_size})
{costs['grad_step_ms']:.2f} ms. Each agent: **{steps} env steps**, {a.gradient_steps} gradient step every
{a.train_freq} env steps ({int(steps * ratio)} updates), SAC (lr 3e-4, gamma 0.99, entropy auto from 0.1),
learning_starts 1000. Residual: scale {a.scale}, observation 41 + base action 10 + base direction 3,
zero-initialized actor mean, initial std 0.1, critic warm-up {a.critic_warmup} gradient steps, collection with
the (zero-mean) policy before learning_starts. From scratch: flat 41-value observation, the action goes to the
env, uniform random actions for the first 1000 steps. Training time: residual
{res_s['train_wall_s'] / 60:.1f} min, from scratch {scr_s['train_wall_s'] / 60:.1f} min.

| agent | test success rate | mean return | mean length |
|---|---|---|---|
| base policy (classical c2) | {fmt_rate(base_test)} | {base_test['mean_return']:.2f} | {base_test['mean_length']:.0f} |
| residual SAC (final model) | {fmt_rate(res_s)} | {res_s['mean_return']:.2f} | {res_s['mean_length']:.0f} |
| SAC from scratch (final model) | {fmt_rate(scr_s)} | {scr_s['mean_return']:.2f} | {scr_s['mean_length']:.0f} |

{verdict} Both succeed on {both} episodes.

Per family (successes / episodes):

| family | base | residual SAC | SAC from scratch |
|---|---|---|---|
{fam_rows}

Episode outcomes:

| outcome | base | residual SAC | SAC from scratch |
|---|---|---|---|
{fail_rows}

![learning curves]({img})

Periodic evaluation, success rate at each step (residual / scratch; base policy on these seeds
{base_eval['success_rate']:.2f}):
residual {', '.join(f"{int(t)}: {s:.2f}" for t, s in zip(curves['residual SAC']['eval_t'], curves['residual SAC']['eval_success']))};
scratch {', '.join(f"{int(t)}: {s:.2f}" for t, s in zip(curves['SAC from scratch']['eval_t'], curves['SAC from scratch']['eval_success']))}.
"""
    write_doc(Path(a.doc), block)
    print(f"wrote {a.doc}, {a.plot}, {out / 'results.json'} ({total_min:.1f} min)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
