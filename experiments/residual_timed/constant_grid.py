"""The best constant speed factor per suite, grid-searched on tuning seeds (issue 24, must-have 4).

For the ``timed`` and ``strict`` suites' conditions (each family id with the suite's overrides:
the family's time budget, or the 60 N limit), the classical default (c2) times a constant speed
factor k (``ConstantSpeed``: the whole action scaled, then clipped) runs ``--episodes`` episodes
per family on the tuning seeds ``episode_seed(7, family, i)`` (the seeds the timed budgets were
chosen on; reserved, so no suite uses them). The best k is the one with the most successes over
all families (ties: the one closer to 1). Writes ``results/constant_grid.json`` (every factor's
successes and outcomes per family, the best per suite), ``results/constant_grid.md`` and
``results/constant_grid.png`` and the README's block ``GRID``.

Usage: ``python -m experiments.residual_timed.constant_grid [--episodes 40] [--workers 2]``.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path


from door_gym_lab.bench.suites import get_suite
from door_gym_lab.pool import run_tasks
from door_gym_lab.specs import EpisodeTask, PolicySpec, episode_seed
from experiments.residual_rl.report import write_doc
from experiments.residual_timed.rules import CONSTANT_SPEED_FACTORY

HERE = Path(__file__).resolve().parent
#: The factors searched per suite.
GRIDS: dict[str, tuple[float, ...]] = {
    "timed": tuple(round(0.6 + 0.1 * i, 2) for i in range(15)),   # 0.6 ... 2.0
    "strict": tuple(round(0.5 + 0.1 * i, 2) for i in range(11)),  # 0.5 ... 1.5
}
TUNING_BASE = 7


def constant_spec(factor: float) -> PolicySpec:
    return PolicySpec(kind="factory", label=f"x{factor:g}", controller=None, factory=CONSTANT_SPEED_FACTORY,
                      factory_kwargs=json.dumps({"factor": float(factor)}))


def family_of(env_id: str) -> str:
    from door_gym.registration import FAMILY_TO_ID

    return {v: k for k, v in FAMILY_TO_ID.items()}[env_id]


def grid_tasks(suite_name: str, factors, episodes: int) -> list[EpisodeTask]:
    suite = get_suite(suite_name)
    return [EpisodeTask(constant_spec(k), family_of(env_id), i, episode_seed(TUNING_BASE, family_of(env_id), i),
                        suite.kwargs_of(env_id), save_series=False, env_id=env_id)
            for k in factors for env_id in suite.ids for i in range(episodes)]


def best_factor(successes: dict[float, int]) -> float:
    """The factor with the most successes; ties: the one closest to 1 (the base policy)."""
    return max(successes, key=lambda k: (successes[k], -abs(k - 1.0)))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=40, help="tuning episodes per family and factor (default 40)")
    p.add_argument("--suites", default="timed,strict")
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    t0 = time.time()
    out: dict = {"command": f"python -m experiments.residual_timed.constant_grid --episodes {a.episodes}"
                            + ("" if a.suites == "timed,strict" else f" --suites {a.suites}"),
                 "tuning_seeds": f"door_gym_lab.specs.episode_seed({TUNING_BASE}, family, i), i < {a.episodes}",
                 "suites": {}}
    for name in a.suites.split(","):
        factors = GRIDS[name]
        tasks = grid_tasks(name, factors, a.episodes)
        results = run_tasks(tasks, workers=a.workers, desc=f"{name} grid")
        rows: dict = {}
        for task, (rec, _) in zip(tasks, results):
            k = json.loads(task.policy.factory_kwargs)["factor"]
            r = rows.setdefault(str(k), {"factor": k, "successes": 0, "episodes": 0, "per_family": {}, "outcomes": Counter()})
            fam = r["per_family"].setdefault(task.family, 0)
            r["per_family"][task.family] = fam + bool(rec["success"])
            r["successes"] += bool(rec["success"])
            r["episodes"] += 1
            r["outcomes"]["success" if rec["success"] else rec["failure_reason"]] += 1
        for r in rows.values():
            r["outcomes"] = dict(sorted(r["outcomes"].items()))
        best = best_factor({r["factor"]: r["successes"] for r in rows.values()})
        out["suites"][name] = {"factors": list(rows.values()), "best": best}
        print(f"{name}: best constant factor {best} ({rows[str(best)]['successes']}/{rows[str(best)]['episodes']}); "
              f"base (1.0) {rows['1.0']['successes']}/{rows['1.0']['episodes']} ({time.time() - t0:.0f} s)", flush=True)
    out["minutes"] = round((time.time() - t0) / 60, 1)
    res = HERE / "results"
    res.mkdir(parents=True, exist_ok=True)
    old = res / "constant_grid.json"
    if old.exists():  # a run of some suites keeps the other suites' earlier grids
        before = json.loads(old.read_text())
        kept = {k: v for k, v in before["suites"].items() if k not in out["suites"]}
        if kept and before.get("tuning_seeds") == out["tuning_seeds"]:
            out["suites"] = {**kept, **out["suites"]}
            out["command"] = f"{before['command']}; {out['command']}"
            out["minutes"] = round(before["minutes"] + out["minutes"], 1)
    (res / "constant_grid.json").write_text(json.dumps(out, indent=1))
    (res / "constant_grid.md").write_text(grid_markdown(out))
    write_doc(HERE / "README.md", grid_markdown(out), "GRID")
    plot_grid(out, res / "constant_grid.png")
    return 0


def grid_markdown(out: dict) -> str:
    lines = [f"Generated by `{out['command']}` ({out['minutes']} min); tuning seeds {out['tuning_seeds']}.", ""]
    for name, s in out["suites"].items():
        fams = list(s["factors"][0]["per_family"])
        n = s["factors"][0]["episodes"] // len(fams)
        lines += [f"**`{name}`** (best constant factor: **{s['best']}**; {n} episodes per family and factor)", "",
                  "| k | all | " + " | ".join(fams) + " | outcomes |", "|---|---|" + "---|" * len(fams) + "---|"]
        for r in s["factors"]:
            mark = "**" if r["factor"] == s["best"] else ""
            lines.append(f"| {mark}{r['factor']:g}{mark} | {mark}{r['successes']}/{r['episodes']}{mark} | "
                         + " | ".join(str(r["per_family"][f]) for f in fams) + " | "
                         + ", ".join(f"{k} {v}" for k, v in r["outcomes"].items()) + " |")
        per_fam = {f: max(s["factors"], key=lambda r: (r["per_family"][f], -abs(r["factor"] - 1.0))) for f in fams}
        lines += ["", f"A constant per family (the best k of each column: not a policy, the family is not observed, and "
                  f"picked in-sample, so an optimistic mark of what adapting the speed to the mechanism could gain): {sum(r['per_family'][f] for f, r in per_fam.items())}/"
                  f"{s['factors'][0]['episodes']} (" + ", ".join(f"{f} {r['factor']:g}" for f, r in per_fam.items()) + ").", ""]
    return "\n".join(lines)


def plot_grid(out: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(out["suites"]), figsize=(6 * len(out["suites"]), 4), squeeze=False)
    for ax, (name, s) in zip(axes[0], out["suites"].items()):
        ks = [r["factor"] for r in s["factors"]]
        fams = list(s["factors"][0]["per_family"])
        n = s["factors"][0]["episodes"] // len(fams)
        for f in fams:
            ax.plot(ks, [r["per_family"][f] / n for r in s["factors"]], alpha=0.5, label=f)
        ax.plot(ks, [r["successes"] / r["episodes"] for r in s["factors"]], "k-o", lw=2, label="all")
        ax.axvline(s["best"], color="k", ls=":")
        ax.set(title=f"{name}: classical c2 x constant speed factor (tuning seeds)", xlabel="speed factor k",
               ylabel="success rate", ylim=(0, 1.02))
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
