"""Configuration of the classical whole-body door-opening pipeline (Maljkovic, ETH 2021).

One frozen dataclass per concern; its field defaults are the default policy (v2.4), so
``ClassicalPolicyConfig()`` and e.g. ``RecoveryConfig()`` say what the shipped pipeline does. Bad
values raise ``ValueError`` naming the offending field. The control laws live in their modules
(``policies.force_regulation``, ``policies.velocity_profile``, ...); these classes are data.

Presets
-------
* ``ClassicalPolicyConfig()`` (the default, v2): every time constant in physical units (seconds,
  Hz, rad/s), so the behaviour does not depend on the control period, plus the v2 modules the
  thesis does not have: unlatching, the probing search before the first pull and blocked-pull
  recovery, force regulation with lateral and rotational compliance, a force-proportional haptic
  step, mechanism-type awareness (the angular planner only on revolute mechanisms), the joint-limit
  horizon, sensor-fault safe stops and wall avoidance. docs/policy.md gives the measurement behind
  each deviation.
* ``ClassicalPolicyConfig.thesis(control_dt)``: the values printed in sec. 7.1 (the study runs it at
  the thesis's 1/240 s), converted to physical units at ``control_dt``; the v2 modules off except
  sensor faults and walls (see its docstring).
* ``ClassicalPolicyConfig.real_robot()``: ch. 8.
* ``ClassicalPolicyConfig.tuned()``: the v0 tuned preset (thesis values, f_c = 1/(20 dt)).
* Previous releases (v2.3, v2.2) for comparisons: ``experiments/policy_releases`` (not the library).

Units
-----
One unit per parameter, physical: the thesis's per-iteration numbers are rates here
(``haptic_rate`` for eq. 4.3's alpha, ``rate_init``/``rate_regular`` for eq. 5.2's alpha_init and
alpha_regular, ``mid_range_rate`` for eq. 5.13's gamma, ``probe_time`` for N_m, ``cutoff_hz`` for
f_c). The per-iteration value is computed where it is used, from the control period:
``OnlineEstimationConfig.haptic_step(dt)``, ``SplitterConfig.gamma(dt)``,
``InitialEstimationConfig.probe_steps(dt)``, ``policies.velocity_profile.VelocityProfile``.
``thesis(control_dt)`` converts the printed numbers with :func:`per_second`, exactly (rate * dt
is the printed float). The thesis tuned them for its 240 Hz loop; at 20 Hz the same per-iteration
numbers mean a ~12x slower estimator in physical time.

The online loop's length, start-up and buffer are times too (``duration``, ``startup_time``,
``buffer_time`` [s]); ``thesis()`` sets them from the printed N_total with N_start-up = floor(N_total
/ 10) = L_buff (eq. 2.1, sec. 7.1, :func:`thesis_loop`), and ``with_total_iterations(n)`` changes
N_total by the same rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from door_gym.model import panda as _panda

Controller = Literal["c1", "c2", "c3", "c4"]
CONTROLLERS: tuple[str, ...] = ("c1", "c2", "c3", "c4")


def _positive(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{type(obj).__name__}.{name} must be a finite number > 0, got {value!r}")


def per_second(per_iteration: float, control_dt: float) -> float:
    """The rate [1/s] whose per-iteration value at ``control_dt`` is ``per_iteration`` *exactly*:
    ``per_second(a, dt) * dt == a`` in floating point (the nearest float to a / dt, nudged by an ulp
    where the product would round off), so a preset given per iteration (the thesis's) runs with
    the printed number itself."""
    rate = per_iteration / control_dt
    for _ in range(4):
        product = rate * control_dt
        if product == per_iteration:
            return rate
        rate = math.nextafter(rate, math.inf if product < per_iteration else -math.inf)
    raise ValueError(f"no rate gives {per_iteration!r} per iteration at control_dt={control_dt!r}")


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
    probe_time: float = 0.15
    """[s] length of each forth and each back movement: N_m = probe_time / dt iterations
    (:meth:`probe_steps`; ch. 8: N_m = 3 at 0.05 s, i.e. 0.15 s)."""
    settle_time: float = 0.25
    """[s] wait (zero command) before each probe's |F_start| is read, so the previous probe's
    back-movement transient has decayed (thesis: none)."""
    force_reference: str = "max_end"
    """Reference of the weights (eq. 3.3): "start" = |F_start| as printed in the thesis; "max_end" =
    the largest |F_end| over all probes (our default: a compensated wrench reads ~0 N at rest, which
    makes every thesis weight 0; see ``initial_direction_from_probes``)."""

    def __post_init__(self) -> None:
        for name in ("n_x", "n_y"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 3 or value % 2 == 0:
                raise ValueError(f"InitialEstimationConfig.{name} must be an odd int >= 3, got {value!r}")
        _positive(self, "probe_speed", "probe_time")
        if not (isinstance(self.settle_time, (int, float)) and self.settle_time >= 0):
            raise ValueError(f"InitialEstimationConfig.settle_time must be >= 0, got {self.settle_time!r}")
        if self.force_reference not in ("start", "max_end"):
            raise ValueError(f"InitialEstimationConfig.force_reference must be 'start' or 'max_end', got {self.force_reference!r}")

    def probe_steps(self, control_dt: float) -> int:
        """N_m [iterations] of Algorithm 1 at the control period: round(probe_time / dt), at least 1."""
        return max(1, int(round(self.probe_time / control_dt)))


@dataclass(frozen=True)
class OnlineEstimationConfig:
    """Online direction estimation, ch. 4 (Algorithm 2)."""

    haptic_rate: float = 2.0
    """[rad/s] haptic update step per second: eq. 4.3's alpha = haptic_rate * dt per iteration
    (:meth:`haptic_step`; sec. 7.1: alpha 0.1 at 1/240 s, i.e. 24 rad/s)."""
    haptic_force_ref: float = 10.0
    """F_ref [N]: with > 0 the haptic step is proportional to the lateral force,
    alpha_k = alpha * min(1, |P F| / F_ref), instead of eq. 4.3's unit step (0: thesis)."""
    mixing: float = 0.5
    """m [-], weight of the haptic estimate against the PCA one (eq. 4.19; sec. 7.1: 0.5)."""
    cutoff_hz: float = 1.0
    """f_c [Hz] of the 2nd-order Butterworth filter (sec. 7.1: f0 = 1/(50 dt), 4.8 Hz at 1/240 s)."""
    buffer_epsilon: float = 1e-4
    """epsilon [m], minimum EE displacement to log a new buffer point (eq. 4.5). Not given by
    the thesis; 0.1 mm is below one step at the slowest profile speed (0.005 m/s * 0.05 s)."""

    def __post_init__(self) -> None:
        _positive(self, "haptic_rate")
        if not (isinstance(self.haptic_force_ref, (int, float)) and self.haptic_force_ref >= 0):
            raise ValueError(f"OnlineEstimationConfig.haptic_force_ref must be >= 0, got {self.haptic_force_ref!r}")
        _in_closed_unit(self, "mixing")
        _positive(self, "cutoff_hz", "cutoff_scale")
        if not (self.buffer_epsilon >= 0):
            raise ValueError(f"OnlineEstimationConfig.buffer_epsilon must be >= 0, got {self.buffer_epsilon!r}")

    cutoff_scale: float = 1.0
    """The filter runs at cutoff_scale * ``cutoff_hz``; the thesis's sweep of sec. 7.1.4 uses 0.5, 1, 1.5."""

    @property
    def cutoff(self) -> float:
        """f_c [Hz] the filter runs at: ``cutoff_scale`` x ``cutoff_hz``."""
        return self.cutoff_scale * self.cutoff_hz

    def haptic_step(self, control_dt: float) -> float:
        """alpha [-] of eq. 4.3, the haptic step per iteration: haptic_rate * dt."""
        return self.haptic_rate * control_dt


@dataclass(frozen=True)
class VelocityProfileConfig:
    """Linear speed profile |v|(t), eq. 5.2-5.4 (``policies.velocity_profile``; t in iterations there,
    the arctan rates per iteration = the rates below x dt, t0 = floor(T_init / 3) as in sec. 7.1)."""

    v1: float = 0.025
    """v1 [m/s], start-up speed (sec. 7.1: 0.025; ch. 8: 0.005)."""
    v2: float = 0.1
    """v2 [m/s], regular speed, limit for t -> inf (sec. 7.1: 0.1; ch. 8: 0.01)."""
    rate_init: float = 10.0
    """[1/s] shape of the start-up arctan segment: eq. 5.2's alpha_init = rate_init * dt per
    iteration (sec. 7.1: 0.5 at 1/240 s, i.e. 120 1/s)."""
    rate_regular: float = 10.0
    """[1/s] shape of the regular arctan segment: alpha_regular = rate_regular * dt (sec. 7.1: 0.5)."""

    def __post_init__(self) -> None:
        _positive(self, "v1", "v2", "rate_init", "rate_regular")


@dataclass(frozen=True)
class AngularPlannerConfig:
    """Angular velocity planner, eq. 5.5-5.6."""

    k: float = 0.1
    """k [1/s] (rad/s of omega per rad of misalignment), gain of eq. 5.6 (sec. 7.1: 0.2). 0.1: tuning
    seeds 0-49 of room door, cabinet door and dishwasher opened 148/150 against 143/150 at 0.2,
    139/150 at 0.35, 136/150 at 0.5, 121/150 with k = 0."""
    theta_des: float = 0.0
    """theta_des [rad], desired residual angle between z_EE and -n (eq. 5.5: 0)."""

    def __post_init__(self) -> None:
        if not (self.k >= 0 and math.isfinite(self.k)):
            raise ValueError(f"AngularPlannerConfig.k must be a finite number >= 0, got {self.k!r}")
        if not (0.0 <= self.theta_des <= math.pi):
            raise ValueError(f"AngularPlannerConfig.theta_des must lie in [0, pi], got {self.theta_des!r}")


@dataclass(frozen=True)
class UnlatchConfig:
    """Turning a lever/knob before the pull, under torque sensing (v2; ``policies.unlatch``)."""

    enabled: bool = True
    turn_rate: float = 0.3
    """[rad/s] rate of the turn about the turning axis."""
    block_torque: float = 1.5
    """[N m] torque about z_EE against the turn (above the phase's start) that means resisted."""
    early_torque: float = 0.6
    """[N m] before ``free_angle`` a handle resists its turn by less than early_torque +
    max_stiffness * turn (measured: <= 0.5 N m over the first 10 deg; a light slider's bar twisted
    in the grip: ~1.1 N m at 4 deg)."""
    max_stiffness: float = 2.0
    """[N m/rad] see ``early_torque``."""
    settle_time: float = 0.2
    """[s] of turning in a sense before the early test applies (the axis adapts first)."""
    free_angle: float = math.radians(10.0)
    """[rad] a handle that turned this far before resisting turns: resisted now = at its stop."""
    max_angle: float = math.radians(100.0)
    """[rad] stop turning here in any case (treated as released)."""
    max_time: float = 8.0
    """[s] give up (and pull anyway) after this long."""
    force_damping: float = 400.0
    """[N s/m] translational admittance: hand velocity = force change / this."""
    max_tilt: float = math.radians(35.0)
    """[rad] the turning axis stays within this cone about z_EE."""
    axis_gain: float = 0.2
    """[1/(N m)] per step: the turning axis tilts away from the torque across it, a += gain s tau_perp."""
    max_speed: float = 0.06
    """[m/s] bound on the admittance's hand speed."""
    filter_gain: float = 0.5
    """Exponential smoothing gain (per control step, in (0, 1]) on the wrench the phase decides on."""

    def __post_init__(self) -> None:
        if not 0.0 < self.filter_gain <= 1.0:
            raise ValueError(f"UnlatchConfig.filter_gain must lie in (0, 1], got {self.filter_gain!r}")
        for name in ("turn_rate", "block_torque", "free_angle", "max_angle", "max_time", "force_damping",
                     "axis_gain", "max_speed", "max_tilt", "max_stiffness", "settle_time", "early_torque"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"UnlatchConfig.{name} must be a finite number > 0, got {v!r}")
        if self.free_angle >= self.max_angle:
            raise ValueError(f"UnlatchConfig.free_angle must be below max_angle, got {self.free_angle} >= {self.max_angle}")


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
    mid_range_rate: float = 0.2
    """[1/s] the joints' pull toward mid-range: eq. 5.13's gamma (fraction of the way per iteration)
    = min(1, mid_range_rate * dt) (:meth:`gamma`). The thesis used gamma 0.5 on the real robot
    (ch. 8; 10 1/s at 0.05 s): that asks for 10 rad/s per rad of offset, which saturates qdot_max
    for any offset > 0.22 rad and makes J qdot_mid ~1 m/s, dwarfing |v| <= 0.1 m/s, so Delta always
    sits on the beta |v| bound. 0.2 1/s is a 5 s time constant: 0.2 rad/s per rad of offset, of the
    order of the task speed (the ``thesis()`` preset's 0.01 per iteration)."""
    lcqp_backend: str = "projection"
    """How c2's LCQP (eq. 5.30-5.39) is solved: "projection" (v2.3 default; its G is isotropic, so
    the minimizer is the closed-form projection of G^-1 a onto the polygon) or "piqp" (the QP
    solver, v1-v2.2). Same minimizer within piqp's tolerance (~1e-8)."""

    socp_backend: str = "exact"
    """How c4's SOCP (eq. 5.17-5.29) is solved: "exact" (v2.3 default; the 2-D problem's minimizer in
    closed form or by Newton's method along the disk's circle, certified by its KKT conditions,
    clarabel where not certified) or "clarabel" (the conic solver, v1-v2.2)."""

    def __post_init__(self) -> None:
        _positive(self, "mid_range_rate")
        if self.socp_backend not in ("exact", "clarabel"):
            raise ValueError(f"SplitterConfig.socp_backend must be 'exact' or 'clarabel', got {self.socp_backend!r}")
        if self.lcqp_backend not in ("projection", "piqp"):
            raise ValueError(f"SplitterConfig.lcqp_backend must be 'projection' or 'piqp', got {self.lcqp_backend!r}")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"SplitterConfig.controller must be one of {CONTROLLERS}, got {self.controller!r}")
        _positive(self, "c1", "c2", "beta", "lambda_rate")
        if not (self.r_lim >= 0):
            raise ValueError(f"SplitterConfig.r_lim must be >= 0, got {self.r_lim!r}")
        if not isinstance(self.n_polygon, int) or self.n_polygon < 3:
            raise ValueError(f"SplitterConfig.n_polygon must be an int >= 3, got {self.n_polygon!r}")

    def gamma(self, control_dt: float) -> float:
        """gamma [-] of eq. 5.13 per iteration: min(1, mid_range_rate * dt)."""
        return min(1.0, self.mid_range_rate * control_dt)


