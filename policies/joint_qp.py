"""Joint velocities within the hardware constraints (sec. 5.4, eq. 5.40-5.57).

min_zeta ||J zeta - v_total||^2 + eps ||zeta||^2      (eq. 5.41, plus the regularization)
s.t. lower <= zeta <= upper                            (eq. 5.49-5.50: position, velocity, acceleration)
     tau_min + Kd qdot - bias <= (Kp dt + Kd) zeta <= tau_max + Kd qdot - bias   (eq. 5.53)

with bias = Coriolis + gravity torque (7,) [Nm]. Kp dt + Kd is diagonal, so each torque row is an
interval on one joint: v2.3 intersects them with the box and solves the box QP exactly
(:func:`solve_box_qp`, ``JointQPConfig.solver="active_set"``), with piqp on the full problem as the
fallback and as ``solver="piqp"`` (v1-v2.2). Failure never raises: the result carries
qdot = zeros and a status. Statuses: "solved", "solved_relaxed" (some box bounds crossed and
were relaxed, see ``JointQPResult.relaxed_joints``), "infeasible_torque" (the torque rows
cannot be met inside the box), "failed_<solver status>" / "failed_exception:<type>".
"""

from __future__ import annotations

import math
import time
from operator import mul as _mul
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
from scipy.linalg.lapack import dposv as _dposv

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
    box_lower: np.ndarray | None = None
    """(7,) the box intersected with the torque rows (each an interval on one joint: G is
    diagonal), what ``solve_box_qp`` solves over; None: not built."""
    box_upper: np.ndarray | None = None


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


_RHS_TEMPLATE: dict[int, np.ndarray] = {}  # n -> [0 | I] (n, n + 1), the right-hand side of solve_box_qp


def _solve_small(A: list[list[float]], b: list[float]) -> list[float] | None:
    """A x = b for a small symmetric positive definite A (lists), Gaussian elimination on floats
    (no pivoting needed for SPD); None when a pivot is not positive."""
    m = len(b)
    A = [row[:] for row in A]
    b = b[:]
    for k in range(m):
        pivot = A[k][k]
        if not pivot > 0.0:
            return None
        row_k = A[k]
        for r in range(k + 1, m):
            f = A[r][k] / pivot
            if f != 0.0:
                row_r = A[r]
                for j in range(k, m):
                    row_r[j] -= f * row_k[j]
                b[r] -= f * b[k]
    x = [0.0] * m
    for k in range(m - 1, -1, -1):
        row_k = A[k]
        x[k] = (b[k] - sum(map(_mul, row_k[k + 1:], x[k + 1:]))) / row_k[k]
    return x


def _bound_set_minimizer(B: list, t: list, state: list, lo: list, Pi: list, Pl: list, cl: list,
                         xu_l: list) -> tuple[list, list] | None:
    """The minimizer with the variables B held at their bounds t, and the multipliers mu on B
    (see :func:`solve_box_qp`), on Python floats; None when the small system is singular."""
    n = len(xu_l)
    if 2 * len(B) <= n:  # few bounds: the multipliers' system (|B| x |B|)
        mu = _solve_small([[Pi[i][j] for j in B] for i in B], [xu_l[i] - ti for i, ti in zip(B, t)])
        if mu is None:
            return None
        xs = [xu_l[k] - sum(map(_mul, [Pi[k][j] for j in B], mu)) for k in range(n)]
    else:  # many bounds: the free variables' system (|F| x |F|), mu = -(P x + c)_B
        F = [i for i in range(n) if state[i] == 0]
        xs = lo[:]
        for i, ti in zip(B, t):
            xs[i] = ti
        if F:
            x_f = _solve_small([[Pl[i][j] for j in F] for i in F],
                               [-cl[i] - sum(map(_mul, [Pl[i][j] for j in B], t)) for i in F])
            if x_f is None:
                return None
            for i, v in zip(F, x_f):
                xs[i] = v
        mu = [-(cl[i] + sum(map(_mul, Pl[i], xs))) for i in B]
    for i, ti in zip(B, t):
        xs[i] = ti
    return xs, mu


def _broken_conditions(state: list, xs: list, mu_of: dict, lo: list, hi: list, tol: float) -> list:
    """(variable, new state) for every variable that breaks its KKT condition: a free one outside
    the box (-> the bound it crossed), a bound one with the wrong sign of mu (-> free)."""
    broken = []
    for i in range(len(xs)):
        s = state[i]
        if s == 0:
            if xs[i] < lo[i] - tol:
                broken.append((i, -1))
            elif xs[i] > hi[i] + tol:
                broken.append((i, 1))
        elif lo[i] != hi[i] and (mu_of[i] > tol if s < 0 else mu_of[i] < -tol):
            broken.append((i, 0))
    return broken


