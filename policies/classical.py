"""The thesis's whole-body pipeline as a deterministic, SB3-style policy for door_gym.

:class:`ClassicalPolicy` turns a door_gym observation into a :class:`~policies.planner.PlannerInput`
using only what the real robot has: joint encoders (q, qdot), the wrist wrench estimate, base
odometry, and its **own** robot model (:class:`door_gym.model.kinematics.RobotKinematics`, a
robot-only MuJoCo model used like libfranka's model library for the Jacobian, the mass matrix and
the gravity/Coriolis torques). It never reads the simulator, ``info`` or the mechanism.

Its action is the env's normalized action: in the joint mode the joint velocities / qdot_max and the
base velocity / limits (10 values), in the ee mode (``action_mode="ee_velocity"``) the planned hand
twist and base velocity / the env's ``max_*`` speeds (9 values; ``_EEActionMap``).
After every step :attr:`ClassicalPolicy.diagnostics` holds the estimate of the unconstrained
direction (EE, base and odometry frames), the phase, the planned velocities, the solver statuses
and the time per module.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from door_gym.layout import OBS_KEYS, OBS_SIZE, action_scale, split_flat
from door_gym.model.kinematics import RobotKinematics
from door_gym.model.robot import RobotConfig
from door_gym.perception import LidarConfig

from ._records import make
from .config import ClassicalPolicyConfig, SplitterConfig
from .planner import PlannerInput, PlannerOutput, WholeBodyPlanner
from .scan_walls import walls_from_scan
from .walls import WallConstraints



def _yaw_rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def unflatten_observation(flat: np.ndarray) -> dict[str, np.ndarray]:
    """Split a flat door_gym observation (41,) into its ``Dict`` form (order: ``OBS_KEYS``)."""
    return split_flat(flat)


class ClassicalPolicy:
    """Deterministic classical policy with an SB3-style ``predict``.

    Args:
        config: the pipeline's configuration (default: the v2 pipeline; ``ClassicalPolicyConfig.thesis()``
            for the printed sec. 7.1 values).
        controller: shortcut to set ``config.splitter.controller`` ("c1" fixed base, "c2" LCQP,
            "c3" QCCO, "c4" SOCP).
        robot: the robot description (must match the env's; action scaling uses its base limits).
        reference: solve both optimizations with scipy SLSQP (benchmark reference).
        env: the door_gym env it will control (optional, recommended). Its control period
            (``env.unwrapped.dt``) must equal ``config.control_dt`` (a mismatch is a ``ValueError``;
            :meth:`for_env` adopts the env's instead), and the force regulation takes the env's
            interaction force limit (``SafetyConfig.max_force``), as does the probes' early stop
            (``RecoveryConfig.probe_force_fraction``: probe_force capped at that fraction of it).

    Walls: :meth:`set_wall_map` gives the split the env's map (``info["wall_map"]`` at reset), or,
    when the observation has a ``lidar`` key (``EnvConfig.perception``), the policy extracts the
    walls from the episode's first scan itself (``policies.scan_walls``; ``config.walls.source``
    chooses); the base then keeps ``config.walls.margin`` from every wall (``policies.walls``).
    ``lidar`` is the scanners' description (the env's ``EnvConfig.lidar``, taken from ``env``
    when given; default ``LidarConfig()``).

    ``predict`` never raises on bad *values*: a non-finite, saturated or frozen wrench or joint
    reading, or an exception inside the pipeline, gives a zero action (safe stop, held until
    ``reset``) and ``diagnostics["status"]`` saying why ("sensor_fault:<kind>" or
    "policy_error:<type>"; "ok" otherwise). A wrongly *shaped* observation is a programming error
    and raises ``ValueError``.
    """

    def __init__(self, config: ClassicalPolicyConfig | None = None, controller: str | None = None,
                 robot: RobotConfig = RobotConfig(), reference: bool = False,
                 initial_estimation: bool | None = None, env: Any = None, lidar: Any = None) -> None:
        import dataclasses

        config = config if config is not None else ClassicalPolicyConfig()
        if env is not None:
            config = _bind_to_env(config, env, adopt_dt=False)
        if controller is not None:
            config = dataclasses.replace(config, splitter=dataclasses.replace(config.splitter, controller=controller))
        if initial_estimation is not None:
            config = dataclasses.replace(config, initial=dataclasses.replace(config.initial, enabled=initial_estimation))
        self.config = config
        self.robot = robot
        self.reference = reference
        env_config = getattr(getattr(env, "unwrapped", env), "config", None) if env is not None else None
        mode = getattr(env_config, "action_mode", "joint_velocity")
        if mode not in ("joint_velocity", "ee_velocity"):
            raise ValueError(f"ClassicalPolicy drives the action modes 'joint_velocity' and 'ee_velocity', got {mode!r}")
        #: the env's action mode: "joint_velocity" (10 values) or "ee_velocity" (9: the planned hand twist and base velocity)
        self.action_mode = mode
        self._ee = _EEActionMap(env_config.ee, config) if mode == "ee_velocity" else None
        self.action_size = 9 if self._ee is not None else 10
        # the env's joint-mode action_scale (1 by default): +-1 maps to that fraction of the limits
        self._action_scale = action_scale(robot) * float(getattr(env_config, "action_scale", 1.0))
        self._action_scale_list = self._action_scale.astype(float).tolist()
        self.lidar = lidar if lidar is not None else (getattr(env_config, "lidar", None) or LidarConfig())
        #: values of this policy's lidar observation (all scanners)
        self._lidar_size = self.lidar.rays_per_scanner * len(self.lidar.mounts(robot.base_size))
        self._wall_maps: list[Any] = []
        self._scan_pending: list[bool] = []
        self._kinematics: list[RobotKinematics] = []
        self._planners: list[WholeBodyPlanner] = []
        self._diagnostics: list[dict[str, Any] | None] = []
        self._monitors: list[SensorMonitor] = []
        self._ensure(1)

    @classmethod
    def for_env(cls, env: Any, config: ClassicalPolicyConfig | None = None, **kwargs: Any) -> "ClassicalPolicy":
        """A policy for ``env``: ``config`` (default: v2) with the env's control period and force limit."""
        config = _bind_to_env(config if config is not None else ClassicalPolicyConfig(), env, adopt_dt=True)
        return cls(config, env=env, **kwargs)

    @property
    def controller(self) -> str:
        return self.config.splitter.controller

    def _ensure(self, n: int) -> None:
        while len(self._planners) < n:
            self._planners.append(WholeBodyPlanner(self.config, reference=self.reference))
            self._kinematics.append(RobotKinematics(self.robot))
            self._diagnostics.append(None)
            self._monitors.append(SensorMonitor(self.config.sensors, self.config.limits))
            self._wall_maps.append(None)
            self._scan_pending.append(True)

    def set_wall_map(self, wall_map: Any, env_index: int = 0) -> None:
        """The walls around the robot for the base/arm split (``policies.walls``): the env's
        ``info["wall_map"]`` at reset (``{"segments": (N, 2, 2), "free_normals": (N, 2)}`` in the
        odometry frame, the frame of ``obs["base_pose"]``), for env ``env_index`` when batched;
        None (or an empty map) clears it. Kept across ``reset`` and ``episode_start``: set it
        (or clear it) after every env reset. Ignored with ``config.walls.enabled`` False."""
        if isinstance(env_index, bool) or not isinstance(env_index, (int, np.integer)) or env_index < 0:
            raise ValueError(f"env_index must be an int >= 0, got {env_index!r}")
        self._ensure(int(env_index) + 1)
        if self.config.walls.source != "scan":
            self._use_walls(int(env_index), wall_map)

    def _use_walls(self, i: int, wall_map: Any) -> None:
        walls = None
        if wall_map is not None and self.config.walls.enabled:
            walls = WallConstraints(wall_map, tuple(self.robot.base_size[:2]), self.config.walls)
            if len(walls) == 0:
                walls = None
        self._wall_maps[i] = wall_map if walls is not None else None
        self._planners[i].set_walls(walls)

    def wall_map_of(self, env_index: int = 0) -> dict[str, np.ndarray] | None:
        """The walls the split uses for env ``env_index`` (from ``set_wall_map`` or the scan), None without."""
        return self._wall_maps[env_index]

    def _scan_walls(self, i: int, obs: dict[str, np.ndarray]) -> None:
        """At an episode's first step: the walls from its ``lidar`` scan (``config.walls.source``)."""
        self._scan_pending[i] = False
        if "lidar" not in obs or self.config.walls.source == "map" or not self.config.walls.enabled:
            return
        ranges = np.asarray(obs["lidar"], dtype=float)
        if ranges.shape != (self._lidar_size,):
            raise ValueError(f"observation['lidar'] must have shape ({self._lidar_size},) for this policy's LidarConfig, "
                             f"got {ranges.shape}")
        ranges = np.where(np.isfinite(ranges), ranges, self.lidar.lidar_range[1])  # a bad value: no return
        try:
            walls = walls_from_scan(ranges, self.lidar, self.robot.base_size, self.config.walls.scan)
        except Exception as err:  # noqa: BLE001 - a control loop gets a safe stop, not an exception
            self._monitors[i].latch(f"policy_error:scan_walls:{type(err).__name__}")
            return
        self._use_walls(i, walls)

    def _episode_start(self, i: int) -> None:
        self._planners[i].reset()
        self._monitors[i].reset()
        self._scan_pending[i] = True

    def reset(self) -> None:
        """Reset every internal state (phase, filters, buffers, a latched safe stop): call at episode start."""
        for i in range(len(self._planners)):
            self._episode_start(i)
        self._diagnostics = [None] * len(self._planners)

    @property
    def diagnostics(self) -> dict[str, Any] | None:
        """Diagnostics of the last step (of env 0 when batched)."""
        return self._diagnostics[0]

    def diagnostics_of(self, env_index: int) -> dict[str, Any] | None:
        return self._diagnostics[env_index]

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Return ``(action, state)`` like an SB3 policy; accepts a single or a batched observation
        (``Dict`` or flat). ``episode_start`` (bool per env) resets the corresponding planner."""
        obs = self._as_dict(observation)
        q = np.asarray(obs["arm_qpos"], dtype=float)
        batched = q.ndim == 2
        if not batched:
            if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
                self._episode_start(0)
            return self._safe_act(0, {k: np.asarray(v, dtype=float) for k, v in obs.items()}), state
        n = q.shape[0]
        self._ensure(n)
        starts = np.zeros(n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(n)
        actions = np.zeros((n, self.action_size), dtype=np.float32)
        for i in range(n):
            if starts[i]:
                self._episode_start(i)
            actions[i] = self._safe_act(i, {k: np.asarray(v[i], dtype=float) for k, v in obs.items()})
        return actions, state

    def _as_dict(self, observation) -> dict[str, Any]:
        """A ``Dict`` observation as it is; a flat one split (41 values, then the lidar ranges if any)."""
        if isinstance(observation, dict):
            return observation
        flat = np.asarray(observation)
        if flat.shape[-1:] == (OBS_SIZE,):
            return unflatten_observation(flat)
        n = self._lidar_size
        if flat.shape[-1:] != (OBS_SIZE + n,):
            raise ValueError(f"flat observation must have {OBS_SIZE} values (or {OBS_SIZE + n} with this policy's lidar) "
                             f"in its last axis, got shape {flat.shape}")
        obs = unflatten_observation(flat[..., :OBS_SIZE])
        obs["lidar"] = flat[..., OBS_SIZE:]
        return obs

    def _safe_act(self, i: int, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``_act`` behind the sensor checks and a catch-all: never raises on values, never
        returns a non-finite action."""
        for key, n in OBS_KEYS:
            if key not in obs or obs[key].shape != (n,):
                raise ValueError(f"observation[{key!r}] must have shape ({n},), got "
                                 f"{None if key not in obs else obs[key].shape}")
        if self._scan_pending[i]:
            self._scan_walls(i, obs)
        monitor = self._monitors[i]
        fault = monitor.check(obs)
        if fault is None:
            try:
                action = self._act(i, obs)
            except Exception as err:  # noqa: BLE001 - a control loop gets a safe stop, not an exception
                fault = monitor.latch(f"policy_error:{type(err).__name__}")
            else:
                values = action.tolist()
                if math.isfinite(sum(values)):
                    monitor.commanded(values)
                    return action
                fault = monitor.latch("policy_error:non_finite_action")
        self._diagnostics[i] = {"phase": "safe_stop", "status": fault, "direction_ee": np.full(3, np.nan),
                                "mechanism_type": "unknown", "recoveries": 0, "speed_factor": 0.0,
                                "timings": {}, "qp_status": "safe_stop", "splitter_status": "safe_stop"}
        return np.zeros(self.action_size, dtype=np.float32)

    def planner_input(self, obs: dict[str, np.ndarray], env_index: int = 0) -> PlannerInput:
        """Measurements -> planner input, with the robot's own model (no simulator state)."""
        return self._planner_input(obs, env_index)[0]

    def _planner_input(self, obs: dict[str, np.ndarray], env_index: int) -> tuple[PlannerInput, tuple[float, float]]:
        """planner_input and (cos, sin) of the base yaw (R_world_base = _yaw_rot(yaw))."""
        kin = self._kinematics[env_index]
        q, qdot = obs["arm_qpos"], obs["arm_qvel"]
        # (a finite sum means all finite; nan, inf or an overflow goes to the exact check)
        if q.shape != (7,) or (not math.isfinite(sum(q.tolist()) + sum(qdot.ravel().tolist()))
                               and not (np.isfinite(q).all() and np.isfinite(qdot).all())):
            raise ValueError(f"observation arm_qpos/arm_qvel must be finite (7,) arrays, got {q.shape}")
        kin.update(q, qdot)
        p_base_ee = kin.ee_pos
        r_base_ee = kin.ee_rot
        x, y, yaw = np.asarray(obs["base_pose"], dtype=float).tolist()
        c, s = math.cos(yaw), math.sin(yaw)
        # R_world_base = [[c, -s, 0], [s, c, 0], [0, 0, 1]] applied on Python floats (cheaper than
        # building it and two small matmuls)
        px, py, pz = p_base_ee.tolist()
        p_world_ee = np.array([x + (c * px - s * py), y + (s * px + c * py), pz])  # [x, y, 0] + R_world_base p_base_ee
        (a0, a1, a2), (b0, b1, b2), row2 = r_base_ee.tolist()
        r_world_ee = np.array([c * a0 - s * b0, c * a1 - s * b1, c * a2 - s * b2,
                               s * a0 + c * b0, s * a1 + c * b1, s * a2 + c * b2, *row2]).reshape(3, 3)  # R_world_base R_base_ee
        inp = make(
            PlannerInput,
            q=q, qdot=qdot, force_ee=np.array(obs["wrench_ee"][:3], dtype=float),
            torque_ee=np.array(obs["wrench_ee"][3:], dtype=float),
            p_base_ee=p_base_ee, R_base_ee=r_base_ee, J_base_ee=kin.jacobian(), bias_torque=kin.bias_torque(),
            p_world_ee=p_world_ee, R_world_ee=r_world_ee, base_pose=np.array([x, y, yaw]),
        )
        return inp, (c, s)

    def _act(self, i: int, obs: dict[str, np.ndarray]) -> np.ndarray:
        inp, (c, s) = self._planner_input(obs, i)
        out: PlannerOutput = self._planners[i].step(inp)
        if self._ee is not None:
            action = self._ee.action(out, inp.R_base_ee)
        else:
            # np.clip(cmd / scale, -1, 1) as float32, on Python floats (nan stays nan)
            action = []
            for value, scale in zip(out.qdot_arm.tolist() + out.base_velocity.tolist(), self._action_scale_list):
                value /= scale
                action.append(-1.0 if value < -1.0 else (1.0 if value > 1.0 else value))
            action = np.array(action, dtype=np.float32)
        dx, dy, dz = out.unconstrained_direction_base.tolist()
        direction_world = np.array([c * dx - s * dy, s * dx + c * dy, dz])  # R_world_base direction_base
        self._diagnostics[i] = {
            "phase": out.phase,
            "iteration": out.iteration,
            "direction_ee": out.unconstrained_direction_ee,
            "direction_base": out.unconstrained_direction_base,
            "direction_world": direction_world,
            "v_des_base": out.v_des_base,
            "v_arm_base": out.v_arm_base,
            "v_base_base": out.v_base_base,
            "omega_ee": out.omega_ee,
            "qdot_arm": out.qdot_arm,
            "base_velocity": out.base_velocity,
            "lam": out.lam,
            "splitter_status": out.splitter_status,
            "qp_status": out.qp_status,
            "timings": dict(out.timings),
            # d_init of Algorithm 1 once probing has finished (None before, or with probing off).
            "initial_direction_ee": self._planners[i].initial_direction_ee,
            "mechanism_type": out.mechanism_type,
            "speed_factor": out.speed_factor,
            "recoveries": out.recoveries,
            "status": "ok",
        }
        return action


