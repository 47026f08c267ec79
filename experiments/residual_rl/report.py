"""The residual-RL comparison's statistics and report: success summaries with Wilson and
over-seed intervals, paired sign tests, learning curves, the headline JSON and the Markdown block
that :mod:`experiments.residual_rl.run` writes into its README."""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from door_gym_lab.bench.scorecard import wilson_interval as wilson


def markers(block: str = "RESULTS") -> tuple[str, str]:
    """The ``doc`` comment lines around the generated block named ``block``."""
    if not block.replace("_", "").isalnum():
        raise ValueError(f"block must be letters, digits and '_', got {block!r}")
    return f"<!-- BEGIN {block} -->", f"<!-- END {block} -->"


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
    from door_gym_lab.bench.compare import sign_test_p

    counts = []
    for sm in runs:
        pairs = list(zip(sm["successes"], reference["successes"]))
        counts.append((sum(bool(x and not y) for x, y in pairs), sum(bool(y and not x) for x, y in pairs)))
    g, l = sum(c[0] for c in counts), sum(c[1] for c in counts)
    return counts, sign_test_p(g, l)


def fmt_rate(s: dict[str, Any]) -> str:
    lo, hi = s["ci95"]
    return f"{s['success_rate']:.2f} ({s['k']}/{s['n']}; 95% CI {lo:.2f}-{hi:.2f})"


