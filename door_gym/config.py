"""Configuration of a door_gym environment: one frozen dataclass per concern, SI units.

``gym.make("door_gym/Drawer-v1", **overrides)`` accepts any field of these dataclasses by name (for
example ``control_dt=0.1`` or ``grasp_force=50.0``) or a whole dataclass (``robot=RobotConfig(...)``);
unknown names raise ``ValueError``.

Sections that belong to one part of the env live next to its code and are imported here:
``WallConfig``/``HallwayConfig`` (``door_gym.model.walls``), the action modes' configs
(``door_gym.actions``) and the sensors' (``door_gym.perception``); ``RobotConfig`` (``door_gym.model.robot``).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from door_gym.actions import ACTION_MODES, EEVelocityConfig, JointVelocityConfig
from door_gym.model.end_stops import END_STOP_SOLIMP, END_STOP_SOLREF
from door_gym.model.mechanisms import FAMILIES, HALLWAY_FAMILIES, HANDLE_TYPES, TURN_HANDLE_FAMILIES, WALL_FAMILIES
from door_gym.model.robot import RobotConfig
from door_gym.model.walls import HallwayConfig, WallConfig
from door_gym.perception import PERCEPTION, DepthCameraConfig, LidarConfig, RGBCameraConfig
from door_gym.validation import check_real, check_reals


@dataclass(frozen=True)
class SimConfig:
    """Simulation timing and contact settings."""

    control_dt: float = 0.05
    """Control period Delta T [s] (the thesis's real-robot value); must be a multiple of ``timestep``."""
    timestep: float = 0.002
    """Physics timestep [s], at most 5 ms (the v3 ids: 5 ms, with ``door_gym.model.timestep_scaling``'s
    contact settings; a coarser step without them softens every contact)."""
    impratio: float = 10.0
    """Frictional-to-normal impedance ratio of the elliptic cones (stiffer friction, less creep); the v3 ids
    set 25 (``door_gym.model.timestep_scaling``)."""
    end_stop_solref: tuple[float, float] = END_STOP_SOLREF
    """MuJoCo solref (time constant [s], damping ratio [-]) of every joint limit (``door_gym.model.end_stops``)."""
    end_stop_solimp: tuple[float, float, float, float, float] = END_STOP_SOLIMP
    """MuJoCo solimp (d0, d_width, width [m], midpoint, power) of every joint limit."""

    def __post_init__(self) -> None:
        check_reals(self)
        object.__setattr__(self, "end_stop_solref", tuple(float(v) for v in self.end_stop_solref))
        object.__setattr__(self, "end_stop_solimp", tuple(float(v) for v in self.end_stop_solimp))
        if len(self.end_stop_solref) != 2 or not all(0 < v < math.inf for v in self.end_stop_solref):
            raise ValueError(f"end_stop_solref must be 2 finite values > 0 (time constant [s], damping ratio), "
                             f"got {self.end_stop_solref!r}")
        d0, dw, width, mid, power = self.end_stop_solimp if len(self.end_stop_solimp) == 5 else (0,) * 5
        if not (0 < d0 < 1 and 0 < dw < 1 and 0 < width < math.inf and 0 < mid < 1 and 1 <= power < math.inf):
            raise ValueError("end_stop_solimp must be (d0, d_width, width, midpoint, power) with d0, d_width and "
                             f"midpoint in (0, 1), width > 0 [m], power >= 1, got {self.end_stop_solimp!r}")
        if not 0 < self.timestep <= 0.005:
            raise ValueError(f"timestep must be in (0, 0.005] s, got {self.timestep}")
        if not self.control_dt >= self.timestep:
            raise ValueError(f"control_dt must be >= timestep ({self.timestep} s), got {self.control_dt}")
        n = self.control_dt / self.timestep
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f"control_dt ({self.control_dt}) must be a multiple of timestep ({self.timestep})")
        if self.impratio < 1:
            raise ValueError(f"impratio must be >= 1, got {self.impratio}")

    @property
    def n_substeps(self) -> int:
        return int(round(self.control_dt / self.timestep))

    @property
    def end_stops(self) -> tuple[tuple[float, float], tuple[float, ...]]:
        """(solref, solimp) of every joint limit, as ``build_scene`` takes them."""
        return self.end_stop_solref, self.end_stop_solimp