# The Panda's gains and limits come from door_gym's robot description (one source; door_gym.model.panda).
PANDA_KP: tuple[float, ...] = tuple(float(v) for v in _panda.PANDA_KP)
PANDA_KD: tuple[float, ...] = tuple(float(v) for v in _panda.PANDA_KD)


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
    limit_margin: float = 0.0
    """[rad] the position bounds of eq. 5.46 lie this far inside q_min, q_max (thesis: 0)."""
    limit_horizon: float | None = 0.25
    """[s] eq. 5.46 with this time in place of Delta T, (q_min + margin - q) / T: a joint
    approaches its limit at most at (distance / T), slowing down as it nears it, instead of
    reaching it in one control step (None: Delta T, as printed). Values below Delta T act as Delta T.
    0.25 s (v2.2): with the printed rows an arm joint ran into its hard stop at up to 1.8 rad/s (a
    one-step 283 N spike on the wrist, the room door's remaining excessive_force failures: tuning
    seeds base 8, 2 of 30; 30/30 with the horizon)."""
    solver: str = "active_set"
    """How the QP is solved: "active_set" (v2.3 default: Kp dt + Kd is diagonal, so each torque row
    is an interval on one joint and the QP is box-constrained; ``policies.joint_qp.solve_box_qp``,
    exact, with piqp as the fallback) or "piqp" (piqp with the torque rows, v1-v2.2). Same
    minimizer within piqp's tolerance."""

    def __post_init__(self) -> None:
        if self.solver not in ("active_set", "piqp"):
            raise ValueError(f"JointQPConfig.solver must be 'active_set' or 'piqp', got {self.solver!r}")
        _vector7(self, "kp", positive=True)
        _vector7(self, "kd", positive=True)
        if not (self.regularization > 0):
            raise ValueError(f"JointQPConfig.regularization must be > 0, got {self.regularization!r}")
        if not (isinstance(self.limit_margin, (int, float)) and 0.0 <= self.limit_margin <= 0.2):
            raise ValueError(f"JointQPConfig.limit_margin must be in [0, 0.2] rad, got {self.limit_margin!r}")
        if self.limit_horizon is not None and not (math.isfinite(self.limit_horizon) and self.limit_horizon > 0):
            raise ValueError(f"JointQPConfig.limit_horizon must be None or a finite number > 0 [s], got {self.limit_horizon!r}")


