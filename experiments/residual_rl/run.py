"""Residual RL vs the classical base policy alone vs the same algorithm from scratch, several
training seeds each.

Usage (``python -m experiments.residual_rl.run --help``)::

    # the current result (README, run 9): PPO speed residual, one decision per episode, on policy v2.4
    python -m experiments.residual_rl.run --config experiments/residual_rl/configs/run9_episode_speed.json
    # smoke test
    python -m experiments.residual_rl.run --set train.run.steps=2000 --set experiment.seeds=[0] \\
        --set experiment.test_episodes=4 --set train.run.eval_episodes=2 --set experiment.out=/tmp/rx \\
        --set experiment.doc=/tmp/rx/README.md --set experiment.json=/tmp/rx/h.json --set experiment.plot=/tmp/rx/c.png

The configuration is ``configs/base.json`` (the experiment's training settings, shared by both
agents, and its own settings), then every ``--config FILE`` in order, then every ``--set
FIELD=VALUE``; a file is ``{"train": <TrainConfig sections>, "experiment": <ExperimentConfig
fields>}``, a field ``train.<section>.<name>`` or ``experiment.<name>``.

What it does (all numbers in the report are computed here):

1. evaluates the base policy (``ClassicalPolicy.for_env(env, controller="c2")``: bound to the env's
   control period and force limit) on the ``test_episodes`` seeded test episodes (seeds
   ``test_seed`` ...) and on the periodic-evaluation episodes;
2. trains the residual agent and the agent from scratch for every seed of ``seeds``
   (``door_gym_lab.train_residual.train``, same env steps, network and update ratio), ``workers``
   runs at a time, with periodic seeded evaluations;
3. evaluates every final agent through ``door_gym_lab.train_residual.load_agent`` (raw env
   observations, as the evaluation runner does) on the same test episodes;
4. plots the learning curves (``plot``), writes the results block of ``doc`` (between
   ``<!-- BEGIN RESULTS -->`` and ``<!-- END RESULTS -->``; ``block`` for another block), the
   headline numbers to ``json`` and everything to ``OUT/results.json``.

With ``train.env.base_brake`` (speed mode) the residual's base policy is the classical pipeline
inside the hand-written ``door_gym_lab.train_residual.speed_rules.ForceBrake``; the braked base
alone is then evaluated on the same test episodes too, and the report says, by a paired sign test,
whether learning changed the rule's result. ``experiment.reuse`` tests finished runs of the same
configuration again instead of training them.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

import door_gym  # noqa: F401
from door_gym_lab.train_residual import TrainConfig, evaluate, load_agent, resolve_config, train
from door_gym_lab.train_residual.config import parse_value
from experiments.residual_rl.report import (Measured, code_version, fmt_rate, headline, markers, moving_success, plot,
                                            report_block, summarize, write_doc)
from policies.classical import ClassicalPolicy

HERE = Path(__file__).resolve().parent
#: The experiment's settings: its training fields (both agents) and its own.
BASE_CONFIG = HERE / "configs" / "base.json"
#: The residual-only training fields a from-scratch agent leaves at their defaults (or off).
RESIDUAL_ONLY = ("residual_mode", "speed_range", "include_prev_wrench", "base_brake", "base_speed", "decision_steps")


@dataclass(frozen=True)
class ExperimentConfig:
    """The experiment's own settings (the training ones are a :class:`TrainConfig`)."""

    seeds: tuple = (0, 1, 2)
    """Training seeds (one run per agent and seed)."""
    workers: int = 2
    """Training runs at a time (processes)."""
    test_episodes: int = 100
    test_seed: int = 10_000
    select: str = "best"
    """"best": test the best periodic-evaluation model (validation seeds, disjoint from the test
    seeds); "final": the final one."""
    scratch_steps: int | None = None
    """Env steps per from-scratch run (None: ``train.run.steps``; the report says when they differ)."""
    reuse: bool = False
    """Test, without training again, the runs under ``out`` that finished with the same configuration."""
    constant_speed: float | None = None
    """Also test the base policy times this constant speed factor (not learned;
    ``door_gym_lab.train_residual.speed_rules.ConstantSpeed``) as a column of the report."""
    out: str = "results/residual/experiment"
    doc: str = "experiments/residual_rl/README.md"
    block: str = "RESULTS"
    """Name of the generated block of ``doc`` (between <!-- BEGIN NAME --> and <!-- END NAME -->)."""
    json: str = "experiments/residual_rl/results/residual_rl.json"
    plot: str = "experiments/residual_rl/results/residual_learning_curves.png"
    progress: bool = True

    def __post_init__(self) -> None:
        seeds = tuple(int(s) for s in self.seeds)
        if not seeds:
            raise ValueError("ExperimentConfig.seeds: give at least one training seed, e.g. [0, 1, 2]")
        object.__setattr__(self, "seeds", seeds)
        if self.workers < 1:
            raise ValueError(f"ExperimentConfig.workers must be >= 1, got {self.workers}")
        if self.select not in ("best", "final"):
            raise ValueError(f"ExperimentConfig.select must be 'best' or 'final', got {self.select!r}")
        try:
            markers(self.block)
        except ValueError as exc:
            raise ValueError(f"ExperimentConfig.{exc}") from None