@dataclass(frozen=True)
class ResetConfig:
    """Initial state: the robot stands in front of the mechanism with the handle grasped.

    The base faces the mechanism (its x axis along the inward normal, turned by ``yaw``) with the
    handle ``distance`` ahead of its centre along the normal and ``lateral`` to the side. The hand's approach
    axis is turned by the grasp misalignment about the fingers' closing axis (for a vertical face with
    a horizontal bar: in the horizontal plane, between approach axis and door normal, as in the thesis).
    """

    distance: tuple[float, float] = (0.70, 0.85)
    """Handle-to-base-centre distance along the mechanism's normal [m]."""
    lateral: tuple[float, float] = (-0.10, 0.10)
    """Lateral offset of the base [m] (thesis: -0.1 to 0.1)."""
    yaw: tuple[float, float] = (-np.deg2rad(15), np.deg2rad(15))
    """Base yaw offset from facing the handle [rad] (thesis: -15 to 15 deg)."""
    misalignment: tuple[float, float] = (-np.deg2rad(45), np.deg2rad(45))
    """Grasp misalignment range [rad] (thesis: 45 deg), signed by the mechanism: positive turns the
    pull axis -z_EE toward the opening side of a slider (toward the hinge for a room door's bar;
    mirror-symmetric elsewhere), see ``door_gym.reset.misalignment_side``."""
    misalignment_side: str = "both"
    """``"both"``: phi drawn from ``misalignment`` as it is (two-sided, default); ``"open"``: |phi|
    (the pull axis starts with a component along the opening direction, the thesis's simulation
    setting); ``"closed"``: -|phi| (toward the closed side: a slider's first pull goes into its stop)."""
    mechanism_yaw: tuple[float, float] = (-np.pi, np.pi)
    """World yaw of the mechanism [rad], so that a policy cannot memorize world axes."""
    mechanism_offset: float = 2.0
    """Half side of the square [m] in which the mechanism's origin is placed."""
    joint_margin: float = 0.1
    """Required distance of every arm joint from its limits at the grasp [rad] (room to move)."""
    min_manipulability: float = 0.01
    """Floor on sqrt(det(J J^T)) at the grasp (thesis values are 0.03 to 0.08)."""
    max_tries: int = 50
    """Placement attempts before reset raises RuntimeError."""
    settle_time: float = 0.01
    """Time to close the fingers and let the contact settle [s] (v1: 0.3 s from 3 mm open; since v2
    the pads start 0.2 mm from the handle's faces and the grip settles within 5 physics steps: the
    wrist reads < 0.1 N at reset and 0 after one idle step on 40 seeds of every family)."""
    finger_gap: float = 0.0002
    """The finger pads start this far from the handle's faces before they close [m] (v1: 0.003)."""
    placement: str = "analytic"
    """How the grasp posture is found: ``"analytic"`` (v2: the Panda's analytic IK over a q7 grid,
    ``door_gym.reset.analytic_ik_candidates``) or ``"ik_search"`` (v1: damped least squares from
    seed postures, ``door_gym.reset.projected_ik``). The sampled base pose and misalignment are
    drawn alike; the arm posture and the redraw rate differ."""

    def __post_init__(self) -> None:
        check_reals(self)
        if self.placement not in ("analytic", "ik_search"):
            raise ValueError(f"placement must be 'analytic' or 'ik_search', got {self.placement!r}")
        if self.misalignment_side not in ("both", "open", "closed"):
            raise ValueError(f"misalignment_side must be 'both', 'open' or 'closed', got {self.misalignment_side!r}")
        for name in ("distance", "lateral", "yaw", "misalignment", "mechanism_yaw"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"{name} must be a (low, high) range with low <= high, got {(lo, hi)}")
        if self.distance[0] <= 0:
            raise ValueError(f"distance must be positive, got {self.distance}")
        if self.max_tries < 1:
            raise ValueError(f"max_tries must be >= 1, got {self.max_tries}")
        if not 0.0 <= self.finger_gap <= 0.02:
            raise ValueError(f"finger_gap must be in [0, 0.02] m, got {self.finger_gap!r}")
        if self.settle_time < 0 or self.joint_margin < 0 or self.min_manipulability < 0 or self.mechanism_offset < 0:
            raise ValueError("settle_time, joint_margin, min_manipulability and mechanism_offset must be >= 0")

    def draw_misalignment(self, rng: np.random.Generator) -> float:
        """One grasp misalignment [rad] from ``misalignment`` folded by ``misalignment_side``."""
        phi = float(rng.uniform(*self.misalignment))
        if self.misalignment_side == "open":
            return abs(phi)
        if self.misalignment_side == "closed":
            return -abs(phi)
        return phi