class _EEActionMap:
    """The planner's output as the env's ee-mode action (``door_gym.actions.EEVelocityConfig``): the
    hand's planned twist (the EE velocity v_des of eq. 5.7-5.9 and omega_EE of eq. 5.6, in the base's
    axes; with ``twist_frame="base"`` the arm's share of v_des, the hand's motion relative to the
    base) and the split's base velocity (zero for c1), each divided by the env's ``max_*`` speed and
    clipped to +-1 as the env clips. The joint-level QP's role (eq. 5.10-5.13) is the env's: its
    damped least squares with joint limits and force yielding turn the twist into joint velocities."""

    def __init__(self, ee: Any, config: ClassicalPolicyConfig) -> None:
        top = max(config.profile.v1, config.profile.v2)
        if ee.max_linear_speed < top:
            raise ValueError(f"the env's EEVelocityConfig.max_linear_speed ({ee.max_linear_speed} m/s) is below the "
                             f"policy's pull speed (VelocityProfileConfig v1/v2, up to {top} m/s): the ee action cannot "
                             f"express the pipeline's pull; raise max_linear_speed or lower the profile")
        self.twist_frame = ee.twist_frame
        self.scale = [float(v) for v in ee.scale]

    def action(self, out: PlannerOutput, r_base_ee: np.ndarray) -> np.ndarray:
        linear = out.v_des_base if self.twist_frame == "odometry" else out.v_arm_base
        angular = r_base_ee @ out.omega_ee
        values = linear.tolist() + angular.tolist() + out.base_velocity.tolist()
        action = []
        for value, scale in zip(values, self.scale):
            value /= scale
            action.append(-1.0 if value < -1.0 else (1.0 if value > 1.0 else value))
        return np.array(action, dtype=np.float32)


