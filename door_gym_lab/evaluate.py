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
"""

from __future__ import annotations

import argparse

import dataclasses
import importlib
import json
import math
import multiprocessing as mp
import os
import re
import shutil
import sys
import time
import uuid
import warnings
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from door_gym_lab import metrics as M
from door_gym_lab import ray_backend
from door_gym.env import FAILURE_REASONS as ENV_FAILURE_REASONS
from door_gym.layout import OBS_SIZE, split_flat

# --------------------------------------------------------------------------------------------------
# Names and orders
# --------------------------------------------------------------------------------------------------
#: Family order of the thesis's tables (m1..m5, sec. 7.1) plus our sixth family.
FAMILY_ORDER: tuple[str, ...] = ("dishwasher", "drawer", "room_door", "sliding_door", "sliding_lid", "cabinet_door")
THESIS_FAMILIES: tuple[str, ...] = FAMILY_ORDER[:5]
FAMILY_SYMBOL = {fam: f"m{i + 1}" for i, fam in enumerate(FAMILY_ORDER)}
CONTROLLERS: tuple[str, ...] = ("c1", "c2", "c3", "c4")
CONTROLLER_NAMES = {"c1": "fixed base", "c2": "LCQP", "c3": "QCCO", "c4": "SOCP", "oracle": "privileged oracle"}
PHASE_CODES = {"probing": 0, "startup": 1, "regular": 2, "done": 3, "recovery": 4, "safe_stop": 5, "unlatch": 6}
"""Per-iteration ``phase`` series codes; -1 = unknown (policies without diagnostics)."""
ONLINE_PHASES = (1, 2, -1)
"""Iterations that enter the metrics: the online loop (startup + regular), or all of them for
policies that report no phase. Probing (Algorithm 1), v2 recovery probing, safe stops and "done"
iterations are excluded."""

#: Per-run metric keys (record fields) and their labels in the tables.
METRICS: tuple[tuple[str, str], ...] = (
    ("rmse_init", "RMSE_init"),
    ("dot_avr", "<n_true, n_est>^avr"),
    ("mu_avr", "mu^avr"),
    ("mu_end", "mu^end"),
    ("t_total", "T_total^avr [s]"),
    ("dt_avr", "Delta t^avr [s]"),
)
METRIC_FORMAT = {"rmse_init": "{:.4f}", "dot_avr": "{:.4f}", "mu_avr": "{:.4f}", "mu_end": "{:.4f}",
                 "t_total": "{:.4f}", "dt_avr": "{:.6f}", "success_rate": "{:.2f}", "mean_opening": "{:.3f}",
                 "expected_n_fail": "{:.4f}"}
#: Record fields that hold wall-clock measurements (differ between otherwise identical runs).
TIMING_FIELDS: tuple[str, ...] = ("t_total", "dt_avr", "wall_s", "reset_wall_s")
TIMING_SERIES: tuple[str, ...] = ("dt_plan", "dt_wall")
#: The env's failure reasons plus the evaluation's own (a policy-side QP failure, the step limit, a crash).
FAILURE_REASONS = ENV_FAILURE_REASONS + ("infeasible_qp", "not_opened", "policy_error")


def episode_seed(base_seed: int, family: str, episode: int) -> int:
    """The env seed of episode ``episode`` of ``family``: a function of (base seed, family, index)
    only, never of the controller or policy, so all of them start from the same configurations."""
    ss = np.random.SeedSequence([int(base_seed) & 0xFFFFFFFF, zlib.crc32(family.encode()), int(episode)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


#: Task variants: "" the standard ids, "Hard" ``door_gym/Hard<Stem>-v1``, "Wall" and "Hallway" the
#: ids with walls ``door_gym/<Stem>Wall-v1`` / ``<Stem>Hallway-v1`` (``door_gym.WALL_IDS``: room
#: door and sliding door in a wall, room door at the end of a hallway).
VARIANTS: tuple[str, ...] = ("", "Hard", "Wall", "Hallway")


def variant_env_id(family: str, variant: str = "") -> str:
    """The registered id of ``family`` in ``variant`` (``ValueError`` where there is none)."""
    from door_gym.registration import FAMILY_TO_ID, WALL_IDS

    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    base = FAMILY_TO_ID[family]
    if variant in ("", "Hard"):
        return base.replace("door_gym/", "door_gym/" + variant)
    env_id = base.replace(f"-{base.rpartition('-')[2]}", f"{variant}-{base.rpartition('-')[2]}")
    if env_id not in WALL_IDS:
        raise ValueError(f"{family} has no {variant!r} variant; the wall ids are {sorted(WALL_IDS)}")
    return env_id


def _load_callable(path: str) -> Callable:
    """``"package.module:attr"`` (or ``"package.module.attr"``) -> the object."""
    if ":" in path:
        mod, _, attr = path.partition(":")
    else:
        mod, _, attr = path.rpartition(".")
    if not mod or not attr:
        raise ValueError(f"expected 'module:callable', got {path!r}")
    obj: Any = importlib.import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


# --------------------------------------------------------------------------------------------------
# Specifications (picklable, hashable: they travel to the worker processes)
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PolicySpec:
    """What to run. ``kind``: "classical" (``ClassicalPolicy``), "oracle" (``OraclePolicy``, which
    reads ``info``) or "factory" (``factory`` = "module:callable" returning an object with
    ``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)`` like an
    SB3 model, or ``act(obs, info) -> action``; ``reset()``, ``diagnostics`` and ``wrap_env(env)``
    are used when present)."""

    kind: str = "classical"
    label: str = "c2"
    controller: str | None = "c2"
    initial_estimation: bool | None = None
    """Algorithm 1 (ch. 3) on/off; None: the preset's own choice (``real_robot``: on, the others: off)."""
    preset: str = "default"
    """Base ``ClassicalPolicyConfig``: "default" (``ClassicalPolicyConfig()``) or the name of one of
    its classmethod presets (e.g. "tuned", "real_robot"); the overrides below apply on top."""
    mixing: float | None = None
    """m of eq. 4.19 (``online.mixing``); None keeps the policy default."""
    cutoff_scale: float | None = None
    """f_c / f0 with f0 = 1 / (50 control_dt), or / the preset's ``cutoff_hz`` (``online.cutoff_scale``)."""
    beta: float | None = None
    """beta of eq. 5.15 (``splitter.beta``)."""
    c1c2_ratio: float | None = None
    """c1 / c2 of eq. 5.16/5.30: sets ``splitter.c1 = ratio * splitter.c2``."""
    n_total: int | None = None
    """N_total [iterations] (clears the preset's ``duration``); None keeps the preset's."""
    factory: str | None = None
    factory_args: tuple[str, ...] = ()
    """Positional arguments for ``factory`` (``--policy-arg``, e.g. a model path)."""
    factory_kwargs: str = "{}"
    """JSON object of keyword arguments for ``factory``."""
    wrapper: str | None = None
    """"module:callable" applied to the env (``env = wrapper(env)``) before the episode."""

    def __post_init__(self) -> None:
        if self.kind not in ("classical", "oracle", "factory"):
            raise ValueError(f"PolicySpec.kind must be 'classical', 'oracle' or 'factory', got {self.kind!r}")
        if self.kind == "classical" and self.controller not in CONTROLLERS:
            raise ValueError(f"PolicySpec.controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.kind == "factory" and not self.factory:
            raise ValueError("PolicySpec.kind='factory' needs factory='module:callable'")
        json.loads(self.factory_kwargs)

    def key(self) -> tuple:
        """Identity of the behaviour (everything but the label). A classical spec is identified by
        its resolved configuration, so an override equal to the default (for example the nominal
        m = 0.5 of a parameter sweep) is the same run as no override."""
        if self.kind == "classical":
            return ("classical", repr(self.classical_config()), self.wrapper)
        d = dataclasses.asdict(self)
        d.pop("label")
        return tuple(sorted(d.items()))

    def classical_config(self):
        """The ``ClassicalPolicyConfig`` of a classical spec (policy defaults + the overrides)."""
        from policies.config import ClassicalPolicyConfig

        if self.preset == "default":
            cfg = ClassicalPolicyConfig()
        else:
            make = getattr(ClassicalPolicyConfig, self.preset, None)
            if not callable(make):
                raise ValueError(f"unknown ClassicalPolicyConfig preset {self.preset!r}")
            cfg = make()
        rep = dataclasses.replace
        splitter = rep(cfg.splitter, controller=self.controller or cfg.splitter.controller)
        if self.beta is not None:
            splitter = rep(splitter, beta=float(self.beta))
        if self.c1c2_ratio is not None:
            splitter = rep(splitter, c1=float(self.c1c2_ratio) * splitter.c2)
        online = cfg.online
        if self.mixing is not None:
            online = rep(online, mixing=float(self.mixing))
        if self.cutoff_scale is not None:  # f_c / f0, or / the preset's cutoff_hz (OnlineEstimationConfig.cutoff_scale)
            online = rep(online, cutoff_scale=float(self.cutoff_scale))
        # None keeps the preset's own choice (it used to force False: --preset real_robot lost its ch. 8 probing)
        initial = cfg.initial if self.initial_estimation is None else rep(cfg.initial, enabled=bool(self.initial_estimation))
        cfg = rep(cfg, splitter=splitter, online=online, initial=initial)
        if self.n_total is not None:
            cfg = rep(cfg, n_total=int(self.n_total), duration=None)
        return cfg


def classical_spec(controller: str, label: str | None = None, **overrides: Any) -> PolicySpec:
    return PolicySpec(kind="classical", label=label or controller, controller=controller, **overrides)


@dataclass(frozen=True)
class EpisodeTask:
    """One episode: a policy on a family with a seed (and optional reset options)."""

    policy: PolicySpec
    family: str
    episode: int
    seed: int
    env_kwargs: str = "{}"
    """JSON object of ``gym.make`` overrides (``EnvConfig`` fields), e.g. {"randomization": 0.0}."""
    max_steps: int | None = None
    """``max_episode_steps`` override (None: the registration's)."""
    misalignment: float | tuple[float, float] | None = None
    """Grasp misalignment [rad] passed to ``reset(options=...)``; a (lo, hi) range is drawn from a
    generator seeded by the episode seed (same draw for every policy); None: the env's own draw."""
    save_series: bool = True
    video: str | None = None
    """Path of an mp4 to record this episode into (None: no rendering)."""
    video_size: tuple[int, int] = (480, 360)
    """(width, height) of the video frames."""
    variant: str = ""
    """Which registered id (:func:`variant_env_id`): "" (the standard ``door_gym/<Stem>-v1``), "Hard",
    "Wall" or "Hallway"."""

    @property
    def run_id(self) -> str:
        return f"{self.policy.label}/{self.family}/{self.episode:03d}"

    def key(self) -> tuple:
        key = (self.policy.key(), self.family, self.seed, self.env_kwargs, self.max_steps, self.misalignment, self.variant)
        return key if self.video is None else (*key, self.video, tuple(self.video_size))

    def misalignment_value(self, seed: int | None = None) -> float | None:
        if self.misalignment is None:
            return None
        if isinstance(self.misalignment, (tuple, list)):
            lo, hi = self.misalignment
            rng = np.random.default_rng(np.random.SeedSequence([self.seed if seed is None else seed, 0x6D6973]))
            return float(rng.uniform(lo, hi))
        return float(self.misalignment)


RESET_ATTEMPTS = 5
"""Placement attempts per episode: when ``reset`` finds no feasible placement for the episode seed,
the runner retries with seeds derived from it (the same for every policy, so all policies still
start from the same configuration); after that the run counts as "reset_failed" (not a run)."""


def reset_seed(seed: int, attempt: int) -> int:
    """The env seed of placement attempt ``attempt`` (0: the episode seed itself)."""
    if attempt == 0:
        return int(seed)
    return int(np.random.SeedSequence([int(seed), 0x726573, int(attempt)]).generate_state(1, dtype=np.uint32)[0])


# --------------------------------------------------------------------------------------------------
# Video
# --------------------------------------------------------------------------------------------------
VIDEO_INSTALL_HINT = 'pip install -e ".[video]"'


def require_moviepy() -> None:
    """Raise ImportError with the install hint unless moviepy (for gymnasium's RecordVideo) imports."""
    try:
        import moviepy  # noqa: F401
    except ImportError as err:
        raise ImportError(f"--video needs moviepy (the 'video' extra): {VIDEO_INSTALL_HINT}") from err


def video_name(label: str, family: str) -> str:
    """File name of the video of a (policy label, family) cell: ``<label>_<family>.mp4``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", f"{label}_{family}") + ".mp4"


def parse_video_size(text: str) -> tuple[int, int]:
    """``"WxH"`` -> (W, H); both even (H.264 in yuv420p, which every player reads, needs even sizes)."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not m:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, e.g. 480x360, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if w < 16 or h < 16 or w % 2 or h % 2:
        raise argparse.ArgumentTypeError(f"video width and height must be even and >= 16, got {w}x{h}")
    return w, h


def _record_video(env, path: str | Path):
    """``env`` (render_mode="rgb_array") wrapped in gymnasium's ``RecordVideo``, recording its first
    episode to ``path``. The clip is written into a fresh folder beside ``path`` and moved onto it
    when the episode's recording stops (at ``close()``). A rendering or encoding failure warns and
    drops the video; it never changes or ends the episode."""
    from gymnasium.wrappers import RecordVideo

    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    folder = target.parent / f".{target.stem}-{uuid.uuid4().hex[:8]}.tmp"  # absent: RecordVideo creates it

    class _OneVideo(RecordVideo):
        def _drop(self, err: BaseException) -> None:
            warnings.warn(f"video {target} not recorded: {type(err).__name__}: {err}", RuntimeWarning, stacklevel=3)
            self.recorded_frames = []
            self.recording = False

        def _capture_frame(self):
            try:
                super()._capture_frame()
            except Exception as err:  # noqa: BLE001 - a video problem is not an episode failure
                self._drop(err)

        def stop_recording(self):
            try:
                super().stop_recording()
                clips = sorted(folder.glob("*.mp4"))
                if clips:
                    os.replace(clips[0], target)
            except Exception as err:  # noqa: BLE001
                self._drop(err)

        def close(self):
            try:
                super().close()
            finally:
                shutil.rmtree(folder, ignore_errors=True)

    return _OneVideo(env, str(folder), episode_trigger=lambda ep: ep == 0, name_prefix="episode",
                     disable_logger=True)


# --------------------------------------------------------------------------------------------------
# One episode (runs in a worker process)
# --------------------------------------------------------------------------------------------------
_FACTORY_CACHE: dict[tuple, Any] = {}


def _make_policy(spec: PolicySpec):
    """-> (policy object, mode "predict"|"act", n_startup)."""
    from policies.config import ClassicalPolicyConfig

    default_startup = ClassicalPolicyConfig().n_startup
    if spec.kind == "classical":
        from policies.classical import ClassicalPolicy

        cfg = spec.classical_config()
        return ClassicalPolicy(config=cfg), "predict", cfg.n_startup
    if spec.kind == "oracle":
        from door_gym.oracle import OraclePolicy

        return OraclePolicy(), "act", default_startup
    key = spec.key()
    if key not in _FACTORY_CACHE:  # factories (e.g. SB3 model loading) are built once per process
        _FACTORY_CACHE[key] = _load_callable(spec.factory)(*spec.factory_args, **json.loads(spec.factory_kwargs))
    pol = _FACTORY_CACHE[key]
    mode = "predict" if hasattr(pol, "predict") else "act"
    if mode == "act" and not hasattr(pol, "act"):
        raise TypeError(f"{spec.factory} returned {type(pol).__name__}, which has neither predict() nor act()")
    return pol, mode, int(getattr(pol, "n_startup", default_startup))


def _ee_pos_odom(obs) -> np.ndarray:
    """EE (grasp frame) position in the odometry frame (the base frame at reset) from an observation."""
    if not isinstance(obs, Mapping):
        a = np.asarray(obs)
        if a.shape == (OBS_SIZE,):
            obs = split_flat(a)
        else:
            return np.full(3, np.nan)
    if "base_pose" not in obs or "ee_pos_base" not in obs:
        return np.full(3, np.nan)
    x, y, yaw = np.asarray(obs["base_pose"], dtype=float)
    c, s = math.cos(yaw), math.sin(yaw)
    p = np.asarray(obs["ee_pos_base"], dtype=float)
    return np.array([x + c * p[0] - s * p[1], y + s * p[0] + c * p[1], p[2]])


def _base_yaw(obs) -> float:
    try:
        if not isinstance(obs, Mapping):
            obs = split_flat(np.asarray(obs))
        return float(np.asarray(obs["base_pose"])[2])
    except Exception:  # noqa: BLE001 - unknown observation layout
        return 0.0


def _vec3(d: Mapping | None, key: str) -> np.ndarray:
    if d is None or d.get(key) is None:
        return np.full(3, np.nan)
    v = np.asarray(d[key], dtype=float).reshape(-1)
    return v[:3] if v.size >= 3 else np.full(3, np.nan)


def _prober_direction(policy) -> np.ndarray | None:
    """d_init of Algorithm 1 right after probing (``diagnostics["initial_direction_ee"]``), if the
    policy reports it; None otherwise (the caller falls back to the first online estimate)."""
    diag = getattr(policy, "diagnostics", None)
    value = diag.get("initial_direction_ee") if isinstance(diag, Mapping) else None
    return None if value is None else np.asarray(value, dtype=float).copy()


def run_episode(task: EpisodeTask) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Run one episode; returns (record, per-iteration series). Never raises for failures of the
    policy (reason "policy_error") or of the placement (reason "reset_failed", not a run)."""
    import gymnasium as gym

    import door_gym  # noqa: F401  (registers the ids)

    spec = task.policy
    record: dict[str, Any] = {
        "run_id": task.run_id, "label": spec.label, "kind": spec.kind, "controller": spec.controller if spec.kind == "classical" else None,
        "family": task.family, "episode": task.episode, "seed": task.seed,
    }
    kwargs = dict(json.loads(task.env_kwargs))
    if task.max_steps is not None:
        kwargs["max_episode_steps"] = int(task.max_steps)
    if task.video:
        kwargs.update(render_mode="rgb_array", width=int(task.video_size[0]), height=int(task.video_size[1]))
    policy, mode, n_startup = _make_policy(spec)

    def make_env():
        e = gym.make(variant_env_id(task.family, task.variant), **kwargs)
        if task.video:  # innermost: frames of every env step, whatever the policy's wrappers do
            e = _record_video(e, task.video)
        if spec.wrapper:
            return _load_callable(spec.wrapper)(e)
        return policy.wrap_env(e) if hasattr(policy, "wrap_env") else e

    env = make_env()
    control_dt = float(env.unwrapped.config.sim.control_dt)
    if spec.kind == "classical":  # the env's control period and force limit (ClassicalPolicy.for_env)
        from policies.classical import ClassicalPolicy

        policy = ClassicalPolicy.for_env(env, policy.config, controller=spec.controller)
        n_startup = policy.config.n_startup
    record.update(n_startup=int(n_startup), control_dt=control_dt)
    t0 = time.perf_counter()
    for attempt in range(RESET_ATTEMPTS):
        env_seed = reset_seed(task.seed, attempt)
        mis = task.misalignment_value(env_seed)
        try:
            obs, info = env.reset(seed=env_seed, options={"misalignment": mis} if mis is not None else None)
            break
        except RuntimeError as err:
            reset_error = str(err)
            env.close()
            env = make_env()  # a fresh env: gymnasium's checkers keep state across a failed reset
    else:
        env.close()
        record.update(success=False, failure_reason="reset_failed", error=reset_error, steps=0,
                      reset_attempts=RESET_ATTEMPTS)
        return record, {}
    record.update(env_seed=env_seed, reset_attempts=attempt + 1, reset_wall_s=time.perf_counter() - t0)
    record["misalignment_deg"] = float(np.degrees(info.get("misalignment", np.nan)))
    if hasattr(policy, "reset"):
        policy.reset()
    if hasattr(policy, "set_wall_map"):  # the robot's map of the walls (None without walls)
        policy.set_wall_map(info.get("wall_map"))
    walls = getattr(env.unwrapped, "walls", None) is not None
    wall_contact_steps, min_wall_clearance = 0, math.inf

    cols: dict[str, list] = {k: [] for k in ("true_dir", "est_dir", "manipulability", "dt_plan", "dt_wall", "v_arm",
                                             "v_base", "phase", "qp_fail", "split_fallback", "opening", "ee_pos", "yaw")}
    state, first = None, True
    n_qp_fail = n_split_fb = 0
    terminated = truncated = False
    error = None
    init_dot = None
    init_source = None
    prev_phase = None
    last_info = info
    t_episode = time.perf_counter()
    while True:
        cols["true_dir"].append(np.asarray(info.get("true_direction_ee", np.full(3, np.nan)), dtype=float))
        cols["manipulability"].append(float(info.get("manipulability", np.nan)))
        cols["opening"].append(float(info.get("opening_fraction", np.nan)))
        cols["ee_pos"].append(_ee_pos_odom(obs))
        cols["yaw"].append(_base_yaw(obs))
        try:
            t = time.perf_counter()
            if mode == "act":
                action = policy.act(obs, info)
            else:
                action, state = policy.predict(obs, state=state, episode_start=np.array([first]), deterministic=True)
            wall = time.perf_counter() - t
            action = np.asarray(action, dtype=np.float32).reshape(env.action_space.shape)
        except Exception as err:  # noqa: BLE001 - a crashing policy is a failed run, not a crashed study
            error = f"{type(err).__name__}: {err}"
            for k in cols:  # drop the partial row
                if len(cols[k]) > len(cols["dt_wall"]):
                    cols[k].pop()
            break
        first = False
        diag = getattr(policy, "diagnostics", None)
        obs, _, terminated, truncated, info = env.step(action)
        if walls:
            clearance, touch = env.unwrapped.base_wall_clearance()
            wall_contact_steps += touch
            min_wall_clearance = min(min_wall_clearance, clearance)
        if diag is None:
            diag = info.get("policy_diagnostics")  # convention for wrappers that run a policy inside
        last_info = info
        cols["dt_wall"].append(wall)
        timings = (diag or {}).get("timings") or {}
        cols["dt_plan"].append(float(timings.get("total", wall)))
        cols["est_dir"].append(_vec3(diag, "direction_ee"))
        cols["v_arm"].append(_vec3(diag, "v_arm_base"))
        cols["v_base"].append(_vec3(diag, "v_base_base"))
        phase = PHASE_CODES.get((diag or {}).get("phase"), -1)
        cols["phase"].append(phase)
        qp = (diag or {}).get("qp_status")
        qp_failed = qp is not None and qp != "done" and not str(qp).startswith("solved")
        n_qp_fail += qp_failed
        cols["qp_fail"].append(qp_failed)
        sp = (diag or {}).get("splitter_status")
        fb = sp is not None and str(sp).startswith("fallback")
        n_split_fb += fb
        cols["split_fallback"].append(fb)
        if prev_phase == 0 and phase != 0 and init_dot is None:
            d_init = _prober_direction(policy)
            init_source = "prober" if d_init is not None else "first_online_estimate"
            d_init = d_init if d_init is not None else cols["est_dir"][-1]
            init_dot = float(M.direction_dot(cols["true_dir"][-1][None], np.asarray(d_init)[None])[0])
        prev_phase = phase
        if terminated or truncated:
            break
    episode_wall = time.perf_counter() - t_episode
    final_pos = _ee_pos_odom(obs)
    env.close()

    n = len(cols["dt_wall"])
    series: dict[str, np.ndarray] = {
        "true_dir": np.asarray(cols["true_dir"][:n], dtype=float).reshape(n, 3),
        "est_dir": np.asarray(cols["est_dir"], dtype=float).reshape(n, 3),
        "manipulability": np.asarray(cols["manipulability"][:n], dtype=float),
        "dt_plan": np.asarray(cols["dt_plan"], dtype=float),
        "dt_wall": np.asarray(cols["dt_wall"], dtype=float),
        "phase": np.asarray(cols["phase"], dtype=np.int8),
        "qp_fail": np.asarray(cols["qp_fail"], dtype=bool),
        "opening": np.asarray(cols["opening"][:n], dtype=float),
    }
    series["dot"] = M.direction_dot(series["true_dir"], series["est_dir"])
    # Velocities in the odometry frame (the base frame at reset): planned arm and base shares
    # (diagnostics, base frame, rotated by the base yaw) and the measured EE velocity
    # (finite difference of the EE position from odometry + forward kinematics).
    yaw = np.asarray(cols["yaw"][:n], dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)

    def to_odom(v):
        v = np.asarray(v, dtype=float).reshape(n, 3)
        return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]])

    series["v_arm"] = to_odom(cols["v_arm"])
    series["v_base"] = to_odom(cols["v_base"])
    pos = np.vstack([np.asarray(cols["ee_pos"][:n], dtype=float).reshape(n, 3), final_pos[None]])
    ee_vel = np.diff(pos, axis=0) / control_dt
    if last_info.get("failure_reason") == "physics_unstable" and n:
        ee_vel[-1] = np.nan
    series["ee_vel"] = ee_vel
    series["ee_pos"] = pos[:n]

    success = bool(last_info.get("is_success", False)) and error is None
    env_reason = last_info.get("failure_reason")
    if success:
        reason = None
    elif error is not None:
        reason = "policy_error"
    elif n_qp_fail > 0:
        reason = "infeasible_qp"
    elif env_reason:
        reason = str(env_reason)
    else:
        reason = "not_opened"
    online = np.isin(series["phase"], ONLINE_PHASES)
    dots, manip, dt = series["dot"][online], series["manipulability"][online], series["dt_plan"][online]
    opening = [o for o in cols["opening"] if np.isfinite(o)]
    final_opening = float(last_info.get("opening_fraction", opening[-1] if opening else np.nan))
    record.update(
        success=success, failure_reason=reason, env_failure_reason=env_reason, error=error,
        terminated=bool(terminated), truncated=bool(truncated), steps=n, online_steps=int(online.sum()),
        probing_steps=int(np.sum(series["phase"] == 0)),
        opening=final_opening, max_opening=float(max(opening + [final_opening])) if opening else final_opening,
        n_qp_fail=int(n_qp_fail), qp_fail_at_end=bool(n and series["qp_fail"][-1]), n_splitter_fallback=int(n_split_fb),
        init_est_dot=init_dot, init_est_angle_deg=None if init_dot is None else float(M.angle_deg(init_dot)),
        init_est_source=init_source,
        rmse_init=M.run_rmse_init(dots, n_startup) if dots.size else float("nan"),
        dot_avr=M.run_mean(dots), mu_avr=M.run_mean(manip), mu_end=M.run_end_mean(manip, M.N_LAST) if manip.size else float("nan"),
        t_total=M.run_sum(dt), dt_avr=M.run_mean(dt), wall_s=episode_wall,
        peak_force=float(last_info.get("peak_force", np.nan)),
        peak_lateral_force=float(last_info.get("peak_lateral_force", np.nan)),
        peak_handle_speed=float(last_info.get("peak_handle_speed", np.nan)),
    )
    if walls:  # control steps with a base-wall contact (MuJoCo's contacts) and the closest approach [m]
        record.update(base_wall_contact_steps=int(wall_contact_steps), min_base_wall_clearance=float(min_wall_clearance))
    return record, (series if task.save_series else {})


def _run_task_safe(task: EpisodeTask):
    try:
        return run_episode(task)
    except Exception as err:  # noqa: BLE001 - report, keep the study going
        import traceback

        rec = {"run_id": task.run_id, "label": task.policy.label, "kind": task.policy.kind, "family": task.family,
               "episode": task.episode, "seed": task.seed, "success": False, "failure_reason": "policy_error",
               "error": f"{type(err).__name__}: {err}\n{traceback.format_exc(limit=5)}", "steps": 0}
        return rec, {}


def run_tasks(tasks: Sequence[EpisodeTask], workers: int = 2, progress: bool = True,
              desc: str = "episodes", backend: str = "process", address: str | None = None,
              working_dir: str | None = None) -> list[tuple[dict[str, Any], dict[str, np.ndarray]]]:
    """Run episodes (identical tasks only once); results come back in task order.

    ``backend="process"``: in ``workers`` processes (forkserver, or spawn where forkserver is
    unavailable; 1 = in this process). ``backend="ray"``: as Ray tasks, ``workers`` at a time, on a
    local Ray with ``workers`` CPUs (``address=None``) or on the cluster at ``address``
    (``working_dir``: the checkout to upload to it); see :mod:`door_gym_lab.ray_backend`."""
    from tqdm.auto import tqdm

    ray_backend.check_backend(backend)
    if backend == "ray":
        ray_backend.require_ray()  # before the progress bar

    unique: dict[tuple, int] = {}
    order: list[int] = []
    todo: list[EpisodeTask] = []
    for t in tasks:
        k = t.key()
        if k not in unique:
            unique[k] = len(todo)
            todo.append(t)
        order.append(unique[k])
    results: list[Any] = [None] * len(todo)
    worker_fn = importlib.import_module("door_gym_lab.evaluate")._run_task_safe
    with ExitStack() as stack:
        session = None
        if backend == "ray":  # started (or connected) before the progress bar, which then times episodes only
            session = stack.enter_context(ray_backend.ray_session(address, num_cpus=workers, working_dir=working_dir))
            ray_backend.check_workers(session)
        bar = stack.enter_context(tqdm(total=len(todo), desc=desc, unit="ep", file=sys.stderr, disable=not progress,
                                       dynamic_ncols=True))
        if session is not None:
            def done(i: int, result) -> None:
                results[i] = result
                bar.update()

            # Same function as the process pool's; at most ``workers`` tasks in flight (1 CPU each).
            ray_backend.map_unordered(session, worker_fn, todo, max_in_flight=workers, on_result=done)
        elif workers <= 1 or len(todo) <= 1:
            for i, t in enumerate(todo):
                results[i] = _run_task_safe(t)
                bar.update()
        else:
            method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
            # The workers inherit this process's environment (BLAS thread settings included), so that
            # their floating-point results equal an in-process run's bit for bit.
            with ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=mp.get_context(method)) as ex:
                futures = {ex.submit(worker_fn, t): i for i, t in enumerate(todo)}
                for f in as_completed(futures):
                    results[futures[f]] = f.result()
                    bar.update()
    out = []
    for t, i in zip(tasks, order):
        rec, ser = results[i]
        if todo[i] is not t:  # a duplicate: same run under another label / index
            rec = {**rec, "run_id": t.run_id, "label": t.policy.label, "episode": t.episode}
        out.append((rec, ser))
    return out


# --------------------------------------------------------------------------------------------------
# Aggregation and tables
# --------------------------------------------------------------------------------------------------
def aggregate_cell(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Metrics of one (policy, family) cell: over the successful runs (as the thesis, sec. 7.1.1)
    and over all runs; runs whose reset failed (infeasible placement) are not runs."""
    runs = [r for r in records if r.get("failure_reason") != "reset_failed"]
    succ = [r for r in runs if r.get("success")]
    walls = {}
    if any("base_wall_contact_steps" in r for r in runs):  # ids with walls only
        walls = {
            "base_wall_contact_runs": sum(1 for r in runs if r.get("base_wall_contact_steps", 0) > 0),
            "base_wall_contact_success_runs": sum(1 for r in succ if r.get("base_wall_contact_steps", 0) > 0),
            "min_base_wall_clearance": min((r["min_base_wall_clearance"] for r in runs if "min_base_wall_clearance" in r),
                                           default=float("nan")),
        }
    return {**walls,
        "n_runs": len(runs),
        "n_success": len(succ),
        "n_fail": M.n_fail(r.get("success", False) for r in runs),
        "n_reset_failed": len(records) - len(runs),
        "fail_reasons": M.failure_counts(r.get("failure_reason") for r in runs),
        "success_rate": M.success_rate(r.get("success", False) for r in runs),
        "mean_opening": M.mean_opening(r.get("opening", np.nan) for r in runs),
        "mean_steps": M.mean_over_runs(r.get("steps", np.nan) for r in runs),
        "n_qp_fail_runs": sum(1 for r in runs if r.get("n_qp_fail", 0) > 0),
        "successful": {k: M.mean_over_runs(r.get(k, np.nan) for r in succ) for k, _ in METRICS},
        "all": {k: M.mean_over_runs(r.get(k, np.nan) for r in runs) for k, _ in METRICS},
    }


def aggregate(records: Sequence[Mapping[str, Any]], labels: Sequence[str] | None = None,
              families: Sequence[str] | None = None) -> dict[str, Any]:
    """{label: {"families": {family: cell}, "overall": ...}}. "overall" (Table 7.5) averages each
    metric over the families (the thesis's plain mean over mechanisms; families without a value
    are skipped) and gives the expected number of failed runs of eq. 7.7."""
    labels = list(labels) if labels is not None else list(dict.fromkeys(r["label"] for r in records))
    fams_present = {r["family"] for r in records}
    families = [f for f in (families or FAMILY_ORDER) if f in fams_present]
    out: dict[str, Any] = {}
    for lab in labels:
        cells = {}
        for fam in families:
            recs = [r for r in records if r["label"] == lab and r["family"] == fam]
            if recs:
                cells[fam] = aggregate_cell(recs)
        runs = [r for r in records if r["label"] == lab and r.get("failure_reason") != "reset_failed"]
        overall = {
            "families": list(cells),
            "n_runs": len(runs),
            "n_success": sum(1 for r in runs if r.get("success")),
            "n_fail": M.n_fail(r.get("success", False) for r in runs),
            "fail_reasons": M.failure_counts(r.get("failure_reason") for r in runs),
            "expected_n_fail": M.expected_n_fail({f: c["n_fail"] for f, c in cells.items()},
                                                 {f: c["n_runs"] for f, c in cells.items()}),
            "success_rate": M.success_rate(r.get("success", False) for r in runs),
            "mean_opening": M.mean_opening(r.get("opening", np.nan) for r in runs),
            "successful": {k: M.mean_over_runs(c["successful"][k] for c in cells.values()) for k, _ in METRICS},
            "all": {k: M.mean_over_runs(c["all"][k] for c in cells.values()) for k, _ in METRICS},
        }
        out[lab] = {"families": cells, "overall": overall}
    return out


def fmt(value: Any, key: str | None = None) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    return METRIC_FORMAT.get(key or "", "{:.4g}").format(float(value))


def _reasons(d: Mapping[str, int]) -> str:
    return ", ".join(f"{v} {k}" for k, v in d.items()) if d else "-"


def label_title(label: str) -> str:
    return f"{label} ({CONTROLLER_NAMES[label]})" if label in CONTROLLER_NAMES else label


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def family_table(agg_label: Mapping[str, Any], which: str = "successful") -> str:
    """Table 7.1-7.4 layout: metrics as rows, families (m1..m6) as columns, for one policy."""
    cells = agg_label["families"]
    fams = list(cells)
    header = ["Metric"] + [f"{FAMILY_SYMBOL.get(f, '?')} {f}" for f in fams]
    rows = [[name] + [fmt(cells[f][which][k], k) for f in fams] for k, name in METRICS]
    rows.append(["N_fail"] + [str(cells[f]["n_fail"]) for f in fams])
    rows.append(["N_runs"] + [str(cells[f]["n_runs"]) for f in fams])
    rows.append(["failures"] + [_reasons(cells[f]["fail_reasons"]) for f in fams])
    rows.append(["success rate"] + [fmt(cells[f]["success_rate"], "success_rate") for f in fams])
    rows.append(["mean opening"] + [fmt(cells[f]["mean_opening"], "mean_opening") for f in fams])
    if any("base_wall_contact_runs" in cells[f] for f in fams):  # ids with walls
        rows.append(["runs with base-wall contact (of them successful)"]
                    + [f"{cells[f].get('base_wall_contact_runs', '-')} ({cells[f].get('base_wall_contact_success_runs', '-')})"
                       for f in fams])
        rows.append(["min base-wall clearance [m]"] + [fmt(cells[f].get("min_base_wall_clearance")) for f in fams])
    return markdown_table(header, rows)


def overall_table(agg: Mapping[str, Any], labels: Sequence[str] | None = None, which: str = "successful") -> str:
    """Table 7.5 layout: metrics (averaged over the families) as rows, policies as columns."""
    labels = list(labels or agg)
    header = ["Metric"] + labels
    rows = [[name] + [fmt(agg[lab]["overall"][which][k], k) for lab in labels] for k, name in METRICS]
    rows.append(["hat N_fail (7.7)"] + [fmt(agg[lab]["overall"]["expected_n_fail"], "expected_n_fail") for lab in labels])
    rows.append(["N_fail / N_runs"] + [f"{agg[lab]['overall']['n_fail']} / {agg[lab]['overall']['n_runs']}" for lab in labels])
    rows.append(["success rate"] + [fmt(agg[lab]["overall"]["success_rate"], "success_rate") for lab in labels])
    rows.append(["mean opening"] + [fmt(agg[lab]["overall"]["mean_opening"], "mean_opening") for lab in labels])
    return markdown_table(header, rows)


def summary_markdown(agg: Mapping[str, Any], title: str = "Evaluation summary", note: str = "") -> str:
    parts = [f"# {title}", ""]
    if note:
        parts += [note, ""]
    parts += ["Metrics of eqs. 7.1-7.6 averaged over the **successful** runs (as the thesis does); N_fail counts "
              "failed runs; hat N_fail is eq. 7.7 with our run counts as weights. Families: "
              + ", ".join(f"{FAMILY_SYMBOL[f]} = {f}" for f in FAMILY_ORDER) + ".", ""]
    labels = list(agg)
    parts += ["## All policies (Table 7.5 layout, mean over families)", "", overall_table(agg, labels), ""]
    for lab in labels:
        parts += [f"## {label_title(lab)} (Tables 7.1-7.4 layout)", "", family_table(agg[lab]), ""]
    parts += ["## Over all runs (successful and failed)", "", overall_table(agg, labels, which="all"), ""]
    for lab in labels:
        parts += [f"### {label_title(lab)}, all runs", "", family_table(agg[lab], which="all"), ""]
    return "\n".join(parts)


# Saving and loading: door_gym_lab.results_io (shared with the plots, which must not import this module)
from door_gym_lab.results_io import _jsonable, load_results, save_results, write_json  # noqa: E402,F401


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
    """"" (standard ids) or "Hard" (``door_gym/Hard<Stem>-v1``, see ``door_gym.hard``)."""
    backend: str = "process"
    """"process" (``workers`` processes; 1 = in this process) or "ray" (Ray tasks, ``workers`` at a
    time; needs the "distributed" extra)."""
    address: str | None = None
    """backend "ray": None (a local Ray with ``workers`` CPUs, shut down at the end), "auto",
    "HOST:6379" or "ray://HOST:10001" (an existing cluster)."""
    ray_working_dir: str | None = None
    """backend "ray" with ``address``: the checkout to upload to the cluster (``runtime_env``
    working_dir) when its nodes do not have the project installed."""
    """"" (standard ids), "Hard" (``door_gym/Hard<Stem>-v1``, see ``door_gym.hard``), "Wall" or "Hallway"
    (``door_gym/<Stem>Wall-v1``, ``<Stem>Hallway-v1``; see :func:`variant_env_id`)."""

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
        for spec in self.policy_specs():
            for fam in self.families:
                n = self.episodes[fam] if isinstance(self.episodes, Mapping) else int(self.episodes)
                for ep in range(n):
                    video = str(video_dir / video_name(spec.label, fam)) if video_dir is not None and ep == 0 else None
                    out.append(EpisodeTask(spec, fam, ep, episode_seed(self.seed, fam, ep), env_kwargs,
                                           self.max_steps, mis_rad, self.save_series, video,
                                           tuple(int(v) for v in self.video_size), self.variant))
        return out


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
                   help="task variant: standard ids, door_gym/Hard<Stem>-v1, <Stem>Wall-v1 or <Stem>Hallway-v1")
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
        variant=args.variant,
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
