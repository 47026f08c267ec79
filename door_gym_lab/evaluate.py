"""Evaluation runner: a policy on chosen controllers x mechanism families x seeds, with the thesis's
metrics (Maljkovic, ETH 2021, sec. 7.1: eqs. 7.1-7.7, Tables 7.1-7.5).

Usage (see ``docs/evaluation.md``)::

    python -m scripts.evaluate                      # all six families, c1-c4, 2 episodes each
    door-gym-eval --families drawer room_door --controllers c1 c3 oracle --episodes 10
    door-gym-eval --policy my_pkg.agents:make_agent --policy-kwargs '{"path": "model.zip"}'
    door-gym-eval --families drawer --controllers c2 --video videos   # + videos/c2_drawer.mp4

``--backend ray`` (needs the "distributed" extra, ``pip install -e ".[distributed]"``) runs the
episodes as Ray tasks instead of worker processes, on a local Ray (default) or a cluster
(``--address auto``, ``--address HOST:6379``, ``--address ray://HOST:10001``); the records are the
same (see ``door_gym_lab.ray_backend`` and docs/evaluation.md)::

    python -m scripts.evaluate --backend ray --workers 2
    python -m scripts.evaluate --backend ray --address auto --workers 64 --episodes 50

``--video DIR`` (needs the "video" extra, ``pip install -e ".[video]"``) records the first episode
of every (policy, family) cell as ``DIR/<label>_<family>.mp4``, rendered offscreen in the worker
that runs it (rendering only reads the simulation: the records are the same as without video).

Python API::

    from door_gym_lab.evaluate import EvalConfig, run_evaluation
    results = run_evaluation(EvalConfig(families=("drawer",), controllers=("c2",), episodes=3, out=None))
    results.records, results.series, results.aggregates, results.summary

Every episode's seed is derived from (base seed, family, episode index) only, so every controller
(and every hyper-parameter variant) sees the same initial configurations, as in the thesis; the
records do not depend on the number of workers nor on the backend (timing fields aside).

The parts by role (all their public names are importable from here too): ``door_gym_lab.names``
(families, controllers, metrics), ``door_gym_lab.specs`` (``PolicySpec``, ``EpisodeTask``, seeds,
variants), ``door_gym_lab.episode`` (the episode runner and its outcome vocabulary),
``door_gym_lab.episode_record`` (one task -> its record and series), ``door_gym_lab.video``,
``door_gym_lab.pool`` (``run_tasks``: worker processes or Ray), ``door_gym_lab.aggregate`` (tables
and markdown), ``door_gym_lab.results_io`` (files); this module: ``EvalConfig``,
``run_evaluation`` and the command line.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from door_gym_lab import ray_backend
from door_gym_lab.aggregate import (  # noqa: F401  (re-exported)
    _reasons,
    aggregate,
    aggregate_cell,
    family_table,
    fmt,
    label_title,
    markdown_table,
    overall_table,
    summary_markdown,
)
from door_gym_lab.episode import FAILURE_REASONS, RESET_ATTEMPTS, reset_seed  # noqa: F401  (re-exported)
from door_gym_lab.episode_record import _FACTORY_CACHE, _make_policy, run_episode  # noqa: F401  (re-exported)
from door_gym_lab.names import (  # noqa: F401  (re-exported)
    CONTROLLER_NAMES,
    CONTROLLERS,
    FAMILY_ORDER,
    FAMILY_SYMBOL,
    METRIC_FORMAT,
    METRICS,
    ONLINE_PHASES,
    PHASE_CODES,
    THESIS_FAMILIES,
    TIMING_FIELDS,
    TIMING_SERIES,
)
from door_gym_lab.pool import _run_task_safe, run_tasks  # noqa: F401  (re-exported)
from door_gym_lab.results_io import _jsonable, load_results, save_results, write_json  # noqa: F401
from door_gym_lab.specs import (  # noqa: F401  (re-exported)
    VARIANTS,
    EpisodeTask,
    PolicySpec,
    _load_callable,
    classical_spec,
    episode_seed,
    variant_env_id,
)
from door_gym_lab.video import (  # noqa: F401  (re-exported)
    VIDEO_INSTALL_HINT,
    parse_video_size,
    record_video,
    require_moviepy,
    video_name,
)

_record_video = record_video  # the former private name


# --------------------------------------------------------------------------------------------------
# Configuration and API
# --------------------------------------------------------------------------------------------------
@dataclass
class EvalConfig:
    """One evaluation: ``controllers`` (c1-c4, "oracle") and/or a ``policy`` factory, on
    ``families``, ``episodes`` per (policy, family) cell."""

    families: tuple[str, ...] = FAMILY_ORDER
    controllers: tuple[str, ...] = CONTROLLERS
    episodes: int | Mapping[str, int] = 2
    seed: int = 0
    workers: int = 2
    randomization: float = 1.0
    initial_estimation: bool | None = None
    preset: str = "default"
    """``ClassicalPolicyConfig`` preset of the classical controllers ("default", "tuned", ...)."""
    misalignment_deg: float | tuple[float, float] | None = None
    """Grasp misalignment [deg] (value or (lo, hi) range); None: the env's own random draw."""
    mixing: float | None = None
    cutoff_scale: float | None = None
    beta: float | None = None
    c1c2_ratio: float | None = None
    policy: str | None = None
    """"module:callable" factory of an extra policy (see docs/evaluation.md)."""
    policy_args: tuple[str, ...] = ()
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    policy_label: str | None = None
    wrapper: str | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    max_steps: int | None = None
    out: str | None = "results/eval"
    save_series: bool = True
    progress: bool = True
    plots: bool = False
    video: str | None = None
    """Folder for one mp4 per (policy, family) cell, of its first episode (``<label>_<family>.mp4``);
    None: no video. Needs moviepy (``pip install -e ".[video]"``)."""
    video_size: tuple[int, int] = (480, 360)
    """(width, height) of the video frames."""
    variant: str = ""
    """"" (standard ids), "Hard" (``door_gym/Hard<Stem>-v2``, see ``door_gym.hard``), "Wall" or "Hallway"
    (``door_gym/<Stem>Wall-v2``, ``<Stem>Hallway-v2``; see :func:`variant_env_id`)."""
    env_id: str | None = None
    """Any registered id instead of ``families`` x ``variant`` (e.g. ``door_gym/GentleAnyMechanism-v1``,
    ``door_gym/OODDrawer-v2``): ``episodes`` (an int) episodes of it, seeds ``episode_seed(seed, <its
    family or "any">, i)``; an id that draws its family per episode records the drawn one."""
    backend: str = "process"
    """"process" (``workers`` processes; 1 = in this process) or "ray" (Ray tasks, ``workers`` at a
    time; needs the "distributed" extra)."""
    address: str | None = None
    """backend "ray": None (a local Ray with ``workers`` CPUs, shut down at the end), "auto",
    "HOST:6379" or "ray://HOST:10001" (an existing cluster)."""
    ray_working_dir: str | None = None
    """backend "ray" with ``address``: the checkout to upload to the cluster (``runtime_env``
    working_dir) when its nodes do not have the project installed."""

    def policy_specs(self) -> list[PolicySpec]:
        over = dict(mixing=self.mixing, cutoff_scale=self.cutoff_scale, beta=self.beta, c1c2_ratio=self.c1c2_ratio)
        specs = []
        for c in self.controllers:
            if c == "oracle":
                specs.append(PolicySpec(kind="oracle", label="oracle", controller=None, wrapper=self.wrapper))
            else:
                specs.append(PolicySpec(kind="classical", label=c, controller=c, preset=self.preset,
                                        initial_estimation=self.initial_estimation, wrapper=self.wrapper, **over))
        if self.policy:
            specs.append(PolicySpec(kind="factory", label=self.policy_label or self.policy.rpartition(":")[2] or "policy",
                                    controller=None, factory=self.policy, wrapper=self.wrapper,
                                    factory_args=tuple(str(a) for a in self.policy_args),
                                    factory_kwargs=json.dumps(self.policy_kwargs, sort_keys=True)))
        labels = [s.label for s in specs]
        if len(set(labels)) != len(labels):
            raise ValueError(f"policy labels must be unique, got {labels}")
        return specs

    def tasks(self) -> list[EpisodeTask]:
        env_kwargs = json.dumps({"randomization": float(self.randomization), **self.env_kwargs}, sort_keys=True)
        mis = self.misalignment_deg
        if isinstance(mis, (tuple, list)):
            mis_rad: Any = (math.radians(mis[0]), math.radians(mis[1]))
        else:
            mis_rad = None if mis is None else math.radians(mis)
        video_dir = Path(self.video).resolve() if self.video else None  # absolute: workers may start elsewhere
        out = []
        if self.env_id is not None:
            return self._env_id_tasks(env_kwargs, mis_rad)
        for spec in self.policy_specs():
            for fam in self.families:
                n = self.episodes[fam] if isinstance(self.episodes, Mapping) else int(self.episodes)
                for ep in range(n):
                    video = str(video_dir / video_name(spec.label, fam)) if video_dir is not None and ep == 0 else None
                    out.append(EpisodeTask(spec, fam, ep, episode_seed(self.seed, fam, ep), env_kwargs,
                                           self.max_steps, mis_rad, self.save_series, video,
                                           tuple(int(v) for v in self.video_size), self.variant))
        return out


    def _env_id_tasks(self, env_kwargs: str, mis_rad: Any) -> list[EpisodeTask]:
        import gymnasium as gym

        import door_gym  # noqa: F401  (registers the ids)

        try:
            label = gym.spec(self.env_id).kwargs.get("family", "any")
        except gym.error.Error as err:
            raise ValueError(f"EvalConfig.env_id: {self.env_id!r} is not a registered id ({err})") from None
        if isinstance(self.episodes, Mapping):
            raise ValueError("EvalConfig.episodes must be an int with env_id")
        return [EpisodeTask(spec, label, ep, episode_seed(self.seed, label, ep), env_kwargs, self.max_steps, mis_rad,
                            self.save_series, None, tuple(int(v) for v in self.video_size), env_id=self.env_id)
                for spec in self.policy_specs() for ep in range(int(self.episodes))]