@dataclass(frozen=True)
class RobotLimits:
    """Franka Emika Panda limits (manufacturer's published constants); symmetric velocity,
    acceleration and torque limits (min = -max)."""

    q_min: tuple[float, ...] = tuple(float(v) for v in _panda.PANDA_Q_MIN)
    """q_min [rad]."""
    q_max: tuple[float, ...] = tuple(float(v) for v in _panda.PANDA_Q_MAX)
    """q_max [rad]."""
    qdot_max: tuple[float, ...] = tuple(float(v) for v in _panda.PANDA_QDOT_MAX)
    """qdot_max [rad/s]."""
    qddot_max: tuple[float, ...] = tuple(float(v) for v in _panda.PANDA_QDDOT_MAX)
    """qddot_max [rad/s^2]."""
    tau_max: tuple[float, ...] = tuple(float(v) for v in _panda.PANDA_TAU_MAX)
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
class MechanismTypeConfig:
    """Online prismatic/revolute decision from the measured EE path (v2; not in the thesis).

    The grasp point moves on a line for a prismatic joint and on a circle about the hinge for a
    revolute one. A circle is fitted (least squares) to the recent path in its best-fit plane; a
    radius below ``revolute_max_radius`` means revolute, above ``prismatic_min_radius`` (or a
    straight-line residual below ``line_tolerance``) prismatic. The angular planner (eq. 5.6)
    aligns z_EE with the estimate: right for hinges (the handle turns with the panel), wrong on
    a slider bar (it twists the hand on the bar), so it runs only once the type is revolute."""

    enabled: bool = True
    """Decide the type online; False: the angular planner always runs after start-up (thesis)."""
    point_spacing: float = 0.004
    """[m] minimum EE displacement between two path points."""
    window_points: int = 40
    """Path points kept for the fit (the most recent)."""
    min_path: float = 0.03
    """[m] path length (over the kept points) before any decision."""
    revolute_min_radius: float = 0.15
    """[m] a tighter fitted arc is no hinge of a door (a path bent by the handle settling in the grip)."""
    revolute_max_radius: float = 2.0
    """[m] fitted radius below which the path is a hinge's arc (our hinges: 0.3-1.0 m)."""
    prismatic_min_radius: float = 5.0
    """[m] fitted radius above which the path is a line."""
    radius_consistency: float = 0.25
    """Two consecutive fits (3 points apart) must agree on the radius within this fraction."""
    residual_ratio: float = 3.0
    """Revolute needs the line fit's RMS residual to exceed the circle fit's by this factor."""
    line_tolerance: float = 2e-4
    """[m] RMS distance from the best line below which the path is a line, whatever the circle fit."""
    prismatic_lock_path: float | None = None
    """[m] (option, off by default) a prismatic decision made over at least this chord (first to last kept point) is
    final for the episode (None: never final). A hinge's arc is not straight over it: at R = 1 m
    a 0.10 m chord bows 1.25 mm (line RMS ~0.4 mm, twice ``line_tolerance``), so only a slider
    gets locked; a slider's path, bent later by a fraction of a millimetre (the bar turning in
    the grip), then no longer turns the angular planner on (see docs/policy.md)."""
    rotation_ratio: float | None = 0.25
    """(v2.3; None: off, as v2.0-v2.2) a revolute decision also needs the hand's measured rotation about the
    fitted hinge axis, first to last kept point, to be at least this fraction of the arc's angle
    (a hinge turns the handle with its panel, and with it the hand; a slider's path bent by the
    grasp slipping does not turn the hand). See docs/policy.md."""
    def __post_init__(self) -> None:
        _positive(self, "point_spacing", "min_path", "revolute_min_radius", "revolute_max_radius", "prismatic_min_radius", "line_tolerance",
                  "radius_consistency", "residual_ratio")
        if not isinstance(self.window_points, int) or self.window_points < 5:
            raise ValueError(f"MechanismTypeConfig.window_points must be an int >= 5, got {self.window_points!r}")
        if self.prismatic_min_radius <= self.revolute_max_radius:
            raise ValueError("MechanismTypeConfig.prismatic_min_radius must exceed revolute_max_radius")
        if self.rotation_ratio is not None and not (self.rotation_ratio > 0 and math.isfinite(self.rotation_ratio)):
            raise ValueError(f"MechanismTypeConfig.rotation_ratio must be None or a finite number > 0, got {self.rotation_ratio!r}")
        if self.prismatic_lock_path is not None and not (self.prismatic_lock_path > 0 and math.isfinite(self.prismatic_lock_path)):
            raise ValueError(f"MechanismTypeConfig.prismatic_lock_path must be None or a finite number > 0 [m], "
                             f"got {self.prismatic_lock_path!r}")


