"""The door_gym environment (the only module that steps MuJoCo)."""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from door_gym.actions import action_config
from door_gym.config import EnvConfig
from door_gym.layout import OBS_KEYS, OBS_SIZE, OBS_SLICE  # the observation contract
from door_gym.model.mechanisms import (
    FAMILIES, TURN_HANDLE_FAMILIES, MechanismDescription, MechanismParams, handle_axis, handle_state, is_success,
    nominal_params, opening_fraction, sample_params, sample_turn_handle, true_direction_world, turn_handle_indices,
)
from door_gym.model.panda import PANDA_Q_MAX, PANDA_Q_MIN
from door_gym.model.scene import CONTACT_ROLES, SceneCache, SceneIndices, build_scene
from door_gym.model.walls import WallLayout, sample_walls, segments_to_frame
from door_gym.perception import perception_sensors, perception_space
from door_gym.model.fastpath import DataArrays, as_slice
from door_gym.reset import PlacementError, arm_manipulability, place_robot

FAILURE_REASONS = ("grasp_lost", "base_collision", "excessive_force", "excessive_speed", "physics_unstable")
#: Keys ``reset(options=...)`` accepts.
RESET_OPTIONS = ("family", "mechanism", "misalignment")
REWARD_TERMS = ("progress", "force", "action", "success", "failure")


def display_available() -> bool:
    """Whether an interactive window can open (``render_mode="human"``): macOS/Windows, or a
    DISPLAY / WAYLAND_DISPLAY on Linux."""
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class _Slices:
    """Per-scene slices of the robot's qpos/dof/actuator ranges, built once per reset."""

    def __init__(self, r) -> None:
        for name in ("arm_qpos", "arm_dof", "base_qpos", "base_dof", "arm_p_act", "arm_d_act", "base_act"):
            setattr(self, name, as_slice(getattr(r, name)))


class _ObservationNoise:
    """``SensorConfig``'s white noise on the flat observation, drawn in one call: the joint positions
    [rad] and velocities [rad/s] (``joint_noise_std``; the velocities' std is that over the control
    period / 10), then the wrench [N, N m] (``wrench_noise_std``), in that order; the same numbers
    as one ``Generator.normal(0.0, std, n)`` per part (tested)."""

    def __init__(self, config: EnvConfig) -> None:
        s, scales, parts = config.sensors, [], []
        if s.joint_noise_std > 0:
            q, qd = OBS_SLICE["arm_qpos"], OBS_SLICE["arm_qvel"]
            scales += [s.joint_noise_std] * 7 + [s.joint_noise_std / config.sim.control_dt / 10.0] * 7
            parts.append((slice(q.start, qd.stop), slice(0, 14)))
        if s.wrench_noise_std[0] > 0 or s.wrench_noise_std[1] > 0:
            n = len(scales)
            scales += [s.wrench_noise_std[0]] * 3 + [s.wrench_noise_std[1]] * 3
            parts.append((OBS_SLICE["wrench_ee"], slice(n, n + 6)))
        self.scale = np.array(scales)
        #: (entries of the flat observation, their part of the draw)
        self.parts = parts

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        noise = rng.standard_normal(self.scale.size)
        noise *= self.scale
        noise += 0.0  # what Generator.normal(0.0, std) computes: loc + std * z
        return noise

    def add_to(self, flat: np.ndarray, rng: np.random.Generator) -> None:
        noise = self.draw(rng)
        for obs_part, noise_part in self.parts:
            flat[obs_part] += noise[noise_part]


_WARN_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
_ROLE_PAD_L, _ROLE_PAD_R, _ROLE_HANDLE, _ROLE_BASE, _ROLE_BLOCKS = (
    CONTACT_ROLES[k] for k in ("pad_left", "pad_right", "handle", "base", "blocks_base"))

#: Scene structures (family x handle x walls) whose spec, model and ``MjData`` an env keeps for reuse.
_MAX_STRUCTURES = 16


