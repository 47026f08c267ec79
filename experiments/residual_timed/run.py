"""Residual RL where it has room to help (issue 24, must-have 4): a state-dependent speed residual
on the classical policy against the best constant speed factor, on the ``timed`` (or ``strict``) suite.

Steps:

1. the best constant speed factor k* of the suite, from ``results/constant_grid.json``
   (``python -m experiments.residual_timed.constant_grid``: a grid on tuning seeds);
2. a residual PPO speed agent per training seed (``configs/timed_ppo.json``): the base policy is
   the classical default **times k*** (``env.base_speed``), so the agent's zero action *is* the best
   constant rule and anything it learns is a state-dependent change of speed around it; it trains
   on the suite's conditions (``timed``: ``door_gym_exp/TimedAnyMechanism-v0``, a family per episode
   truncated at that family's budget; ``strict``: ``AnyMechanism-v2`` at 60 N) and is validated on
   seeds 100000+ (reserved: no suite seed);
3. every agent's selected model (``best``: the best validation) and the two fixed rules (k = 1, the
   classical default, and k*) scored on the suite's test episodes (score cards, the bench's runner);
4. paired sign tests on the same test episodes (``door_gym_lab.bench.compare``): each agent vs
   k*, vs k = 1; k* vs k = 1.

Writes the score cards and training runs under ``--out`` (not kept in git), ``results/<suite>.json``,
``results/<suite>_learning_curves.png`` and the README's block ``<SUITE>`` (generated; every number
from this run).

Usage::

    python -m experiments.residual_timed.run --suite timed [--seeds 0,1,2] [--workers 2] [--reuse]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import Any

from door_gym_lab.bench.compare import compare_scorecards
from door_gym_lab.bench.run import run_bench
from door_gym_lab.bench.scorecard import load_scorecard, save_scorecard
from door_gym_lab.bench.suites import get_suite
from door_gym_lab.train_residual.config import TrainConfig
from experiments.residual_rl.report import write_doc
from experiments.residual_rl.run import finished_run
from experiments.residual_timed.constant_grid import constant_spec
from experiments.residual_timed.env import TIMED_ANY_MAKE_ID

HERE = Path(__file__).resolve().parent
#: The training task of each suite: (env id, gym.make overrides).
TRAINING_TASK: dict[str, tuple[str, dict[str, Any]]] = {
    "timed": (TIMED_ANY_MAKE_ID, {}),
    "strict": ("door_gym/AnyMechanism-v2", {"max_force": 60.0}),
}


def best_constant(suite: str, grid_path: Path = HERE / "results" / "constant_grid.json") -> float:
    grid = json.loads(grid_path.read_text())
    if suite not in grid["suites"]:
        raise ValueError(f"{grid_path} has no grid for suite {suite!r}: run experiments.residual_timed.constant_grid")
    return float(grid["suites"][suite]["best"])


def training_config(suite: str, seed: int, k_best: float, config_path: Path) -> TrainConfig:
    env_id, env_kwargs = TRAINING_TASK[suite]
    cfg = TrainConfig.load(config_path)
    return cfg.updated({"env.env_id": env_id, "env.env_kwargs": env_kwargs, "env.residual": True,
                        "env.base_speed": k_best, "algorithm.zero_init": True, "run.seed": seed,
                        "run.progress": False, "run.threads": 1})


def _train(job: dict[str, Any]) -> dict[str, Any]:
    """One training run (a process-pool job); reused when the same configuration finished before."""
    import torch as th

    from door_gym_lab.train_residual.training import train

    th.set_num_threads(1)
    out, cfg = Path(job["out"]), TrainConfig.from_dict(job["cfg"])
    reused = job["reuse"] and finished_run(out, cfg)
    if not reused:
        train(cfg, out)
    with open(out / "eval.csv") as fh:
        ev = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    wall = json.loads((out / "train_time.json").read_text())["wall_s"]
    return {"seed": job["seed"], "out": str(out), "reused": reused, "train_wall_s": wall, "eval": ev}


def train_all(jobs: list[dict[str, Any]], workers: int) -> list[dict[str, Any]]:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    done = []
    with ProcessPoolExecutor(max_workers=max(1, min(workers, len(jobs))), mp_context=mp.get_context("spawn")) as ex:
        futs = [ex.submit(_train, j) for j in jobs]
        for f in as_completed(futs):
            r = f.result()
            best = max(r["eval"], key=lambda e: (e["success_rate"], e["mean_reward"]))
            print(f"seed {r['seed']}: trained ({'reused, ' if r['reused'] else ''}{r['train_wall_s'] / 60:.1f} min); "
                  f"validation {r['eval'][0]['success_rate']:.2f} at the start (the zero residual) -> best {best['success_rate']:.2f} "
                  f"at {best['timesteps']:.0f} decisions", flush=True)
            done.append(r)
    return sorted(done, key=lambda r: r["seed"])


def _card(spec, suite: str, episodes: int | None, workers: int, path: Path, reuse: bool) -> dict[str, Any]:
    if reuse and (path / "scorecard.json").exists():
        card = load_scorecard(path / "scorecard.json")
        same_spec = card["policy"]["spec"] == (spec if isinstance(spec, str) else spec.factory + spec.factory_kwargs)
        if same_spec and card["suite"]["episodes_per_id"] == (episodes or get_suite(suite).episodes):
            return card
    card = run_bench(spec, suite, episodes, workers, progress=False)
    save_scorecard(card, path)
    return card


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.residual_timed.run", description=__doc__.split("\n\n")[0])
    p.add_argument("--suite", choices=sorted(TRAINING_TASK), default="timed")
    p.add_argument("--seeds", default="0,1,2", help="training seeds (default 0,1,2)")
    p.add_argument("--config", default=str(HERE / "configs" / "timed_ppo.json"), help="the agents' training configuration")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="a training field on top of --config")
    p.add_argument("--episodes", type=int, default=None, help="test episodes per id (default: the suite's 50)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="results/residual_timed")
    p.add_argument("--reuse", action="store_true", help="reuse finished training runs and score cards under --out")
    p.add_argument("--results", default=str(HERE / "results"), help="where the JSON and the plot go")
    p.add_argument("--doc", default=str(HERE / "README.md"), help="the markdown file whose block <NAME> is written")
    p.add_argument("--name", default=None, help="name of this variant: its --out subfolder, results files and README "
                                                 "block (default: the suite's name)")
    a = p.parse_args(argv)
    t0 = time.time()
    suite = get_suite(a.suite)
    k_best = best_constant(a.suite)
    seeds = [int(s) for s in a.seeds.split(",") if s]
    name = a.name or a.suite
    out = Path(a.out) / name
    from door_gym_lab.train_residual.config import configure

    cfgs = {sd: configure((), a.set, base=training_config(a.suite, sd, k_best, Path(a.config))) for sd in seeds}
    print(f"{a.suite}: best constant speed factor k* = {k_best} (constant_grid.json); training {len(seeds)} agents", flush=True)
    runs = train_all([{"seed": sd, "cfg": cfgs[sd].to_dict(), "out": str(out / f"residual_ppo_seed{sd}"), "reuse": a.reuse}
                      for sd in seeds], a.workers)
    print(f"training done ({(time.time() - t0) / 60:.1f} min); scoring on suite {a.suite}", flush=True)
    cards = {"k=1": _card(constant_spec(1.0), a.suite, a.episodes, a.workers, out / "cards" / "constant_1", a.reuse),
             f"k*={k_best:g}": _card(constant_spec(k_best), a.suite, a.episodes, a.workers, out / "cards" / "constant_best", a.reuse)}
    prior = prior_spec(cfgs[seeds[0]])
    if prior is not None:  # the agents' zero action is another rule than k*: score it too
        cards["zero residual (the base rule)"] = _card(prior, a.suite, a.episodes, a.workers, out / "cards" / "base_rule", a.reuse)
    for r in runs:
        cards[f"residual seed {r['seed']}"] = _card(str(Path(r["out"]) / "best_model.zip"), a.suite, a.episodes, a.workers,
                                                    out / "cards" / f"residual_seed{r['seed']}", a.reuse and r["reused"])
    for label, c in cards.items():
        print(f"  {label:18s} {c['overall']['successes']}/{c['overall']['episodes']}", flush=True)
    profile = speed_profile(runs[0]["out"], k_best, cfgs[seeds[0]])
    result = summarize(a, suite, k_best, runs, cards, cfgs[seeds[0]], (time.time() - t0) / 60, name)
    result["speed_profile"] = {"seed": runs[0]["seed"], "episodes": profile}
    res = Path(a.results)
    res.mkdir(parents=True, exist_ok=True)
    (res / f"{name}.json").write_text(json.dumps(result, indent=1))
    plot_curves(runs, k_best, res / f"{name}_learning_curves.png", name, braked=bool(cfgs[seeds[0]].env.base_brake))
    plot_speed_profile(profile, k_best, res / f"{name}_speed_profile.png", name, runs[0]["seed"])
    write_doc(Path(a.doc), report(result), name.upper())
    print(report(result))
    return 0


def prior_spec(cfg: TrainConfig):
    """The runner spec of the agents' zero action when it is not the constant k* rule (a braked
    base), else None."""
    from experiments.residual_timed.rules import BRAKED_SPEED_FACTORY
    from door_gym_lab.specs import PolicySpec

    e = cfg.env
    if not e.base_brake:
        return None
    f, w, lead = (list(e.base_brake) + [0.0])[:3]
    return PolicySpec(kind="factory", label="base_rule", controller=None, factory=BRAKED_SPEED_FACTORY,
                      factory_kwargs=json.dumps({"factor": e.base_speed, "f_stop": f, "width": w, "lead": lead}))


def base_rule_text(cfg_dict: dict) -> str:
    e = cfg_dict["env"]
    if e["base_brake"]:
        f, w, lead = (list(e["base_brake"]) + [0.0])[:3]
        return (f"the classical default inside the force brake (f_stop {f:g} N, width {w:g} N, lead {lead:g}; "
                f"`env.base_brake`) x {e['base_speed']:g} (`env.base_speed`)")
    return f"the classical default x {e['base_speed']:g} (`env.base_speed`)"


def _pooled(comparisons: list) -> tuple[int, int, float]:
    from door_gym_lab.bench.compare import sign_test_p

    w, l = sum(c.overall.wins for c in comparisons), sum(c.overall.losses for c in comparisons)
    return w, l, sign_test_p(w, l)


def summarize(a, suite, k_best, runs, cards, cfg, minutes, name) -> dict[str, Any]:
    from door_gym_lab.bench.run import code_version

    const, base = cards[f"k*={k_best:g}"], cards["k=1"]
    agents = [(f"residual seed {r['seed']}", cards[f"residual seed {r['seed']}"]) for r in runs]
    vs_const = [compare_scorecards(c, const) for _, c in agents]
    vs_base = [compare_scorecards(c, base) for _, c in agents]
    const_vs_base = compare_scorecards(const, base)
    prior = cards.get("zero residual (the base rule)")
    vs_prior = [compare_scorecards(c, prior) for _, c in agents] if prior is not None else []
    prior_vs_const = compare_scorecards(prior, const).to_dict() if prior is not None else None
    cmd = (f"python -m experiments.residual_timed.run --suite {a.suite} --seeds {a.seeds}" + ("" if a.name is None else f" --name {a.name}")
           + "".join(f" --set {s}" for s in a.set))
    return {
        "command": cmd, "code": code_version(), "minutes": round(minutes, 1), "suite": suite.name, "name": name,
        "reuse": bool(a.reuse),
        "test_episodes": const["overall"]["episodes"], "k_best": k_best,
        "training": {"config": cfg.to_dict(), "runs": [{k: r[k] for k in ("seed", "reused", "train_wall_s", "eval")} for r in runs]},
        "cards": {name: {"overall": c["overall"], "per_id": {i: {k: v for k, v in x.items()} for i, x in c["per_id"].items()}}
                  for name, c in cards.items()},
        "vs_constant": [c.to_dict() for c in vs_const], "vs_base": [c.to_dict() for c in vs_base],
        "constant_vs_base": const_vs_base.to_dict(), "vs_base_rule": [c.to_dict() for c in vs_prior],
        "base_rule_vs_constant": prior_vs_const,
        "pooled_vs_constant": dict(zip(("wins", "losses", "p_value"), _pooled(vs_const))),
        "pooled_vs_base": dict(zip(("wins", "losses", "p_value"), _pooled(vs_base))),
    }


def _rate(c: dict) -> str:
    lo, hi = c["wilson95"]
    return f"**{100 * c['success_rate']:.1f} %** ({c['successes']}/{c['episodes']}; {100 * lo:.0f}-{100 * hi:.0f})"


def report(r: dict[str, Any]) -> str:
    t = r["training"]["config"]
    e, al, ru = t["env"], t["algorithm"], t["run"]
    lo, hi = e["speed_range"]
    k = r["k_best"]
    walls = ", ".join(f"{x['train_wall_s'] / 60:.1f}" for x in r["training"]["runs"])
    how = (f"`--reuse`: the finished training runs and score cards of an earlier run of the same configuration were "
           f"reused; their training took {walls} min" if r.get("reuse") else f"training {walls} min per seed")
    lines = [f"Generated by `{r['command']}` on code {r['code']} ({r['minutes']} min on 2 cores; {how}). "
             f"Suite `{r['suite']}`: {r['test_episodes']} test "
             f"episodes (`door_gym_lab.bench.suites`, disjoint from every tuning, training and validation seed), "
             f"the same for every policy.", "",
             f"Best constant speed factor on the tuning seeds: **k\\* = {k:g}** (`results/constant_grid.md`). "
             f"Residual agents: PPO, the speed residual (`env.residual_mode=speed`) on {base_rule_text(t)}, one decision "
             f"per {e['decision_steps']} control steps, the base rule's action x [{lo:g}, {hi:g}] (zero action = the base "
             f"rule), {ru['steps']} decisions of training "
             f"(up to {ru['steps'] * e['decision_steps']} env steps), lr {al['learning_rate']:g}, gamma {al['gamma']:g}, "
             f"{al['n_steps']} decisions per rollout, MLP {','.join(map(str, al['net_arch']))}; timeout penalty "
             f"{e['timeout_penalty']:g}; validation on {ru['eval_episodes']} seeds from {ru['eval_seed']} every "
             f"{ru['eval_freq']} decisions, the best tested.", "",
             "| policy | test success (Wilson 95 %) | median time to open [s] | peak \\|F\\| p95 [N] | failures |",
             "|---|---|---|---|---|"]
    for name, c in r["cards"].items():
        o = c["overall"]
        fails = ", ".join(f"{kk} {v}" for kk, v in o["failures"].items()) or "-"
        mt = "-" if o["median_time_to_open_s"] is None else f"{o['median_time_to_open_s']:.2f}"
        pf = "-" if o["peak_force_p95_n"] is None else f"{o['peak_force_p95_n']:.0f}"
        lines.append(f"| {name} | {_rate(o)} | {mt} | {pf} | {fails} |")
    lines += ["", "Paired sign tests on the same test episodes (wins / losses = episodes only the first / only the "
              "second opens):", "", "| comparison | wins / losses | p (two-sided) |", "|---|---|---|"]
    cb = r["constant_vs_base"]["overall"]
    lines.append(f"| k\\* vs k = 1 (the classical default) | +{cb['wins']} / -{cb['losses']} | {cb['p_value']:.2g} |")
    for c, seed_run in zip(r["vs_constant"], r["training"]["runs"]):
        o = c["overall"]
        lines.append(f"| residual seed {seed_run['seed']} vs k\\* | +{o['wins']} / -{o['losses']} | {o['p_value']:.2g} |")
    if r.get("base_rule_vs_constant"):
        o = r["base_rule_vs_constant"]["overall"]
        lines.append(f"| zero residual (the base rule) vs k\\* | +{o['wins']} / -{o['losses']} | {o['p_value']:.2g} |")
        for c, seed_run in zip(r["vs_base_rule"], r["training"]["runs"]):
            o = c["overall"]
            lines.append(f"| residual seed {seed_run['seed']} vs its zero residual | +{o['wins']} / -{o['losses']} | {o['p_value']:.2g} |")
    pc, pb = r["pooled_vs_constant"], r["pooled_vs_base"]
    lines.append(f"| residual, pooled over seeds, vs k\\* | +{pc['wins']} / -{pc['losses']} | {pc['p_value']:.2g} |")
    lines.append(f"| residual, pooled over seeds, vs k = 1 | +{pb['wins']} / -{pb['losses']} | {pb['p_value']:.2g} |")
    met = all(c["overall"]["wins"] > c["overall"]["losses"] and c["overall"]["p_value"] < 0.05 for c in r["vs_constant"])
    verdict = ("**Target met**" if met else "**Target missed**") + (": the target is every agent better than the best "
               "constant rule with p < 0.05 (the pooled test shares the test episodes across seeds and overstates the evidence).")
    if r.get("vs_base_rule"):
        learned = all(c["overall"]["wins"] > c["overall"]["losses"] and c["overall"]["p_value"] < 0.05 for c in r["vs_base_rule"])
        verdict += (" Against their own zero residual (the hand-written base rule) "
                    + ("every agent is better with p < 0.05 as well." if learned else
                       "no agent is better with p < 0.05: the gain over k\\* is the base rule's, not learned."))
    lines += ["", verdict,
              "", "Per id (successes of " + str(r["cards"]["k=1"]["per_id"][next(iter(r["cards"]["k=1"]["per_id"]))]["episodes"])
              + " test episodes):", "", "| id | " + " | ".join(r["cards"]) + " |", "|---|" + "---|" * len(r["cards"])]
    for i in r["cards"]["k=1"]["per_id"]:
        lines.append(f"| {i.split('/')[-1]} | " + " | ".join(str(c["per_id"][i]["successes"]) for c in r["cards"].values()) + " |")
    lines += ["", f"Validation success during training ({ru['eval_episodes']} seeds from {ru['eval_seed']}; the first point is the zero residual, the base rule): "
              + "; ".join(f"seed {x['seed']}: " + ", ".join(f"{e['success_rate']:.2f}" for e in x["eval"]) for x in r["training"]["runs"]),
              "", f"Learning curves: `results/{r['name']}_learning_curves.png`.", "",
              f"What the agent of seed {r['speed_profile']['seed']} does on {len(r['speed_profile']['episodes'])} validation "
              "episodes (its training task; the speed factor applied at every control step, k\\* x its own; "
              f"`results/{r['name']}_speed_profile.png`):", "",
              "| family | episodes | opened | mean factor | 5-95 % | mean in the first / second half of the episode |",
              "|---|---|---|---|---|---|", *_profile_rows(r["speed_profile"]["episodes"])]
    return "\n".join(lines)


#: Validation episodes whose per-step speed factor the report shows (the training runs' validation seeds).
PROFILE_EPISODES = 24


def speed_profile(run_dir: str, k_best: float, cfg: TrainConfig) -> list[dict[str, Any]]:
    """The effective speed factor (k* x the agent's) at every control step of the first agent on
    ``PROFILE_EPISODES`` of its validation episodes (its own training task)."""
    from experiments.residual_rl.residual_speed import speed_factors

    seeds = range(cfg.run.eval_seed, cfg.run.eval_seed + PROFILE_EPISODES)
    recs = speed_factors(str(Path(run_dir) / "best_model.zip"), seeds)
    return [{**r, "k": [round(k_best * k, 4) for k in r["k"]]} for r in recs]


def _profile_rows(profile: list[dict[str, Any]]) -> list[str]:
    import numpy as np

    rows = []
    for fam in sorted({r["family"] for r in profile}):
        ks = [r for r in profile if r["family"] == fam]
        allk = np.concatenate([r["k"] for r in ks])
        first = np.concatenate([r["k"][: len(r["k"]) // 2] for r in ks])
        last = np.concatenate([r["k"][len(r["k"]) // 2:] for r in ks])
        rows.append(f"| {fam} | {len(ks)} | {sum(r['outcome'] == 'success' for r in ks)} | {allk.mean():.2f} | "
                    f"{np.percentile(allk, 5):.2f}-{np.percentile(allk, 95):.2f} | {first.mean():.2f} / {last.mean():.2f} |")
    return rows


def plot_speed_profile(profile, k_best: float, path: Path, suite: str, seed: int, dt: float = 0.05) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fams = sorted({r["family"] for r in profile})
    colours = {f: plt.cm.tab10(i) for i, f in enumerate(fams)}
    fig, ax = plt.subplots(figsize=(7, 4))
    for r in profile:
        ax.plot([dt * i for i in range(len(r["k"]))], r["k"], color=colours[r["family"]], lw=1,
                alpha=0.8 if r["outcome"] == "success" else 0.35, ls="-" if r["outcome"] == "success" else "--")
    for f in fams:
        ax.plot([], [], color=colours[f], label=f)
    ax.axhline(k_best, color="k", ls=":", label=f"k* = {k_best:g}")
    ax.set(xlabel="time [s]", ylabel="speed factor applied", title=f"{suite}: residual seed {seed} on validation "
           "episodes (dashed: not opened)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_curves(runs, k_best: float, path: Path, suite: str, braked: bool = False) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for r in runs:
        ax.plot([e["timesteps"] for e in r["eval"]], [e["success_rate"] for e in r["eval"]], "-o", ms=3,
                label=f"residual PPO seed {r['seed']}")
    zero = "the braked base rule (zero residual)" if braked else f"k* = {k_best:g} (zero residual)"
    ax.axhline(runs[0]["eval"][0]["success_rate"], color="k", ls=":", label=zero)
    ax.set(xlabel="agent decisions", ylabel="validation success rate", ylim=(0, 1.02),
           title=f"{suite}: speed residual around " + ("the braked rule" if braked else "the best constant factor"))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
