"""Configuration of the classical whole-body door-opening pipeline (Maljkovic, ETH 2021).

One frozen dataclass per concern, with the thesis's nominal values (sec. 7.1 for the
simulation study, ch. 8 for the real robot) as defaults. Bad values raise ``ValueError``
naming the offending field.

Time base
---------
The thesis's simulation study ran at ``1/240`` s per control iteration; the real robot (and
this project) at ``control_dt = 0.05`` s. Parameters that are *iteration counts* (``n_total``,
``probe_steps``) and *per-iteration rates* (``alpha_init``, ``alpha_regular`` of eq. 5.2, the
haptic step ``alpha`` of eq. 4.3, ``gamma`` of eq. 5.13) keep the thesis's per-iteration
meaning. To reproduce a 240 Hz thesis run over the same *physical* time, convert counts with::

    N_ours = round(N_thesis * (1/240) / control_dt)      # e.g. 1100 -> 92 at 0.05 s

The filter cut-off ``f_c = f0 = 1 / (50 * control_dt)`` (sec. 7.1) is relative to the sampling
rate (f_c / f_s = 1/50 at any period), so it scales with ``control_dt`` automatically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

Controller = Literal["c1", "c2", "c3", "c4"]
CONTROLLERS: tuple[str, ...] = ("c1", "c2", "c3", "c4")


def _positive(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{type(obj).__name__}.{name} must be a finite number > 0, got {value!r}")


def _in_closed_unit(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (0.0 <= value <= 1.0):
            raise ValueError(f"{type(obj).__name__}.{name} must lie in [0, 1], got {value!r}")


def _vector7(obj: object, name: str, positive: bool = False) -> None:
    value = np.asarray(getattr(obj, name), dtype=float)
    if value.shape != (7,) or not np.all(np.isfinite(value)):
        raise ValueError(f"{type(obj).__name__}.{name} must be 7 finite numbers, got {getattr(obj, name)!r}")
    if positive and np.any(value <= 0):
        raise ValueError(f"{type(obj).__name__}.{name} must be > 0 element-wise")


@dataclass(frozen=True)
class InitialEstimationConfig:
    """Initial direction estimation, ch. 3 (Algorithm 1)."""

    enabled: bool = False
    """Run the probing phase (sec. 7.1 turns it off and uses e0 = [0, 0, -1])."""
    n_x: int = 5
    """N_x, odd number of grid points on [-1, 1] along x_EE (eq. 3.1)."""
    n_y: int = 5
    """N_y, odd number of grid points on [-1, 1] along y_EE (eq. 3.1)."""
    probe_speed: float = 0.005
    """V [m/s], speed of each probing movement (ch. 8: 0.005)."""
    probe_steps: int = 3
    """N_m [iterations], length of each forth and each back movement (ch. 8: 3 at 0.05 s)."""
    force_reference: str = "max_end"
    """Reference of the weights (eq. 3.3): "start" = |F_start| as printed in the thesis; "max_end" =
    the largest |F_end| over all probes (our default: a compensated wrench reads ~0 N at rest, which
    makes every thesis weight 0; see ``initial_direction_from_probes``)."""

    def __post_init__(self) -> None:
        for name in ("n_x", "n_y"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 3 or value % 2 == 0:
                raise ValueError(f"InitialEstimationConfig.{name} must be an odd int >= 3, got {value!r}")
        _positive(self, "probe_speed")
        if self.force_reference not in ("start", "max_end"):
            raise ValueError(f"InitialEstimationConfig.force_reference must be 'start' or 'max_end', got {self.force_reference!r}")
        if not isinstance(self.probe_steps, int) or self.probe_steps < 1:
            raise ValueError(f"InitialEstimationConfig.probe_steps must be an int >= 1, got {self.probe_steps!r}")


@dataclass(frozen=True)
class OnlineEstimationConfig:
    """Online direction estimation, ch. 4 (Algorithm 2)."""

    alpha: float = 0.1
    """alpha [-], haptic update step per iteration (eq. 4.3; sec. 7.1: 0.1)."""
    mixing: float = 0.5
    """m [-], weight of the haptic estimate against the PCA one (eq. 4.19; sec. 7.1: 0.5)."""
    cutoff_hz: float | None = None
    """f_c [Hz] of the 2nd-order Butterworth filter; None means f0 = 1/(50 dt) (sec. 7.1)."""
    buffer_epsilon: float = 1e-4
    """epsilon [m], minimum EE displacement to log a new buffer point (eq. 4.5). Not given by
    the thesis; 0.1 mm is below one step at the slowest profile speed (0.005 m/s * 0.05 s)."""

    def __post_init__(self) -> None:
        _positive(self, "alpha")
        _in_closed_unit(self, "mixing")
        if self.cutoff_hz is not None:
            _positive(self, "cutoff_hz")
        if not (self.buffer_epsilon >= 0):
            raise ValueError(f"OnlineEstimationConfig.buffer_epsilon must be >= 0, got {self.buffer_epsilon!r}")

    def cutoff(self, control_dt: float) -> float:
        """f_c [Hz]: ``cutoff_hz`` or the nominal f0 = 1 / (50 control_dt) (sec. 7.1)."""
        return self.cutoff_hz if self.cutoff_hz is not None else 1.0 / (50.0 * control_dt)


@dataclass(frozen=True)
class VelocityProfileConfig:
    """Linear speed profile |v|(t), eq. 5.2-5.4, t in iterations."""

    v1: float = 0.025
    """v1 [m/s], start-up speed (sec. 7.1: 0.025; ch. 8: 0.005)."""
    v2: float = 0.1
    """v2 [m/s], regular speed, limit for t -> inf (sec. 7.1: 0.1; ch. 8: 0.01)."""
    alpha_init: float = 0.5
    """alpha_init [1/iteration], shape of the start-up arctan segment."""
    alpha_regular: float = 0.5
    """alpha_regular [1/iteration], shape of the regular arctan segment."""
    t0: int | None = None
    """t0 [iterations], switch point; None means floor(T_init / 3) with T_init = N_start-up."""

    def __post_init__(self) -> None:
        _positive(self, "v1", "v2", "alpha_init", "alpha_regular")
        if self.t0 is not None and (not isinstance(self.t0, int) or self.t0 < 0):
            raise ValueError(f"VelocityProfileConfig.t0 must be None or an int >= 0, got {self.t0!r}")


@dataclass(frozen=True)
class AngularPlannerConfig:
    """Angular velocity planner, eq. 5.5-5.6."""

    k: float = 0.2
    """k [1/s] (rad/s of omega per rad of misalignment), gain of eq. 5.6 (sec. 7.1: 0.2)."""
    theta_des: float = 0.0
    """theta_des [rad], desired residual angle between z_EE and -n (eq. 5.5: 0)."""

    def __post_init__(self) -> None:
        if not (self.k >= 0 and math.isfinite(self.k)):
            raise ValueError(f"AngularPlannerConfig.k must be a finite number >= 0, got {self.k!r}")
        if not (0.0 <= self.theta_des <= math.pi):
            raise ValueError(f"AngularPlannerConfig.theta_des must lie in [0, pi], got {self.theta_des!r}")


@dataclass(frozen=True)
class SplitterConfig:
    """Splitting of the EE velocity between arm and base, sec. 5.3."""

    controller: Controller = "c2"
    """c1 fixed base, c2 LCQP (5.30-5.39, piqp), c3 QCCO (5.14-5.16, SLSQP), c4 SOCP (5.17-5.29, clarabel)."""
    c1: float = 1.0
    """c1 [-], weight of the base-velocity term (eq. 5.16/5.30; sec. 7.1: 1)."""
    c2: float = 1.0
    """c2 [-], weight of the mid-range term (eq. 5.16/5.30; sec. 7.1: 1)."""
    beta: float = 0.5
    """beta [-], ||Delta|| <= beta |v|(k) (eq. 5.15; sec. 7.1: 0.5)."""
    r_lim: float = 0.1
    """R_lim [m], EE-to-base horizontal distance where lambda changes sign (eq. 5.9)."""
    lambda_rate: float = 0.1
    """alpha [1/m] of eq. 5.9 (sec. 7.1: 0.1)."""
    n_polygon: int = 32
    """N_p, sides of the polygon circumscribing the disk of eq. 5.15 (eq. 5.35-5.38)."""
    gamma: float = 0.01
    """gamma [-] of eq. 5.13, fraction of the way to mid-range per iteration. The thesis used
    0.5 on the real robot (ch. 8). At 0.05 s, 0.5 asks for 10 rad/s per rad of offset, which
    saturates qdot_max for any offset > 0.22 rad and makes J qdot_mid ~1 m/s, dwarfing
    |v| <= 0.1 m/s, so Delta always sits on the beta |v| bound. 0.01 is a 5 s time constant
    (dt / gamma): 0.2 rad/s per rad of offset, of the order of the task speed."""

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"SplitterConfig.controller must be one of {CONTROLLERS}, got {self.controller!r}")
        _positive(self, "c1", "c2", "beta", "lambda_rate")
        if not (self.r_lim >= 0):
            raise ValueError(f"SplitterConfig.r_lim must be >= 0, got {self.r_lim!r}")
        if not isinstance(self.n_polygon, int) or self.n_polygon < 3:
            raise ValueError(f"SplitterConfig.n_polygon must be an int >= 3, got {self.n_polygon!r}")
        if not (0.0 < self.gamma <= 1.0):
            raise ValueError(f"SplitterConfig.gamma must lie in (0, 1], got {self.gamma!r}")


PANDA_KP: tuple[float, ...] = (600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0)
PANDA_KD: tuple[float, ...] = (50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0)


@dataclass(frozen=True)
class JointQPConfig:
    """Joint velocities within hardware constraints, sec. 5.4."""

    kp: tuple[float, ...] = PANDA_KP
    """K_p [Nm/rad], diagonal of eq. 5.52 (franka_control joint impedance example)."""
    kd: tuple[float, ...] = PANDA_KD
    """K_d [Nm s/rad], diagonal of eq. 5.52."""
    regularization: float = 1e-6
    """epsilon [-], added as epsilon * I to J^T J (eq. 5.44) so the Hessian is positive definite:
    J is 6x7, so J^T J has rank <= 6 and the thesis's claim G > 0 does not hold."""
    use_acceleration_limits: bool = True
    """Include the acceleration bounds of eq. 5.48 in 5.49-5.50."""
    use_torque_limits: bool = True
    """Include the torque rows of eq. 5.53-5.55."""

    def __post_init__(self) -> None:
        _vector7(self, "kp", positive=True)
        _vector7(self, "kd", positive=True)
        if not (self.regularization > 0):
            raise ValueError(f"JointQPConfig.regularization must be > 0, got {self.regularization!r}")