def _updates(d: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """A config file's dict -> (dotted training updates, experiment updates)."""
    unknown = sorted(set(d) - {"train", "experiment"})
    if unknown:
        raise ValueError(f"unknown experiment configuration key(s) {unknown}; known: ['train', 'experiment']")
    given = d.get("train", {})
    TrainConfig.from_dict(given)  # the sections' names and values, checked
    if not all(isinstance(v, dict) for v in given.values()):
        raise ValueError("the experiment's \"train\" must be sectioned: {\"env\": {...}, \"algorithm\": {...}, \"run\": {...}}")
    return {f"{s}.{k}": v for s, values in given.items() for k, v in values.items()}, dict(d.get("experiment", {}))


def _parse_set(text: str) -> tuple[str, str, Any]:
    """``train.algorithm.batch_size=64`` -> ("train", "algorithm.batch_size", 64); ``experiment.seeds=[0]``."""
    name, sep, value = text.partition("=")
    part, dot, field_name = name.strip().partition(".")
    if not sep or not dot or part not in ("train", "experiment"):
        raise ValueError(f"expected train.FIELD=VALUE or experiment.FIELD=VALUE, got {text!r}")
    if part == "train":
        return part, field_name, parse_value(field_name, value)
    try:
        return part, field_name, json.loads(value)
    except json.JSONDecodeError:
        return part, field_name, value.strip()


def configure(files=(), assignments=()) -> tuple[TrainConfig, ExperimentConfig]:
    """``configs/base.json``, then ``files``, then ``assignments``: (training config, experiment config)."""
    train_cfg, exp_values = TrainConfig(), {}
    for path in (BASE_CONFIG, *files):
        with open(path) as fh:
            dotted, exp = _updates(json.load(fh))
        train_cfg, exp_values = train_cfg.updated(dotted), {**exp_values, **exp}
    for text in assignments:
        part, name, value = _parse_set(text)
        if part == "train":
            train_cfg = train_cfg.updated({name: value})
        else:
            exp_values[name] = value
    names = {f.name for f in dataclasses.fields(ExperimentConfig)}
    unknown = sorted(set(exp_values) - names)
    if unknown:
        raise ValueError(f"unknown ExperimentConfig field(s) {unknown}; known: {sorted(names)}")
    exp_cfg = ExperimentConfig(**exp_values)
    if train_cfg.env.base_brake and train_cfg.env.residual_mode != "speed":
        raise ValueError("train.env.base_brake is a speed rule: use it with train.env.residual_mode speed")
    return train_cfg, exp_cfg


def agent_configs(cfg: TrainConfig, exp: ExperimentConfig, seed: int) -> dict[str, TrainConfig]:
    """The residual agent's and the from-scratch agent's training configurations of one seed: both
    ``cfg`` with the experiment's run settings; from scratch without the residual's fields."""
    run = {"run.seed": seed, "run.checkpoint_freq": max(cfg.run.steps // 4, 1000), "run.progress": False, "run.threads": 1}
    residual = cfg.updated({**run, "env.residual": True, "algorithm.zero_init": True})
    defaults = TrainConfig().env
    scratch = {**run, "env.residual": False, "env.residual_penalty": 0.0, "env.scale_ramp": 0,
               "algorithm.critic_warmup": 0, "algorithm.zero_init": False, "algorithm.zero_reg": 0.0,
               **{f"env.{k}": getattr(defaults, k) for k in RESIDUAL_ONLY}}
    if exp.scratch_steps is not None:
        scratch.update({"run.steps": exp.scratch_steps, "run.checkpoint_freq": max(exp.scratch_steps // 4, 1000)})
    return {"residual": residual, "scratch": cfg.updated(scratch)}


class _BasePolicyAgent:
    """The base policy as a raw-observation agent (reset + predict), bound to ``env``; inside a
    :class:`door_gym_lab.train_residual.speed_rules.ForceBrake` of ``brake`` (f_stop, width,
    lead[, k_min]) if given, or times a constant speed factor ``factor``
    (:class:`door_gym_lab.train_residual.speed_rules.ConstantSpeed`)."""

    def __init__(self, env, brake: tuple = (), factor: float | None = None) -> None:
        from door_gym_lab.train_residual.speed_rules import ConstantSpeed, ForceBrake

        self.policy = ClassicalPolicy.for_env(env, controller="c2")
        if brake:
            self.policy = ForceBrake(self.policy, *brake)
        if factor is not None:
            self.policy = ConstantSpeed(self.policy, factor)

    def reset(self) -> None:
        self.policy.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.policy.predict(obs, state, episode_start, deterministic)


def finished_run(out: Path, cfg: TrainConfig | dict[str, Any]) -> bool:
    """Whether ``out`` holds a finished training run (``train_time.json``, both models) of exactly
    ``cfg`` (the saved, resolved configuration equals this one's)."""
    try:
        with open(out / "config.json") as fh:
            saved = json.load(fh)
        if not ((out / "train_time.json").exists() and (out / "model.zip").exists() and (out / "best_model.zip").exists()):
            return False
        # both through TrainConfig, so that a field added later (with its behaviour-preserving default)
        # or a config.json in the flat layout of before the sections does not make an older run of the
        # same configuration unusable
        have = json.loads(json.dumps(resolve_config(saved).to_dict(), default=str))
        wanted = json.loads(json.dumps(resolve_config(cfg).to_dict(), default=str))
        return have == wanted
    except (OSError, ValueError, KeyError):
        return False


def _train_and_test(job: dict[str, Any]) -> dict[str, Any]:
    """One training run and its test evaluation (a process-pool job; ``job["cfg"]`` a config dict)."""
    import torch as th

    th.set_num_threads(1)
    out = Path(job["out"])
    cfg = TrainConfig.from_dict(job["cfg"])
    reused = job.get("reuse", False) and finished_run(out, cfg)
    if reused:  # trained before by the same configuration (deterministic): test it again
        with open(out / "train_time.json") as fh:
            train_s = float(json.load(fh)["wall_s"])
    else:
        t0 = time.perf_counter()
        train(cfg, out)
        train_s = time.perf_counter() - t0
    agent = load_agent(out / ("best_model.zip" if job["select"] == "best" else "model.zip"))
    env = gym.make(cfg.env.env_id, **cfg.env.env_kwargs)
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


def evaluate_baselines(cfg: TrainConfig, exp: ExperimentConfig) -> dict[str, Any]:
    """Step 1: the base policy on the test and periodic-evaluation seeds (and the braked base, the
    constant speed factor when asked for); the env's force limit and control period."""
    test_seeds = list(range(exp.test_seed, exp.test_seed + exp.test_episodes))
    eval_seeds = range(cfg.run.eval_seed, cfg.run.eval_seed + cfg.run.eval_episodes)
    raw_env = gym.make(cfg.env.env_id, **cfg.env.env_kwargs)
    brake = cfg.env.base_brake
    t0 = time.perf_counter()
    base = _BasePolicyAgent(raw_env)
    out = {"f_lim": float(raw_env.unwrapped.config.safety.max_force),
           "control_dt": float(raw_env.unwrapped.config.sim.control_dt),
           "base_test": summarize(evaluate(base, raw_env, test_seeds, raw=True)),
           "base_eval": summarize(evaluate(base, raw_env, eval_seeds, raw=True)),
           "prior_test": summarize(evaluate(_BasePolicyAgent(raw_env, brake), raw_env, test_seeds, raw=True)) if brake else None,
           "const_test": (None if exp.constant_speed is None else
                          summarize(evaluate(_BasePolicyAgent(raw_env, factor=exp.constant_speed), raw_env, test_seeds, raw=True)))}
    raw_env.close()
    print(f"base policy: test {fmt_rate(out['base_test'])}, eval {out['base_eval']['success_rate']:.2f} "
          f"({time.perf_counter() - t0:.0f} s)" + (f"; braked base policy: test {fmt_rate(out['prior_test'])}" if brake else ""),
          flush=True)
    return out


def make_jobs(cfg: TrainConfig, exp: ExperimentConfig) -> tuple[dict[str, str], list[dict[str, Any]]]:
    """Step 2's jobs, one per agent and seed: ({agent name: its folder prefix}, jobs)."""
    algo = cfg.algorithm.algo
    A = algo.upper()
    agents = {f"residual {A}": (f"residual_{algo}", "residual"), f"{A} from scratch": (f"scratch_{algo}", "scratch")}
    test_seeds = list(range(exp.test_seed, exp.test_seed + exp.test_episodes))
    jobs = []
    for name, (sub, kind) in agents.items():
        for sd in exp.seeds:
            jobs.append({"name": name, "seed": sd, "cfg": agent_configs(cfg, exp, sd)[kind].to_dict(),
                         "out": str(Path(exp.out) / f"{sub}_seed{sd}"), "test_seeds": test_seeds,
                         "select": exp.select, "reuse": exp.reuse})
    return {name: sub for name, (sub, _) in agents.items()}, jobs


def run_jobs(jobs: list[dict[str, Any]], names, exp: ExperimentConfig) -> dict[str, list[dict[str, Any]]]:
    """Steps 2-3: every job in a process pool (``exp.workers`` at a time); {agent name: summaries in seed order}."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    import multiprocessing as mp

    from tqdm.auto import tqdm

    seeds = list(exp.seeds)
    results: dict[str, list[dict[str, Any]]] = {name: [None] * len(seeds) for name in names}
    with ProcessPoolExecutor(max_workers=min(exp.workers, len(jobs)), mp_context=mp.get_context("spawn")) as ex:
        futs = {ex.submit(_train_and_test, j): j for j in jobs}
        bar = tqdm(total=len(jobs), desc="training runs", unit="run", file=sys.stderr, disable=not exp.progress)
        for f in as_completed(futs):
            j = futs[f]
            sm = f.result()
            results[j["name"]][seeds.index(j["seed"])] = sm
            bar.update()
            print(f"{j['name']} seed {j['seed']}: test {fmt_rate(sm)} (train {sm['train_wall_s'] / 60:.1f} min)",
                  flush=True)
        bar.close()
    return results


def _plot(m: Measured, cfg: TrainConfig, exp: ExperimentConfig) -> None:
    A, env_id, steps, d = cfg.algorithm.algo.upper(), cfg.env.env_id, cfg.run.steps, cfg.env.decision_steps
    curves = {name: [sm["curve"] for sm in runs] for name, runs in m.results.items()}
    plot(curves, m.base_eval["success_rate"], m.base_test["success_rate"], Path(exp.plot),
         f"{env_id}: residual {A} vs base policy vs {A} from scratch ({steps} env steps per run)" if d == 1
         else (f"{env_id}: residual {A} ({steps} decisions of {d} control steps) vs base policy "
               f"vs {A} from scratch"),
         xlabel="env steps" if d == 1 else "agent steps (residual: decisions; from scratch: env steps)")


def write_outputs(m: Measured, cfg: TrainConfig, exp: ExperimentConfig) -> None:
    """Step 4: the plot, the headline JSON, ``OUT/results.json`` and the doc's block."""
    _plot(m, cfg, exp)
    res = agent_configs(cfg, exp, m.seeds[0])["residual"].resolved()
    head = headline(m, exp, res)
    block = report_block(m, exp, res, head)  # adds the paired counts to head
    Path(exp.json).parent.mkdir(parents=True, exist_ok=True)
    with open(exp.json, "w") as fh:
        json.dump(head, fh, indent=1)
        fh.write("\n")
    with open(Path(exp.out) / "results.json", "w") as fh:
        json.dump({"headline": head, "base_policy": m.base_test, "base_policy_eval_seeds": m.base_eval,
                   "braked_base_policy": m.prior_test, "agents": m.results,
                   "config": {"train": cfg.to_dict(), "experiment": dataclasses.asdict(exp)}}, fh, indent=1, default=str)
    write_doc(Path(exp.doc), block, exp.block)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.residual_rl.run", description=__doc__.split("\n\n")[0],
                                epilog=__doc__.split("\n\n", 2)[2].split("\n\nWhat it does")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", action="append", default=[], metavar="FILE",
                   help="a JSON file {\"train\": {...}, \"experiment\": {...}} on top of configs/base.json (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="train.<section>.<name>=VALUE (python -m scripts.train_residual --help lists them) or "
                        "experiment.<name>=VALUE (JSON), after --config (repeatable)")
    return p


def main(argv=None) -> int:
    a = build_parser().parse_args(argv)
    cfg, exp = configure(a.config, a.set)
    t_start = time.perf_counter()
    version = code_version()
    Path(exp.out).mkdir(parents=True, exist_ok=True)
    base = evaluate_baselines(cfg, exp)
    names, jobs = make_jobs(cfg, exp)
    t_train = time.perf_counter()
    results = run_jobs(jobs, names, exp)
    m = Measured(results=results, seeds=list(exp.seeds), version=version,
                 train_wall_min=(time.perf_counter() - t_train) / 60, **base)
    m.total_min = (time.perf_counter() - t_start) / 60
    write_outputs(m, cfg, exp)
    print(f"wrote {exp.doc}, {exp.json}, {exp.plot}, {Path(exp.out) / 'results.json'} ({m.total_min:.1f} min)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