@dataclass(frozen=True)
class SensorConfig:
    """Measurement noise. Defaults are noise-free; the hard tasks turn noise, bias and delay on."""

    wrench_noise_std: tuple[float, float] = (0.0, 0.0)
    """White noise on the F/T reading, (force [N], torque [N m]) standard deviations."""
    wrench_bias_std: tuple[float, float] = (0.0, 0.0)
    """Per-episode constant bias of the F/T reading, (force [N], torque [N m]) standard deviations."""
    wrench_delay_steps: int = 0
    """Delay of the F/T reading in control steps."""
    joint_noise_std: float = 0.0
    """White noise on measured joint positions [rad] (velocities get noise_std / control_dt / 10)."""

    def __post_init__(self) -> None:
        check_reals(self)
        if min(self.wrench_noise_std) < 0 or min(self.wrench_bias_std) < 0 or self.joint_noise_std < 0:
            raise ValueError("noise and bias standard deviations must be >= 0")
        if self.wrench_delay_steps < 0:
            raise ValueError(f"wrench_delay_steps must be >= 0, got {self.wrench_delay_steps}")


@dataclass(frozen=True)
class RewardConfig:
    """Dense reward; ``info["reward_terms"]`` holds the terms, which sum to the reward.

    r = progress_weight * (f_t - f_{t-1}) - force_weight * max(0, |F| - force_free) / 100
        - action_weight * |a|^2 / 10 + success_bonus [on success] - failure_penalty [on failure]
    with f the opening fraction of the mechanism's full range and F the wrist force [N].

    What each term is for: ``progress`` is the task (a potential: it pays 10 for the whole range,
    whatever the path, and gives back what closing takes away); ``force`` discourages pressing
    harder than a gentle pull (the first 20 N are free, so opening a stiff mechanism is not
    punished; 100 N costs 0.08 a step); ``action`` is a small smoothness cost (at most 0.01 a step
    at full command, normalized by the action's length: |a|^2 / 10 of the 10 or 9 values);
    ``success`` pays for ending in a *controlled* opening (both pads still on the handle, no limit
    exceeded); ``failure`` charges any limit exceeded. A failure costs 5 while a slam (the
    classical action x30 in the joint mode) trips the force or speed limit within a few steps,
    having bought at most a few tenths of the range (0.05-0.3 of 10), so its return is negative
    (-5.0 to -5.3 on every family), below idling (0) and far below the classical policy (12-16):
    ``python -m door_gym_lab.reward_order`` measures the order in both action modes (docs/reward_order.md;
    in the ee mode with its default limits a saturated command is the thesis's pull speed and cannot
    slam; with limits that can (0.6 m/s) most slams fail, their median return is negative, though at v3's
5 ms a rare slam opens, docs/environment.md).
    """

    progress_weight: float = 10.0
    force_weight: float = 0.1
    force_free: float = 20.0
    """Force magnitude [N] below which no force penalty applies."""
    action_weight: float = 0.01
    success_bonus: float = 10.0
    failure_penalty: float = 5.0

    def __post_init__(self) -> None:
        check_reals(self)
        for f in dataclasses.fields(self):
            if getattr(self, f.name) < 0:
                raise ValueError(f"{f.name} must be >= 0, got {getattr(self, f.name)}")


@dataclass(frozen=True)
class TerminationConfig:
    """Failure thresholds."""

    max_slip: float = 0.03
    """Handle displacement relative to the grasp frame counted as a lost grasp [m]."""
    max_contact_loss_steps: int = 5
    """Consecutive control steps with neither pad touching the handle counted as a lost grasp."""
    max_qvel: float = 50.0
    """Any |qvel| above this [rad/s or m/s] is a physics instability."""

    def __post_init__(self) -> None:
        check_reals(self)
        if self.max_slip <= 0 or self.max_contact_loss_steps < 1 or self.max_qvel <= 0:
            raise ValueError("max_slip, max_contact_loss_steps and max_qvel must be positive")


