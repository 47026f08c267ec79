"""A Ray Tune sweep of residual-RL training: seeds x a grid of ``TrainConfig`` fields, one Tune
trial per combination, each trained by :func:`door_gym_lab.train_residual.train` into its own folder.

Usage (needs the "rl" and "distributed" extras; ``python -m scripts.tune_residual --help``)::

    python -m scripts.tune_residual --seeds 0,1,2 --grid learning_rate=3e-4,1e-3 --grid scale=0.05,0.1 \\
        --timesteps 50000 --eval-freq 10000 --eval-episodes 10 --out results/tune_residual
    python -m scripts.tune_residual --address auto ...            # on a running Ray cluster

``--grid FIELD=V1,V2,...`` (repeatable) takes any :class:`TrainConfig` field, dotted
(``algorithm.learning_rate``) or bare (``learning_rate``), as ``train_residual --set`` does
(``--set FIELD=VALUE`` fixes one for every trial); values are parsed by the field's type, lists in brackets
(``net_arch=[64,64],[256,256]``). Every trial reports each periodic evaluation (``success_rate``,
``mean_reward``, ``timesteps``) through ``ray.tune.report``, and at the end its final evaluation with
its model as a Tune checkpoint.

Outputs under ``--out``: ``trials/<name>/`` (each trial's training folder: ``model.zip``,
``best_model.zip``, ``eval.csv``, ``tb/``, ... as ``train_residual`` writes it), ``tune/`` (Tune's
experiment folder and the checkpoints), ``results.md`` / ``results.csv`` / ``results.json`` (one row per
trial, and the mean over seeds of every grid point) and ``best/`` (the checkpoint of the trial with
the highest final success rate, then return: ``model.zip`` + ``config.json``, so
``python -m scripts.evaluate --policy door_gym_lab.train_residual:load_agent --policy-arg OUT/best``).

Each trial asks Tune for ``cpus_per_trial`` CPUs (default: ``threads`` torch threads, plus
``n_envs`` when the envs run in subprocesses), and torch uses ``threads`` threads (default 1), so
concurrent trials do not oversubscribe the machine; a local Ray gets the CPUs of
``max_concurrent`` trials.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import re
import shutil
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from door_gym_lab.ray_backend import RAY_INSTALL_HINT, ray_session, require_ray
from door_gym_lab.train_residual import TrainConfig, train
from door_gym_lab.train_residual.config import field_names, field_path, parse_assignment, parse_value  # noqa: F401

#: Files of a trial's folder that make its checkpoint (``load_agent`` needs model.zip + config.json).
CHECKPOINT_FILES: tuple[str, ...] = ("model.zip", "best_model.zip", "config.json", "eval.csv", "evaluations.npz",
                                     "train_time.json")


def _is_field(name: str) -> bool:
    try:
        field_path(name)
    except ValueError:
        return False
    return True


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "x".join(_fmt(v) for v in value)
    return str(value)


# --------------------------------------------------------------------------------------------------
# The sweep
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Trial:
    """One combination: its name (and folder), seed, grid values and full training configuration."""

    name: str
    seed: int
    params: tuple[tuple[str, Any], ...]
    config: TrainConfig


@dataclass(frozen=True)
class SweepConfig:
    """Seeds x ``grid`` (``((field, (values...)), ...)`` over :class:`TrainConfig` fields) on top of
    ``base``; unknown fields, an empty grid axis or a bad value raise ``ValueError``."""

    base: TrainConfig = field(default_factory=TrainConfig)
    seeds: tuple[int, ...] = (0,)
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    out: str = "results/tune_residual"
    address: str | None = None
    """None: a local Ray (the CPUs of ``max_concurrent`` trials); "auto", "HOST:6379" or
    "ray://HOST:10001": a running cluster."""
    working_dir: str | None = None
    """With ``address``: the checkout to upload to the cluster (Ray ``runtime_env`` working_dir)."""
    storage_path: str | None = None
    """Tune's experiment storage (default ``<out>/tune``); on a multi-node cluster a shared
    filesystem path or a cloud URI (``s3://...``), where the trials' checkpoints go."""
    max_concurrent: int = 2
    cpus_per_trial: float | None = None
    """None: ``base.threads`` (+ ``base.n_envs`` with subprocess envs)."""
    verbose: int = 1
    """Tune's console output (0 silent ... 3 most)."""

    def __post_init__(self) -> None:
        if not isinstance(self.base, TrainConfig):
            raise ValueError(f"SweepConfig.base must be a TrainConfig, got {type(self.base).__name__}")
        seeds = tuple(self.seeds)
        if not seeds or any(isinstance(s, bool) or not isinstance(s, (int, np.integer)) for s in seeds):
            raise ValueError(f"SweepConfig.seeds must be a non-empty sequence of ints, got {self.seeds!r}")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"SweepConfig.seeds has duplicates: {seeds}")
        object.__setattr__(self, "seeds", tuple(int(s) for s in seeds))
        grid = tuple((str(k), tuple(v)) for k, v in self.grid)
        names = [k for k, _ in grid]
        unknown = [k for k in names if not _is_field(k)]
        if unknown:
            raise ValueError(f"SweepConfig.grid: unknown TrainConfig field(s) {unknown}; known: {', '.join(field_names())}")
        if any(field_path(k) == ("run", "seed") for k in names):
            raise ValueError("SweepConfig.grid: give the seeds as SweepConfig.seeds (--seeds), not as a grid field")
        if len({field_path(k) for k in names}) != len(names):
            raise ValueError(f"SweepConfig.grid: a field appears twice: {names}")
        empty = [k for k, v in grid if not v]
        if empty:
            raise ValueError(f"SweepConfig.grid: no values for {empty}")
        object.__setattr__(self, "grid", grid)
        if isinstance(self.max_concurrent, bool) or not isinstance(self.max_concurrent, int) or self.max_concurrent < 1:
            raise ValueError(f"SweepConfig.max_concurrent must be an int >= 1, got {self.max_concurrent!r}")
        if self.cpus_per_trial is not None and not self.cpus_per_trial > 0:
            raise ValueError(f"SweepConfig.cpus_per_trial must be > 0, got {self.cpus_per_trial!r}")
        if self.working_dir is not None and self.address is None:
            raise ValueError("SweepConfig.working_dir needs an address (a local Ray uses this checkout)")
        self.trials()  # every combination is a valid TrainConfig (its own ValueError names the field)

    def trials(self) -> list[Trial]:
        """The trials, grid points in order (the first field varies slowest), seeds innermost."""
        names = [k for k, _ in self.grid]
        out = []
        for values in itertools.product(*(v for _, v in self.grid)):
            params = tuple(zip(names, values))
            for seed in self.seeds:
                cfg = self.base.updated({**dict(params), "run.seed": seed, "run.progress": False})
                name = "_".join([f"s{seed}"] + [f"{k}={_fmt(v)}" for k, v in params])
                out.append(Trial(re.sub(r"[^A-Za-z0-9._=+-]+", "-", name), seed, params, cfg))
        return out

    def trial_cpus(self) -> float:
        if self.cpus_per_trial is not None:
            return float(self.cpus_per_trial)
        r = self.base.run
        return float(r.threads + (r.n_envs if r.n_envs > 1 else 0))