@dataclass(frozen=True)
class RobotLimits:
    """Franka Emika Panda limits (manufacturer's published constants); symmetric velocity,
    acceleration and torque limits (min = -max)."""

    q_min: tuple[float, ...] = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
    """q_min [rad]."""
    q_max: tuple[float, ...] = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
    """q_max [rad]."""
    qdot_max: tuple[float, ...] = (2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100)
    """qdot_max [rad/s]."""
    qddot_max: tuple[float, ...] = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
    """qddot_max [rad/s^2]."""
    tau_max: tuple[float, ...] = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
    """tau_max [Nm]."""

    def __post_init__(self) -> None:
        for name in ("q_min", "q_max"):
            _vector7(self, name)
        for name in ("qdot_max", "qddot_max", "tau_max"):
            _vector7(self, name, positive=True)
        if np.any(np.asarray(self.q_min) >= np.asarray(self.q_max)):
            raise ValueError("RobotLimits.q_min must be < RobotLimits.q_max element-wise")

    @property
    def q_mid(self) -> np.ndarray:
        """bar q [rad] (7,), middle of the position range (eq. 5.12)."""
        return 0.5 * (np.asarray(self.q_min) + np.asarray(self.q_max))


@dataclass(frozen=True)
class ClassicalPolicyConfig:
    """Top-level configuration of the classical pipeline."""

    control_dt: float = 0.05
    """Delta T [s], control period (ch. 8 real robot; the PyBullet study used 1/240)."""
    n_total: int = 400
    """N_total [iterations] of the online loop (after probing)."""
    initial: InitialEstimationConfig = field(default_factory=InitialEstimationConfig)
    online: OnlineEstimationConfig = field(default_factory=OnlineEstimationConfig)
    profile: VelocityProfileConfig = field(default_factory=VelocityProfileConfig)
    angular: AngularPlannerConfig = field(default_factory=AngularPlannerConfig)
    splitter: SplitterConfig = field(default_factory=SplitterConfig)
    joint_qp: JointQPConfig = field(default_factory=JointQPConfig)
    limits: RobotLimits = field(default_factory=RobotLimits)

    def __post_init__(self) -> None:
        _positive(self, "control_dt")
        if not isinstance(self.n_total, int) or self.n_total < 10:
            raise ValueError(f"ClassicalPolicyConfig.n_total must be an int >= 10, got {self.n_total!r}")
        cutoff = self.online.cutoff(self.control_dt)
        if cutoff >= 0.5 / self.control_dt:
            raise ValueError(
                f"OnlineEstimationConfig.cutoff_hz must be below Nyquist 1/(2 control_dt), got {cutoff!r}"
            )

    @property
    def n_startup(self) -> int:
        """N_start-up [iterations] = floor(N_total / 10) (eq. 2.1); also L_buff (sec. 7.1)."""
        return self.n_total // 10

    @classmethod
    def tuned(cls) -> "ClassicalPolicyConfig":
        """The thesis's simulation values with the filter cut-off raised to f_c = 1/(20 Delta T)
        (2.5 f0; 1 Hz at 0.05 s).

        Why: the thesis's per-iteration parameters were chosen for its 240 Hz loop. At our 20 Hz
        the same f0 = 1/(50 Delta T) = 0.4 Hz lets the estimate turn ~12x slower in physical time
        while the pulling speed (v1, v2 in m/s) is unchanged, so the interaction force builds up
        before the estimate follows and the friction grasp slips. A faster filter restores the
        balance (measured in docs/policy.md); alpha stays 0.1."""
        base = cls()
        return replace(base, online=replace(base.online, cutoff_hz=1.0 / (20.0 * base.control_dt)))

    @classmethod
    def real_robot(cls) -> "ClassicalPolicyConfig":
        """Preset of the real-robot experiments (ch. 8): dt 0.05 s, N_total 500, v1 0.005,
        v2 0.01 m/s, gamma 0.5, initial estimation on with N_m = 3, V = 0.005 m/s."""
        base = cls()
        return replace(
            base,
            control_dt=0.05,
            n_total=500,
            initial=InitialEstimationConfig(enabled=True, probe_speed=0.005, probe_steps=3),
            profile=replace(base.profile, v1=0.005, v2=0.01),
            splitter=replace(base.splitter, gamma=0.5),
        )