@dataclass(frozen=True)
class SafetyConfig:
    """What counts as a controlled opening (v1). Exceeding a limit ends the episode as a failure.

    The force limit is the wrist force magnitude |F| (true, noise-free) of the interaction. Its
    default, 100 N, is the upper Cartesian collision threshold that libfranka's contact-rich examples
    and Franka-based door/drawer-opening setups configure (the Panda's reflex defaults, 20-25 N,
    would stop any door opening); it is also below the friction limit of the Franka Hand's grasp at
    its continuous force (2 pads x 70 N x mu 1 = 140 N), so a policy that respects it is not
    relying on the grasp failing gracefully.

    The speed limit bounds the handle's linear speed (the joint speed times the handle's distance
    from a hinge axis). 0.5 m/s is five times the thesis's regular pull speed (sec. 7.1: v2 = 0.1
    m/s) and well below a slam (full commands open a drawer at > 0.7 m/s on average).
    """

    max_force: float = 100.0
    """Interaction force limit [N]; above it: failure ``excessive_force``. ``inf`` disables it."""
    max_handle_speed: float = 0.5
    """Handle speed limit [m/s]; above it: failure ``excessive_speed``. ``inf`` disables it."""
    success_requires_grasp: bool = True
    """Success only while both finger pads touch the handle (the hand still holds it)."""

    def __post_init__(self) -> None:
        check_reals(self)
        if not self.max_force > 0 or not self.max_handle_speed > 0:
            raise ValueError(f"max_force and max_handle_speed must be > 0, got {self.max_force}, {self.max_handle_speed}")
        if not isinstance(self.success_requires_grasp, bool):
            raise ValueError(f"success_requires_grasp must be a bool, got {self.success_requires_grasp!r}")