def solve_box_qp(P: np.ndarray, c: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 max_iterations: int = 10) -> np.ndarray | None:
    """argmin 1/2 x^T P x + c^T x s.t. lower <= x <= upper for a symmetric positive definite P
    (n small), exact up to round-off, or None when it does not finish within ``max_iterations``
    or P is not positive definite (the caller then uses the QP solver). Requires lower <= upper.

    One LAPACK Cholesky solve (``dposv``; ~1/6 of ``np.linalg.solve``'s time on a 7x7) gives the
    unconstrained minimizer x_u = -P^-1 c and P^-1; x_u is the answer when it lies in the box
    (the common case). Otherwise, with the variables B held at their bounds t_B, the minimizer is
    x = x_u - P^-1[:, B] mu with (P^-1)_BB mu = x_u,B - t_B, and the gradient P x + c is
    -mu on B, zero elsewhere (the KKT conditions: mu <= 0 at a lower, mu >= 0 at an upper bound);
    with more bounds than free variables the free ones' own system P_FF x_F = -(c_F + P_FB t_B)
    is the smaller one to solve.
    B is found by block principal pivoting (Judice and Pires 1994): every variable that breaks its
    condition (a free one outside the box, a bound one with the wrong sign of mu) changes its
    state at once while that lowers the count of broken conditions (3 tries without progress
    allowed), else only the last one does (Murty's rule, which terminates for a positive definite
    P). It starts from the clip pattern of x_u; the small systems are solved on Python floats. A
    variable with lower == upper stays at its bound."""
    n = len(c)
    rhs = _RHS_TEMPLATE.get(n)
    if rhs is None:
        rhs = _RHS_TEMPLATE[n] = np.hstack([np.zeros((n, 1)), np.eye(n)])
    rhs = rhs.copy()
    rhs[:, 0] = -c
    _, sol, info = _dposv(P, rhs)
    if info != 0:
        return None
    xu = sol[:, 0]
    xs, lo, hi = xu.tolist(), lower.tolist(), upper.tolist()
    if all(lo[i] <= xs[i] <= hi[i] for i in range(n)):
        return xu
    Pi = sol[:, 1:].tolist()
    Pl, cl = P.tolist(), c.tolist()
    xu_l = xs
    # state: -1 at lower, +1 at upper, 0 free; start from the clip pattern of x_u
    state = [-1 if (lo[i] == hi[i] or xs[i] < lo[i]) else (1 if xs[i] > hi[i] else 0) for i in range(n)]
    best, tries = n + 1, 3
    scale = 1.0 + max(map(abs, xu_l))
    for _ in range(max_iterations):
        B = [i for i in range(n) if state[i] != 0]
        t = [lo[i] if state[i] < 0 else hi[i] for i in B]
        candidate = _bound_set_minimizer(B, t, state, lo, Pi, Pl, cl, xu_l)
        if candidate is None:
            return None
        xs, mu = candidate
        broken = _broken_conditions(state, xs, dict(zip(B, mu)), lo, hi, 1e-12 * scale)
        if not broken:
            return np.minimum(np.maximum(np.array(xs), lower), upper)  # round-off of the free ones
        if len(broken) < best:
            best, tries = len(broken), 3
        elif tries > 0:
            tries -= 1
        else:
            broken = broken[-1:]  # Murty's rule
        for i, s in broken:
            state[i] = s
    return None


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
        h_l, h_u, box_l, box_u, infeasible, tol = [], [], [], [], False, _FEAS_TOL
        if torque:
            for lo, hi, qdi, bi, (_, _, _, _, _, tau_min, tau_max, kd, gain) in zip(
                    lower, upper, qdot_l, bias_l, self._joint_constants):
                offset = kd * qdi - bi  # eq. 5.53-5.55, and the interval check of solve()
                hl, hu = tau_min + offset, tau_max + offset
                h_l.append(hl)
                h_u.append(hu)
                t_lo, t_hi = hl / gain, hu / gain
                b_lo, b_hi = (t_lo if t_lo >= lo else lo), (t_hi if t_hi <= hi else hi)  # box and torque row
                if b_lo > b_hi + tol:
                    infeasible = True
                box_l.append(b_lo)
                box_u.append(b_hi if b_hi >= b_lo else b_lo)  # crossings within tol (larger: infeasible)
        if torque:  # (one fromiter is cheaper than six np.array of lists)
            lower, upper, h_l, h_u, box_l, box_u = np.fromiter(lower + upper + h_l + h_u + box_l + box_u, float, 42).reshape(6, 7)
            G = self._G
        else:
            lower, upper = np.fromiter(lower + upper, float, 14).reshape(2, 7)
            G = h_l = h_u = None
            box_l, box_u = lower, upper
        problem = make(JointQPProblem, P=P, c=c, lower=lower, upper=upper, G=G, h_l=h_l, h_u=h_u, relaxed_joints=relaxed,
                       box_lower=box_l, box_upper=box_u)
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
        if self.config.solver == "active_set" and problem.box_lower is not None:
            if problem.G is None or problem.G is self._G:  # torque rows (diagonal) already in the box
                x = solve_box_qp(problem.P, problem.c, problem.box_lower, problem.box_upper)
                if x is not None:
                    return x, "solved"
        return self._solve_piqp(problem)

    def _solve_piqp(self, problem: JointQPProblem) -> tuple[np.ndarray | None, str]:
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