@dataclass
class SweepResults:
    rows: list[dict[str, Any]]
    """One per trial (``trials()`` order): name, seed, grid values, status, final/best success rate, ..."""
    points: list[dict[str, Any]]
    """One per grid point: the mean (and std) over its seeds."""
    best: dict[str, Any] | None
    out: Path


def _trial_fn(config: dict[str, Any], specs: Mapping[str, Mapping[str, Any]]) -> None:
    """One Tune trial (runs in a Ray worker): train ``specs[config["trial"]]``, report every
    evaluation, then the final one with the model as a checkpoint."""
    from ray import tune

    spec = specs[config["trial"]]
    out = Path(spec["dir"])
    history: list[dict[str, float]] = []

    def on_eval(row: dict[str, float]) -> None:
        history.append(row)
        tune.report({**row, "final": 0})

    model = train(TrainConfig.from_dict(spec["train"]), out, on_eval=on_eval)
    last = history[-1]
    import torch

    final = {**last, "final": 1, "best_success_rate": max(h["success_rate"] for h in history),
             "timesteps": float(model.num_timesteps), "torch_threads": torch.get_num_threads()}
    with tempfile.TemporaryDirectory() as tmp:
        for name in CHECKPOINT_FILES:
            if (out / name).exists():
                shutil.copy2(out / name, Path(tmp) / name)
        tune.report(final, checkpoint=_checkpoint_class().from_directory(tmp))