#: The values of ``EnvConfig.step_info``.
STEP_INFO = ("full", "minimal")


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an environment instance."""

    family: str = "drawer"
    """Mechanism family, one of ``door_gym.FAMILIES``, or ``"any"`` (a family drawn per episode)."""
    families: tuple[str, ...] | None = None
    """With ``family="any"``: the families to draw from (default: all)."""
    randomization: float = 1.0
    """Scale of the mechanism's parameter randomization, 0 = nominal parameters, 1 = full ranges."""
    grasp: str = "friction"
    """``"friction"`` (default, can slip) or ``"weld"`` (an ideal fixed grasp, for ablations only)."""
    flat_obs: bool = False
    """Return a flat ``Box`` observation (for MLP policies) instead of a ``Dict``."""
    robot: RobotConfig = field(default_factory=RobotConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    reset: ResetConfig = field(default_factory=ResetConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    walls: WallConfig = field(default_factory=WallConfig)
    """The wall around a room door's / sliding door's frame (a bool is short for ``enabled``)."""
    hallway: HallwayConfig = field(default_factory=HallwayConfig)
    """A hallway in front of a room door (a bool is short for ``enabled``; implies the wall)."""
    mechanism_overrides: tuple[tuple[str, Any], ...] = ()
    """Fields of ``MechanismParams`` forced after sampling, e.g. (("spring_stiffness", 5.0),)."""
    handle_type: str = "bar"
    """``"bar"`` (a fixed grip bar), ``"lever"`` or ``"knob"`` (turned to release a latch; room and
    cabinet doors only: ``door_gym.model.mechanisms.sample_turn_handle``)."""
    action_mode: str = "joint_velocity"
    """``"joint_velocity"`` (10 values: arm joint velocities + base; the classical policy's) or
    ``"ee_velocity"`` (9 values: the hand's twist + base, differential IK inside the env; for
    learning agents). See ``door_gym.actions``."""
    action_scale: float = 1.0
    """Joint mode: the fraction of the joint and base speed limits that +-1 maps to, in (0, 1]."""
    ee: EEVelocityConfig = field(default_factory=EEVelocityConfig)
    """The ee mode's limits and differential IK (``door_gym.actions.EEVelocityConfig``)."""
    perception: tuple[str, ...] = ()
    """Exteroceptive observation keys, any subset of ``door_gym.perception.PERCEPTION``: ``"lidar"``
    (base scans), ``"wrist_depth"`` (hand depth image), ``"rgb"`` (``head_rgb``/``wrist_rgb``
    images); default none (the proprioceptive observation). ``flat_obs=True`` appends the lidar
    ranges; it cannot hold images."""
    lidar: LidarConfig = field(default_factory=LidarConfig)
    """The base scanners (``door_gym.perception.LidarConfig``), used with ``"lidar"`` in ``perception``."""
    wrist_depth: DepthCameraConfig = field(default_factory=DepthCameraConfig)
    """The hand depth camera (``door_gym.perception.DepthCameraConfig``)."""
    rgb: RGBCameraConfig = field(default_factory=RGBCameraConfig)
    """The RGB cameras (``door_gym.perception.RGBCameraConfig``)."""
    step_info: str = "full"
    """What ``step`` returns as ``info``: ``"full"`` (the ground truth listed in ``DoorEnv``'s "Info")
    or ``"minimal"`` (``is_success``, ``failure_reason`` and ``opening_fraction`` only; cheaper to
    compute and, above all, to send between processes: for vectorized training, e.g.
    ``gymnasium.vector.AsyncVectorEnv``). ``reset`` returns the full info either way. The oracle
    (``door_gym.oracle``) reads the full info."""
    max_episode_time: float | None = None
    """Episode length [s] after which the env truncates (``truncated=True``), at any ``control_dt``;
    None: no limit of the env's own. The registered ids set it (10-20 s); ``gym.make(id,
    max_episode_steps=N)`` replaces it with a limit of N steps."""

    def __post_init__(self) -> None:
        for name, cls in _SECTION_TYPES.items():
            value = getattr(self, name)
            if not isinstance(value, cls) and not (name in ("walls", "hallway") and isinstance(value, bool)):
                raise ValueError(f"{name} must be a {cls.__name__}" + (" or a bool" if name in ("walls", "hallway") else "")
                                 + f", got {value!r} ({type(value).__name__}); pass its fields by name instead, "
                                 f"e.g. gym.make(id, {_example_field(cls)}=...)")
        names = self.perception
        if isinstance(names, str) or not isinstance(names, (tuple, list)) or any(n not in PERCEPTION for n in names) \
                or len(set(names)) != len(names):
            raise ValueError(f"perception must be a tuple of distinct names from {PERCEPTION} (or empty), got {names!r}")
        object.__setattr__(self, "perception", tuple(n for n in PERCEPTION if n in names))  # canonical order
        if self.flat_obs and ("wrist_depth" in self.perception or "rgb" in self.perception):
            raise ValueError(f"flat_obs=True cannot hold images (perception={self.perception}); use the Dict "
                             "observation (SB3: MultiInputPolicy; door_gym.wrappers.DepthImageObservation)")
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.action_mode!r}")
        h, contact_tc = self.sim.timestep, min(float(self.robot.pad_solref[0]), self.sim.end_stop_solref[0])
        if contact_tc < 2.0 * h - 1e-12:
            warnings.warn(f"timestep {h} s with pad_solref {tuple(self.robot.pad_solref)} and end_stop_solref "
                          f"{self.sim.end_stop_solref}: MuJoCo clamps a contact's time constant to 2 x timestep, so "
                          f"these contacts are softer than their settings say; "
                          f"door_gym.model.timestep_scaling.contact_settings({h}) gives the settings that keep v2's "
                          "contacts at this timestep (the v3 ids use them)", UserWarning, stacklevel=2)
        JointVelocityConfig(action_scale=self.action_scale)  # validates action_scale
        if self.step_info not in STEP_INFO:
            raise ValueError(f"step_info must be one of {STEP_INFO}, got {self.step_info!r}")
        if self.max_episode_time is not None:
            check_real("EnvConfig", "max_episode_time", self.max_episode_time)
            if not self.max_episode_time > 0 or not np.isfinite(self.max_episode_time):
                raise ValueError(f"max_episode_time must be a positive number of seconds or None, got {self.max_episode_time!r}")
        if self.family != "any" and self.family not in FAMILIES:
            raise ValueError(f"family must be one of {FAMILIES} or 'any', got {self.family!r}")
        if self.families is not None:
            bad = [f for f in self.families if f not in FAMILIES]
            if bad or not self.families:
                raise ValueError(f"families must be a non-empty subset of {FAMILIES}, got {self.families}")
        check_real("EnvConfig", "randomization", self.randomization)
        if not isinstance(self.flat_obs, bool):
            raise ValueError(f"flat_obs must be a bool (True or False), got {self.flat_obs!r}")
        if not 0.0 <= self.randomization <= 1.0:
            raise ValueError(f"randomization must be in [0, 1], got {self.randomization}")
        if self.grasp not in ("friction", "weld"):
            raise ValueError(f"grasp must be 'friction' or 'weld', got {self.grasp!r}")
        if self.handle_type not in HANDLE_TYPES:
            raise ValueError(f"handle_type must be one of {HANDLE_TYPES}, got {self.handle_type!r}")
        if self.handle_type != "bar":
            fams = (self.families or TURN_HANDLE_FAMILIES) if self.family == "any" else (self.family,)
            bad = [f for f in fams if f not in TURN_HANDLE_FAMILIES]
            if bad:
                raise ValueError(f"handle_type {self.handle_type!r} needs families in {TURN_HANDLE_FAMILIES}, got {bad}")
        for name, cls in (("walls", WallConfig), ("hallway", HallwayConfig)):
            value = getattr(self, name)
            if isinstance(value, bool):  # walls=True is short for WallConfig(enabled=True)
                object.__setattr__(self, name, cls(enabled=value))
            elif not isinstance(value, cls):
                raise ValueError(f"{name} must be a {cls.__name__} or a bool, got {value!r}")
        if self.hallway.enabled and not self.walls.enabled:  # the hallway ends at the door's wall
            object.__setattr__(self, "walls", dataclasses.replace(self.walls, enabled=True))
        drawn = (self.families or FAMILIES) if self.family == "any" else (self.family,)
        for name, allowed in (("walls", WALL_FAMILIES), ("hallway", HALLWAY_FAMILIES)):
            bad = [f for f in drawn if f not in allowed]
            if getattr(self, name).enabled and bad:
                raise ValueError(f"{name}.enabled needs families in {allowed}, got {bad} (family={self.family!r})")

    _SECTIONS = ("robot", "sim", "reset", "sensors", "reward", "termination", "safety", "walls", "hallway", "ee",
                 "lidar", "wrist_depth", "rgb")

    def with_overrides(self, **overrides: Any) -> "EnvConfig":
        """Return a copy with fields replaced by name, searching this class and its sections."""
        top: dict[str, Any] = {}
        per_section: dict[str, dict[str, Any]] = {s: {} for s in self._SECTIONS}
        top_names = {f.name for f in dataclasses.fields(self)}
        for key, value in overrides.items():
            if key in top_names:
                top[key] = value
                continue
            owners = [s for s in self._SECTIONS if key in {f.name for f in dataclasses.fields(getattr(self, s))}]
            if not owners:
                raise ValueError(f"unknown configuration field {key!r}")
            if len(owners) > 1:
                raise ValueError(f"configuration field {key!r} exists in several sections {owners}; "
                                 f"pass the section instead, e.g. {owners[0]}=dataclasses.replace(...)")
            per_section[owners[0]][key] = _as_tuples(value)  # a JSON list is a tuple field's value
        for s in ("walls", "hallway"):  # a bool section (walls=True) plus its fields (extent=...)
            if isinstance(top.get(s), bool):
                top[s] = dataclasses.replace(getattr(self, s), enabled=top[s])
        replaced = {s: dataclasses.replace(top.get(s, getattr(self, s)), **kv) for s, kv in per_section.items() if kv}
        if "mechanism_overrides" in top and isinstance(top["mechanism_overrides"], dict):
            top["mechanism_overrides"] = tuple(sorted(top["mechanism_overrides"].items()))
        return dataclasses.replace(self, **{**top, **replaced})


def _as_tuples(value: Any) -> Any:
    """``value`` with every list turned into a tuple, nested ones too (the config's sequence fields
    are tuples; JSON and command lines give lists)."""
    if isinstance(value, list):
        return tuple(_as_tuples(v) for v in value)
    return value


#: Section name -> its dataclass (``EnvConfig`` checks each section's kind).
_SECTION_TYPES: dict[str, type] = {
    "robot": RobotConfig, "sim": SimConfig, "reset": ResetConfig, "sensors": SensorConfig, "reward": RewardConfig,
    "termination": TerminationConfig, "safety": SafetyConfig, "walls": WallConfig, "hallway": HallwayConfig,
    "ee": EEVelocityConfig, "lidar": LidarConfig, "wrist_depth": DepthCameraConfig, "rgb": RGBCameraConfig,
}


def _example_field(cls: type) -> str:
    return dataclasses.fields(cls)[0].name