@dataclass(frozen=True)
class RecoveryConfig:
    """Blocked-pull detection and direction recovery by force-limited probing (v2).

    Blocked: over the last ``window`` seconds the EE advanced along the estimate by less than
    ``min_progress`` of the commanded distance while the environment pushes back along the pull
    with more than ``block_force``. Then: back off along -e until |F| < ``release_force``, settle,
    and probe the axis across the estimate in the plane across the fingers, both signs: each probe moves the hand ``probe_distance`` at
    ``probe_speed`` and stops early when the force has risen by ``probe_force``; the measured displacement says how free the axis is and, for a
    free one, which way the mechanism actually moved (the new estimate). A free probe ends the
    search at once; otherwise the freest wins (or the old estimate, if none moved)."""

    enabled: bool = True
    window: float = 0.6
    """[s] window over which progress is measured."""
    min_progress: float = 0.3
    """Measured / commanded advance along the estimate below which the pull counts as blocked."""
    max_progress: float = 0.0015
    """[m] and advanced less than this (a heavy mechanism that moves slowly is not blocked)."""
    block_force: float = 25.0
    """[N] force of the environment against the pull needed to call the pull blocked."""
    release_force: float = 5.0
    """[N] the back-off ends once |F| is below this (or after ``release_time``)."""
    release_time: float = 0.6
    """[s] longest back-off."""
    settle_time: float = 0.15
    """[s] zero command after the back-off and after each probe's return."""
    probe_distance: float = 0.015
    """[m] length of each probe."""
    probe_speed: float = 0.025
    """[m/s] speed of each probe."""
    probe_force: float = 50.0
    """[N] rise of the force (vector change since the probe started) that ends a probe early (capped
    by ``probe_force_fraction`` once the policy is bound to an env)."""
    probe_force_fraction: float | None = 0.5
    """(v2.4; None: off, as v2.0-v2.3) bound to an env (``ClassicalPolicy(env=...)``
    or ``for_env``) with a finite force limit F_max (``SafetyConfig.max_force``), ``probe_force``
    becomes min(probe_force, fraction x F_max): 50 N at the standard 100 N (as before), 30 N at 60 N,
    still 50 N above 100 N; an unbound policy keeps ``probe_force``. A fixed 50 N let a probe into a
    stiff constraint reach a 60 N limit (with the Hard wrench delay of 0.1 s) before it stopped."""
    free_ratio: float = 0.6
    """A probe whose hand moved this fraction of ``probe_distance`` found a free axis."""
    min_displacement: float = 0.002
    """[m] a probe that moved at least this far and 3x as far as any other is the free axis too."""
    max_recoveries: int = 4
    """Recoveries per episode; afterwards a blocked pull is left to the estimator."""
    opened_distance: float = 0.001
    """[m] net hand displacement since the episode's first step (across the fingers) beyond which
    it says which way the mechanism opened: probes back against it are skipped."""
    grace_time: float = 1.0
    """[s] after a recovery no new block is detected (the profile restarts from v1)."""
    start_free_ratio: float = 0.3
    """The first pull of the search before the online loop is free once the hand moved this
    fraction of ``probe_distance`` (any direction across the fingers): a slider grasped at phi to
    its axis follows the pull only by sin(phi), and that motion is along its axis."""
    probe_at_start: bool = True
    """Run the probing search once before the online loop starts (after any unlatching), with the
    pull e0 itself as the first candidate: the online pull then starts along the measured motion
    instead of along e0 (v2.2; not counted in ``max_recoveries``)."""

    def __post_init__(self) -> None:
        _positive(self, "window", "min_progress", "max_progress", "block_force", "release_force", "release_time", "probe_distance",
                  "probe_speed", "probe_force", "free_ratio", "start_free_ratio", "min_displacement", "opened_distance")
        if not (self.settle_time >= 0 and self.grace_time >= 0):
            raise ValueError("RecoveryConfig.settle_time and grace_time must be >= 0")
        if not isinstance(self.max_recoveries, int) or self.max_recoveries < 0:
            raise ValueError(f"RecoveryConfig.max_recoveries must be an int >= 0, got {self.max_recoveries!r}")
        if self.start_free_ratio * self.probe_distance < self.min_displacement:
            raise ValueError("RecoveryConfig.start_free_ratio * probe_distance must be >= min_displacement "
                             f"(a free first pull must count as moved), got {self.start_free_ratio} * {self.probe_distance}")
        if not isinstance(self.probe_at_start, bool):
            raise ValueError(f"RecoveryConfig.probe_at_start must be a bool, got {self.probe_at_start!r}")
        if self.probe_force_fraction is not None and (isinstance(self.probe_force_fraction, bool)
                                                      or not isinstance(self.probe_force_fraction, (int, float))
                                                      or not 0.0 < self.probe_force_fraction <= 1.0):
            raise ValueError(f"RecoveryConfig.probe_force_fraction must be None or in (0, 1], got {self.probe_force_fraction!r}")