def _checkpoint_class():
    """``ray.tune.Checkpoint`` (``ray.train.Checkpoint`` before it was re-exported there)."""
    from ray import tune

    if hasattr(tune, "Checkpoint"):
        return tune.Checkpoint
    from ray.train import Checkpoint

    return Checkpoint


def _trial_dirname(trial) -> str:
    return trial.config["trial"]


def run_sweep(sweep: SweepConfig, overwrite: bool = False) -> SweepResults:
    """Run the sweep on Ray Tune; write the tables and ``best/`` under ``sweep.out``. A folder that
    already holds a sweep's outputs is an error (``FileExistsError``), or, with ``overwrite``, is
    cleared first (its ``trials/``, ``tune/``, ``best/`` and tables)."""
    require_ray()
    from ray import tune

    out = Path(sweep.out).resolve()
    trials = sweep.trials()
    previous = [out / n for n in ("trials", "tune", "best", "results.md", "results.csv", "results.json") if (out / n).exists()]
    if previous and not overwrite:
        raise FileExistsError(f"{out} already holds a sweep ({', '.join(p.name for p in previous)}): "
                              "choose another --out or pass --overwrite")
    for p in previous:
        shutil.rmtree(p) if p.is_dir() else p.unlink()
    specs = [{"name": t.name, "dir": str(out / "trials" / t.name), "train": t.config.to_dict()} for t in trials]
    cpus = sweep.trial_cpus()
    local_cpus = max(1, math.ceil(cpus * min(sweep.max_concurrent, len(trials))))
    storage = sweep.storage_path or str(out / "tune")
    if "://" not in storage:
        storage = str(Path(storage).resolve())
    (out / "trials").mkdir(parents=True, exist_ok=True)
    with ray_session(sweep.address, num_cpus=local_cpus, working_dir=sweep.working_dir, match_threads=False):
        tuner = tune.Tuner(
            tune.with_resources(tune.with_parameters(_trial_fn, specs={s["name"]: s for s in specs}), {"cpu": cpus}),
            param_space={"trial": tune.grid_search([s["name"] for s in specs])},
            tune_config=tune.TuneConfig(max_concurrent_trials=sweep.max_concurrent, trial_dirname_creator=_trial_dirname,
                                        trial_name_creator=_trial_dirname),
            run_config=tune.RunConfig(name="sweep", storage_path=storage, verbose=sweep.verbose,
                                      failure_config=tune.FailureConfig(max_failures=0)),
        )
        grid = tuner.fit()
        by_name = {r.config["trial"]: r for r in grid}
        rows = [_row(t, by_name.get(t.name), specs[i]["dir"]) for i, t in enumerate(trials)]
        best = _best(rows)
        if best is not None:
            target = out / "best"
            if target.exists():
                shutil.rmtree(target)
            by_name[best["name"]].checkpoint.to_directory(str(target))
            (target / "trial.json").write_text(json.dumps(best, indent=1, default=str) + "\n")
    points = _points(rows, sweep)
    results = SweepResults(rows, points, best, out)
    write_tables(results, sweep)
    return results


def _row(trial: Trial, result, folder: str) -> dict[str, Any]:
    row: dict[str, Any] = {"name": trial.name, "seed": trial.seed, **dict(trial.params)}
    metrics = (result.metrics or {}) if result is not None else {}
    error = None if result is None else result.error
    ok = result is not None and error is None and metrics.get("final") == 1 and result.checkpoint is not None
    row.update(status="ok" if ok else "error",
               success_rate=metrics.get("success_rate") if ok else None,
               best_success_rate=metrics.get("best_success_rate") if ok else None,
               mean_reward=metrics.get("mean_reward") if ok else None,
               timesteps=int(metrics["timesteps"]) if ok else None,
               dir=folder,
               error=None if ok else (str(error).strip().splitlines()[-1] if error else "no final report"))
    return row


