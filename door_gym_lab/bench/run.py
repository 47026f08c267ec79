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
from door_gym_lab.bench.scorecard import build_scorecard, load_scorecard, save_scorecard, scorecard_markdown
from door_gym_lab.bench.suites import SUITES, get_suite
from door_gym_lab.pool import run_tasks
from door_gym_lab.provenance import code_version
from door_gym_lab.specs import EpisodeTask, PolicySpec, _load_callable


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
    p.add_argument("--overwrite", action="store_true",
                   help="replace a score card under --out that another suite, policy, episode count or env version made")
    return p


def check_out(out: Path, suite: str, spec: str, episodes: int, overwrite: bool) -> None:
    """Before any episode: ``out`` is (or can be made) a writable directory, and a card already there
    came from the same suite, policy, episodes per id and env version (else ``--overwrite``). ``ValueError``
    saying what is wrong."""
    from door_gym.registration import VERSION

    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_probe"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise ValueError(f"--out {out} is not a writable directory: {err}") from None
    existing = out / "scorecard.json"
    if existing.exists() and not overwrite:
        try:
            card = load_scorecard(existing)
            mine = (card["suite"]["name"], card["policy"]["spec"], card["suite"]["episodes_per_id"], card.get("door_gym_version"))
        except (ValueError, KeyError, OSError) as err:
            raise ValueError(f"--out {out} holds a scorecard.json this code cannot read ({err}); use --overwrite "
                             "or another --out") from None
        if mine != (suite, spec, episodes, VERSION):
            raise ValueError(f"--out {out} holds the card of another run (suite {mine[0]!r}, policy {mine[1]!r}, "
                             f"{mine[2]} episodes per id, env {mine[3]}); use --overwrite to replace it or another --out")


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.list:
        for s in SUITES.values():
            print(f"{s.name} (v{s.version}, {s.episodes} episodes per id, overrides {s.env_kwargs}): {s.description}")
            print("  " + ", ".join(s.ids))
        return 0
    parser = build_parser()
    if not args.policy or not args.suite:
        parser.error("--policy and --suite are required (or --list)")
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    try:  # everything that can be checked before the first episode
        spec, _ = resolve_policy(args.policy)
        if spec.kind == "factory":
            try:
                _load_callable(spec.factory)
            except Exception as err:  # noqa: BLE001 - any import failure is the spec's problem
                raise ValueError(f"--policy {args.policy!r}: cannot load {spec.factory!r}: {type(err).__name__}: {err}") from None
        suite = get_suite(args.suite)
        n = len(suite.tasks(args.episodes)) // len(suite.ids)
        out = Path(args.out) if args.out else Path("results/bench") / args.suite / spec.label
        check_out(out, args.suite, args.policy, n, args.overwrite)
    except ValueError as err:
        parser.error(str(err))
    card = run_bench(args.policy, args.suite, args.episodes, args.workers, args.backend, args.address,
                     progress=not args.no_progress)
    json_path, md_path = save_scorecard(card, out)
    print(scorecard_markdown(card))
    print(f"wrote {json_path} and {md_path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
