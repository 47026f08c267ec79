"""The `timed` suite's per-family time budgets (issue 24): the time at which the classical default
opens about half of the mechanisms, chosen on tuning seeds.

For each family the default preset, controller c2, runs ``--episodes`` episodes of the standard
id on the tuning seeds ``episode_seed(7, family, i)`` (base 7: the seeds the v2.1 force
regulation was tuned on; ``door_gym_lab.bench.suites.tuning_and_training_seeds`` reserves them,
so no suite uses them) with the registered time limit; the budget is the median time to open
(a failed episode counts as never opening), rounded up to a whole control period (0.05 s). Writes
``results/budgets_<version>.json`` (the env version of the standard ids; ``results/budgets.json`` is
v2's) and prints the table. ``door_gym_lab.bench.suites.TIMED_BUDGETS`` holds the values it produced.

Usage: ``python -m experiments.timed_budgets.run [--episodes 40]`` (about 3 min with 2 workers).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from door_gym_lab.evaluate import EvalConfig, run_evaluation

HERE = Path(__file__).resolve().parent


def budget(times: list[float], control_dt: float = 0.05) -> float:
    """The median of the times to open (inf for a failure), rounded up to a whole control period."""
    median = float(np.median(times))
    return round(math.ceil(median / control_dt - 1e-9) * control_dt, 6) if math.isfinite(median) else math.inf


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    res = run_evaluation(EvalConfig(controllers=("c2",), episodes=a.episodes, seed=a.seed, workers=a.workers,
                                    save_series=False, plots=False, progress=False, out=str(HERE / "results" / "runs")))
    rows = {}
    for fam in sorted({r["family"] for r in res.records}):
        recs = [r for r in res.records if r["family"] == fam]
        times = [r["steps"] * r["control_dt"] if r["success"] else math.inf for r in recs]
        b = budget(times)
        rows[fam] = {"episodes": len(recs), "successes": sum(r["success"] for r in recs),
                     "median_time_to_open_s": float(np.median(times)), "budget_s": b,
                     "opened_within_budget": sum(t <= b for t in times)}
        print(fam, rows[fam], flush=True)
    out = HERE / "results"
    out.mkdir(parents=True, exist_ok=True)
    cmd = f"python -m experiments.timed_budgets.run --episodes {a.episodes} --seed {a.seed}"
    from door_gym.registration import VERSION

    (out / f"budgets_{VERSION}.json").write_text(json.dumps({"command": cmd, "env_version": VERSION, "families": rows},
                                                           indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