def _best(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any] | None:
    """The finished trial with the highest final success rate, then mean reward (first in order on ties)."""
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return None
    return dict(max(ok, key=lambda r: (r["success_rate"], r["mean_reward"], -rows.index(r))))


def _points(rows: Sequence[Mapping[str, Any]], sweep: SweepConfig) -> list[dict[str, Any]]:
    names = [k for k, _ in sweep.grid]
    points: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        points.setdefault(tuple(_fmt(r[k]) for k in names), []).append(r)
    out = []
    for group in points.values():
        ok = [r for r in group if r["status"] == "ok"]
        succ = [r["success_rate"] for r in ok]
        out.append({**{k: group[0][k] for k in names}, "seeds": len(group), "finished": len(ok),
                    "success_rate_mean": float(np.mean(succ)) if succ else None,
                    "success_rate_std": float(np.std(succ)) if succ else None,
                    "best_success_rate_mean": float(np.mean([r["best_success_rate"] for r in ok])) if ok else None,
                    "mean_reward_mean": float(np.mean([r["mean_reward"] for r in ok])) if ok else None})
    return out


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3f}" if math.isfinite(v) else "-"
    return _fmt(v)


def _table(rows: Sequence[Mapping[str, Any]], keys: Sequence[str], raw: Sequence[str] = ()) -> str:
    """Markdown table; the ``raw`` columns (grid values) are written as given, not rounded."""
    lines = ["| " + " | ".join(keys) + " |", "|" + "|".join("---" for _ in keys) + "|"]
    lines += ["| " + " | ".join(_fmt(r.get(k)) if k in raw else _cell(r.get(k)) for k in keys) + " |" for r in rows]
    return "\n".join(lines)


def write_tables(results: SweepResults, sweep: SweepConfig) -> None:
    """``results.md``, ``results.csv`` (one row per trial) and ``results.json`` under ``results.out``."""
    out = results.out
    names = [k for k, _ in sweep.grid]
    trial_keys = ["name", "seed", *names, "status", "success_rate", "best_success_rate", "mean_reward", "timesteps"]
    point_keys = [*names, "seeds", "finished", "success_rate_mean", "success_rate_std", "best_success_rate_mean",
                  "mean_reward_mean"]
    b = sweep.base
    md = ["# Residual-RL sweep (Ray Tune)", "",
          f"{len(results.rows)} trials: seeds {list(sweep.seeds)} x "
          + (" x ".join(f"{k} {[_fmt(x) for x in v]}" for k, v in sweep.grid) or "no grid")
          + f"; {b.algorithm.algo} on {b.env.env_id}, {b.run.steps} steps, {b.run.eval_episodes} evaluation episodes (seeds from "
          f"{b.run.eval_seed}) every {b.run.eval_freq} steps and at the end. success_rate: the final evaluation; "
          "best_success_rate: the best periodic one.", "",
          "## Trials", "", _table(results.rows, trial_keys, names), ""]
    if names:
        md += ["## Grid points (mean over seeds)", "", _table(results.points, point_keys, names), ""]
    if results.best is not None:
        md += [f"Best trial: `{results.best['name']}` (final success rate {_cell(results.best['success_rate'])}, "
               f"mean reward {_cell(results.best['mean_reward'])}); its checkpoint is in `best/`.", ""]
    errors = [r for r in results.rows if r["status"] != "ok"]
    for r in errors:
        md.append(f"- `{r['name']}` failed: {r['error']}")
    (out / "results.md").write_text("\n".join(md).rstrip() + "\n")
    with open(out / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=[*trial_keys, "dir", "error"])
        w.writeheader()
        for r in results.rows:
            w.writerow({k: ("" if r.get(k) is None else _fmt(r.get(k)) if k in names else r.get(k))
                        for k in [*trial_keys, "dir", "error"]})
    payload = {"trials": results.rows, "grid_points": results.points, "best": results.best,
               "sweep": {"seeds": list(sweep.seeds), "grid": {k: list(v) for k, v in sweep.grid},
                         "base": sweep.base.to_dict(), "address": sweep.address, "max_concurrent": sweep.max_concurrent,
                         "cpus_per_trial": sweep.trial_cpus()}}
    (out / "results.json").write_text(json.dumps(payload, indent=1, default=str) + "\n")