@dataclass
class EvalResults:
    records: list[dict[str, Any]]
    series: dict[str, dict[str, np.ndarray]]
    aggregates: dict[str, Any]
    summary: str
    wall_s: float
    out: Path | None = None
    videos: list[Path] = field(default_factory=list)
    """The mp4 files written (``config.video``)."""


def _onoff_preset(value: bool | None) -> str:
    return "the preset's" if value is None else ("on" if value else "off")


def _workers_text(config: EvalConfig) -> str:
    text = f"{config.workers} worker(s)"
    if config.backend == "ray":
        text += f" (Ray, {'local' if config.address is None else config.address})"
    return text


def run_evaluation(config: EvalConfig) -> EvalResults:
    """Run ``config``; write its files under ``config.out`` (unless None); return the results."""
    bad = [f for f in config.families if f not in FAMILY_ORDER]
    if bad:
        raise ValueError(f"unknown families {bad}; expected some of {FAMILY_ORDER}")
    if config.workers < 1:
        raise ValueError(f"workers must be >= 1, got {config.workers}")
    if config.backend not in ray_backend.BACKENDS:
        raise ValueError(f"EvalConfig.backend must be one of {ray_backend.BACKENDS}, got {config.backend!r}")
    if config.backend != "ray" and (config.address or config.ray_working_dir):
        raise ValueError("EvalConfig.address and ray_working_dir need backend='ray'")
    if config.ray_working_dir and not config.address:
        raise ValueError("EvalConfig.ray_working_dir needs an address (a local Ray uses this checkout)")
    if config.backend == "ray":
        ray_backend.require_ray()  # before any episode runs
    for fam in config.families:
        variant_env_id(fam, config.variant)  # ValueError before any episode runs
    if config.video:
        require_moviepy()  # before any episode runs
        parse_video_size(f"{config.video_size[0]}x{config.video_size[1]}")
    t0 = time.perf_counter()
    tasks = config.tasks()
    results = run_tasks(tasks, config.workers, config.progress, backend=config.backend, address=config.address,
                        working_dir=config.ray_working_dir)
    videos = [Path(t.video) for t in tasks if t.video]
    missing = [str(v) for v in videos if not v.exists()]
    if missing:  # e.g. a failed reset (no episode), or a rendering problem (warned in the worker)
        warnings.warn(f"{len(missing)} video(s) not written: {', '.join(missing)}", RuntimeWarning, stacklevel=2)
    videos = [v for v in videos if v.exists()]
    records = [r for r, _ in results]
    series = {r["run_id"]: s for r, s in results if s}
    labels = [s.label for s in config.policy_specs()]
    agg = aggregate(records, labels, config.families)
    wall = time.perf_counter() - t0
    mis = "env's random draw" if config.misalignment_deg is None else f"{config.misalignment_deg} deg"
    note = (f"{len(records)} episodes, {config.episodes} per cell, base seed {config.seed}, policy preset {config.preset}, randomization "
            f"{config.randomization}, initial estimation {_onoff_preset(config.initial_estimation)}, grasp "
            f"misalignment {mis}; {wall:.1f} s wall with {_workers_text(config)}.")
    summary = summary_markdown(agg, note=note)
    out = None
    if config.out:
        out = save_results(config.out, records, series, agg, summary, config)
        if config.plots and series:
            from door_gym_lab import plots

            plots.plot_results(records, series, Path(config.out) / "img")
    return EvalResults(records, series, agg, summary, wall, out, videos)


