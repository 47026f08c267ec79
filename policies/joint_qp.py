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

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from ._records import lazy_piqp as _piqp
from ._records import make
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
    q: np.ndarray, qdot: np.ndarray, limits: RobotLimits, dt: float, use_acceleration_limits: bool = True,
    margin: float = 0.0, horizon: float | None = None,
) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """(lower, upper, relaxed) of eq. 5.49-5.50, each bound (7,) [rad/s], for finite q, qdot (7,).

    lower = max((q_min - q)/dt, qdot_min, qdot + qddot_min dt), upper = min(...). Where they
    cross (a joint already past a position limit, or moving faster than the acceleration limit
    lets it stop), the position bound is dropped first and zeta is pinned to the end of the
    velocity/acceleration interval that moves back toward the position range; if velocity and
    acceleration bounds cross too (|qdot| beyond qdot_max + qddot_max dt), the velocity bound
    alone is kept and zeta is pinned to its end nearest qdot. (One implementation,
    :func:`_box_rows`, shared with the joint QP's hot path.)

    v2 (``JointQPConfig.limit_margin``, ``limit_horizon``): the position rows use q_min + margin,
    q_max - margin and the time max(dt, horizon) in place of dt; margin 0 and horizon None are the
    printed eq. 5.46."""
    q_l, qdot_l = _finite7(q, "q"), _finite7(qdot, "qdot")
    v_max = np.asarray(limits.qdot_max, dtype=float).tolist()
    a_dt = (np.asarray(limits.qddot_max, dtype=float) * dt).tolist() if use_acceleration_limits else [0.0] * 7
    joints = [(float(lo) + margin, float(hi) - margin, -vm, vm, ad)
              for lo, hi, vm, ad in zip(limits.q_min, limits.q_max, v_max, a_dt)]
    lower, upper, relaxed = _box_rows(q_l, qdot_l, joints, use_acceleration_limits, dt, horizon)
    return np.array(lower), np.array(upper), relaxed


def _finite7(x, name: str) -> list[float]:
    values = np.asarray(x, dtype=float).ravel().tolist()
    if len(values) != 7 or not math.isfinite(sum(values)):
        raise ValueError(f"{name} must be 7 finite values, got {x!r}")
    return values


def _box_rows(q: list, qdot: list, joints: list, acc: bool, dt: float,
              horizon: float | None = None) -> tuple[list, list, tuple[int, ...]]:
    """(lower, upper, relaxed) of eqs. 5.46-5.50 with the relaxation of :func:`box_bounds`, the one
    implementation, on Python floats (the hot path: numpy calls on 7-vectors cost more than the
    arithmetic). ``joints``: per joint (q_min, q_max, v_min, v_max, qddot_max dt, ...), the
    position limits with any margin applied; ``horizon`` [s]: the position rows' time (None or
    below dt: dt)."""
    lower, upper, relaxed = [], [], []
    t_pos = dt if horizon is None or horizon < dt else horizon
    for i, (qi, qdi, lim) in enumerate(zip(q, qdot, joints)):
        q_min, q_max, v_min, v_max, a_dt = lim[:5]
        pos_lo = (q_min - qi) / t_pos  # eq. 5.46
        pos_hi = (q_max - qi) / t_pos
        if acc:  # eq. 5.47-5.48
            t = qdi - a_dt
            hard_lo = v_min if v_min >= t else t
            t = qdi + a_dt
            hard_hi = v_max if v_max <= t else t
        else:
            hard_lo, hard_hi = v_min, v_max  # eq. 5.47
        lo = pos_lo if pos_lo >= hard_lo else hard_lo  # eq. 5.49-5.50
        hi = pos_hi if pos_hi <= hard_hi else hard_hi
        if lo > hi + _FEAS_TOL:  # crossed: relaxed
            relaxed.append(i)
            if hard_lo <= hard_hi:
                lo = hi = hard_hi if pos_lo > hard_hi else hard_lo
            else:
                v = qdi if qdi >= -v_max else -v_max
                lo = hi = v if v <= v_max else v_max
        if not hi >= lo:  # remove sub-tolerance crossings
            hi = lo
        lower.append(lo)
        upper.append(hi)
    return lower, upper, tuple(relaxed)