@dataclass(frozen=True)
class ForceRegulationConfig:
    """Pull speed scaled down as the interaction force approaches the env's limit (v2).

    factor = clip((stop - |F|) / (stop - slow), 0, 1) on |v|(k), with slow/stop the fractions of
    ``force_limit`` (door_gym's ``SafetyConfig.max_force``, 100 N; ``ClassicalPolicy(env=...)``
    reads it from the env). The haptic update keeps turning the estimate meanwhile, which is what
    removes a lateral force. v2.1 adds compliance across the pull: the hand moves along the
    measured force's component across the estimate (``lateral_gain``) and turns about the
    measured torque (``torque_gain``), each beyond a deadband, so it follows the mechanism's
    constraint instead of loading it (see docs/policy.md).

    v2.1 compliance: tuning seeds episode_seed(7, family, 0..39), c2: 239/240 opened against 234/240
    without it; median peak |F| 51 -> 24 N on the dishwasher, 27 -> 15 N on the room door. The lateral
    term alone lost 3 of 30 cabinet doors (the bar twisted in the grip), hence the rotational term.
    v2.2 removed v2.0's give-way along the force beyond the stop force (it changed nothing on the
    standard seeds and lost Hard sliding doors to a force oscillation). v2.3: the Nyquist notch, paired
    on fresh seeds episode_seed(4000/5000, family, 0..49): standard c4 599 -> 600/600, Hard c2 580 ->
    581/600, c4 578 -> 583/600, largest peaks lower."""

    enabled: bool = True
    force_limit: float = 100.0
    """[N] the interaction force limit the policy must respect."""
    slow_fraction: float = 0.35
    """Fraction of ``force_limit`` at which the pull starts to slow down."""
    stop_fraction: float = 0.7
    """Fraction of ``force_limit`` at which the pull speed reaches ``min_factor``."""
    min_factor: float = 0.0
    """Smallest speed factor."""
    lateral_gain: float = 0.002
    """[m/s per N] lateral compliance (v2.1): the hand also moves along the part of the measured force
    that lies across the pull, v += lateral_gain (|F_lat| - lateral_deadband) F_lat/|F_lat| (0: off).
    A velocity along the estimate and a force-free motion across it: the hand follows the
    mechanism's constraint instead of loading it (the joint impedance would otherwise keep a
    lateral spring force once the pull slows). Bounded by ``max_lateral_speed``."""
    lateral_deadband: float = 5.0
    """[N] lateral force below which the lateral compliance does nothing (sensor bias, noise)."""
    max_lateral_speed: float = 0.05
    """[m/s] bound on the lateral compliance's speed."""
    torque_gain: float = 0.05
    """[rad/s per N m] rotational compliance (v2.1): the hand also turns about the measured torque,
    omega += torque_gain (|T| - torque_deadband) T/|T| (0: off), so a handle that turns with its
    panel turns the hand with it instead of twisting in the grip."""
    torque_deadband: float = 0.5
    """[N m] torque below which the rotational compliance does nothing."""
    max_turn_rate: float = 0.5
    """[rad/s] bound on the rotational compliance's rate."""
    nyquist_notch: bool = True
    """(v2.3; off in v2.0-v2.2) the speed factor and the lateral compliance act on the mean of the last two force
    samples, (F(k) + F(k-1)) / 2 (a zero at the Nyquist frequency), instead of F(k). Both are
    integral actions (a force sets a velocity) on a stiff grasp; against a stiff slider contact
    their loop gain passes 2 and the force grows in a period-2 oscillation (see docs/policy.md)."""

    def __post_init__(self) -> None:
        _positive(self, "force_limit", "slow_fraction", "stop_fraction", "max_lateral_speed",
                  "max_turn_rate")
        for name in ("torque_gain", "torque_deadband"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"ForceRegulationConfig.{name} must be a finite number >= 0, got {v!r}")
        if not (self.lateral_gain >= 0 and math.isfinite(self.lateral_gain)):
            raise ValueError(f"ForceRegulationConfig.lateral_gain must be a finite number >= 0, got {self.lateral_gain!r}")
        if not (self.lateral_deadband >= 0 and math.isfinite(self.lateral_deadband)):
            raise ValueError(f"ForceRegulationConfig.lateral_deadband must be a finite number >= 0, got {self.lateral_deadband!r}")
        if not self.slow_fraction < self.stop_fraction <= 1.0:
            raise ValueError("ForceRegulationConfig needs slow_fraction < stop_fraction <= 1")
        _in_closed_unit(self, "min_factor")
        if not isinstance(self.nyquist_notch, bool):
            raise ValueError(f"ForceRegulationConfig.nyquist_notch must be a bool, got {self.nyquist_notch!r}")