class DoorEnv(gym.Env):
    """A mobile Panda that has grasped the handle of an unknown mechanism must open it.

    The robot is a Franka Panda (7 DOF, joint impedance control) with a Franka Hand on an
    omnidirectional Ridgeback-like base. Each episode samples a mechanism of the configured family
    (drawer, sliding door, sliding lid, room door, dishwasher door, cabinet door) with randomized
    dimensions, joint range, damping, friction, optional return spring, handle and world pose, places
    the robot in front of it (random base pose and grasp misalignment), solves the grasp IK and closes
    the fingers, so the episode starts with the handle in the hand (after the thesis's "navigate"
    and "grasp" skills).

    ## Action space
    ``EnvConfig.action_mode`` (``door_gym.actions``); values outside [-1, 1] are clipped.

    ``"joint_velocity"`` (default; the classical policy's): ``Box(-1, 1, (10,), float32)``

    | index | command | scaling of +-1 (x ``action_scale``, default 1) | unit |
    |---|---|---|---|
    | 0-6 | arm joint velocity qdot_cmd_i | Panda qdot_max (2.175 x4, 2.61 x3) | rad/s |
    | 7, 8 | base linear velocity vx, vy (base frame) | ``base_max_speed`` (1.1) | m/s |
    | 9 | base yaw rate wz | ``base_max_yaw_rate`` (1.0) | rad/s |

    ``"ee_velocity"`` (for learning agents): ``Box(-1, 1, (9,), float32)``, turned into joint
    velocities by damped-least-squares differential IK at the control rate, joint position and
    velocity limits respected, the impedance setpoint re-anchored on the measured joints, force
    limiting on the wrist F/T (``EEVelocityConfig``, defaults below):

    | index | command | scaling of +-1 | unit |
    |---|---|---|---|
    | 0-2 | hand (TCP) linear velocity, base axes, relative to the floor (the arm compensates the base) | ``max_linear_speed`` (0.1) | m/s |
    | 3-5 | hand angular velocity, base axes | ``max_angular_speed`` (0.5) | rad/s |
    | 6, 7 | base linear velocity vx, vy (base frame) | ``max_base_speed`` (0.1) | m/s |
    | 8 | base yaw rate wz | ``max_base_yaw_rate`` (0.2) | rad/s |

    The arm runs joint impedance inside MuJoCo at the physics rate (thesis sec. 2.2, eq. 5.51-5.52):
    tau = Kp (q_des - q) + Kd (qdot_cmd - qdot) + g(q) + c(q, qdot), where q_des integrates qdot_cmd
    (an ``intvelocity`` actuator), the damping term is a ``velocity`` actuator, their sum is clipped to
    tau_max by the joint's ``actfrcrange``, gravity is compensated by body ``gravcomp`` and Coriolis
    by ``qfrc_applied`` refreshed once per control step. The base tracks (vx, vy, wz) with a velocity
    servo (the base-frame command is rotated into the world once per control step).

    ## Observation space
    What the real robot measures (``Dict``; ``flat_obs=True`` concatenates in this order, 41 values):

    | key | shape | meaning | unit |
    |---|---|---|---|
    | arm_qpos | 7 | joint encoder positions | rad |
    | arm_qvel | 7 | joint velocities | rad/s |
    | arm_torque | 7 | measured joint torques (impedance + gravity + Coriolis) | N m |
    | base_pose | 3 | odometry (x, y, yaw) relative to the pose at reset | m, m, rad |
    | base_velocity | 3 | (vx, vy, wz) in the base frame | m/s, rad/s |
    | ee_pos_base | 3 | grasp frame (TCP) position in the base frame | m |
    | ee_quat_base | 4 | grasp frame orientation in the base frame (w, x, y, z) | - |
    | wrench_ee | 6 | external wrench exerted by the environment on the hand, from the wrist F/T sensor, compensated for the hand's weight, in the grasp frame, torque about the TCP | N, N m |
    | gripper_opening | 1 | distance between the finger pads (>= 0) | m |

    The grasp frame's z axis is the approach axis (into the handle), y the fingers' closing axis.
    Noise, bias and delay on the wrench and joint readings are set by ``SensorConfig`` (off by default).

    Optional exteroception (``EnvConfig.perception``, any subset; default none; ``door_gym.perception``):

    | key | shape, dtype | meaning | unit |
    |---|---|---|---|
    | lidar | 542 float32 | base scans at 0.2 m, front then rear scanner, 271 rays over 270 deg each (``LidarConfig``) | m (10 = no return) |
    | wrist_depth | (48, 64) float32 | hand camera depth image, z-depth (``DepthCameraConfig``) | m (0 = no return) |
    | head_rgb, wrist_rgb | (96, 128, 3) uint8 | mast and hand camera images, OpenGL (``RGBCameraConfig``) | - |

    ``flat_obs=True`` appends the lidar ranges after the 41 values; images need the ``Dict``
    observation. The ray-cast sensors never see the robot (its geoms are in group 2, cast with it off).

    ## Reward
    ``r = 10 (f_t - f_{t-1}) - 0.1 max(0, |F| - 20) / 100 - 0.01 |a|^2 / 10 + 10 [success] - 5 [failure]``
    with f the opening fraction and F the wrist force [N] (weights in ``RewardConfig``).
    ``info["reward_terms"]`` holds the terms ``progress``, ``force``, ``action``, ``success``, ``failure``;
    they sum to the reward exactly.

    ## Episode end
    Terminated on success or failure; truncated after ``EnvConfig.max_episode_time`` seconds (the
    registered v2 ids: 10-20 s, ``door_gym.registration``) at any ``control_dt``, or after
    ``max_episode_steps`` when ``gym.make`` is given one (it replaces the time limit; v1 ids: the
    registration's step count).
    Success is a *controlled* opening: the mechanism opened past ``success_position`` (per family:
    see ``door_gym.model.mechanisms``) while both finger pads still touch the handle
    (``SafetyConfig.success_requires_grasp``) and no limit was exceeded. Failures, checked in this
    order: ``grasp_lost`` (slip beyond ``max_slip`` or no pad contact for
    ``max_contact_loss_steps``), ``base_collision`` (base touches the mechanism or a wall),
    ``excessive_force`` (wrist force |F| above ``SafetyConfig.max_force``, 100 N),
    ``excessive_speed`` (handle speed above ``SafetyConfig.max_handle_speed``, 0.5 m/s) and
    ``physics_unstable``. Slamming a mechanism open therefore fails.

    ## Grasp misalignment (reset)
    The approach axis z_EE is turned from the face normal by phi about the fingers' closing axis,
    i.e. toward one end of the bar. The sign has a meaning fixed to the mechanism (not to the random
    finger orientation): phi > 0 turns the pull axis -z_EE toward the opening direction of a
    slider (sliding door, lid) and toward the hinge for a room door (where the handle's path
    turns); drawer, dishwasher and cabinet door are mirror-symmetric (see
    ``door_gym.reset.misalignment_side``). ``ResetConfig.misalignment`` (+-45 deg) and
    ``misalignment_side`` ("both", "open", "closed") set the draw; ``options["misalignment"]`` fixes it.

    ## Info (privileged ground truth, for evaluation and RL only)
    ``true_direction_world``/``true_direction_ee`` (unit vectors: slide axis, or door normal for
    hinges), ``mechanism_qpos``, ``opening_fraction``, ``slip`` [m], ``grasp_contacts`` (pads
    touching the handle, 0-2), ``manipulability`` sqrt(det(J J^T)), ``is_success``,
    ``failure_reason`` (None or one of ``FAILURE_REASONS``), ``peak_force`` [N], ``peak_lateral_force``
    [N] (the force component across the true opening direction) and ``peak_handle_speed`` [m/s]
    (maxima so far in the episode), ``handle_angle`` [rad] and ``latched`` (lever/knob handles: the
    handle's turn and whether the latch bolt still holds the panel; 0.0 and False for bars),
    ``handle_axis_ee`` (its hinge axis, positive = unlatching) and ``handle_lever_ee`` (hinge ->
    grasp point [m]), both in the grasp frame (zeros for bars),
    ``reward_terms``, ``family``; at reset
    also ``mechanism`` (the sampled parameters), ``misalignment`` [rad, signed as above],
    ``misalignment_side`` ("opening", "hinge" or "symmetric") and ``reset_tries``.
    ``EnvConfig.step_info="minimal"``: ``step`` returns only ``is_success``, ``failure_reason`` and
    ``opening_fraction`` (for vectorized training; the reset's info stays full).

    ``env.unwrapped.dt`` is the control period; ``model`` and ``data`` are the current MuJoCo
    model and data (a nominal scene from construction on, rebuilt by every reset; a scene of a
    structure seen before, the same family, handle and walls, is compiled into that structure's
    model object, so a model kept from an earlier episode may hold this episode's values:
    ``door_gym.model.scene.SceneCache``).

    ## Handles
    ``EnvConfig.handle_type``: ``"bar"`` (default), or on room and cabinet doors ``"lever"`` /
    ``"knob"``: the handle turns on its own spring-returned hinge about the face normal and drives a
    latch bolt that holds the panel closed (a real contact with a strike plate, 2 mm of play) until it
    is turned past a randomized ``latch_angle`` (ids ``RoomDoorLever``, ``RoomDoorKnob``,
    ``CabinetDoorKnob``; ``door_gym.model.mechanisms.build._add_turn_handle``).

    ## Walls (``WallConfig``, ``HallwayConfig``; the ids ``RoomDoorWall-v1``, ``SlidingDoorWall-v1``,
    ``RoomDoorHallway-v1``)
    A room door or sliding door can stand in a wall around its frame, a room door also at the end
    of a hallway (``door_gym.model.walls``; sizes drawn per episode). The arm and the base collide
    with walls; the base touching one is ``base_collision``. The reset's info then also holds
    ``wall_map``: the robot's map (a configured map, as from a 2-D laser scan at reset), not
    privileged: ``{"segments": (N, 2, 2), "free_normals": (N, 2)}`` in the odometry frame (the frame
    of ``base_pose``), see :meth:`wall_map`.

    ## Version history
    * v3: v2 at a 5 ms physics timestep (10 substeps, was 25 at 2 ms), the pads', friction's and end
      stops' contact settings rescaled to keep v2's contacts (``door_gym.model.timestep_scaling``).
    * v2: the time limit in seconds, millisecond resets, the ee action mode.
    * v1: controlled-opening success (force and speed limits), stiff end stops, walls and handles.
    * v0: first release.

    CHANGELOG.md has every change, with the measurements behind it.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None,
                 width: int = 640, height: int = 480, mechanism_sampler: Any = None, **overrides: Any) -> None:
        if config is not None and not isinstance(config, EnvConfig):
            raise ValueError(f"config must be an EnvConfig or None, got {type(config).__name__}")
        config = (config or EnvConfig()).with_overrides(**overrides) if overrides else (config or EnvConfig())
        # Without a display "human" cannot work: it is left out of this instance's render modes (so
        # Gymnasium's check_env tests only what can run here) and asking for it is a clear error.
        modes = [m for m in self.metadata["render_modes"] if m != "human" or display_available()]
        if render_mode is not None and render_mode not in modes:
            why = " (no display: DISPLAY/WAYLAND_DISPLAY unset; use 'rgb_array' headless)" if render_mode == "human" else ""
            raise ValueError(f"render_mode must be one of {modes} or None, got {render_mode!r}{why}")
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise ValueError(f"{name} must be a positive integer (pixels), got {value!r}")
        if mechanism_sampler is not None and not callable(mechanism_sampler):
            raise ValueError(f"mechanism_sampler must be callable (family, rng, randomization) -> MechanismParams, "
                             f"got {type(mechanism_sampler).__name__}")
        self.config = config
        #: (family, rng, randomization) -> MechanismParams; the task distribution of the mechanisms
        self.mechanism_sampler = mechanism_sampler if mechanism_sampler is not None else sample_params
        self.render_mode = render_mode
        self._width, self._height = int(width), int(height)
        self.metadata = {**self.metadata, "render_modes": modes, "render_fps": int(round(1.0 / config.sim.control_dt))}
        all_families = FAMILIES if config.handle_type == "bar" else TURN_HANDLE_FAMILIES
        self._families = (config.families or all_families) if config.family == "any" else (config.family,)
        self._action = action_config(config.action_mode, config.action_scale, config.ee).build(self)
        self.action_space = self._action.space
        inf = np.inf
        dict_space = spaces.Dict({
            "arm_qpos": spaces.Box(PANDA_Q_MIN.astype(np.float32) - 0.1, PANDA_Q_MAX.astype(np.float32) + 0.1, dtype=np.float32),
            "arm_qvel": spaces.Box(-inf, inf, (7,), np.float32),
            "arm_torque": spaces.Box(-inf, inf, (7,), np.float32),
            "base_pose": spaces.Box(-inf, inf, (3,), np.float32),
            "base_velocity": spaces.Box(-inf, inf, (3,), np.float32),
            "ee_pos_base": spaces.Box(-inf, inf, (3,), np.float32),
            "ee_quat_base": spaces.Box(-1.0, 1.0, (4,), np.float32),
            "wrench_ee": spaces.Box(-inf, inf, (6,), np.float32),
            "gripper_opening": spaces.Box(0.0, 0.1, (1,), np.float32),
        })
        #: the sensors of ``config.perception`` (``door_gym.perception``), observed after the proprioception
        self._perception = perception_sensors(self)
        dict_space = spaces.Dict({**dict_space.spaces, **perception_space(self._perception)})
        self._dict_space = dict_space
        if config.flat_obs:  # the proprioception, then the lidar ranges (images are refused by EnvConfig)
            keys = [k for k, _ in OBS_KEYS] + [k for k in dict_space.spaces if k not in OBS_SLICE]
            lo = np.concatenate([dict_space[k].low for k in keys])
            hi = np.concatenate([dict_space[k].high for k in keys])
            self.observation_space = spaces.Box(lo, hi, dtype=np.float32)
        else:
            self.observation_space = dict_space
        # Like Gymnasium's MujocoEnv, ``model``/``data`` exist from construction (a nominal scene of the
        # first family); every reset builds a new scene with the sampled mechanism and replaces them.
        self.mechanism: MechanismDescription | None = None
        #: this episode's walls (mechanism root frame; None without ``WallConfig.enabled``)
        self.walls: WallLayout | None = None
        self.model, self.mechanism = build_scene(config.robot, nominal_params(self._families[0]), np.zeros(3), 0.0,
                                                 config.sim.timestep, config.sim.impratio, end_stops=config.sim.end_stops)
        self._use_data(mujoco.MjData(self.model))
        mujoco.mj_forward(self.model, self.data)
        self._idx: SceneIndices | None = None
        self._episode_constants()
        #: each scene structure's spec and model, updated in place (``door_gym.model.scene.SceneCache``)
        self._scene_cache = SceneCache(_MAX_STRUCTURES)
        self._renderer = None
        self._viewer = None
        self._needs_reset = True
        met = config.max_episode_time
        #: the time limit in control steps (None: off); the last step ends at or past max_episode_time
        self._time_limit_steps = None if met is None else max(1, int(math.ceil(met / config.sim.control_dt - 1e-9)))

    @property
    def dt(self) -> float:
        """Control period [s] (``SimConfig.control_dt``): one ``step`` advances the simulation by it."""
        return self.config.sim.control_dt

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._needs_reset = True  # until this reset has placed the robot: a reset that raises leaves no episode to step
        super().reset(seed=seed)
        options = self._check_options(options)
        params = self._build_scene(options)
        self._place_robot(params.family, options.get("misalignment"))
        self._start_episode()
        obs = self._observation()
        info = self._info(terms=None, success=False, failure=None)
        info["mechanism"] = params
        info["misalignment"] = self._placement.misalignment
        info["misalignment_side"] = self._placement.misalignment_side
        info["reset_tries"] = self._placement.tries
        if self.walls is not None:
            info["wall_map"] = self.wall_map()
        return obs, info

    def wall_map(self) -> dict[str, np.ndarray]:
        """The robot's map of the walls (what a configured map, or a 2-D laser scan at reset, gives):
        ``{"segments": (N, 2, 2), "free_normals": (N, 2)}`` in the odometry frame (the base frame at
        reset, the frame of ``obs["base_pose"]``) [m]: each wall face a scan at base height sees, as
        two (x, y) end points, and the unit normal pointing from it into the free space. The door
        frame is the mechanism's, not in the map. Needs walls (``WallConfig.enabled``) and a reset."""
        if self.walls is None or not hasattr(self, "_base_pose0"):
            raise RuntimeError("wall_map() needs walls (WallConfig.enabled) and a reset")
        return segments_to_frame(self.walls, self._mech_pose[0], self._mech_pose[1], self._base_pose0)

    def _build_scene(self, options: dict[str, Any]) -> MechanismParams:
        """Draw the family, the mechanism (``mechanism_sampler``) and its world pose; compile the scene."""
        rng, cfg = self.np_random, self.config
        family = options.get("family") or self._families[int(rng.integers(len(self._families)))]
        params = options.get("mechanism") or self.mechanism_sampler(family, rng, cfg.randomization)
        if cfg.mechanism_overrides:
            params = dataclasses.replace(params, **dict(cfg.mechanism_overrides))
        if cfg.handle_type != "bar" and params.handle_type == "bar":
            params = sample_turn_handle(params, cfg.handle_type, rng, cfg.randomization)
        off = cfg.reset.mechanism_offset
        mech_pos = np.array([rng.uniform(-off, off), rng.uniform(-off, off), 0.0])
        mech_yaw = float(rng.uniform(*cfg.reset.mechanism_yaw))
        # walls are drawn only when enabled: the standard ids' draws (and trajectories) are unchanged
        self.walls = (sample_walls(params, cfg.walls, cfg.hallway, rng, cfg.robot.base_size[1] / 2)
                      if cfg.walls.enabled else None)
        self._mech_pose = (mech_pos, mech_yaw)
        self.model, self.mechanism = build_scene(cfg.robot, params, mech_pos, mech_yaw, cfg.sim.timestep, cfg.sim.impratio,
                                                 walls=self.walls, cache=self._scene_cache, end_stops=cfg.sim.end_stops)
        self._reuse_or_make_data()
        return params

    def _reuse_or_make_data(self) -> None:
        """Indices and ``MjData`` for the new model. The scene cache returns the same model object
        for a structure seen before (``SceneCache``): that object's last ``MjData`` (reset with
        ``mj_resetData``, which is what a new ``MjData`` starts from) and indices are reused, for
        up to ``_MAX_STRUCTURES`` model objects; anything else builds them anew."""
        m = self.model
        cache = self.__dict__.setdefault("_structures", {})
        hit = cache.get(id(m))
        if hit is not None and hit[0] is m:
            _, self._idx, self._turn_handle, data, self._sl, self._act_adr = hit
            mujoco.mj_resetData(m, data)
            self._use_data(data)
            return
        self._idx = SceneIndices.from_model(m, self.mechanism)
        self._turn_handle = turn_handle_indices(m, self.mechanism)
        self._use_data(mujoco.MjData(m))
        self._sl = _Slices(self._idx.robot)
        self._act_adr = as_slice(m.actuator_actadr[self._idx.robot.arm_p_act])
        cache.pop(id(m), None)
        cache[id(m)] = (m, self._idx, self._turn_handle, self.data, self._sl, self._act_adr)
        while len(cache) > _MAX_STRUCTURES:
            cache.pop(next(iter(cache)))

    def _use_data(self, data: mujoco.MjData) -> None:
        """``data`` as the env's ``MjData``, with the views of its arrays the step uses (``DataArrays``)."""
        self.data = data
        self._arrays = DataArrays(data)

    def _place_robot(self, family: str, misalignment: float | None) -> None:
        """The thesis's navigate-and-grasp stand-in (``door_gym.reset.place_robot``)."""
        try:
            self._placement = place_robot(self.model, self.data, self._idx, self.mechanism, self.config,
                                          self.np_random, misalignment=misalignment)
        except PlacementError as err:
            raise RuntimeError(f"reset: could not place the robot for {family}: {err}") from err
        if self.config.grasp == "weld":
            self._activate_weld()
        self._close_renderer()

    def _episode_constants(self) -> None:
        """What the step reads of ``config`` in the units it computes in, taken at each episode's start
        (an env may change its config between episodes: ``door_gym.variants``)."""
        config = self.config
        self._minimal_info = config.step_info == "minimal"
        self._n_substeps = config.sim.n_substeps
        self._max_qvel = float(config.termination.max_qvel)  # Python-float comparisons in _is_unstable
        noise = _ObservationNoise(config)
        self._obs_noise = noise if noise.parts else None

    def _start_episode(self) -> None:
        """Per-episode state: odometry origin, slices and buffers, sensor bias and delay line, peaks."""
        self._episode_constants()
        idx, d, rng, s = self._idx, self.data, self.np_random, self.config.sensors
        self._base_pose0 = d.qpos[idx.robot.base_qpos].copy()
        x0, y0, yaw0 = self._base_pose0
        self._odom_origin = (float(x0), float(y0), float(yaw0), float(np.cos(yaw0)), float(np.sin(yaw0)))
        self._quat_buf = np.empty(4)
        self._rot_base_t = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        self._rot_buf = np.empty((3, 3))
        self._jac_buf = np.zeros((6, self.model.nv))
        self._handle_in_grasp0 = self._handle_in_grasp().tolist()  # (3,) Python floats, for _slip
        self._wrench_bias = np.concatenate([
            rng.normal(0.0, s.wrench_bias_std[0], 3), rng.normal(0.0, s.wrench_bias_std[1], 3)])
        self._wrench_history = [self._wrench_ee_true()] * (s.wrench_delay_steps + 1)
        self._prev_fraction = self._opening_fraction()
        self._lever = self._handle_lever_arm()
        self._peak_force = 0.0
        self._peak_lateral_force = 0.0
        self._peak_speed = 0.0
        self._contact_loss_steps = 0
        self._steps = 0
        self._needs_reset = False

    @staticmethod
    def _check_options(options: Any) -> dict[str, Any]:
        if options is None:
            return {}
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; accepted: {list(RESET_OPTIONS)}")
        family = options.get("family")
        if family is not None and family not in FAMILIES:
            raise ValueError(f"options['family'] must be one of {FAMILIES}, got {family!r}")
        mech = options.get("mechanism")
        if mech is not None:
            if not isinstance(mech, MechanismParams):
                raise ValueError(f"options['mechanism'] must be a MechanismParams, got {type(mech).__name__}")
            if family is not None and mech.family != family:
                raise ValueError(f"options['mechanism'] is a {mech.family}, but options['family'] is {family!r}")
        mis = options.get("misalignment")
        if mis is not None and (isinstance(mis, bool) or not isinstance(mis, (int, float, np.floating, np.integer))
                                or not abs(float(mis)) <= np.pi / 2):
            raise ValueError(f"options['misalignment'] must be an angle in [-pi/2, pi/2] rad, got {mis!r}")
        return options

    def _handle_lever_arm(self) -> float:
        """Handle speed per unit joint speed: 1 for a slide, the handle's distance from the hinge axis."""
        if self.mechanism.joint_type == "slide":
            return 1.0
        d, jid = self.data, self._idx.mech_joint
        axis = d.xanchor[jid] - d.site_xpos[self._idx.handle_site]
        axis = axis - (axis @ d.xaxis[jid]) * d.xaxis[jid]
        return float(np.linalg.norm(axis))

    def _activate_weld(self) -> None:
        m, d, idx = self.model, self.data, self._idx
        eq = idx.weld_eq
        hb, ob = idx.robot.hand_body, idx.handle_body
        r1, r2 = d.xmat[hb].reshape(3, 3), d.xmat[ob].reshape(3, 3)
        # Weld data: anchor (3), relpos of body2 in body1 (3), relquat (4), torquescale.
        relpos = r1.T @ (d.xpos[ob] - d.xpos[hb])
        relquat = np.zeros(4)
        mujoco.mju_mat2Quat(relquat, (r1.T @ r2).flatten())
        m.eq_data[eq, 0:3] = 0.0
        m.eq_data[eq, 3:6] = relpos
        m.eq_data[eq, 6:10] = relquat
        m.eq_data[eq, 10] = 1.0
        d.eq_active[eq] = 1

    # ------------------------------------------------------------------- step
    def step(self, action):
        if self._needs_reset or self.data is None:
            raise RuntimeError("step() called before a successful reset() (never reset, the episode ended, or the last reset raised)")
        action = self._check_action(action)
        self._action.apply(self, action)
        mujoco.mj_step(self.model, self.data, nstep=self._n_substeps)
        self._steps += 1

        if self._is_unstable():
            fraction, wrench, force = self._prev_fraction, np.zeros(6), 0.0
            success, failure, contacts, slip = False, "physics_unstable", 0, None
        else:
            fraction = self._opening_fraction()
            wrench = self._wrench_ee_true()
            force = math.sqrt(wrench[0] ** 2 + wrench[1] ** 2 + wrench[2] ** 2)
            success, failure, contacts, slip = self._outcome(force)
        reward, terms = self._reward(fraction, force, action, success, failure)
        self._prev_fraction = fraction
        terminated = bool(success or failure is not None)
        if failure == "physics_unstable":
            obs = self._zero_observation()
            info = {"is_success": False, "failure_reason": failure, "reward_terms": terms, "family": self.mechanism.family}
        else:
            self._wrench_history.append(wrench)
            self._wrench_history.pop(0)
            obs = self._observation()
            if not self._minimal_info:
                info = self._info(terms, success, failure, contacts=contacts, slip=slip, fraction=fraction,
                                  force_ee=wrench[:3])
        if self._minimal_info:  # also after physics_unstable: the same three keys every step
            info = {"is_success": bool(success), "failure_reason": failure, "opening_fraction": fraction}
        truncated = not terminated and self._time_limit_steps is not None and self._steps >= self._time_limit_steps
        if terminated or truncated:
            self._needs_reset = True
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    @property
    def placement(self):
        """This episode's reset placement (``door_gym.reset.Placement``: base pose, arm posture, the
        drawn distance, lateral offset, yaw and misalignment, tries); None before the first reset."""
        return getattr(self, "_placement", None)

    @property
    def max_episode_time(self) -> float | None:
        """The env's own time limit [s] (``EnvConfig.max_episode_time``), None when off or replaced
        by a step limit (``gym.make(..., max_episode_steps=N)``, see :meth:`use_step_limit`)."""
        return None if self._time_limit_steps is None else self._time_limit_steps * self.dt

    def use_step_limit(self) -> None:
        """Turn the env's own time limit off: a ``TimeLimit`` wrapper of ``max_episode_steps`` takes
        over. ``gym.make`` calls this when it is given ``max_episode_steps`` (the step limit wins)."""
        self._time_limit_steps = None

    def _check_action(self, action) -> np.ndarray:
        raw = np.asarray(action)
        if raw.dtype.kind not in "biuf":  # complex (its imaginary part would be dropped), strings, objects
            raise ValueError(f"action must be real numbers, got {raw.dtype} values: {action!r}")
        action = raw.astype(np.float64, copy=False)
        n = self._action.size
        if action.shape != (n,):
            raise ValueError(f"action must have shape ({n},) in action_mode {self.config.action_mode!r}, got {action.shape}")
        if not all(map(math.isfinite, action.tolist())):
            raise ValueError(f"action must be finite (no NaN or inf), got {action}")
        return np.minimum(np.maximum(action, -1.0), 1.0)

    def _is_unstable(self) -> bool:
        d = self._arrays
        limit = self._max_qvel
        lo = -limit
        for v in d.qvel.tolist():  # NaN fails the comparison too
            if not lo <= v <= limit:
                return True
        return not all(map(math.isfinite, d.qpos.tolist())) or self.data.warning[_WARN_BADQACC].number > 0

    def _outcome(self, force: float) -> tuple[bool, str | None, int, float]:
        """(success, failure reason or None, pads on the handle, slip [m]) after a stable step;
        updates the episode's peaks and the contact-loss counter. See "Episode end" above."""
        d, idx = self._arrays, self._idx
        tc, sc = self.config.termination, self.config.safety
        contacts, base_hit = self._contacts()
        speed = abs(float(d.qvel[idx.mech_dof])) * self._lever
        self._peak_force = max(self._peak_force, force)
        self._peak_speed = max(self._peak_speed, speed)
        self._contact_loss_steps = self._contact_loss_steps + 1 if contacts == 0 else 0
        slip = self._slip()
        success = is_success(d.qpos[idx.mech_qpos], self.mechanism)
        failure = None
        if slip > tc.max_slip or self._contact_loss_steps >= tc.max_contact_loss_steps:
            failure = "grasp_lost"
        elif base_hit:
            failure = "base_collision"
        elif force > sc.max_force:
            failure = "excessive_force"
        elif speed > sc.max_handle_speed:
            failure = "excessive_speed"
        elif success and sc.success_requires_grasp and contacts < 2:
            success = False  # reached the opening without holding the handle: not yet a success
        return success and failure is None, failure, contacts, slip

    def _reward(self, fraction: float, force: float, action: np.ndarray, success: bool,
                failure: str | None) -> tuple[float, dict[str, float]]:
        """The reward and its terms (``RewardConfig``); the terms sum to the reward exactly."""
        rc = self.config.reward
        terms = {
            "progress": rc.progress_weight * (fraction - self._prev_fraction),
            "force": -rc.force_weight * max(0.0, force - rc.force_free) / 100.0,
            "action": -rc.action_weight * float(action @ action) / 10.0,
            "success": rc.success_bonus if success else 0.0,
            "failure": -rc.failure_penalty if failure is not None else 0.0,
        }
        return float(sum(terms.values())), terms

    # ------------------------------------------------------------ measurements
    def _opening_fraction(self) -> float:
        return float(opening_fraction(self._arrays.qpos[self._idx.mech_qpos], self.mechanism))

    def _handle_in_grasp(self) -> np.ndarray:
        d, idx = self._arrays, self._idx
        g = idx.robot.grasp_site
        rg = d.site_xmat[g].reshape(3, 3)
        return rg.T @ (d.site_xpos[idx.handle_site] - d.site_xpos[g])

    def _slip(self) -> float:
        (hx, hy, hz), (x0, y0, z0) = self._handle_in_grasp().tolist(), self._handle_in_grasp0
        dx, dy, dz = hx - x0, hy - y0, hz - z0
        return math.sqrt(dx * dx + dy * dy + dz * dz)

    def _contacts(self) -> tuple[int, bool]:
        """(number of pads touching the handle's body, base touching the mechanism or a wall)."""
        d = self.data
        if d.ncon == 0:
            return 0, False
        roles = self._idx.geom_contact_roles  # bit flags per geom (scene.CONTACT_ROLES)
        pad_l, pad_r, handle, base, blocks = _ROLE_PAD_L, _ROLE_PAD_R, _ROLE_HANDLE, _ROLE_BASE, _ROLE_BLOCKS
        seen = 0  # 1: left pad on the handle, 2: right pad on the handle, 4: base on the mechanism or a wall
        for g1, g2 in d.contact.geom.tolist():
            r1, r2 = roles[g1], roles[g2]
            if r1 & pad_l and r2 & handle or r2 & pad_l and r1 & handle:
                seen |= 1
            if r1 & pad_r and r2 & handle or r2 & pad_r and r1 & handle:
                seen |= 2
            if r1 & base and r2 & blocks or r2 & base and r1 & blocks:
                seen |= 4
        return (seen & 1) + (seen >> 1 & 1), bool(seen & 4)

    def _wrench_ee_true(self) -> np.ndarray:
        """External wrench on the hand in the grasp frame (torque about the TCP), weight removed."""
        d, r = self._arrays, self._idx.robot
        rs = d.site_xmat[r.ft_site].reshape(3, 3)
        sensordata = d.sensordata
        # MuJoCo's force/torque sensor reads what the flange (parent) exerts on the hand (child),
        # in the site frame. Quasi-statically, flange + weight + external = 0, so the external
        # wrench is minus the reading minus the hand's weight (inertial terms are neglected, as a
        # real F/T gravity compensation does). The 3-vector arithmetic is written out in Python
        # floats, operation for operation what numpy's elementwise form computes (weight (0, 0, w)).
        fx, fy, fz = (rs @ sensordata[r.ft_force_adr:r.ft_force_adr + 3]).tolist()
        tx, ty, tz = (rs @ sensordata[r.ft_torque_adr:r.ft_torque_adr + 3]).tolist()
        w = -9.81 * r.hand_subtree_mass
        f_w = (-fx - 0.0, -fy - 0.0, -fz - w)
        cx, cy, cz = d.subtree_com[r.hand_body].tolist()
        px, py, pz = d.site_xpos[r.ft_site].tolist()
        ax, ay, az = cx - px, cy - py, cz - pz  # (com - p_s) x weight
        t_w = (-tx - (ay * w - az * 0.0), -ty - (az * 0.0 - ax * w), -tz - (ax * 0.0 - ay * 0.0))
        gx, gy, gz = d.site_xpos[r.grasp_site].tolist()
        bx, by, bz = px - gx, py - gy, pz - gz  # (p_s - p_g) x f_w
        fx, fy, fz = f_w
        both = np.array((f_w, (t_w[0] + (by * fz - bz * fy), t_w[1] + (bz * fx - bx * fz), t_w[2] + (bx * fy - by * fx))))
        rg_t = d.site_xmat[r.grasp_site].reshape(3, 3).T
        out = np.empty(6)
        np.matmul(rg_t, both[0], out=out[:3])
        np.matmul(rg_t, both[1], out=out[3:])
        return out

    def measured_wrench(self) -> np.ndarray:
        """The wrist wrench as the robot measures it (6,): the delayed, biased reading of
        ``SensorConfig`` without its white noise, grasp frame [N, N m] (the ee controller's input)."""
        return self._wrench_history[0] + self._wrench_bias

    def _observation(self):
        d, r = self._arrays, self._idx.robot
        flat = np.empty(OBS_SIZE)  # filled in OBS_KEYS order, converted to float32 once
        sl = self._sl
        qpos = d.qpos
        flat[0:7] = qpos[sl.arm_qpos]
        flat[7:14] = d.qvel[sl.arm_dof]
        np.add(d.qfrc_actuator[sl.arm_dof], d.qfrc_gravcomp[sl.arm_dof], out=flat[14:21])
        flat[14:21] += d.qfrc_applied[sl.arm_dof]
        # the base pose and velocity in Python floats (the same IEEE arithmetic, without numpy's
        # per-scalar cost)
        bx, by, byaw = qpos[sl.base_qpos].tolist()
        x0, y0, yaw0, c0, s0 = self._odom_origin
        dx, dy = bx - x0, by - y0
        cb, sb = math.cos(byaw), math.sin(byaw)
        vx, vy, wz = d.qvel[sl.base_dof].tolist()
        pgx, pgy, pgz = d.site_xpos[r.grasp_site].tolist()
        ex, ey = pgx - bx, pgy - by
        flat[21:30] = (c0 * dx + s0 * dy, -s0 * dx + c0 * dy, (byaw - yaw0 + math.pi) % (2 * math.pi) - math.pi,
                       cb * vx + sb * vy, -sb * vx + cb * vy, wz,
                       cb * ex + sb * ey, -sb * ex + cb * ey, pgz)
        rb_t = self._rot_base_t  # the base yaw's rotation, transposed (its constant entries set once)
        rb_t[0, 0], rb_t[0, 1], rb_t[1, 0], rb_t[1, 1] = cb, sb, -sb, cb
        np.matmul(rb_t, d.site_xmat[r.grasp_site].reshape(3, 3), out=self._rot_buf)
        mujoco.mju_mat2Quat(self._quat_buf, self._rot_buf.reshape(9))
        flat[30:34] = self._quat_buf
        flat[34:40] = self.measured_wrench()  # the delayed, biased reading; its white noise below
        if self._obs_noise is not None:
            self._obs_noise.add_to(flat, self.np_random)
        # The width a gripper reports is never below its mechanical zero; the fingers' stiff stops
        # still let the 70 N grip press them ~0.05 mm past it.
        f0, f1 = r.finger_qpos
        flat[40] = max(0.0, qpos[f0] + qpos[f1])
        obs = flat.astype(np.float32)
        if self._perception:
            return self._with_perception(obs)
        if self.config.flat_obs:
            return obs
        return {k: obs[sl] for k, sl in OBS_SLICE.items()}

    def _with_perception(self, proprio: np.ndarray):
        """The proprioceptive observation plus the keys of ``config.perception``."""
        extra: dict[str, np.ndarray] = {}
        for sensor in self._perception:
            extra.update(sensor.read(self))
        if self.config.flat_obs:
            return np.concatenate([proprio] + list(extra.values()))
        out = {k: proprio[sl] for k, sl in OBS_SLICE.items()}
        out.update(extra)
        return out

    def _zero_observation(self):
        keys = [k for k, _ in OBS_KEYS] + [k for k in self._dict_space.spaces if k not in OBS_SLICE]
        obs = {k: np.zeros(self._dict_space[k].shape, self._dict_space[k].dtype) for k in keys}
        obs["ee_quat_base"][0] = 1.0
        return np.concatenate([obs[k] for k in keys]) if self.config.flat_obs else obs

    def base_wall_clearance(self) -> tuple[float, bool]:
        """(smallest signed distance [m] between the base's geoms and the walls, capped at 1 m;
        whether a base geom touches a wall now, from MuJoCo's contacts) for evaluation; (inf,
        False) without walls. Not used by the env itself."""
        idx, m, d = self._idx, self.model, self.data
        if idx is None or not idx.wall_geoms.size:
            return math.inf, False
        dist = min(mujoco.mj_geomDistance(m, d, int(g), int(w), 1.0, None)
                   for g in idx.robot.base_geoms for w in idx.wall_geoms)
        touch = False
        if d.ncon:
            g1, g2 = d.contact.geom[:, 0], d.contact.geom[:, 1]
            wall, base = idx.geom_is_wall, idx.geom_is_base
            touch = bool(((base[g1] & wall[g2]) | (base[g2] & wall[g1])).any())
        return float(dist), touch

    def manipulability(self) -> float:
        """sqrt(det(J J^T)) of the arm's 6x7 grasp-frame Jacobian (eq. 7.3, ``reset.arm_manipulability``)."""
        return arm_manipulability(self.model, self.data, self._idx, self._jac_buf)

    def _info(self, terms, success, failure, contacts=None, slip=None, fraction=None, force_ee=None) -> dict[str, Any]:
        d, idx = self._arrays, self._idx  # the ground-truth queries read these arrays as of an MjData
        direction = true_direction_world(self.model, d, self.mechanism, idx.mech_joint, idx.handle_site)
        rg = d.site_xmat[idx.robot.grasp_site].reshape(3, 3)
        direction_ee = rg.T @ direction
        if contacts is None:
            contacts, _ = self._contacts()
        ids = self._turn_handle
        angle, latched = handle_state(self.model, d, self.mechanism, ids)
        h_axis, h_pivot = handle_axis(self.model, d, self.mechanism, ids)
        if ids is not None:
            h_axis = rg.T @ h_axis
            h_pivot = rg.T @ (d.site_xpos[idx.robot.grasp_site] - h_pivot)
        if force_ee is not None:  # the force across the opening direction (what makes a grasp slip)
            lateral = force_ee - (force_ee @ direction_ee) * direction_ee
            self._peak_lateral_force = max(self._peak_lateral_force, math.sqrt(lateral @ lateral))
        return {
            "family": self.mechanism.family,
            "true_direction_world": direction,
            "true_direction_ee": direction_ee,
            "mechanism_qpos": float(d.qpos[idx.mech_qpos]),
            "opening_fraction": self._opening_fraction() if fraction is None else fraction,
            "slip": self._slip() if slip is None else slip,
            "grasp_contacts": int(contacts),
            "manipulability": self.manipulability(),
            "peak_force": self._peak_force,
            "peak_lateral_force": self._peak_lateral_force,
            "peak_handle_speed": self._peak_speed,
            "handle_angle": angle,
            "latched": latched,
            "handle_axis_ee": h_axis,
            "handle_lever_ee": h_pivot,
            "is_success": bool(success),
            "failure_reason": failure,
            "reward_terms": terms if terms is not None else {k: 0.0 for k in REWARD_TERMS},
        }

    # -------------------------------------------------------------- rendering
    def _camera(self) -> mujoco.MjvCamera:
        d, idx = self.data, self._idx
        cam = mujoco.MjvCamera()
        base = d.xpos[idx.robot.base_body]
        handle = d.site_xpos[idx.handle_site]
        cam.lookat[:] = 0.5 * (base + handle) + np.array([0, 0, 0.3])
        diff = handle - base
        cam.distance = 2.8
        cam.azimuth = float(np.degrees(np.arctan2(diff[1], diff[0]))) - 35.0
        cam.elevation = -25.0
        if self.walls is not None and self.walls.hallway_width is not None:  # look over the side walls
            cam.distance, cam.elevation = 3.2, -62.0
            cam.azimuth += 25.0
        return cam

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.data is None:
            raise RuntimeError("render() called before reset()")
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.model, self._height, self._width)
            self._renderer.update_scene(self.data, camera=self._camera())
            return self._renderer.render()
        if self._viewer is None:
            from mujoco import viewer as mujoco_viewer

            self._viewer = mujoco_viewer.launch_passive(self.model, self.data)
            cam = self._camera()
            self._viewer.cam.lookat[:] = cam.lookat
            self._viewer.cam.distance, self._viewer.cam.azimuth, self._viewer.cam.elevation = cam.distance, cam.azimuth, cam.elevation
        self._viewer.sync()
        return None

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def close(self) -> None:
        self._close_renderer()
        for sensor in self._perception:
            sensor.close()

    # -------------------------------------------------------------- pickling
    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["_viewer"] = None
        state["_structures"] = {}  # the reuse cache: rebuilt on demand (the same episodes, see _reuse_or_make_data)
        state["_arrays"] = None  # views of ``data``'s arrays: made again for the unpickled ``data``
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._arrays = DataArrays(self.data) if self.data is not None else None