class JointVelocityQP:
    """Eq. 5.40-5.57 solved with piqp DenseSolver, set up once and then ``update``d each step;
    re-set up after any non-solved status. The constant data (limits, eps I, G = Kp dt + Kd) are
    converted once and the bounds are computed on floats, so a step costs little beyond the solve.
    The built problem's G is that one shared, read-only matrix."""

    def __init__(self, config: JointQPConfig, limits: RobotLimits, control_dt: float) -> None:
        self.config = config
        self.limits = limits
        self.control_dt = float(control_dt)
        kp, kd = np.asarray(config.kp, dtype=float), np.asarray(config.kd, dtype=float)
        self.kd = kd
        self.torque_gain = kp * self.control_dt + kd  # diagonal of Kp dt + Kd (eq. 5.53)
        self._solver = None
        # Constant data, converted once (arrays for the numpy path, lists for the float path).
        dt = self.control_dt
        self._reg_eye = config.regularization * np.eye(7)
        self._q_min = np.asarray(limits.q_min, dtype=float)
        self._q_max = np.asarray(limits.q_max, dtype=float)
        self._v_max = np.asarray(limits.qdot_max, dtype=float)
        self._v_min = -self._v_max
        self._a_max_dt = np.asarray(limits.qddot_max, dtype=float) * dt if config.use_acceleration_limits else None
        self._tau_max = np.asarray(limits.tau_max, dtype=float)
        self._tau_min = -self._tau_max
        self._G = np.diag(self.torque_gain)
        self._G.flags.writeable = False  # shared by every built problem
        self._G_f = np.asfortranarray(self._G)
        margin = float(config.limit_margin)
        self._limit_horizon = config.limit_horizon
        self._joint_constants = list(zip(
            (self._q_min + margin).tolist(), (self._q_max - margin).tolist(), self._v_min.tolist(), self._v_max.tolist(),
            (self._a_max_dt if self._a_max_dt is not None else np.zeros(7)).tolist(),
            self._tau_min.tolist(), self._tau_max.tolist(), self.kd.tolist(), self.torque_gain.tolist(),
        ))

    def build(self, J: np.ndarray, v_total: np.ndarray, q: np.ndarray, qdot: np.ndarray, bias_torque: np.ndarray) -> JointQPProblem:
        """Assemble the QP. J (6, 7) base-frame [linear; angular] Jacobian; v_total (6,) =
        [v_arm (m/s); omega (rad/s)] in the base frame; q, qdot (7,); bias_torque (7,) [Nm]."""
        return self._assemble(J, v_total, q, qdot, bias_torque)[0]

    def _assemble(self, J, v_total, q, qdot, bias_torque) -> tuple[JointQPProblem, bool]:
        """(problem, torque rows infeasible within the box)."""
        J = np.asarray(J, dtype=float)
        Jt = J.T
        P = Jt @ J + self._reg_eye  # eq. 5.44 + eps I
        c = -(Jt @ np.asarray(v_total, dtype=float))  # -a, eq. 5.45
        torque = self.config.use_torque_limits
        q_l, qdot_l = _finite7(q, "q"), _finite7(qdot, "qdot")
        bias_l = _finite7(bias_torque, "bias_torque") if torque else [0.0] * 7
        # The bounds on Python floats (eqs. 5.46-5.50: _box_rows), then the torque rows per joint.
        lower, upper, relaxed = _box_rows(q_l, qdot_l, self._joint_constants, self._a_max_dt is not None,
                                          self.control_dt, self._limit_horizon)
        h_l, h_u, infeasible, tol = [], [], False, _FEAS_TOL
        if torque:
            for lo, hi, qdi, bi, (_, _, _, _, _, tau_min, tau_max, kd, gain) in zip(
                    lower, upper, qdot_l, bias_l, self._joint_constants):
                offset = kd * qdi - bi  # eq. 5.53-5.55, and the interval check of solve()
                hl, hu = tau_min + offset, tau_max + offset
                h_l.append(hl)
                h_u.append(hu)
                t_lo, t_hi = hl / gain, hu / gain
                if (t_lo if t_lo >= lo else lo) > (t_hi if t_hi <= hi else hi) + tol:
                    infeasible = True
        if torque:  # (one fromiter is cheaper than four np.array of lists)
            lower, upper, h_l, h_u = np.fromiter(lower + upper + h_l + h_u, float, 28).reshape(4, 7)
            G = self._G
        else:
            lower, upper = np.fromiter(lower + upper, float, 14).reshape(2, 7)
            G = h_l = h_u = None
        problem = make(JointQPProblem, P=P, c=c, lower=lower, upper=upper, G=G, h_l=h_l, h_u=h_u, relaxed_joints=relaxed)
        return problem, infeasible

    def solve(self, J: np.ndarray, v_total: np.ndarray, q: np.ndarray, qdot: np.ndarray, bias_torque: np.ndarray) -> JointQPResult:
        """zeta* for one control step (arguments as in ``build``); never raises."""
        start = time.perf_counter()
        try:
            # Kp dt + Kd is diagonal, so each torque row is an interval on one joint: _assemble
            # checks it against the box up front instead of relying on the solver's
            # infeasibility detection.
            try:
                problem, infeasible = self._assemble(J, v_total, q, qdot, bias_torque)
            except ValueError:  # q, qdot or the bias torque not 7 finite values
                return JointQPResult(np.zeros(7), "failed_non_finite_input", time.perf_counter() - start)
            if infeasible:
                return JointQPResult(np.zeros(7), "infeasible_torque", time.perf_counter() - start, problem.relaxed_joints)
            qdot_star, status = self._solve(problem)
        except Exception as exc:
            return JointQPResult(np.zeros(7), f"failed_exception:{type(exc).__name__}", time.perf_counter() - start)
        if qdot_star is None or not (math.isfinite(sum(qdot_star.tolist())) or np.isfinite(qdot_star).all()):
            return JointQPResult(np.zeros(7), f"failed_{status}", time.perf_counter() - start, problem.relaxed_joints)
        status = "solved_relaxed" if problem.relaxed_joints else "solved"
        return make(JointQPResult, qdot=qdot_star, status=status, solve_time_s=time.perf_counter() - start,
                    relaxed_joints=problem.relaxed_joints)

    def _solve(self, problem: JointQPProblem) -> tuple[np.ndarray | None, str]:
        piqp = _piqp()
        P = np.asfortranarray(problem.P)
        G = problem.G
        if G is not None:
            G = self._G_f if G is self._G else np.asfortranarray(G)
        try:
            if self._solver is None:
                self._solver = piqp.DenseSolver()
                self._solver.settings.verbose = False
                # Keep the setup's Ruiz scaling on update (halves the update's cost; the scaling
                # only conditions the problem: the solution changes within the solver tolerance,
                # ~1e-11 here, at the same iteration counts).
                self._solver.settings.preconditioner_reuse_on_update = True
                self._solver.setup(P, problem.c, None, None, G, problem.h_l, problem.h_u, problem.lower, problem.upper)
            else:
                # G is constant, but passing it again keeps piqp's results bit-identical to the
                # earlier every-field update (leaving it out changes them at the 1e-11 level).
                self._solver.update(P=P, c=problem.c, G=G, h_l=problem.h_l, h_u=problem.h_u, x_l=problem.lower, x_u=problem.upper)
            status = self._solver.solve()
        except Exception:
            self._solver = None  # never reuse a solver left in an unknown state
            raise
        if status != piqp.Status.PIQP_SOLVED:
            self._solver = None
            return None, status.name
        return self._solver.result.x.copy(), "solved"  # (x is a read-only view into the solver)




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
