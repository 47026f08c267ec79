"""One control step of the classical whole-body pipeline (Fig. 2.1), independent of MuJoCo.

Phases, one handler each (``WholeBodyPlanner.step`` dispatches to the first one still active):
"unlatch" (turning a lever/knob, :mod:`policies.unlatch`) -> "probing" (Algorithm 1, base fixed,
only if enabled) -> "startup" (online iterations k <= N_start-up: haptic estimate only, no angular
velocity, slow profile) -> "regular" (PCA mixing and angular planner on) -> "done" (after N_total
online iterations: zero commands).
v2 adds "recovery" (:mod:`policies.recovery`: a blocked pull is backed off and the free axis
probed, base fixed; afterwards the online loop restarts its start-up from the new estimate), the
mechanism-type gate of the angular planner (:mod:`policies.mechanism_type`) and the force
regulation of the pull speed and the compliance (:mod:`policies.force_regulation`).

Per online iteration k: e_EE = estimator (Algorithm 2); |v|(k) (eq. 5.2);
v_des = |v| R_base_ee e_EE; omega_EE (eq. 5.6, after start-up); split v_des (sec. 5.3);
qdot = joint QP with v_total = [v_arm; R_base_ee omega_EE] (sec. 5.4).

If the joint QP fails the arm AND the base get zero commands (the base must not drag a
stopped arm); if the splitter fails it has already fallen back to all-to-the-arm.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import force_regulation
from ._records import make
from .angular import plan_angular_velocity
from .config import ClassicalPolicyConfig
from .estimation import E0_EE, InitialDirectionProber, OnlineDirectionEstimator
from .joint_qp import JointQPResult, JointVelocityQP, JointVelocitySLSQP
from .mechanism_type import MechanismTypeClassifier
from .unlatch import HandleUnlatcher
from .recovery import BlockedPullRecovery
from .splitting import SplitResult, make_splitter
from .velocity_profile import VelocityProfile

Z_BASE = np.array([0.0, 0.0, 1.0])
"""Gravity axis in the base frame (gravity along -z_base)."""
_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False  # shared zero vector (every output field gets its own copy)


@dataclass(frozen=True)
class PlannerInput:
    """Measurements for one control step."""

    q: np.ndarray
    """(7,) [rad] arm joint positions."""
    qdot: np.ndarray
    """(7,) [rad/s] arm joint velocities."""
    force_ee: np.ndarray
    """(3,) [N] force of the environment on the EE, EE frame."""
    p_base_ee: np.ndarray
    """(3,) [m] EE position in the base frame."""
    R_base_ee: np.ndarray
    """(3, 3) EE->base rotation."""
    J_base_ee: np.ndarray
    """(6, 7) arm Jacobian [linear; angular] in the base frame."""
    bias_torque: np.ndarray
    """(7,) [Nm] Coriolis + gravity torque."""
    p_world_ee: np.ndarray
    """(3,) [m] EE position in the world (odometry) frame."""
    R_world_ee: np.ndarray
    """(3, 3) EE->world rotation."""
    torque_ee: np.ndarray | None = None
    """(3,) [N m] torque of the environment on the EE about the TCP, EE frame (None: not measured;
    the unlatching phase is then skipped)."""
    base_pose: np.ndarray | None = None
    """(3,) odometry (x [m], y [m], yaw [rad]) of the base: the split's wall rows need it (walls
    set with ``WholeBodyPlanner.set_walls``); None: walls are not considered."""


@dataclass(frozen=True)
class PlannerOutput:
    qdot_arm: np.ndarray
    """(7,) [rad/s] arm joint velocity command."""
    base_velocity: np.ndarray
    """(3,) (vx [m/s], vy [m/s], wz [rad/s]) base command in the base frame; wz = 0."""
    phase: str
    """"probing", "startup", "regular" or "done"."""
    unconstrained_direction_ee: np.ndarray
    """(3,) unit estimate e_EE, EE frame."""
    unconstrained_direction_base: np.ndarray
    """(3,) the same in the base frame."""
    v_des_base: np.ndarray
    """(3,) [m/s] desired EE linear velocity, base frame."""
    v_arm_base: np.ndarray
    """(3,) [m/s] arm share of v_des (or the probing velocity)."""
    v_base_base: np.ndarray
    """(3,) [m/s] base share of v_des."""
    omega_ee: np.ndarray
    """(3,) [rad/s] planned EE angular velocity, EE frame."""
    lam: float
    """lambda of eq. 5.9 (0 while probing/done)."""
    splitter_status: str
    """SplitResult.status, or "probing"/"done" in those phases."""
    qp_status: str
    """JointQPResult.status, or "done"; base_velocity is zeroed unless it starts with "solved"."""
    timings: dict[str, float] = field(default_factory=dict)
    """Seconds per module: probing, estimation, profile, angular, splitter, joint_qp, total."""
    iteration: int = 0
    """Online iteration k (0 during probing)."""
    mechanism_type: str = "unknown"
    """The online decision "unknown", "prismatic" or "revolute" (always "unknown" when typing is off)."""
    speed_factor: float = 1.0
    """Force regulation's factor on |v|(k) (1: none)."""
    recoveries: int = 0
    """Blocked-pull recoveries so far in the episode."""