# --------------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------------
def parse_families(values: Sequence[str] | None) -> tuple[str, ...]:
    if not values:
        return FAMILY_ORDER
    out: list[str] = []
    for v in values:
        for name in v.split(","):
            name = name.strip()
            if not name:
                continue
            if name == "all":
                out += FAMILY_ORDER
            elif name == "thesis":
                out += THESIS_FAMILIES
            elif name in FAMILY_SYMBOL.values():
                out.append(FAMILY_ORDER[int(name[1:]) - 1])
            elif name in FAMILY_ORDER:
                out.append(name)
            else:
                raise argparse.ArgumentTypeError(f"unknown family {name!r}; choose from {FAMILY_ORDER}, m1-m6, all, thesis")
    return tuple(dict.fromkeys(out))


def _misalignment(text: str | None):
    if text is None:
        return None
    if ":" in text:
        lo, hi = (float(x) for x in text.split(":"))
        return (lo, hi)
    return float(text)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="door-gym-eval", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--families", nargs="+", default=None, help="families (names, m1-m6, 'all', 'thesis'); default all six")
    p.add_argument("--controllers", nargs="+", default=None, choices=[*CONTROLLERS, "oracle"],
                   help="controllers to run; default c1-c4 (none if --policy is given)")
    p.add_argument("--episodes", type=int, default=2, help="episodes per (controller, family)")
    p.add_argument("--seed", type=int, default=0, help="base seed (episode seeds derive from it, the family and the index)")
    p.add_argument("--workers", type=int, default=2,
                   help="worker processes (1 = in process); with --backend ray: Ray tasks at a time (and a local Ray's CPUs)")
    p.add_argument("--backend", choices=("process", "ray"), default="process",
                   help=f"run the episodes in worker processes or as Ray tasks (ray needs: {ray_backend.RAY_INSTALL_HINT})")
    p.add_argument("--address", default=None,
                   help="--backend ray: an existing cluster ('auto', HOST:6379 or ray://HOST:10001); default a local Ray")
    p.add_argument("--ray-working-dir", default=None, metavar="DIR",
                   help="--backend ray with --address: upload this checkout to the cluster (runtime_env working_dir)")
    p.add_argument("--randomization", type=float, default=1.0, help="mechanism randomization scale in [0, 1]")
    p.add_argument("--initial-estimation", choices=("on", "off", "preset"), default="preset",
                   help="Algorithm 1 probing: on, off (sec. 7.1: e0 = [0,0,-1]) or the preset's own choice "
                        "(default: real_robot on, every other preset off)")
    p.add_argument("--misalignment-deg", default=None, help="grasp misalignment [deg], a value or LO:HI; default the env's random draw")
    p.add_argument("--preset", default="default", help="ClassicalPolicyConfig preset: default (v2), thesis, tuned, real_robot")
    p.add_argument("--variant", default="", choices=VARIANTS,
                   help="task variant: standard ids, door_gym/Hard<Stem>-v3, <Stem>Wall-v3 or <Stem>Hallway-v3 (the current version)")
    p.add_argument("--env-id", default=None,
                   help="any registered id instead of --families/--variant (e.g. door_gym/GentleAnyMechanism-v1)")
    p.add_argument("--mixing", type=float, default=None, help="m of eq. 4.19 (policy default 0.5)")
    p.add_argument("--cutoff-scale", type=float, default=None, help="f_c / f0 (policy default 1)")
    p.add_argument("--beta", type=float, default=None, help="beta of eq. 5.15 (policy default 0.5)")
    p.add_argument("--c1c2-ratio", type=float, default=None, help="c1 / c2 of eq. 5.16/5.30 (policy default 1)")
    p.add_argument("--policy", default=None, help="extra policy: 'module:callable' returning an object with predict() (SB3-style) or act(obs, info)")
    p.add_argument("--policy-arg", action="append", default=[], help="positional argument for --policy (repeatable), e.g. a model path")
    p.add_argument("--policy-kwargs", default="{}", help="JSON keyword arguments for --policy")
    p.add_argument("--policy-label", default=None, help="column name of --policy in the tables")
    p.add_argument("--wrapper", default=None, help="'module:callable' applied to every env (env = wrapper(env))")
    p.add_argument("--env-kwargs", default="{}", help="JSON gym.make overrides (EnvConfig fields)")
    p.add_argument("--max-steps", type=int, default=None, help="max_episode_steps override")
    p.add_argument("--out", default="results/eval", help="output directory ('' = write nothing)")
    p.add_argument("--no-series", action="store_true", help="do not keep per-iteration series")
    p.add_argument("--plots", action="store_true", help="write PNG plots into OUT/img")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--all-tables", action="store_true", help="print every table of summary.md, not only Table 7.5's")
    p.add_argument("--video", default=None, metavar="DIR",
                   help=f"record the first episode of every (controller, family) as DIR/<controller>_<family>.mp4 "
                        f"(needs moviepy: {VIDEO_INSTALL_HINT})")
    p.add_argument("--video-size", type=parse_video_size, default=(480, 360), metavar="WxH",
                   help="video frame size (even numbers)")
    return p