def code_version() -> str:
    """``<commit>`` plus the locally modified files under door_gym/, policies/, door_gym_lab/ and experiments/residual_rl/ (the code measured)."""
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        st = subprocess.run(["git", "status", "--porcelain", "--", "door_gym", "policies", "door_gym_lab", "experiments/residual_rl"], capture_output=True,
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


def per_family(summaries: list[dict[str, Any]]) -> dict[str, list[int]]:
    """family -> [successes, episodes] pooled over runs."""
    out: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for sm in summaries:
        for f, (k, n) in sm["per_family"].items():
            out[f][0] += k
            out[f][1] += n
    return dict(out)


def force_stats(summaries: list[dict[str, Any]]) -> dict[str, str]:
    """family -> "median / p95" of the per-episode peak |F| [N], pooled over runs."""
    per: dict[str, list[float]] = defaultdict(list)
    for sm in summaries:
        for f, v in zip(sm["families"], sm["peak_forces"]):
            if np.isfinite(v):
                per[f].append(v)
                per["all"].append(v)
    return {f: f"{np.median(v):.0f} / {np.percentile(v, 95):.0f}" for f, v in per.items()}




@dataclass
class Measured:
    """What one experiment measured: test summaries of the base policy (and of the braked base /
    the constant speed factor when asked for), the agents' runs per name in seed order, the env's
    force limit and control period, the code version and the wall times [min]."""

    base_test: dict[str, Any]
    base_eval: dict[str, Any]
    prior_test: dict[str, Any] | None
    const_test: dict[str, Any] | None
    results: dict[str, list[dict[str, Any]]]
    seeds: list[int]
    f_lim: float
    control_dt: float
    version: str
    train_wall_min: float
    total_min: float = 0.0


def _pooled_fail(runs: list[dict[str, Any]]) -> Counter:
    c: Counter = Counter()
    for sm in runs:
        c.update(sm["failures"])
    return c


def headline(m: Measured, exp, res) -> dict[str, Any]:
    """The headline numbers (``exp.json``): base, residual and scratch success, failure rates,
    whether the residual agent halves the base policy's failures; ``res`` the residual config."""
    A = res.algorithm.algo.upper()
    res_runs, scr_runs = m.results[f"residual {A}"], m.results[f"{A} from scratch"]
    res_rates = [sm["success_rate"] for sm in res_runs]
    scr_rates = [sm["success_rate"] for sm in scr_runs]
    res_m, res_lo, res_hi = seed_interval(res_rates)
    scr_m, scr_lo, scr_hi = seed_interval(scr_rates)
    base_fail = 1.0 - m.base_test["success_rate"]
    res_fail = 1.0 - res_m
    halved = res_fail <= 0.5 * base_fail + 1e-9  # a tie counts (failure rates are ratios of counts)
    steps, brake = res.run.steps, res.env.base_brake
    return {
        "env_id": res.env.env_id, "test_episodes": exp.test_episodes,
        "test_seeds": [exp.test_seed, exp.test_seed + exp.test_episodes - 1],
        "training_seeds": m.seeds, "steps_per_run": steps,
        "scratch_steps_per_run": steps if exp.scratch_steps is None else exp.scratch_steps,
        "base": {"success": m.base_test["success_rate"], "ci95_wilson": list(m.base_test["ci95"])},
        "residual": {"success": res_rates, "success_mean": res_m, "ci95_seeds": [res_lo, res_hi],
                     "train_episodes": [sm.get("train_episodes") for sm in res_runs]},
        "scratch": {"success": scr_rates, "success_mean": scr_m, "ci95_seeds": [scr_lo, scr_hi],
                    "train_episodes": [sm.get("train_episodes") for sm in scr_runs]},
        "failure_rate": {"base": base_fail, "residual_mean": res_fail},
        "residual_halves_base_failures": bool(halved),
        **({"braked_base": {"success": m.prior_test["success_rate"], "ci95_wilson": list(m.prior_test["ci95"]),
                            "rule": list(brake)}} if brake else {}),
        **({"constant_speed": {"success": m.const_test["success_rate"], "ci95_wilson": list(m.const_test["ci95"]),
                               "factor": exp.constant_speed}} if m.const_test is not None else {}),
        "decision_steps": res.env.decision_steps,
        "total_minutes": m.total_min,
    }


def _seed_row(name: str, runs: list[dict[str, Any]]) -> str:
    m, lo, hi = seed_interval([sm["success_rate"] for sm in runs])
    per = ", ".join(f"{sm['success_rate']:.2f}" for sm in runs)
    return (f"| {name} | **{m:.3f}** (95% t-interval over seeds {lo:.3f}-{hi:.3f}) | {per} | "
            f"{np.mean([sm['mean_return'] for sm in runs]):.2f} | {np.mean([sm['mean_length'] for sm in runs]):.0f} |")


def _tables(m: Measured, exp, res) -> dict[str, str]:
    """The per-family, peak-force and outcome tables' header, rule and rows (columns: base
    [, braked base][, constant speed], residual, scratch)."""
    A = res.algorithm.algo.upper()
    res_runs, scr_runs = m.results[f"residual {A}"], m.results[f"{A} from scratch"]
    brake = res.env.base_brake
    col_runs = ([[m.base_test]] + ([[m.prior_test]] if brake else []) + ([[m.const_test]] if m.const_test is not None else [])
                + [res_runs, scr_runs])
    col_head = ("| base |" + (" braked base |" if brake else "")
                + (f" base x {exp.constant_speed:g} |" if m.const_test is not None else "") + f" residual {A} | {A} from scratch |")
    fams = [per_family(runs) for runs in col_runs]
    families = sorted(set(fams[0]) | set(fams[-2]))
    frcs = [force_stats(runs) for runs in col_runs]
    fails = [_pooled_fail(runs) for runs in col_runs]
    return {
        "col_head": col_head, "col_rule": "|---|" + "---|" * len(col_runs),
        "fam_rows": "\n".join(f"| {f} | " + " | ".join("{}/{}".format(*d.get(f, [0, 0])) for d in fams) + " |"
                              for f in families),
        "frc_rows": "\n".join(f"| {f} | " + " | ".join(d.get(f, "-") for d in frcs) + " |" for f in families + ["all"]),
        "fail_rows": "\n".join(f"| {k} | " + " | ".join(str(c.get(k, 0)) for c in fails) + " |"
                               for k in sorted(set().union(*fails))),
    }


def _verdict(m: Measured, exp, res, head: dict[str, Any]) -> tuple[str, str, str]:
    """(verdict, per-seed paired counts, pooled paired counts); adds the paired counts to ``head``."""
    A = res.algorithm.algo.upper()
    res_runs = m.results[f"residual {A}"]
    base_fail, res_fail = head["failure_rate"]["base"], head["failure_rate"]["residual_mean"]
    halved = head["residual_halves_base_failures"]
    counts_b, p_b = paired_counts(res_runs, m.base_test)
    head["paired_vs_base"] = {"gained": sum(c[0] for c in counts_b), "lost": sum(c[1] for c in counts_b),
                              "sign_test_p": p_b}
    paired = [f"seed {sd}: +{g} / -{l}" for sd, (g, l) in zip(m.seeds, counts_b)]
    paired_b = (f"pooled +{sum(c[0] for c in counts_b)} / -{sum(c[1] for c in counts_b)}, "
                f"two-sided sign test p = {p_b:.2g}")
    verdict = ("**Target met**: the residual agent's mean failure rate "
               f"{res_fail:.3f} is at most half the base policy's {base_fail:.3f}." if halved else
               f"**Target missed**: the residual agent's mean failure rate {res_fail:.3f} is not at most half the base "
               f"policy's {base_fail:.3f} (half: {0.5 * base_fail:.3f}).")
    if res.env.base_brake:
        prior_fail = 1.0 - m.prior_test["success_rate"]
        counts_p, p_p = paired_counts(res_runs, m.prior_test)
        g_p, l_p = sum(c[0] for c in counts_p), sum(c[1] for c in counts_p)
        significant = p_p < 0.05
        verdict += (f" Against its own start, the braked base policy (failure rate {prior_fail:.3f}), the learned "
                    f"correction changes the mean failure rate by {res_fail - prior_fail:+.3f}; on the same test episodes "
                    f"it wins {g_p} and loses {l_p} of the rule's (pooled over the seeds, sign test p = {p_p:.2g}): "
                    + (("learning improves on the rule." if g_p > l_p else "learning makes it worse than the rule.")
                       if significant else "**no significant change from learning**.")
                    + (" The halving of the base's failures is the rule's, not learning's."
                       if halved and not (significant and g_p > l_p) else ""))
        head["paired_vs_braked_base"] = {"gained": g_p, "lost": l_p, "sign_test_p": p_p}
        for i, (g, l) in enumerate(counts_p):
            paired[i] += f" (vs the braked base: +{g} / -{l})"
    if m.const_test is not None:
        counts_c, p_c = paired_counts(res_runs, m.const_test)
        g_c, l_c = sum(c[0] for c in counts_c), sum(c[1] for c in counts_c)
        verdict += (f" Against the base policy uniformly slowed to {exp.constant_speed:g} (failure rate "
                    f"{1.0 - m.const_test['success_rate']:.3f}) the learned agent wins {g_c} and loses {l_c} test episodes "
                    f"(pooled, sign test p = {p_c:.2g}).")
        head["paired_vs_constant_speed"] = {"gained": g_c, "lost": l_c, "sign_test_p": p_c}
    return verdict, "; ".join(paired), paired_b


def _prior_rows(m: Measured, exp) -> str:
    """The table rows of the braked base policy and the constant speed factor (not learned), if measured."""
    rows = ""
    if m.prior_test is not None:
        p = m.prior_test
        rows = (f"| base policy in the force brake (the residual's zero action; not learned) | "
                f"**{p['success_rate']:.3f}** (Wilson 95% {p['ci95'][0]:.3f}-{p['ci95'][1]:.3f}) "
                f"| - | {p['mean_return']:.2f} | {p['mean_length']:.0f} |\n")
    if m.const_test is not None:
        c = m.const_test
        rows += (f"| base policy x constant speed factor {exp.constant_speed:g} (not learned) | "
                 f"**{c['success_rate']:.3f}** (Wilson 95% {c['ci95'][0]:.3f}-{c['ci95'][1]:.3f}) "
                 f"| - | {c['mean_return']:.2f} | {c['mean_length']:.0f} |\n")
    return rows


def _mode_text(res) -> str:
    e = res.env
    if e.residual_mode != "speed":
        return (f"additive: env action clip(base + {e.scale} x a, -1, 1), a (10,), "
                f"reward penalty {e.residual_penalty} x mean(a^2)")
    lo, hi = e.speed_range
    text = (f"**speed mode**: one agent value a, the env receives clip(k(a) x base action, -1, 1) with the "
            f"speed factor k(0) = 1, k(-1) = {lo:g}, k(+1) = {hi:g} (times scale {e.scale:g}), "
            f"reward penalty {e.residual_penalty} x a^2")
    if e.base_brake:
        brake = e.base_brake
        text += ("; **on the braked base policy**: the base action is the classical pipeline's inside the "
                 "hand-written force brake `ForceBrake(f_stop={:g} N, width={:g} N, lead={:g}{})` "
                 "(`door_gym_lab.train_residual.speed_rules`), so the zero residual is that rule and the agent learns a "
                 "correction of it").format(*brake[:3], f", k_min={brake[3]:g}" if len(brake) > 3 else "")
    return text


def _shaping_text(res, f_lim: float) -> str:
    e = res.env
    shaping = (f" Reward shaping for both agents: - {e.peak_force_penalty:g} x (rise of the episode's peak force above "
               f"{f_lim / 2:g} N) / {f_lim / 2:g} N (`door_gym.wrappers.PeakForcePenalty`: {e.peak_force_penalty:g} in total "
               f"at the {f_lim:g} N limit)." if e.peak_force_penalty else "")
    if e.timeout_penalty:
        shaping += (f"{'' if shaping else ' Reward shaping for both agents:'} - {e.timeout_penalty:g} when an episode times "
                    f"out without success (`door_gym.wrappers.TimeoutPenalty`; the env charges a failure 5 and a timeout "
                    f"nothing).")
    return shaping


def _algorithm_text(res) -> dict[str, str]:
    """The algorithm's description: exploration / PPO settings, n-step, TD3 regularisation, off-policy settings."""
    a = res.algorithm
    noise_text = {"sac": ", entropy auto from 0.1", "td3": f", Gaussian action noise {a.action_noise:g}",
                  "ppo": f", {a.n_steps} agent steps per rollout, {a.n_epochs} epochs, minibatch {a.ppo_batch_size}"}[a.algo]
    if a.n_step > 1:
        noise_text += f", {a.n_step}-step returns"
    return {
        "noise_text": noise_text,
        "reg_text": (f", actor regularised toward the zero residual (actor loss -{a.zero_reg:g} Q/mean|Q| + mean(a^2), "
                     f"TD3+BC-style)" if a.zero_reg else ""),
        "offpolicy_text": ("" if a.algo == "ppo" else
                           f", batch {a.batch_size}, {a.gradient_steps} gradient step(s) every {a.train_freq} agent step(s), "
                           f"learning_starts {a.learning_starts}"),
    }


def _steps_text(m: Measured, exp, res) -> dict[str, str]:
    """The budget's description (decisions or env steps, the from-scratch budget), the training
    episodes per run and the reused runs."""
    steps, d = res.run.steps, res.env.decision_steps
    if d > 1:
        steps_text = (f"**{steps} agent steps** for the residual agent, each a decision held over "
                      f"{d} control steps ({d * m.control_dt:g} s; the base policy runs at every "
                      f"one), i.e. up to {steps * d} env steps (fewer where an episode ends inside a "
                      f"decision; its step counts below, warm-up and evaluation period included, count decisions)")
    else:
        steps_text = f"**{steps} env steps**"
    scratch_steps = steps if exp.scratch_steps is None else exp.scratch_steps
    scratch_text = ("" if scratch_steps == steps else
                    f"; **{scratch_steps} env steps per from-scratch run** (fewer than the residual runs' "
                    f"{steps if d == 1 else f'up to {steps * d}'}, "
                    "for wall time: a from-scratch episode ends within a few steps, so nearly every step is a reset)")
    episodes_text = (" Training episodes per run (its Monitor's count, seeds " + ", ".join(map(str, m.seeds)) + "): "
                     + "; ".join(f"{name} {', '.join(str(sm.get('train_episodes')) for sm in runs)}"
                                 for name, runs in m.results.items()) + ".")
    reused = [f"{name} seed {sd} ({sm['train_wall_s'] / 60:.0f} min)" for name, runs in m.results.items()
              for sd, sm in zip(m.seeds, runs) if sm.get("reused")]
    reuse_text = ("" if not reused else
                  f" Runs trained before by this command with the same configuration and tested again here "
                  f"(`--reuse`; training is deterministic, their training wall time is their own): {', '.join(reused)}.")
    return {"steps_text": steps_text, "scratch_text": scratch_text, "episodes_text": episodes_text,
            "reuse_text": reuse_text}


def report_block(m: Measured, exp, res, head: dict[str, Any]) -> str:
    """The Markdown results block (``exp.doc`` between the ``exp.block`` markers); ``res`` is the
    residual agent's resolved training configuration (the scratch agent shares its algorithm)."""
    A, a, e, r = res.algorithm.algo.upper(), res.algorithm, res.env, res.run
    res_runs, scr_runs = m.results[f"residual {A}"], m.results[f"{A} from scratch"]
    verdict, paired, paired_b = _verdict(m, exp, res, head)
    t = {**_tables(m, exp, res), **_algorithm_text(res), **_steps_text(m, exp, res)}
    bt = m.base_test
    img = os.path.relpath(Path(exp.plot).resolve(), Path(exp.doc).resolve().parent)
    env_kwargs = e.env_kwargs
    obs_text = "41 + base action 10 + base direction 3" + (" + previous wrench 6" if e.include_prev_wrench else "")
    n_tr = len(res_runs[0]["curve"]["eval_t"]) if res_runs else 0
    net_arch = ",".join(str(x) for x in a.net_arch)
    tested = (('the best periodic evaluation on the validation seeds, which are disjoint from the test seeds; '
               + ('only evaluations at the full residual scale count (not the zero-residual start)' if e.scale_ramp else
                  'the zero-residual start counts, so a residual agent that never beats the base there is tested as the base'))
              if exp.select == 'best' else 'the final model')
    return f"""
Generated by `python -m experiments.residual_rl.run` on {time.strftime('%Y-%m-%d %H:%M')} (total {m.total_min:.0f} min
on 2 CPU cores, {exp.workers} training runs at a time, torch 1 thread each; training and testing
{m.train_wall_min:.0f} min; code: {m.version}). Task `{e.env_id}`{f' with `gym.make` overrides `{json.dumps(env_kwargs)}`' if env_kwargs else ''}; test: {exp.test_episodes} seeded episodes (seeds
{exp.test_seed}-{exp.test_seed + exp.test_episodes - 1}), the same for every agent and seed; training seeds {', '.join(map(str, m.seeds))};
periodic evaluation during training: {r.eval_episodes} other fixed seeds (from {r.eval_seed}) every {r.eval_freq} steps
({n_tr} points). Headline numbers also in `{exp.json}`.{t['reuse_text']}

Each run: {t['steps_text']}, {A} (lr {a.learning_rate:g}, gamma {a.gamma:g} per agent step{t['noise_text']}, MLP {net_arch}{t['offpolicy_text']}).{_shaping_text(res, m.f_lim)} Residual:
{_mode_text(res)}, observation {obs_text}, zero-initialised actor mean{f', initial std {a.init_std:g}' if a.algo in ('sac', 'ppo') else ''}{t['reg_text']},
critic warm-up {a.critic_warmup} {'epochs' if a.algo == 'ppo' else 'gradient steps'} on base-policy transitions{f', residual scale ramped from 0 over {e.scale_ramp} env steps after the warm-up (only full-scale evaluations can be the best model)' if e.scale_ramp else ''}{', LayerNorm in the critic (both agents)' if a.critic_layer_norm else ''}; the base policy is
`ClassicalPolicy.for_env(env, controller="c2")` (bound to the env's {m.f_lim:g} N limit). From scratch: flat 41-value
observation{'' if a.algo == 'ppo' else f', uniform random actions for the first {a.learning_starts} steps'}{t['scratch_text']}.{t['episodes_text']} Tested model: **{exp.select}**
({tested}).

| agent | test success, mean over seeds | per seed | mean return | mean length |
|---|---|---|---|---|
| base policy (classical c2) | **{bt['success_rate']:.3f}** (Wilson 95% {bt['ci95'][0]:.3f}-{bt['ci95'][1]:.3f}) | - | {bt['mean_return']:.2f} | {bt['mean_length']:.0f} |
{_prior_rows(m, exp)}{_seed_row(f'residual {A}', res_runs)}
{_seed_row(f'{A} from scratch', scr_runs)}

{verdict} Paired with the base policy on the same test episodes (episodes the residual agent gains / loses):
{paired}; {paired_b}.

Per family (successes / episodes; residual and scratch pooled over the {len(m.seeds)} seeds):

| family {t['col_head']}
{t['col_rule']}
{t['fam_rows']}

Peak interaction force |F| per episode [N], median / p95 (the env's limit: {m.f_lim:g} N):

| family {t['col_head']}
{t['col_rule']}
{t['frc_rows']}

Episode outcomes (pooled):

| outcome {t['col_head']}
{t['col_rule']}
{t['fail_rows']}

![learning curves]({img})
"""