def _bind_to_env(config: ClassicalPolicyConfig, env: Any, adopt_dt: bool) -> ClassicalPolicyConfig:
    """Check (or adopt) the env's control period; take its force limit for the force regulation
    (and, with ``RecoveryConfig.probe_force_fraction``, for the probes' early stop)."""
    import dataclasses

    base = getattr(env, "unwrapped", env)
    dt = getattr(base, "dt", None)
    if dt is None:
        raise ValueError(f"env has no control period 'dt' (got {type(base).__name__})")
    if adopt_dt:
        config = config.at_control_dt(float(dt))  # the preset's time base decides what stays
    elif abs(float(dt) - config.control_dt) > 1e-9:
        raise ValueError(f"the policy's control_dt ({config.control_dt} s) does not match the env's dt ({dt} s); "
                         f"use ClassicalPolicy.for_env(env, config) or set control_dt={dt}")
    safety = getattr(getattr(base, "config", None), "safety", None)
    if safety is not None and math.isfinite(safety.max_force):
        config = dataclasses.replace(config, force=dataclasses.replace(config.force, force_limit=float(safety.max_force)))
        fraction = config.recovery.probe_force_fraction
        if fraction is not None:  # a cap: min(probe_force, fraction x limit); binding twice changes nothing
            config = dataclasses.replace(config, recovery=dataclasses.replace(
                config.recovery, probe_force=min(config.recovery.probe_force, fraction * float(safety.max_force))))
    return config