def config_from_args(args: argparse.Namespace) -> EvalConfig:
    controllers = tuple(args.controllers) if args.controllers else (() if args.policy else CONTROLLERS)
    if not controllers and not args.policy:
        raise SystemExit("nothing to evaluate: give --controllers and/or --policy")
    return EvalConfig(
        families=parse_families(args.families), controllers=controllers, episodes=args.episodes, seed=args.seed,
        workers=args.workers, randomization=args.randomization, initial_estimation={"on": True, "off": False, "preset": None}[args.initial_estimation],
        preset=args.preset,
        variant=args.variant, env_id=args.env_id,
        misalignment_deg=_misalignment(args.misalignment_deg), mixing=args.mixing, cutoff_scale=args.cutoff_scale,
        beta=args.beta, c1c2_ratio=args.c1c2_ratio, policy=args.policy, policy_args=tuple(args.policy_arg),
        policy_kwargs=json.loads(args.policy_kwargs),
        policy_label=args.policy_label, wrapper=args.wrapper, env_kwargs=json.loads(args.env_kwargs),
        max_steps=args.max_steps, out=args.out or None, save_series=not args.no_series, progress=not args.no_progress,
        plots=args.plots, video=args.video or None, video_size=tuple(args.video_size),
        backend=args.backend, address=args.address or None, ray_working_dir=args.ray_working_dir or None,
    )


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    config = config_from_args(args)
    if config.video:
        try:
            require_moviepy()
        except ImportError as err:
            raise SystemExit(f"error: {err}") from None
    if config.backend == "ray":
        try:
            ray_backend.require_ray()
        except ImportError as err:
            raise SystemExit(f"error: {err}") from None
    elif config.address or config.ray_working_dir:
        raise SystemExit("error: --address and --ray-working-dir need --backend ray")
    res = run_evaluation(config)
    if args.all_tables:
        print(res.summary)
    else:
        labels = list(res.aggregates)
        print("## Average performance (Table 7.5 layout; successful runs, mean over families)\n")
        print(overall_table(res.aggregates, labels))
        print()
        for lab in labels:
            print(f"## {label_title(lab)} per family (Tables 7.1-7.4 layout)\n")
            print(family_table(res.aggregates[lab]))
            print()
    errors = [r for r in res.records if r.get("error")]
    for r in errors[:5]:
        print(f"error in {r['run_id']}: {str(r['error']).splitlines()[0]}", file=sys.stderr)
    where = f"; files in {res.out}" if res.out else ""
    print(f"{len(res.records)} episodes in {res.wall_s:.1f} s with {_workers_text(config)}{where}")
    if config.video:
        print(f"{len(res.videos)} video(s) in {Path(config.video).resolve()}")
    return 0


if __name__ == "__main__":
    # Re-enter through the package module so that pickled tasks refer to door_gym_lab.evaluate, not __main__.
    from door_gym_lab import evaluate as _self

    raise SystemExit(_self.main())
