"""One :class:`~door_gym_lab.specs.EpisodeTask` (runs in a worker process): its policy, its env, the
episode (:func:`door_gym_lab.episode.play_episode`) and the evaluation's record and per-iteration
series, collected by the observers below."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from door_gym.layout import OBS_SIZE, split_flat
from door_gym_lab import metrics as M
from door_gym_lab.episode import (
    INFEASIBLE_QP,
    RESET_ATTEMPTS,
    RESET_FAILED,
    EpisodeObserver,
    EpisodeOutcome,
    Step,
    classify,
    play_episode,
)
from door_gym_lab.names import ONLINE_PHASES, PHASE_CODES
from door_gym_lab.specs import EpisodeTask, PolicySpec, _load_callable, variant_env_id
from door_gym_lab.video import record_video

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


class SeriesObserver(EpisodeObserver):
    """The evaluation's per-iteration series (true and estimated direction, manipulability, planning
    time, velocities, phase, QP and splitter status, opening, EE position) and the counts and the
    initial estimate read from the policy's diagnostics. Rows of iterations the policy failed on are
    not recorded."""

    COLUMNS = ("true_dir", "est_dir", "manipulability", "dt_plan", "dt_wall", "v_arm", "v_base", "phase", "qp_fail",
               "split_fallback", "opening", "ee_pos", "yaw")

    def __init__(self, policy, control_dt: float) -> None:
        self.policy = policy
        self.control_dt = control_dt
        self.cols: dict[str, list] = {k: [] for k in self.COLUMNS}
        self.n_qp_fail = self.n_split_fb = 0
        self.init_dot: float | None = None
        self.init_source: str | None = None
        self._prev_phase: int | None = None

    def on_step(self, env, step: Step) -> None:
        cols, info, diag = self.cols, step.info_before, step.diagnostics
        cols["true_dir"].append(np.asarray(info.get("true_direction_ee", np.full(3, np.nan)), dtype=float))
        cols["manipulability"].append(float(info.get("manipulability", np.nan)))
        cols["opening"].append(float(info.get("opening_fraction", np.nan)))
        cols["ee_pos"].append(_ee_pos_odom(step.obs_before))
        cols["yaw"].append(_base_yaw(step.obs_before))
        cols["dt_wall"].append(step.policy_s)
        timings = (diag or {}).get("timings") or {}
        cols["dt_plan"].append(float(timings.get("total", step.policy_s)))
        cols["est_dir"].append(_vec3(diag, "direction_ee"))
        cols["v_arm"].append(_vec3(diag, "v_arm_base"))
        cols["v_base"].append(_vec3(diag, "v_base_base"))
        phase = PHASE_CODES.get((diag or {}).get("phase"), -1)
        cols["phase"].append(phase)
        qp = (diag or {}).get("qp_status")
        qp_failed = qp is not None and qp != "done" and not str(qp).startswith("solved")
        self.n_qp_fail += qp_failed
        cols["qp_fail"].append(qp_failed)
        sp = (diag or {}).get("splitter_status")
        fb = sp is not None and str(sp).startswith("fallback")
        self.n_split_fb += fb
        cols["split_fallback"].append(fb)
        if self._prev_phase == 0 and phase != 0 and self.init_dot is None:
            d_init = _prober_direction(self.policy)
            self.init_source = "prober" if d_init is not None else "first_online_estimate"
            d_init = d_init if d_init is not None else cols["est_dir"][-1]
            self.init_dot = float(M.direction_dot(cols["true_dir"][-1][None], np.asarray(d_init)[None])[0])
        self._prev_phase = phase

    def series(self, outcome: EpisodeOutcome) -> dict[str, np.ndarray]:
        """The series of the ended episode (``outcome.final_obs`` gives the last EE position)."""
        cols = self.cols
        n = len(cols["dt_wall"])
        series: dict[str, np.ndarray] = {
            "true_dir": np.asarray(cols["true_dir"], dtype=float).reshape(n, 3),
            "est_dir": np.asarray(cols["est_dir"], dtype=float).reshape(n, 3),
            "manipulability": np.asarray(cols["manipulability"], dtype=float),
            "dt_plan": np.asarray(cols["dt_plan"], dtype=float),
            "dt_wall": np.asarray(cols["dt_wall"], dtype=float),
            "phase": np.asarray(cols["phase"], dtype=np.int8),
            "qp_fail": np.asarray(cols["qp_fail"], dtype=bool),
            "opening": np.asarray(cols["opening"], dtype=float),
        }
        series["dot"] = M.direction_dot(series["true_dir"], series["est_dir"])
        # Velocities in the odometry frame (the base frame at reset): planned arm and base shares
        # (diagnostics, base frame, rotated by the base yaw) and the measured EE velocity
        # (finite difference of the EE position from odometry + forward kinematics).
        yaw = np.asarray(cols["yaw"], dtype=float)
        c, s = np.cos(yaw), np.sin(yaw)

        def to_odom(v):
            v = np.asarray(v, dtype=float).reshape(n, 3)
            return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]])

        series["v_arm"] = to_odom(cols["v_arm"])
        series["v_base"] = to_odom(cols["v_base"])
        pos = np.vstack([np.asarray(cols["ee_pos"], dtype=float).reshape(n, 3), _ee_pos_odom(outcome.final_obs)[None]])
        ee_vel = np.diff(pos, axis=0) / self.control_dt
        if outcome.final_info.get("failure_reason") == "physics_unstable" and n:
            ee_vel[-1] = np.nan
        series["ee_vel"] = ee_vel
        series["ee_pos"] = pos[:n]
        return series


class WallClearanceObserver(EpisodeObserver):
    """On ids with walls: control steps with a base-wall contact (MuJoCo's contacts) and the closest
    approach [m] (``env.unwrapped.base_wall_clearance()`` after every step)."""

    def __init__(self) -> None:
        self.walls = False
        self.contact_steps, self.min_clearance = 0, math.inf

    def on_reset(self, env, obs, info) -> None:
        self.walls = getattr(env.unwrapped, "walls", None) is not None

    def on_step(self, env, step: Step) -> None:
        if self.walls:
            clearance, touch = env.unwrapped.base_wall_clearance()
            self.contact_steps += touch
            self.min_clearance = min(self.min_clearance, clearance)

    def record(self) -> dict[str, Any]:
        if not self.walls:
            return {}
        return {"base_wall_contact_steps": int(self.contact_steps), "min_base_wall_clearance": float(self.min_clearance)}


def _env_factory(task: EpisodeTask, policy):
    """``make_env()`` of ``task``: the variant's id with the task's overrides, the video recorder
    (innermost: frames of every env step, whatever the policy's wrappers do), then the spec's
    wrapper or the policy's ``wrap_env``."""
    import gymnasium as gym

    import door_gym  # noqa: F401  (registers the ids)

    spec = task.policy
    kwargs = dict(json.loads(task.env_kwargs))
    if task.max_steps is not None:
        kwargs["max_episode_steps"] = int(task.max_steps)
    if task.video:
        kwargs.update(render_mode="rgb_array", width=int(task.video_size[0]), height=int(task.video_size[1]))

    def make_env():
        e = gym.make(task.resolved_env_id(), **kwargs)
        if task.video:
            e = record_video(e, task.video)
        if spec.wrapper:
            return _load_callable(spec.wrapper)(e)
        return policy.wrap_env(e) if hasattr(policy, "wrap_env") else e

    return make_env


def _misalignment_options(task: EpisodeTask):
    """Reset options of an attempt's env seed: the task's misalignment (drawn from the seed for a range)."""
    def options(env_seed: int):
        mis = task.misalignment_value(env_seed)
        return {"misalignment": mis} if mis is not None else None

    return options


def _episode_fields(outcome: EpisodeOutcome, obs: SeriesObserver, series: Mapping[str, np.ndarray],
                    n_startup: int) -> dict[str, Any]:
    """The record's fields of an episode that ran: outcome, counts, openings, the thesis's metrics."""
    info = outcome.final_info
    success = outcome.success
    reason = None if success else classify(False, outcome.error, info.get("failure_reason"),
                                           INFEASIBLE_QP if obs.n_qp_fail > 0 else None)
    n = outcome.steps
    online = np.isin(series["phase"], ONLINE_PHASES)
    dots, manip, dt = series["dot"][online], series["manipulability"][online], series["dt_plan"][online]
    opening = [o for o in obs.cols["opening"] if np.isfinite(o)]
    final_opening = float(info.get("opening_fraction", opening[-1] if opening else np.nan))
    init_dot = obs.init_dot
    return dict(
        success=success, failure_reason=reason, env_failure_reason=info.get("failure_reason"), error=outcome.error,
        terminated=outcome.terminated, truncated=outcome.truncated, steps=n, online_steps=int(online.sum()),
        probing_steps=int(np.sum(series["phase"] == 0)),
        opening=final_opening, max_opening=float(max(opening + [final_opening])) if opening else final_opening,
        n_qp_fail=int(obs.n_qp_fail), qp_fail_at_end=bool(n and series["qp_fail"][-1]),
        n_splitter_fallback=int(obs.n_split_fb),
        init_est_dot=init_dot, init_est_angle_deg=None if init_dot is None else float(M.angle_deg(init_dot)),
        init_est_source=obs.init_source,
        rmse_init=M.run_rmse_init(dots, n_startup) if dots.size else float("nan"),
        dot_avr=M.run_mean(dots), mu_avr=M.run_mean(manip), mu_end=M.run_end_mean(manip, M.N_LAST) if manip.size else float("nan"),
        t_total=M.run_sum(dt), dt_avr=M.run_mean(dt), wall_s=outcome.wall_s,
        peak_force=float(info.get("peak_force", np.nan)),
        peak_lateral_force=float(info.get("peak_lateral_force", np.nan)),
        peak_handle_speed=float(info.get("peak_handle_speed", np.nan)),
    )


def run_episode(task: EpisodeTask) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Run one episode; returns (record, per-iteration series). Never raises for failures of the
    policy (reason "policy_error") or of the placement (reason "reset_failed", not a run)."""
    spec = task.policy
    record: dict[str, Any] = {
        "run_id": task.run_id, "label": spec.label, "kind": spec.kind, "controller": spec.controller if spec.kind == "classical" else None,
        "family": task.family, "episode": task.episode, "seed": task.seed,
    }
    if task.env_id is not None:
        record["env_id"] = task.env_id
    policy, _, n_startup = _make_policy(spec)
    make_env = _env_factory(task, policy)
    env = make_env()
    control_dt = float(env.unwrapped.config.sim.control_dt)
    if spec.kind == "classical":  # the env's control period and force limit (ClassicalPolicy.for_env)
        from policies.classical import ClassicalPolicy

        policy = ClassicalPolicy.for_env(env, policy.config, controller=spec.controller)
        n_startup = policy.config.n_startup
    record.update(n_startup=int(n_startup), control_dt=control_dt)
    series_obs, walls_obs = SeriesObserver(policy, control_dt), WallClearanceObserver()
    outcome = play_episode(env, policy, task.seed, (series_obs, walls_obs), options=_misalignment_options(task),
                           make_env=make_env, close=True)
    if outcome.outcome == RESET_FAILED:
        record.update(success=False, failure_reason=RESET_FAILED, error=outcome.error, steps=0,
                      reset_attempts=RESET_ATTEMPTS)
        return record, {}
    record.update(env_seed=outcome.env_seed, reset_attempts=outcome.reset_attempts, reset_wall_s=outcome.reset_wall_s)
    record["misalignment_deg"] = float(np.degrees(outcome.reset_info.get("misalignment", np.nan)))
    series = series_obs.series(outcome)
    record.update(_episode_fields(outcome, series_obs, series, n_startup))
    if task.env_id is not None and outcome.final_info.get("family"):
        record["family"] = outcome.final_info["family"]  # an id that draws its family: the drawn one
    record.update(walls_obs.record())
    return record, (series if task.save_series else {})