@dataclass(frozen=True)
class SensorFaultConfig:
    """Safe stop on implausible measurements: non-finite, saturated or frozen readings."""

    enabled: bool = True
    max_force: float = 1000.0
    """[N] |F| component at or above which the F/T reading is saturated."""
    max_torque: float = 100.0
    """[N m] |torque| component at or above which the F/T reading is saturated."""
    joint_margin: float = 0.3
    """[rad] a joint reading this far outside its limits is a fault."""
    frozen_steps: int = 10
    """Consecutive identical wrench or joint readings, while the arm is commanded to move, that
    count as a frozen sensor."""

    def __post_init__(self) -> None:
        _positive(self, "max_force", "max_torque", "joint_margin")
        if not isinstance(self.frozen_steps, int) or self.frozen_steps < 2:
            raise ValueError(f"SensorFaultConfig.frozen_steps must be an int >= 2, got {self.frozen_steps!r}")


WALL_SOURCES = ("auto", "map", "scan")


@dataclass(frozen=True)
class ScanWallConfig:
    """Walls from the base lidar's first scan of an episode (``policies.scan_walls``, issue 25):
    split-and-merge line extraction on each scanner's ordered returns."""

    gap: float = 0.15
    """[m] consecutive returns farther apart than this (or than 3 ray spacings at their range)
    start a new run of points (an edge, an opening)."""
    split_tolerance: float = 0.03
    """[m] a run is split at its farthest point from the chord while that is farther than this."""
    min_length: float = 0.5
    """[m] shorter segments are not walls (handles, frame posts, the ends of walls)."""
    min_points: int = 8
    """Fewest returns of a segment."""
    merge_angle: float = 0.087
    """[rad] two segments whose lines differ by less than this angle and ``merge_offset`` are one
    wall (the front and rear scanners see the same one): the one nearer the robot is kept."""
    merge_offset: float = 0.05
    """[m] see ``merge_angle``."""

    def __post_init__(self) -> None:
        _positive(self, "gap", "split_tolerance", "min_length", "merge_angle", "merge_offset")
        if not isinstance(self.min_points, int) or isinstance(self.min_points, bool) or self.min_points < 2:
            raise ValueError(f"ScanWallConfig.min_points must be an int >= 2, got {self.min_points!r}")


@dataclass(frozen=True)
class WallAvoidanceConfig:
    """Walls in the base/arm split (``policies.walls``; issue 12). Used only once walls are known
    (``ClassicalPolicy.set_wall_map``, or the ``lidar`` observation, see ``source``); without any
    the split is the thesis's, bit for bit."""

    enabled: bool = True
    """Use walls (False: ignore any map or scan)."""
    source: str = "auto"
    """Where the walls come from: ``"auto"``: the episode's first ``lidar`` scan when the
    observation has one (the map of ``set_wall_map`` is then not used), else the map; ``"map"``:
    only ``set_wall_map``; ``"scan"``: only the lidar (no lidar, no walls)."""
    scan: ScanWallConfig = field(default_factory=ScanWallConfig)
    """The line extraction of the ``lidar`` scan."""
    margin: float = 0.05
    """[m] the base's footprint keeps this far from every wall (after ``horizon``)."""
    horizon: float = 0.5
    """[s] the base's velocity is held this long in the check n . (p_corner + v_base T) <= d - margin:
    toward a wall the base may move at most (slack / horizon) m/s, so it slows down as it nears."""
    min_lambda: float = 0.05
    """[-] below this |lambda| the wall rows would act on v_des itself (v_base = v_des - lambda Delta):
    they are left out and the base velocity's component toward the wall is clipped instead."""

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"WallAvoidanceConfig.enabled must be a bool, got {self.enabled!r}")
        if self.source not in WALL_SOURCES:
            raise ValueError(f"WallAvoidanceConfig.source must be one of {WALL_SOURCES}, got {self.source!r}")
        if not isinstance(self.scan, ScanWallConfig):
            raise ValueError(f"WallAvoidanceConfig.scan must be a ScanWallConfig, got {type(self.scan).__name__}")
        if not (isinstance(self.margin, (int, float)) and math.isfinite(self.margin) and 0.0 <= self.margin <= 0.5):
            raise ValueError(f"WallAvoidanceConfig.margin must be in [0, 0.5] m, got {self.margin!r}")
        _positive(self, "horizon", "min_lambda")
        if self.min_lambda >= 1.0:
            raise ValueError(f"WallAvoidanceConfig.min_lambda must be < 1 (|lambda| < 1), got {self.min_lambda!r}")