# --------------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------------
def _seeds(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(s) for s in text.split(",") if s.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated ints, got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    d = TrainConfig()
    p = argparse.ArgumentParser(prog="python -m scripts.tune_residual", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--seeds", type=_seeds, default=(0,), help="training seeds, e.g. 0,1,2 (one trial per seed and grid point)")
    p.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2",
                   help="a TrainConfig field and its values (repeatable; the grid is their product)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="a TrainConfig field for every trial (repeatable)")
    p.add_argument("--env", default=d.env.env_id, help="gymnasium id")
    p.add_argument("--env-kwargs", default="{}", help="JSON dict of gym.make overrides")
    p.add_argument("--algo", default=d.algorithm.algo, choices=("sac", "td3", "ppo"))
    p.add_argument("--timesteps", type=int, default=d.run.steps, help="env steps per trial (TrainConfig.run.steps)")
    p.add_argument("--eval-freq", type=int, default=d.run.eval_freq, help="env steps between evaluations (each is reported to Tune)")
    p.add_argument("--eval-episodes", type=int, default=d.run.eval_episodes)
    p.add_argument("--threads", type=int, default=d.run.threads, help="torch threads per trial")
    p.add_argument("--out", default="results/tune_residual")
    p.add_argument("--max-concurrent", type=int, default=2, help="trials at a time (a local Ray gets their CPUs)")
    p.add_argument("--cpus-per-trial", type=float, default=None, help="CPUs Tune reserves per trial (default: threads, + n_envs if > 1)")
    p.add_argument("--address", default=None, help="a running Ray cluster: auto, HOST:6379 or ray://HOST:10001; default a local Ray")
    p.add_argument("--ray-working-dir", default=None, metavar="DIR", help="with --address: upload this checkout to the cluster")
    p.add_argument("--storage-path", default=None, help="Tune's storage (default OUT/tune; shared or s3://... on a multi-node cluster)")
    p.add_argument("--tune-verbose", type=int, default=1, help="Tune's console output, 0-3")
    p.add_argument("--overwrite", action="store_true", help="clear OUT's previous sweep first")
    return p


def sweep_from_args(args: argparse.Namespace) -> SweepConfig:
    fixed: dict[str, Any] = dict(parse_assignment(a, many=False) for a in args.set)
    base = {"env.env_id": args.env, "env.env_kwargs": json.loads(args.env_kwargs), "algorithm.algo": args.algo,
            "run.steps": args.timesteps, "run.eval_freq": args.eval_freq, "run.eval_episodes": args.eval_episodes,
            "run.threads": args.threads}
    base.update({".".join(field_path(k)): v for k, v in fixed.items()})
    grid = tuple(parse_assignment(g, many=True) for g in args.grid)
    return SweepConfig(base=TrainConfig().updated(base), seeds=args.seeds, grid=grid, out=args.out, address=args.address,
                       working_dir=args.ray_working_dir, storage_path=args.storage_path,
                       max_concurrent=args.max_concurrent, cpus_per_trial=args.cpus_per_trial, verbose=args.tune_verbose)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        sweep = sweep_from_args(args)
        require_ray()
    except (ValueError, ImportError) as err:
        raise SystemExit(f"error: {err}") from None
    try:
        res = run_sweep(sweep, overwrite=args.overwrite)
    except FileExistsError as err:
        raise SystemExit(f"error: {err}") from None
    print((res.out / "results.md").read_text())
    failed = [r["name"] for r in res.rows if r["status"] != "ok"]
    if res.best is not None:
        print(f"best: {res.best['name']} -> {res.out / 'best'}")
    if failed:
        print(f"{len(failed)} trial(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


__all__ = ["SweepConfig", "SweepResults", "Trial", "run_sweep", "parse_value", "parse_assignment", "main",
           "RAY_INSTALL_HINT"]
