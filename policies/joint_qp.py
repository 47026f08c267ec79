"""Joint velocities within the hardware constraints (sec. 5.4, eq. 5.40-5.57).

min_zeta ||J zeta - v_total||^2 + eps ||zeta||^2      (eq. 5.41, plus the regularization)
s.t. lower <= zeta <= upper                            (eq. 5.49-5.50: position, velocity, acceleration)
     tau_min + Kd qdot - bias <= (Kp dt + Kd) zeta <= tau_max + Kd qdot - bias   (eq. 5.53)

with bias = Coriolis + gravity torque (7,) [Nm]. Failure never raises: the result carries
qdot = zeros and a status. Statuses: "solved", "solved_relaxed" (some box bounds crossed and
were relaxed, see ``JointQPResult.relaxed_joints``), "infeasible_torque" (the torque rows
cannot be met inside the box), "failed_<solver status>" / "failed_exception:<type>".
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from .config import JointQPConfig, RobotLimits

_FEAS_TOL = 1e-9


@dataclass(frozen=True)
class JointQPResult:
    qdot: np.ndarray
    """zeta* (7,) [rad/s] commanded arm joint velocities (zeros on failure)."""
    status: str
    solve_time_s: float
    relaxed_joints: tuple[int, ...] = field(default=())
    """Joints whose 5.49-5.50 bounds crossed and were relaxed."""

    @property
    def ok(self) -> bool:
        return self.status.startswith("solved")


@dataclass(frozen=True)
class JointQPProblem:
    """The assembled problem: Hessian P (7, 7), linear term c (7,) of 1/2 z^T P z + c^T z
    (eq. 5.43-5.45 plus eps I), box (7,) lower/upper, torque rows G (7, 7) with h_l/h_u (7,)
    (None when torque limits are off)."""

    P: np.ndarray
    c: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    G: np.ndarray | None
    h_l: np.ndarray | None
    h_u: np.ndarray | None
    relaxed_joints: tuple[int, ...]


def box_bounds(
    q: np.ndarray, qdot: np.ndarray, limits: RobotLimits, dt: float, use_acceleration_limits: bool = True
) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """(lower, upper, relaxed) of eq. 5.49-5.50, each bound (7,) [rad/s].

    lower = max((q_min - q)/dt, qdot_min, qdot + qddot_min dt), upper = min(...). Where they
    cross (a joint already past a position limit, or moving faster than the acceleration limit
    lets it stop), the position bound is dropped first and zeta is pinned to the end of the
    velocity/acceleration interval that moves back toward the position range; if velocity and
    acceleration bounds cross too (|qdot| beyond qdot_max + qddot_max dt), the velocity bound
    alone is kept and zeta is pinned to its end nearest qdot."""
    q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
    v_max = np.asarray(limits.qdot_max, dtype=float)
    pos_lo = (np.asarray(limits.q_min) - q) / dt  # eq. 5.46
    pos_hi = (np.asarray(limits.q_max) - q) / dt
    hard_lo, hard_hi = -v_max.copy(), v_max.copy()  # eq. 5.47
    if use_acceleration_limits:
        a_max = np.asarray(limits.qddot_max, dtype=float)
        hard_lo = np.maximum(hard_lo, qdot - a_max * dt)  # eq. 5.48
        hard_hi = np.minimum(hard_hi, qdot + a_max * dt)
    lower, upper = np.maximum(pos_lo, hard_lo), np.minimum(pos_hi, hard_hi)  # eq. 5.49-5.50
    relaxed = []
    for i in np.flatnonzero(lower > upper + _FEAS_TOL):
        relaxed.append(int(i))
        if hard_lo[i] <= hard_hi[i]:
            value = hard_hi[i] if pos_lo[i] > hard_hi[i] else hard_lo[i]
        else:
            value = np.clip(qdot[i], -v_max[i], v_max[i])
        lower[i] = upper[i] = value
    upper = np.maximum(upper, lower)  # remove sub-tolerance crossings
    return lower, upper, tuple(relaxed)


class JointVelocityQP:
    """Eq. 5.40-5.57 solved with piqp DenseSolver, set up once and then ``update``d (measured
    ~50 us per solve vs ~55 us with a fresh setup); re-set up after any non-solved status."""

    def __init__(self, config: JointQPConfig, limits: RobotLimits, control_dt: float) -> None:
        self.config = config
        self.limits = limits
        self.control_dt = float(control_dt)
        kp, kd = np.asarray(config.kp, dtype=float), np.asarray(config.kd, dtype=float)
        self.kd = kd
        self.torque_gain = kp * self.control_dt + kd  # diagonal of Kp dt + Kd (eq. 5.53)
        self._solver = None

    def build(self, J: np.ndarray, v_total: np.ndarray, q: np.ndarray, qdot: np.ndarray, bias_torque: np.ndarray) -> JointQPProblem:
        """Assemble the QP. J (6, 7) base-frame [linear; angular] Jacobian; v_total (6,) =
        [v_arm (m/s); omega (rad/s)] in the base frame; q, qdot (7,); bias_torque (7,) [Nm]."""
        J = np.asarray(J, dtype=float)
        P = J.T @ J + self.config.regularization * np.eye(7)  # eq. 5.44 + eps I
        c = -J.T @ np.asarray(v_total, dtype=float)  # -a, eq. 5.45
        lower, upper, relaxed = box_bounds(q, qdot, self.limits, self.control_dt, self.config.use_acceleration_limits)
        G = h_l = h_u = None
        if self.config.use_torque_limits:
            tau_max = np.asarray(self.limits.tau_max, dtype=float)
            offset = self.kd * np.asarray(qdot, dtype=float) - np.asarray(bias_torque, dtype=float)
            G = np.diag(self.torque_gain)
            h_l, h_u = -tau_max + offset, tau_max + offset  # eq. 5.53-5.55
        return JointQPProblem(P, c, lower, upper, G, h_l, h_u, relaxed)

    def solve(self, J: np.ndarray, v_total: np.ndarray, q: np.ndarray, qdot: np.ndarray, bias_torque: np.ndarray) -> JointQPResult:
        """zeta* for one control step (arguments as in ``build``); never raises."""
        start = time.perf_counter()
        try:
            problem = self.build(J, v_total, q, qdot, bias_torque)
            if problem.G is not None:
                # Kp dt + Kd is diagonal, so each torque row is an interval on one joint:
                # check it against the box up front instead of relying on the solver's
                # infeasibility detection.
                t_lo, t_hi = problem.h_l / self.torque_gain, problem.h_u / self.torque_gain
                if np.any(np.maximum(t_lo, problem.lower) > np.minimum(t_hi, problem.upper) + _FEAS_TOL):
                    return JointQPResult(np.zeros(7), "infeasible_torque", time.perf_counter() - start, problem.relaxed_joints)
            qdot_star, status = self._solve(problem)
        except Exception as exc:
            return JointQPResult(np.zeros(7), f"failed_exception:{type(exc).__name__}", time.perf_counter() - start)
        if qdot_star is None or not np.all(np.isfinite(qdot_star)):
            return JointQPResult(np.zeros(7), f"failed_{status}", time.perf_counter() - start, problem.relaxed_joints)
        status = "solved_relaxed" if problem.relaxed_joints else "solved"
        return JointQPResult(qdot_star, status, time.perf_counter() - start, problem.relaxed_joints)

    def _solve(self, problem: JointQPProblem) -> tuple[np.ndarray | None, str]:
        import piqp

        P = np.asfortranarray(problem.P)
        G = None if problem.G is None else np.asfortranarray(problem.G)
        if self._solver is None:
            self._solver = piqp.DenseSolver()
            self._solver.settings.verbose = False
            self._solver.setup(P, problem.c, None, None, G, problem.h_l, problem.h_u, problem.lower, problem.upper)
        else:
            self._solver.update(P=P, c=problem.c, G=G, h_l=problem.h_l, h_u=problem.h_u, x_l=problem.lower, x_u=problem.upper)
        status = self._solver.solve()
        if status != piqp.Status.PIQP_SOLVED:
            self._solver = None
            return None, status.name
        return np.array(self._solver.result.x), "solved"


class JointVelocitySLSQP(JointVelocityQP):
    """Same problem and interface, solved with scipy SLSQP (reference for benchmarks/tests)."""

    def _solve(self, problem: JointQPProblem) -> tuple[np.ndarray | None, str]:
        P, c = problem.P, problem.c
        constraints = []
        if problem.G is not None:
            G, h_l, h_u = problem.G, problem.h_l, problem.h_u
            constraints = [
                {"type": "ineq", "fun": lambda z: G @ z - h_l, "jac": lambda z: G},
                {"type": "ineq", "fun": lambda z: h_u - G @ z, "jac": lambda z: -G},
            ]
        x0 = np.clip(np.zeros(7), problem.lower, problem.upper)
        res = scipy.optimize.minimize(
            lambda z: 0.5 * z @ P @ z + c @ z, x0, jac=lambda z: P @ z + c, method="SLSQP",
            bounds=list(zip(problem.lower, problem.upper)), constraints=constraints,
            options={"ftol": 1e-14, "maxiter": 500},
        )
        return (res.x, "solved") if res.success else (None, f"slsqp_{res.status}")