def thesis_loop(n_total: int, control_dt: float) -> dict[str, float]:
    """The thesis's online loop in this configuration's seconds: N_total iterations, N_start-up =
    floor(N_total / 10) (eq. 2.1) and L_buff = N_start-up (sec. 7.1), at ``control_dt``
    (``duration``, ``startup_time``, ``buffer_time``; each recovers its iteration count exactly)."""
    if isinstance(n_total, bool) or not isinstance(n_total, int) or n_total < 10:
        raise ValueError(f"n_total must be an int >= 10 (iterations), got {n_total!r}")
    n_startup = n_total // 10
    return {"duration": n_total * control_dt, "startup_time": n_startup * control_dt, "buffer_time": n_startup * control_dt}


@dataclass(frozen=True)
class ClassicalPolicyConfig:
    """Top-level configuration of the classical pipeline; the defaults are the default policy (v2.4)."""

    control_dt: float = 0.05
    """Delta T [s], control period (ch. 8 real robot; the PyBullet study used 1/240). Must match
    the env's ``dt``: ``ClassicalPolicy(env=...)`` checks it (and reads it when built with
    ``ClassicalPolicy.for_env``)."""
    duration: float = 30.0
    """[s] length of the online loop (N_total = duration / dt; the thesis: N_total iterations, see
    :func:`thesis_loop`)."""
    startup_time: float = 1.0
    """[s] start-up period (eq. 2.1's N_start-up = startup_time / dt; the thesis: floor(N_total / 10))."""
    buffer_time: float = 1.0
    """[s] EE position buffer of the PCA estimate (L_buff = buffer_time / dt; the thesis: N_start-up)."""
    initial: InitialEstimationConfig = field(default_factory=InitialEstimationConfig)
    online: OnlineEstimationConfig = field(default_factory=OnlineEstimationConfig)
    profile: VelocityProfileConfig = field(default_factory=VelocityProfileConfig)
    angular: AngularPlannerConfig = field(default_factory=AngularPlannerConfig)
    splitter: SplitterConfig = field(default_factory=SplitterConfig)
    joint_qp: JointQPConfig = field(default_factory=JointQPConfig)
    limits: RobotLimits = field(default_factory=RobotLimits)
    mechanism_type: MechanismTypeConfig = field(default_factory=MechanismTypeConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    force: ForceRegulationConfig = field(default_factory=ForceRegulationConfig)
    sensors: SensorFaultConfig = field(default_factory=SensorFaultConfig)
    unlatch: UnlatchConfig = field(default_factory=UnlatchConfig)
    walls: WallAvoidanceConfig = field(default_factory=WallAvoidanceConfig)
    time_base: str = "physical"
    """What a change of control period (:meth:`at_control_dt`, ``ClassicalPolicy.for_env`` adopting
    the env's period) keeps: ``"physical"`` (the default) the rates [1/s], times [s] and f_c [Hz];
    ``"iteration"`` (``thesis()`` and the presets built on it: the algorithm as printed, defined in
    iterations) their per-iteration values, N_m, alpha, alpha_init, alpha_regular, gamma and f_c dt."""

    def __post_init__(self) -> None:
        _positive(self, "control_dt")
        if self.time_base not in ("physical", "iteration"):
            raise ValueError(f"ClassicalPolicyConfig.time_base must be 'physical' or 'iteration', got {self.time_base!r}")
        _positive(self, "duration", "startup_time", "buffer_time")
        if self.total_iterations < 10:
            raise ValueError(f"ClassicalPolicyConfig.duration must be at least 10 control periods, got {self.duration!r} s "
                             f"at control_dt {self.control_dt} s")
        cutoff = self.online.cutoff
        if cutoff >= 0.5 / self.control_dt:
            raise ValueError(
                f"OnlineEstimationConfig.cutoff_hz must be below Nyquist 1/(2 control_dt), got {cutoff!r}"
            )

    def at_control_dt(self, control_dt: float) -> "ClassicalPolicyConfig":
        """The configuration at another control period, by ``time_base``: physical rates stay, or
        (``"iteration"``) the per-iteration values stay, converted exactly (:func:`per_second`)."""
        old, dt = self.control_dt, float(control_dt)
        if self.time_base == "physical" or dt == old:
            return replace(self, control_dt=dt)
        ini, onl, pro, spl = self.initial, self.online, self.profile, self.splitter
        loop = dict(duration=self.total_iterations * dt, startup_time=self.n_startup * dt, buffer_time=self.buffer_length * dt)
        samples_per_cycle = 1.0 / (onl.cutoff_hz * old)  # f_c = 1 / (N dt): thesis N = 50, tuned N = 20
        n = round(samples_per_cycle)
        cutoff = 1.0 / (n * dt) if abs(samples_per_cycle - n) < 1e-6 * n else onl.cutoff_hz * old / dt
        return replace(
            self, control_dt=dt, **loop,
            initial=replace(ini, probe_time=ini.probe_steps(old) * dt),
            online=replace(onl, haptic_rate=per_second(onl.haptic_step(old), dt), cutoff_hz=cutoff),
            profile=replace(pro, rate_init=per_second(pro.rate_init * old, dt),
                            rate_regular=per_second(pro.rate_regular * old, dt)),
            splitter=replace(spl, mid_range_rate=per_second(spl.gamma(old), dt)),
        )

    def _iterations(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.control_dt)))

    @property
    def total_iterations(self) -> int:
        """N_total [iterations]: duration / dt."""
        return self._iterations(self.duration)

    @property
    def n_startup(self) -> int:
        """N_start-up [iterations]: startup_time / dt (eq. 2.1)."""
        return self._iterations(self.startup_time)

    @property
    def buffer_length(self) -> int:
        """L_buff [points]: buffer_time / dt (sec. 7.1)."""
        return self._iterations(self.buffer_time)

    def with_total_iterations(self, n_total: int) -> "ClassicalPolicyConfig":
        """The online loop set to ``n_total`` iterations at this control period; a thesis-based
        configuration (``time_base="iteration"``) also takes the thesis's N_start-up = L_buff =
        floor(N_total / 10) (:func:`thesis_loop`), the default keeps its start-up and buffer times."""
        if isinstance(n_total, bool) or not isinstance(n_total, int) or n_total < 10:
            raise ValueError(f"n_total must be an int >= 10 (iterations), got {n_total!r}")
        if self.time_base == "iteration":
            return replace(self, **thesis_loop(n_total, self.control_dt))
        return replace(self, duration=n_total * self.control_dt)

    @classmethod
    def thesis(cls, control_dt: float = 1.0 / 240.0, n_total: int = 1100) -> "ClassicalPolicyConfig":
        """The values printed in sec. 7.1, per iteration at ``control_dt`` (the thesis's 1/240 s by
        default), converted to this configuration's physical units exactly (:func:`per_second`) and
        kept per iteration across a change of period (``time_base="iteration"``, :meth:`at_control_dt`):
        N_total 1100 (600 for lid and dishwasher), N_start-up = N_total / 10 = L_buff, alpha 0.1,
        m 0.5, f_c = f0 = 1/(50 dt), v1 0.025, v2 0.1 m/s, alpha_init = alpha_regular = 0.5,
        t0 = floor(T_init / 3), k 0.2, c1 = c2 = 1, beta 0.5, lambda rate 0.1, R_lim 0.1, N_p 32,
        e0 = [0, 0, -1] (initial estimation off; if turned on: N_m = 3 iterations, no settling).
        gamma (eq. 5.13) is not printed for the simulation: 0.01 per iteration (see ``SplitterConfig.mid_range_rate``).

        Off: the v2 modules that change the pull (unlatching, the search before the first pull and
        blocked-pull recovery, force regulation and compliance, mechanism typing, the force-proportional
        haptic step, the joint-limit horizon). Kept on, because they only act where the thesis's
        pipeline has no answer: the sensor-fault safe stop (``SensorFaultConfig``: non-finite,
        saturated or frozen readings) and wall avoidance in the split (``WallAvoidanceConfig``:
        only once walls are known; without any the split is the thesis's). Also kept: the
        initial estimation's ``force_reference="max_end"`` (the printed "start" weights are all 0
        with a compensated wrench) and the buffer's ``buffer_epsilon``."""
        return cls(
            control_dt=control_dt, **thesis_loop(n_total, control_dt),
            time_base="iteration",
            initial=InitialEstimationConfig(probe_time=3 * control_dt, settle_time=0.0),
            online=OnlineEstimationConfig(haptic_rate=per_second(0.1, control_dt), haptic_force_ref=0.0,
                                          cutoff_hz=1.0 / (50.0 * control_dt)),
            profile=VelocityProfileConfig(rate_init=per_second(0.5, control_dt), rate_regular=per_second(0.5, control_dt)),
            angular=AngularPlannerConfig(k=0.2),
            splitter=SplitterConfig(mid_range_rate=per_second(0.01, control_dt)),
            joint_qp=JointQPConfig(limit_horizon=None),
            mechanism_type=MechanismTypeConfig(enabled=False, rotation_ratio=None),
            recovery=RecoveryConfig(enabled=False, probe_at_start=False, probe_force_fraction=None),
            force=ForceRegulationConfig(enabled=False, lateral_gain=0.0, torque_gain=0.0, nyquist_notch=False),
            unlatch=UnlatchConfig(enabled=False),
        )

    @classmethod
    def tuned(cls) -> "ClassicalPolicyConfig":
        """The thesis's simulation values with the filter cut-off raised to f_c = 1/(20 Delta T)
        (2.5 f0; 1 Hz at 0.05 s).

        Why: the thesis's per-iteration parameters were chosen for its 240 Hz loop. At our 20 Hz
        the same f0 = 1/(50 Delta T) = 0.4 Hz lets the estimate turn ~12x slower in physical time
        while the pulling speed (v1, v2 in m/s) is unchanged, so the interaction force builds up
        before the estimate follows and the friction grasp slips. A faster filter restores the
        balance (measured in docs/policy.md); alpha stays 0.1."""
        base = cls.thesis(control_dt=0.05, n_total=400)
        return replace(base, online=replace(base.online, cutoff_hz=1.0 / (20.0 * base.control_dt)))

    @classmethod
    def real_robot(cls) -> "ClassicalPolicyConfig":
        """Preset of the real-robot experiments (ch. 8): dt 0.05 s, N_total 500, v1 0.005,
        v2 0.01 m/s, gamma 0.5, initial estimation on with N_m = 3, V = 0.005 m/s."""
        base = cls.thesis(control_dt=0.05, n_total=400)
        return replace(
            base,
            control_dt=0.05,
            **thesis_loop(500, base.control_dt),
            initial=replace(base.initial, enabled=True, probe_speed=0.005),
            profile=replace(base.profile, v1=0.005, v2=0.01),
            splitter=replace(base.splitter, mid_range_rate=per_second(0.5, base.control_dt)),
        )
