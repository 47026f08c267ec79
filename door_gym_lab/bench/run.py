"""Run a policy on a suite and write its score card: ``door-gym-bench`` / ``python -m scripts.bench``.

Usage::

    door-gym-bench --policy classical --suite standard                 # 50 episodes per id, 2 workers
    door-gym-bench --policy experiments/learnability/results/drawer_ppo/model.zip --suite standard --episodes 10
    door-gym-bench --policy random --suite strict --episodes 5 --backend ray
    door-gym-bench --list                                              # the suites and their ids

``--policy`` forms: :mod:`door_gym_lab.bench.policy_specs`; suites: :mod:`door_gym_lab.bench.suites`;
the score card's schema: :mod:`door_gym_lab.bench.scorecard`. Writes ``scorecard.json`` and
``scorecard.md`` under ``--out`` (default ``results/bench/<suite>/<policy label>``) and prints the table.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from door_gym_lab.bench.policy_specs import env_kwargs_json, resolve_policy
from door_gym_lab.bench.scorecard import build_scorecard, save_scorecard, scorecard_markdown
from door_gym_lab.bench.suites import SUITES, get_suite
from door_gym_lab.pool import run_tasks
from door_gym_lab.provenance import code_version
from door_gym_lab.specs import EpisodeTask, PolicySpec


def suite_tasks(suite, policy_spec, policy_kwargs: dict[str, Any], episodes: int | None) -> list[EpisodeTask]:
    """The evaluation tasks of a suite for one policy (``family`` labels the id by its stem; no
    per-iteration series: a score card needs none)."""
    return [EpisodeTask(policy_spec, t.env_id.split("/")[-1].rsplit("-", 1)[0], t.index, t.seed,
                        env_kwargs_json(t.env_kwargs, policy_kwargs), save_series=False, env_id=t.env_id)
            for t in suite.tasks(episodes)]


def run_bench(policy: "str | PolicySpec", suite: str, episodes: int | None = None, workers: int = 2,
              backend: str = "process", address: str | None = None, progress: bool = True) -> dict[str, Any]:
    """The score card of ``policy`` on ``suite`` (its first ``episodes`` per id). ``policy`` is a
    ``--policy`` SPEC, or a :class:`door_gym_lab.specs.PolicySpec` (e.g. a factory with keyword
    arguments, which no SPEC string carries; the card's ``policy.spec`` is the factory followed by the
    JSON of its keyword arguments)."""
    s = get_suite(suite)
    if isinstance(policy, PolicySpec):
        spec, policy_kwargs = policy, {}
        policy = spec.factory + spec.factory_kwargs if spec.kind == "factory" else spec.label
    else:
        spec, policy_kwargs = resolve_policy(policy)
    tasks = suite_tasks(s, spec, policy_kwargs, episodes)
    results = run_tasks(tasks, workers=workers, progress=progress, desc=f"{suite}: {spec.label}", backend=backend,
                        address=address)
    return build_scorecard([r for r, _ in results], s, policy, spec.label, policy_kwargs, code_version(),
                           time.strftime("%Y-%m-%d %H:%M"), backend, workers)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="door-gym-bench", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", help="classical[:PRESET][:CONTROLLER] | oracle | random | idle | PATH.zip | module:callable")
    p.add_argument("--suite", choices=sorted(SUITES), help="which suite")
    p.add_argument("--episodes", type=int, default=None, help="episodes per id (default: the suite's, 50)")
    p.add_argument("--workers", type=int, default=2, help="parallel episodes (default: 2)")
    p.add_argument("--backend", choices=("process", "ray"), default="process", help="process pool (default) or Ray")
    p.add_argument("--address", default=None, help="with --backend ray: an existing cluster (auto, HOST:6379)")
    p.add_argument("--out", default=None, help="output directory (default: results/bench/<suite>/<policy label>)")
    p.add_argument("--list", action="store_true", help="print the suites and their ids, then exit")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.list:
        for s in SUITES.values():
            print(f"{s.name} (v{s.version}, {s.episodes} episodes per id, overrides {s.env_kwargs}): {s.description}")
            print("  " + ", ".join(s.ids))
        return 0
    if not args.policy or not args.suite:
        build_parser().error("--policy and --suite are required (or --list)")
    card = run_bench(args.policy, args.suite, args.episodes, args.workers, args.backend, args.address,
                     progress=not args.no_progress)
    out = Path(args.out) if args.out else Path("results/bench") / args.suite / card["policy"]["label"]
    json_path, md_path = save_scorecard(card, out)
    print(scorecard_markdown(card))
    print(f"wrote {json_path} and {md_path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