class SensorMonitor:
    """Plausibility of the measurements (``SensorFaultConfig``): non-finite, saturated, out-of-range
    or frozen readings latch a safe stop until ``reset``."""

    def __init__(self, config, limits) -> None:
        self.config = config
        self._q_lo = (np.asarray(limits.q_min) - config.joint_margin).tolist()
        self._q_hi = (np.asarray(limits.q_max) + config.joint_margin).tolist()
        self.reset()

    def reset(self) -> None:
        self.fault: str | None = None
        self._last_wrench: list[float] | None = None
        self._last_q: list[float] | None = None
        self._same_wrench = self._same_q = 0
        self._moving = False

    def latch(self, fault: str) -> str:
        self.fault = self.fault or fault
        return self.fault

    def commanded(self, action: list[float]) -> None:
        self._moving = max(map(abs, action[:7])) > 1e-4

    def check(self, obs: dict[str, np.ndarray]) -> str | None:
        if self.fault is not None:
            return self.fault
        c = self.config
        if not c.enabled:
            return None
        # Python floats: a sum is finite only if every term is (nan, inf or an overflow go to the
        # exact check); numpy calls per key would cost more than the whole check
        lists = {key: value.tolist() for key, value in obs.items()}
        if not math.isfinite(sum(sum(v) for v in lists.values())):
            for key, value in lists.items():
                if not all(map(math.isfinite, value)):
                    return self.latch(f"sensor_fault:non_finite_{key}")
        w, ql = lists["wrench_ee"], lists["arm_qpos"]
        if max(map(abs, w[:3])) >= c.max_force or max(map(abs, w[3:])) >= c.max_torque:
            return self.latch("sensor_fault:saturated_wrench_ee")
        if any(x < lo or x > hi for x, lo, hi in zip(ql, self._q_lo, self._q_hi)):
            return self.latch("sensor_fault:arm_qpos_out_of_range")
        self._same_wrench = self._same_wrench + 1 if (self._moving and w == self._last_wrench) else 0
        self._same_q = self._same_q + 1 if (self._moving and ql == self._last_q) else 0
        self._last_wrench, self._last_q = w, ql
        if self._same_wrench >= c.frozen_steps:
            return self.latch("sensor_fault:frozen_wrench_ee")
        if self._same_q >= c.frozen_steps:
            return self.latch("sensor_fault:frozen_arm_qpos")
        return None


__all__ = ["ClassicalPolicy", "SensorMonitor", "unflatten_observation", "SplitterConfig"]