class WholeBodyPlanner:
    """Composes the pipeline. ``reference=True`` solves both optimizations with scipy SLSQP
    (``make_splitter(..., reference=True)`` and ``JointVelocitySLSQP``) for benchmarks."""

    def __init__(self, config: ClassicalPolicyConfig | None = None, reference: bool = False) -> None:
        self.config = config if config is not None else ClassicalPolicyConfig()
        self.reference = reference
        cfg = self.config
        self.prober = InitialDirectionProber(cfg.initial, cfg.control_dt)
        self.estimator = OnlineDirectionEstimator(cfg.online, cfg.control_dt, cfg.n_startup, cfg.buffer_length)
        self.profile = VelocityProfile(cfg.profile, cfg.n_startup, cfg.control_dt)
        self.splitter = make_splitter(cfg, reference=reference)
        qp_class = JointVelocitySLSQP if reference else JointVelocityQP
        self.joint_qp = qp_class(cfg.joint_qp, cfg.limits, cfg.control_dt)
        self.classifier = MechanismTypeClassifier(cfg.mechanism_type)
        self.recovery = BlockedPullRecovery(cfg.recovery, cfg.control_dt)
        self.unlatcher = HandleUnlatcher(cfg.unlatch, cfg.control_dt)
        self._typing = cfg.mechanism_type.enabled
        self._force = cfg.force if cfg.force.enabled else None
        self._n_total = cfg.total_iterations
        self._n_startup = cfg.n_startup
        self.reset()

    def reset(self) -> None:
        self.prober.reset()
        self.probing = self.config.initial.enabled
        self.unlatching = self.config.unlatch.enabled
        self.unlatcher.reset()
        self.k = 0
        self._k0 = 0  # iteration at which the online loop (re)started (after a recovery)
        self.estimator.reset(E0_EE)
        self.classifier.reset()
        self.recovery.reset()
        self._probe_at_start = self.config.recovery.enabled and self.config.recovery.probe_at_start
        self._force_prev = None  # F(k-1) of the online loop (ForceRegulationConfig.nyquist_notch)

    def set_walls(self, walls) -> None:
        """The episode's walls for the split (:class:`policies.walls.WallConstraints`, None: no
        walls); kept across ``reset`` (the map belongs to the environment)."""
        self.splitter.walls = walls

    @property
    def initial_direction_ee(self) -> np.ndarray | None:
        """d_init (3,) of Algorithm 1 (EE frame) once probing has finished, else None."""
        result = self.prober._result
        return None if result is None else result.copy()

    @property
    def direction_ee(self) -> np.ndarray:
        return self.estimator.estimate.copy()

    def step(self, m: PlannerInput) -> PlannerOutput:
        """One control step: the first phase handler that is still active answers (unlatch ->
        probing -> done -> recovery / the search before the first pull -> the online pull); a
        handler returns None once its phase has ended, and the next one takes the same step."""
        t_start = time.perf_counter()
        timings: dict[str, float] = {}
        R_base_ee = np.asarray(m.R_base_ee, dtype=float)
        J = np.asarray(m.J_base_ee, dtype=float)
        self.recovery.set_origin(m.p_world_ee)  # kept from the episode's first step (no-op after it)
        for phase in (self._unlatch_phase, self._probing_phase, self._done_phase, self._recovery_phase):
            out = phase(m, R_base_ee, J, timings, t_start)
            if out is not None:
                return out
        return self._online_phase(m, R_base_ee, J, timings, t_start)

    def _unlatch_phase(self, m, R_base_ee, J, timings, t_start) -> PlannerOutput | None:
        """Turning the handle (``policies.unlatch``, base fixed); skipped without a torque reading."""
        if not self.unlatching:
            return None
        if m.torque_ee is None:
            self.unlatching = False
            return None
        t = time.perf_counter()
        cmd = self.unlatcher.step(m.force_ee, m.torque_ee, m.R_world_ee)
        timings["unlatch"] = time.perf_counter() - t
        if cmd.done:
            self.unlatching = False
            return None
        v = R_base_ee @ cmd.velocity_ee  # the arm turns the hand
        qp = self._joint_qp(J, np.concatenate([v, R_base_ee @ cmd.omega_ee]), m, timings)
        return self._output(qp, _ZERO3, "unlatch", self.estimator.estimate, R_base_ee, v, v, _ZERO3, cmd.omega_ee, 0.0,
                            "unlatch_" + cmd.stage, timings, t_start)

    def _probing_phase(self, m, R_base_ee, J, timings, t_start) -> PlannerOutput | None:
        """Algorithm 1 (base fixed); its d_init then starts the online estimator."""
        if not self.probing:
            return None
        t = time.perf_counter()
        fx, fy, fz = np.asarray(m.force_ee, dtype=float).tolist()
        gravity_dir_ee = R_base_ee[2]  # = R_base_ee^T Z_BASE (a view: only read)
        probe = self.prober.step(math.sqrt(fx * fx + fy * fy + fz * fz), gravity_dir_ee)
        timings["probing"] = time.perf_counter() - t
        if probe.done:
            self.probing = False
            self.estimator.reset(probe.direction_ee)
            return None
        v_probe = R_base_ee @ probe.velocity_ee  # V d in the base frame
        qp = self._joint_qp(J, np.concatenate([v_probe, _ZERO3]), m, timings)
        return self._output(qp, _ZERO3, "probing", self.estimator.estimate, R_base_ee, v_probe, v_probe, _ZERO3, _ZERO3,
                            0.0, "probing", timings, t_start)

    def _done_phase(self, m, R_base_ee, J, timings, t_start) -> PlannerOutput | None:
        """After N_total online iterations: zero commands."""
        if self.k < self._n_total:
            return None
        qp = JointQPResult(np.zeros(7), "done", 0.0)
        return self._output(qp, _ZERO3, "done", self.estimator.estimate, R_base_ee, _ZERO3, _ZERO3, _ZERO3, _ZERO3, 0.0,
                            "done", timings, t_start)

    def _recovery_phase(self, m, R_base_ee, J, timings, t_start) -> PlannerOutput | None:
        """The probing search (``policies.recovery``, base fixed): once before the first pull
        (``RecoveryConfig.probe_at_start``, phase "probing") or after a blocked pull ("recovery");
        its result restarts the online loop's start-up from the new estimate."""
        recovery = self.recovery
        if self._probe_at_start:  # once, before the first pull
            self._probe_at_start = False
            R_world_ee = np.asarray(m.R_world_ee, dtype=float)
            recovery.start_probe(m.p_world_ee, R_world_ee @ self.estimator.estimate,
                                 R_world_ee @ np.asarray(m.force_ee, dtype=float), R_world_ee[:, 1])
        if not recovery.active:
            return None
        t = time.perf_counter()
        R_world_ee = np.asarray(m.R_world_ee, dtype=float)
        cmd = recovery.step(m.p_world_ee, R_world_ee @ np.asarray(m.force_ee, dtype=float))
        timings["recovery"] = time.perf_counter() - t
        self.k += 1
        if cmd.done:
            self.estimator.reset(R_world_ee.T @ cmd.direction_world)
            self.classifier.reset()
            self._k0 = self.k
            self._force_prev = None
            return None
        v_probe = R_base_ee @ (R_world_ee.T @ cmd.velocity_world)  # the arm moves the hand
        qp = self._joint_qp(J, np.concatenate([v_probe, _ZERO3]), m, timings)
        # the search before the first pull is an initial estimation (phase "probing", like
        # Algorithm 1); one after a blocked pull is a "recovery"
        phase, status = ("probing", "start_probe_") if recovery.initial else ("recovery", "recovery_")
        return self._output(qp, _ZERO3, phase, self.estimator.estimate, R_base_ee, v_probe, v_probe, _ZERO3,
                            _ZERO3, 0.0, status + cmd.stage, timings, t_start)

    def _online_phase(self, m, R_base_ee, J, timings, t_start) -> PlannerOutput:
        """Online iteration k (start-up, then regular): estimate, pull velocity, angular velocity,
        split, joint QP."""
        k = self.k - self._k0
        phase = "startup" if k <= self._n_startup else "regular"
        clock = time.perf_counter
        t = clock()
        e = self.estimator.update(k, m.force_ee, m.p_world_ee, m.R_world_ee, R_base_ee[2])
        timings["estimation"] = clock() - t

        t = clock()
        speed, factor, v_des, e_base = self._pull_velocity(k, m, R_base_ee, e)
        timings["profile"] = clock() - t

        t = clock()
        kind, omega_ee = self._angular_velocity(phase, m, e)
        if self.recovery.config.enabled:
            R_world_ee = np.asarray(m.R_world_ee, dtype=float)
            self.recovery.observe(m.p_world_ee, R_world_ee @ e, speed, R_world_ee @ np.asarray(m.force_ee, dtype=float),
                                  R_world_ee[:, 1])
        timings["angular"] = clock() - t

        split: SplitResult = self.splitter.split(v_des, m.p_base_ee, J[:3], m.q, speed, base_pose=m.base_pose)
        timings["splitter"] = split.solve_time_s

        v_total = np.concatenate((split.v_arm_base, R_base_ee @ omega_ee))
        qp = self._joint_qp(J, v_total, m, timings)
        self.k += 1
        return self._output(
            qp, split.v_base_base, phase, e, R_base_ee, v_des, split.v_arm_base, split.v_base_base, omega_ee,
            split.lam, split.status, timings, t_start, e_base=e_base, kind=kind, factor=factor,
        )

    def _pull_velocity(self, k: int, m: PlannerInput, R_base_ee: np.ndarray, e: np.ndarray):
        """-> (|v| [m/s], force regulation's factor, v_des (3,) base frame, e_base): the profile's
        speed (eq. 5.2) scaled by the force regulation, along the estimate, plus the lateral compliance."""
        speed = self.profile(k)
        factor = 1.0
        force_reg = m.force_ee
        if self._force is not None:
            if self._force.nyquist_notch:
                f_now = np.asarray(m.force_ee, dtype=float)
                if self._force_prev is not None:
                    force_reg = 0.5 * (f_now + self._force_prev)
                self._force_prev = f_now
            fx, fy, fz = np.asarray(force_reg, dtype=float).tolist()
            factor = force_regulation.speed_factor(self._force, math.sqrt(fx * fx + fy * fy + fz * fz))
            speed *= factor
        e_base = R_base_ee @ e
        v_des = speed * e_base
        if self._force is not None:
            lateral = force_regulation.lateral_velocity(self._force, force_reg, e)
            if lateral is not None:  # follow the mechanism across the pull (lateral compliance)
                v_des = v_des + R_base_ee @ lateral
        return speed, factor, v_des, e_base

    def _angular_velocity(self, phase: str, m: PlannerInput, e: np.ndarray) -> tuple[str, np.ndarray]:
        """-> (mechanism type, omega_EE (3,)): eq. 5.6 in the regular phase (once the type is
        revolute when typing is on), plus the rotational compliance."""
        # the path is logged once the pull is steady (regular phase): during start-up the handle
        # may still settle in the grip, which bends the path of a slider
        if not self._typing:
            kind = "unknown"
        elif phase == "regular":
            kind = self.classifier.update(m.p_world_ee, m.R_world_ee)
        else:
            kind = self.classifier.kind
        if phase == "regular" and (not self._typing or kind == "revolute"):
            omega_ee = plan_angular_velocity(e, self.config.angular)
        else:
            omega_ee = np.zeros(3)
        if self._force is not None and m.torque_ee is not None:
            turn = force_regulation.turn_rate(self._force, m.torque_ee)
            if turn is not None:  # let the handle turn the hand (rotational compliance)
                omega_ee = omega_ee + turn
        return kind, omega_ee

    def _joint_qp(self, J: np.ndarray, v_total: np.ndarray, m: PlannerInput, timings: dict[str, float]) -> JointQPResult:
        qp = self.joint_qp.solve(J, v_total, m.q, m.qdot, m.bias_torque)
        timings["joint_qp"] = qp.solve_time_s
        return qp

    def _output(self, qp, v_base, phase, e, R_base_ee, v_des, v_arm, v_base_share, omega_ee, lam, split_status, timings,
                t_start, e_base=None, kind=None, factor=1.0) -> PlannerOutput:
        """The step's output. With e_base given (the regular path) every array argument is a fresh
        array of this step that nothing else holds, so it is handed on without a copy."""
        if qp.ok:
            vx, vy = v_base.tolist()[:2]
            base_cmd = np.array([vx, vy, 0.0])
        else:
            base_cmd = np.zeros(3)
        timings["total"] = time.perf_counter() - t_start
        if e_base is None:  # probing / done: shared or aliased arrays
            qdot, e, e_base = qp.qdot.copy(), e.copy(), R_base_ee @ e
            v_des, v_arm, v_base_share, omega_ee = (np.array(v, dtype=float) for v in (v_des, v_arm, v_base_share, omega_ee))
        else:
            qdot = qp.qdot
        return make(
            PlannerOutput,
            qdot_arm=qdot,
            base_velocity=base_cmd,
            phase=phase,
            unconstrained_direction_ee=e,
            unconstrained_direction_base=e_base,
            v_des_base=v_des,
            v_arm_base=v_arm,
            v_base_base=v_base_share,
            omega_ee=omega_ee,
            lam=float(lam),
            splitter_status=split_status,
            qp_status=qp.status,
            timings=timings,
            iteration=self.k,
            mechanism_type=kind if kind is not None else self.classifier.kind,
            speed_factor=factor,
            recoveries=self.recovery.count,
        )
