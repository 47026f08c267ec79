"""Splitting the desired EE velocity between the arm and the mobile base (sec. 5.3).

All vectors are in the base frame. v_des = v_base + v_arm (eq. 5.7) with
v_arm = [lam D1, lam D2, v_des_z] (eq. 5.10) and v_base = [v_des_x - lam D1, v_des_y - lam D2, 0]
(eq. 5.11); the splitters differ only in how they choose Delta = [D1, D2]:

* c1 ``FixedBaseSplitter``: identity, everything to the arm (the thesis's baseline).
* c2 ``LCQPSplitter``: eq. 5.30-5.39, disk replaced by a circumscribed N_p-gon, piqp.
* c3 ``QCCOSplitter``: eq. 5.14-5.16 (compact form 5.16), scipy SLSQP as in the thesis.
* c4 ``SOCPSplitter``: eq. 5.17-5.29, clarabel.

Failure never raises: ``SplitResult.status`` says what happened and the split falls back to the
safe fixed-base split (all to the arm, base zero), which the joint QP still bounds.

Walls (issue 12, :mod:`policies.walls`): with ``VelocitySplitter.walls`` set and the base pose
given to :meth:`VelocitySplitter.split`, every wall adds one linear row G Delta <= h to the
splitter's own problem (c2: beside the polygon rows; c3: an SLSQP constraint; c4: a nonnegative
cone), and the resulting base velocity is clipped as a final guard (``WallConstraints.clip``;
the arm then takes v_des - v_base). Without walls nothing changes (same code path, same numbers).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.sparse

from ._records import lazy_piqp as _piqp
from ._records import make
from .config import ClassicalPolicyConfig, RobotLimits, SplitterConfig
from .walls import Constraint, WallConstraints

LAMBDA_EPS = 1e-4
"""|lambda| below this is replaced by +-LAMBDA_EPS when forming hat v_mid = w / lambda."""


def adaptive_scaling(distance: float, r_lim: float, rate: float) -> float:
    """lambda = sgn(R - R_lim) (1 - exp(-alpha |R - R_lim|)) (eq. 5.9), in (-1, 1).

    distance R [m] = horizontal EE-base distance (eq. 5.8); r_lim R_lim [m]; rate alpha [1/m]."""
    gap = float(distance) - r_lim
    if gap != gap:  # nan in, nan out (as np.sign)
        return math.nan
    sign = 1.0 if gap > 0 else (-1.0 if gap < 0 else 0.0)
    return sign * (1.0 - math.exp(-rate * abs(gap)))


def mid_range_joint_velocity(
    q: np.ndarray,
    q_mid: np.ndarray,
    dt: float,
    gamma: float,
    qdot_min: np.ndarray,
    qdot_max: np.ndarray,
) -> np.ndarray:
    """dot bar q (7,) [rad/s] driving q toward mid-range (eq. 5.12-5.13), element-wise:
    gamma (q_mid - q) / dt clipped to [qdot_min, qdot_max].

    NOTE: eq. 5.13 as printed writes gamma (q_k - q_mid) / dt in its second case
    (q_mid - q_k < 0), which would push away from mid-range; the intended value in both cases
    is gamma (q_mid - q_k) / dt, clipped by the velocity limit on its side."""
    return np.array(_mid_range_list(np.asarray(q_mid, dtype=float).tolist(), np.asarray(q, dtype=float).tolist(),
                                    dt, gamma, np.asarray(qdot_min, dtype=float).tolist(),
                                    np.asarray(qdot_max, dtype=float).tolist()))


def _mid_range_list(q_mid: list, q: list, dt: float, gamma: float, qdot_min: list, qdot_max: list) -> list:
    """The one implementation of eq. 5.12-5.13, on Python floats (the split's hot path calls it
    directly; numpy calls on 7-vectors cost more than the arithmetic). nan stays nan, as in np.clip."""
    out = []
    for qm, qi, lo, hi in zip(q_mid, q, qdot_min, qdot_max):
        step = gamma * (qm - qi) / dt  # eq. 5.12 scaled
        out.append(lo if step < lo else (hi if step > hi else step))
    return out


def polygon_constraints(n_polygon: int, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """(N, d): N (N_p, 2) rows n_i = [cos phi_i, sin phi_i], phi_i = 2 pi i / N_p, and
    d (N_p,) = radius, so N Delta <= d is the N_p-gon circumscribed about the disk
    ||Delta|| <= radius (eq. 5.35-5.38); its vertices lie at radius / cos(pi / N_p)."""
    phi = 2.0 * np.pi * np.arange(n_polygon) / n_polygon  # eq. 5.37
    return np.column_stack([np.cos(phi), np.sin(phi)]), np.full(n_polygon, float(radius))


def project_onto_regular_polygon(x: float, y: float, radius: float, n_polygon: int) -> tuple[float, float]:
    """Euclidean projection of (x, y) onto the N_p-gon {Delta : N Delta <= radius} of
    :func:`polygon_constraints` (eq. 5.35-5.38), in closed form on Python floats.

    The LCQP's G = (c2 + c1 lam^2) I is isotropic (eq. 5.33), so its constrained minimizer is this
    projection of the unconstrained one G^-1 a (eq. 5.34). For a regular polygon the largest
    n_i . p belongs to the normal nearest p's angle (k); p is inside when n_k . p <= radius,
    else its projection is the foot on edge k or, beyond the edge's half-length
    radius tan(pi / N_p), the edge's vertex in that direction (the normal cones of edge k and its
    two vertices cover every outside point whose nearest normal is k)."""
    step = 2.0 * math.pi / n_polygon
    k = round(math.atan2(y, x) / step) % n_polygon
    phi = k * step  # eq. 5.37
    nx, ny = math.cos(phi), math.sin(phi)
    excess = nx * x + ny * y - radius
    if excess <= 0.0:
        return x, y
    t = ny * -x + nx * y  # coordinate along the edge (tangent [-sin phi, cos phi])
    half = radius * math.tan(math.pi / n_polygon)
    if -half <= t <= half:
        return x - excess * nx, y - excess * ny
    t = half if t > 0.0 else -half
    return radius * nx - t * ny, radius * ny + t * nx


def solve_qcco_on_the_disk(v_hat_des: tuple[float, float], v_hat_mid: tuple[float, float], lam: float, radius: float,
                           c1: float, c2: float, max_iterations: int = 30) -> tuple[float, float] | None:
    """argmin c1 ||lam D - v_hat_des|| + c2 ||D - v_hat_mid|| s.t. ||D|| <= radius (eq. 5.16-5.17, the
    problem of c3 and c4) on Python floats, or None when not certified (the caller then uses the
    conic solver). c4's default solve (v2.3, ``SplitterConfig.socp_backend``).

    With lam != 0 the objective is w1 ||D - p|| + w2 ||D - m||, w1 = c1 |lam|, p = v_hat_des / lam,
    w2 = c2, m = v_hat_mid: a weighted sum of distances to two points, minimized (without the disk)
    at the heavier point (w1 (|D - p|) + w2 |D - m| >= w2 |p - m| when w2 >= w1, with equality at m).
    If that point lies in the disk it is the answer. Otherwise the minimizer is on the circle
    D = radius (cos t, sin t): Newton's method on the derivative of the objective along the circle,
    from the heavier point's angle, and the result is certified by the KKT conditions of the convex
    problem (tangential gradient zero, gradient pointing into the disk: grad f = -mu D, mu >= 0)."""
    (d0, d1), (m0, m1) = v_hat_des, v_hat_mid
    R = radius
    if not R > 0.0:
        return None
    if lam == 0.0:  # the first term is constant: project m onto the disk
        n = math.hypot(m0, m1)
        return (m0, m1) if n <= R else (m0 * R / n, m1 * R / n)
    w1, w2 = c1 * abs(lam), c2
    p0, p1 = d0 / lam, d1 / lam
    if w2 >= w1:
        h0, h1 = m0, m1
    else:
        h0, h1 = p0, p1
    nh = math.hypot(h0, h1)
    if nh <= R:
        return (h0, h1)
    t = math.atan2(h1, h0)
    scale = (w1 + w2) * R
    for _ in range(max_iterations):
        ct, st = math.cos(t), math.sin(t)
        x0, x1 = R * ct, R * st
        g1 = g2 = 0.0
        grad0 = grad1 = 0.0
        for w, q0, q1 in ((w1, p0, p1), (w2, m0, m1)):
            e0, e1 = x0 - q0, x1 - q1
            h = math.hypot(e0, e1)
            if not h > 1e-15 * (1.0 + R):
                return None  # at a point: not differentiable there
            hd = (e0 * -x1 + e1 * x0) / h  # (x - q) . x' / h, x' = R (-sin t, cos t)
            hdd = (R * R - (e0 * x0 + e1 * x1)) / h - hd * hd / h
            g1 += w * hd
            g2 += w * hdd
            grad0 += w * e0 / h
            grad1 += w * e1 / h
        if abs(g1) <= 1e-13 * scale:
            if grad0 * x0 + grad1 * x1 <= 1e-12 * scale:  # KKT: grad f = -mu x, mu >= 0
                return (x0, x1)
            return None
        if g2 > 0.0:
            step = -g1 / g2
            step = max(-0.5, min(0.5, step))
        else:
            step = -0.1 if g1 > 0 else 0.1
        t += step
    return None


def qcco_objective(delta: np.ndarray, v_hat_des: np.ndarray, v_hat_mid: np.ndarray, lam: float, c1: float, c2: float) -> float:
    """c1 ||hat v_des - lam Delta|| + c2 ||Delta - hat v_mid|| (eq. 5.16)."""
    return float(c1 * np.linalg.norm(v_hat_des - lam * delta) + c2 * np.linalg.norm(delta - v_hat_mid))


@dataclass(frozen=True)
class SplitResult:
    """Output of a splitter; all vectors in the base frame."""

    v_arm_base: np.ndarray
    """v_b^arm (3,) [m/s], EE velocity relative to the base (eq. 5.10)."""
    v_base_base: np.ndarray
    """v_b^base (3,) [m/s], base linear velocity, z = 0 (eq. 5.11)."""
    delta: np.ndarray
    """Delta (2,) [m/s]."""
    lam: float
    """lambda of eq. 5.9."""
    status: str
    """"solved", "fixed_base", "zero_speed" or "fallback_<reason>" (safe split used); with walls
    "_walls_relaxed" is appended when the wall rows made the problem infeasible (solved without them)
    and "_wall_clipped" when the final guard cut the base velocity toward a wall."""
    solve_time_s: float
    """Wall time of the whole split [s]."""

    @property
    def ok(self) -> bool:
        return not self.status.startswith("fallback")


class VelocitySplitter:
    """Common interface and pre-processing (eq. 5.8-5.13); subclasses implement ``_solve``."""

    name = "base"

    def __init__(self, config: SplitterConfig, limits: RobotLimits, control_dt: float) -> None:
        self.config = config
        self.limits = limits
        self.control_dt = float(control_dt)
        self._gamma = config.gamma(self.control_dt)  # eq. 5.13's gamma per iteration
        self.q_mid = limits.q_mid
        self.qdot_max = np.asarray(limits.qdot_max, dtype=float)
        self._q_mid_list = np.asarray(self.q_mid, dtype=float).tolist()
        self._qdot_max_list = self.qdot_max.tolist()
        self._qdot_min_list = [-v for v in self._qdot_max_list]
        #: the walls of the episode (:class:`policies.walls.WallConstraints`), None: no walls
        self.walls: WallConstraints | None = None

    def split(
        self,
        v_des_base: np.ndarray,
        p_base_ee: np.ndarray,
        J_lin_base: np.ndarray,
        q: np.ndarray,
        speed: float,
        base_pose: np.ndarray | None = None,
    ) -> SplitResult:
        """Split v_des (3,) [m/s, base frame].

        p_base_ee (3,) [m] EE position in the base frame; J_lin_base (3, 7) arm linear Jacobian
        in the base frame; q (7,) [rad]; speed |v|(k) [m/s] sets the bound beta |v|(k) (5.15);
        base_pose (3,) odometry (x [m], y [m], yaw [rad]): needed for ``walls`` (ignored without)."""
        if self.walls is not None and base_pose is not None:
            return self._split_walls(v_des_base, p_base_ee, J_lin_base, q, speed, base_pose)
        start = time.perf_counter()
        cfg = self.config
        v_des = np.asarray(v_des_base, dtype=float)
        px, py = np.asarray(p_base_ee, dtype=float)[:2].tolist()
        lam = adaptive_scaling(math.hypot(px, py), cfg.r_lim, cfg.lambda_rate)  # 5.8-5.9
        v_hat_mid, radius = self._mid_and_radius(J_lin_base, q, lam, speed)
        try:
            delta, status = self._solve(v_des[:2].copy(), v_hat_mid, lam, radius)
        except Exception as exc:  # a solver must never take the control loop down
            delta, status = None, f"fallback_exception:{type(exc).__name__}"
        if delta is not None:
            delta = np.asarray(delta, dtype=float)
        if delta is None or not all(map(math.isfinite, delta.ravel().tolist())):
            status = status if status.startswith("fallback") else f"fallback_{status}"
            return self._result(v_des, np.zeros(2), lam, status, start, all_to_arm=True)
        return self._result(v_des, delta, lam, status, start)

    def _split_walls(self, v_des_base, p_base_ee, J_lin_base, q, speed, base_pose) -> SplitResult:
        """``split`` with the wall rows in the problem and the final clip (module docstring)."""
        start = time.perf_counter()
        walls = self.walls
        self.walls = None  # the plain pre-processing and solve, then the walls on top
        try:
            nb, u = walls.bounds(base_pose)
            plain = None
            cfg = self.config
            v_des = np.asarray(v_des_base, dtype=float)
            px, py = np.asarray(p_base_ee, dtype=float)[:2].tolist()
            lam = adaptive_scaling(math.hypot(px, py), cfg.r_lim, cfg.lambda_rate)  # 5.8-5.9
            con = walls.delta_constraint(nb, u, v_des[:2], lam)
            if con is not None:
                v_hat_mid, radius = self._mid_and_radius(J_lin_base, q, lam, speed)
                try:
                    delta, status = self._solve(v_des[:2].copy(), v_hat_mid, lam, radius, constraint=con)
                except Exception as exc:  # noqa: BLE001 - a solver must never take the control loop down
                    delta, status = None, f"fallback_exception:{type(exc).__name__}"
                if delta is not None and all(map(math.isfinite, np.asarray(delta, dtype=float).ravel().tolist())):
                    plain = self._result(v_des, np.asarray(delta, dtype=float), lam, status, start)
            if plain is None:  # no rows (|lambda| small), or infeasible with them: the plain split
                plain = self.split(v_des_base, p_base_ee, J_lin_base, q, speed)
                if con is not None and plain.ok:
                    plain = make(SplitResult, **{**plain.__dict__, "status": plain.status + "_walls_relaxed"})
        finally:
            self.walls = walls
        vb = plain.v_base_base
        clipped = walls.clip(nb, u, vb[:2])  # the final guard (the fallback for |lambda| ~ 0)
        status, v_arm, v_base = plain.status, plain.v_arm_base, vb
        change = abs(clipped[0] - vb[0]) + abs(clipped[1] - vb[1])
        if change > 0.0:
            v_base = np.array([clipped[0], clipped[1], 0.0])
            v_arm = np.array([v_des[0] - clipped[0], v_des[1] - clipped[1], v_des[2]])  # the arm takes the rest (eq. 5.7)
            if change > 1e-6:
                status += "_wall_clipped"
        return make(SplitResult, v_arm_base=v_arm, v_base_base=v_base, delta=plain.delta, lam=plain.lam,
                    status=status, solve_time_s=time.perf_counter() - start)

    def _mid_and_radius(self, J_lin_base, q, lam: float, speed: float) -> tuple[np.ndarray, float]:
        """hat v_mid (eq. 5.12-5.13, 5.16) and the bound beta |v| (5.15)."""
        cfg = self.config
        q_l = np.asarray(q, dtype=float).tolist()
        if len(q_l) != len(self._q_mid_list):
            raise ValueError(f"q must have {len(self._q_mid_list)} values, got {len(q_l)}")
        qdot_mid = _mid_range_list(self._q_mid_list, q_l, self.control_dt, self._gamma, self._qdot_min_list,
                                   self._qdot_max_list)  # eq. 5.12-5.13
        mid_x, mid_y = (np.asarray(J_lin_base, dtype=float) @ np.array(qdot_mid))[:2].tolist()  # = lam * hat v_mid (eq. 5.16)
        lam_safe = lam if abs(lam) >= LAMBDA_EPS else (LAMBDA_EPS if lam >= 0 else -LAMBDA_EPS)
        return np.array([mid_x / lam_safe, mid_y / lam_safe]), cfg.beta * max(0.0, float(speed))

    def _result(self, v_des: np.ndarray, delta: np.ndarray, lam: float, status: str, start: float, all_to_arm: bool = False) -> SplitResult:
        if all_to_arm:  # safe split: the arm takes v_des, the base stays still
            v_arm, delta = v_des.copy(), np.zeros(2)
            v_base = v_des - v_arm  # eq. 5.7 / 5.11
            v_base[2] = 0.0
        else:
            vx, vy, vz = v_des.tolist()
            d0, d1 = delta.tolist()
            ax, ay = lam * d0, lam * d1
            v_arm = np.array([ax, ay, vz])  # eq. 5.10
            v_base = np.array([vx - ax, vy - ay, 0.0])  # eq. 5.7 / 5.11
        return make(SplitResult, v_arm_base=v_arm, v_base_base=v_base, delta=delta, lam=lam, status=status,
                    solve_time_s=time.perf_counter() - start)

    def _solve(self, v_hat_des: np.ndarray, v_hat_mid: np.ndarray, lam: float, radius: float,
               constraint: Constraint | None = None) -> tuple[np.ndarray | None, str]:
        """Delta and a status; ``constraint``: extra rows G Delta <= h (the walls)."""
        raise NotImplementedError


class FixedBaseSplitter(VelocitySplitter):
    """c1: the base never moves, v_arm = v_des (identity; ch. 2)."""

    name = "c1"

    def split(self, v_des_base, p_base_ee, J_lin_base, q, speed, base_pose=None) -> SplitResult:  # type: ignore[override]
        v_des = np.asarray(v_des_base, dtype=float)  # the base never moves: walls need nothing
        return make(SplitResult, v_arm_base=v_des.copy(), v_base_base=np.zeros(3), delta=np.zeros(2), lam=0.0,
                    status="fixed_base", solve_time_s=0.0)


class LCQPSplitter(VelocitySplitter):
    """c2: min c1 ||hat v_des - lam Delta||^2 + c2 ||Delta - hat v_mid||^2 (eq. 5.30)
    s.t. N Delta <= beta |v| (N_p-gon, eq. 5.35-5.39), as the QP 1/2 Delta^T G Delta - a^T Delta
    with G = (c2 + c1 lam^2) I (5.33), a = c1 lam hat v_des + c2 hat v_mid (5.34).

    ``backend`` (None: ``config.lcqp_backend``): ``"projection"`` (v2.3 default: G is isotropic,
    so the minimizer is the closed-form projection of G^-1 a onto the polygon,
    :func:`project_onto_regular_polygon`; ~1/6 of piqp's time), ``"piqp"`` (the QP solver: set up once, then each step ``update``s G, a and the
    bound; v1-v2.2's default) or ``"slsqp"`` (reference for benchmarks). The three agree within
    the solvers' tolerances (tests/policies/test_splitting.py)."""

    name = "c2"

    def __init__(self, config: SplitterConfig, limits: RobotLimits, control_dt: float, backend: str | None = None) -> None:
        super().__init__(config, limits, control_dt)
        backend = config.lcqp_backend if backend is None else backend
        if backend not in ("projection", "piqp", "slsqp"):
            raise ValueError(f"backend must be 'projection', 'piqp' or 'slsqp', got {backend!r}")
        self.backend = backend
        self.normals, _ = polygon_constraints(config.n_polygon, 1.0)
        self._normals_f = np.asfortranarray(self.normals)
        self._solver = None
        # piqp copies its data on setup/update, so these buffers are refilled in place each step.
        self._P = np.zeros((2, 2), order="F")
        self._h = np.empty(len(self.normals))
        self._lower = np.full(len(self.normals), -np.inf)

    def _solve(self, v_hat_des, v_hat_mid, lam, radius, constraint=None):
        if radius <= 0.0:
            return np.zeros(2), "zero_speed"
        c = self.config
        g = c.c2 + c.c1 * lam**2  # eq. 5.33
        if constraint is not None:
            return self._solve_rows(v_hat_des, v_hat_mid, lam, radius, g, constraint)
        if self.backend == "projection":
            c1_lam = c.c1 * lam
            (d0, d1), (m0, m1) = np.asarray(v_hat_des, dtype=float).tolist(), np.asarray(v_hat_mid, dtype=float).tolist()
            x, y = (c1_lam * d0 + c.c2 * m0) / g, (c1_lam * d1 + c.c2 * m1) / g  # G^-1 a (eq. 5.33-5.34)
            if not math.isfinite(x + y + radius):
                return None, "projection_non_finite"
            x, y = project_onto_regular_polygon(x, y, radius, c.n_polygon)  # onto the polygon of 5.38
            return np.array([x, y]), "solved"
        if self.backend == "slsqp":
            a = c.c1 * lam * v_hat_des + c.c2 * v_hat_mid  # eq. 5.34
            h = np.full(len(self.normals), radius)  # eq. 5.38
            res = scipy.optimize.minimize(
                lambda x: 0.5 * g * x @ x - a @ x, np.zeros(2), jac=lambda x: g * x - a, method="SLSQP",
                constraints=[{"type": "ineq", "fun": lambda x: h - self.normals @ x, "jac": lambda x: -self.normals}],
                options={"ftol": 1e-12, "maxiter": 200},
            )
            return (res.x, "solved") if res.success else (None, f"slsqp_{res.status}")
        piqp = _piqp()
        c1_lam = c.c1 * lam
        (d0, d1), (m0, m1) = np.asarray(v_hat_des, dtype=float).tolist(), np.asarray(v_hat_mid, dtype=float).tolist()
        minus_a = np.array([-(c1_lam * d0 + c.c2 * m0), -(c1_lam * d1 + c.c2 * m1)])  # -a, eq. 5.34
        P = self._P
        P[0, 0] = P[1, 1] = g  # G = g I (eq. 5.33)
        h = self._h
        h.fill(radius)  # eq. 5.38
        try:
            if self._solver is None:
                self._solver = piqp.DenseSolver()
                self._solver.settings.verbose = False
                # Keep the setup's Ruiz scaling on update (halves the update's cost; the solution
                # changes within the solver tolerance, ~1e-8, at the same iteration counts).
                self._solver.settings.preconditioner_reuse_on_update = True
                self._solver.setup(P, minus_a, None, None, self._normals_f, self._lower, h, None, None)
            else:  # only what changes: G (via lambda), a and the bound
                self._solver.update(P=P, c=minus_a, h_u=h)
            status = self._solver.solve()
        except Exception:
            self._solver = None  # never reuse a solver left in an unknown state
            raise
        if status != piqp.Status.PIQP_SOLVED:
            self._solver = None  # set up afresh next time
            return None, f"piqp_{status.name}"
        return self._solver.result.x.copy(), "solved"  # (x is a read-only view into the solver)

    def _solve_rows(self, v_hat_des, v_hat_mid, lam, radius, g, constraint: Constraint):
        """The LCQP with extra rows (walls): polygon rows and ``constraint.G`` stacked, a fresh
        solve each step (the rows change with the pose; the plain problem's solver is untouched)."""
        c = self.config
        a = c.c1 * lam * np.asarray(v_hat_des, dtype=float) + c.c2 * np.asarray(v_hat_mid, dtype=float)  # eq. 5.34
        G = np.vstack([self.normals, constraint.G])
        h = np.concatenate([np.full(len(self.normals), radius), constraint.h])
        if self.backend == "slsqp":
            res = scipy.optimize.minimize(
                lambda x: 0.5 * g * x @ x - a @ x, np.zeros(2), jac=lambda x: g * x - a, method="SLSQP",
                constraints=[{"type": "ineq", "fun": lambda x: h - G @ x, "jac": lambda x: -G}],
                options={"ftol": 1e-12, "maxiter": 200},
            )
            ok = res.success and np.all(G @ res.x <= h + 1e-9)
            return (res.x, "solved") if ok else (None, f"slsqp_{res.status}")
        piqp = _piqp()
        solver = piqp.DenseSolver()
        solver.settings.verbose = False
        solver.setup(np.asfortranarray(g * np.eye(2)), -a, None, None, np.asfortranarray(G),
                     np.full(len(h), -np.inf), h, None, None)
        status = solver.solve()
        if status != piqp.Status.PIQP_SOLVED:
            return None, f"piqp_{status.name}"
        return solver.result.x.copy(), "solved"




class QCCOSplitter(VelocitySplitter):
    """c3: min c1 ||hat v_des - lam Delta|| + c2 ||Delta - hat v_mid|| (eq. 5.16)
    s.t. ||Delta||^2 <= beta^2 |v|^2 (eq. 5.15), scipy SLSQP as in the thesis.

    The objective is non-smooth where either norm vanishes; gradients use sqrt(||.||^2 + 1e-18).
    SLSQP starts at hat v_mid projected onto the disk (the optimum whenever c2 >= c1 |lam|)."""

    name = "c3"

    def _solve(self, v_hat_des, v_hat_mid, lam, radius, constraint=None):
        if radius <= 0.0:
            return np.zeros(2), "zero_speed"
        c1, c2 = self.config.c1, self.config.c2

        def fun(x):
            r1, r2 = v_hat_des - lam * x, x - v_hat_mid
            return c1 * np.sqrt(r1 @ r1 + 1e-18) + c2 * np.sqrt(r2 @ r2 + 1e-18)

        def jac(x):
            r1, r2 = v_hat_des - lam * x, x - v_hat_mid
            return -c1 * lam * r1 / np.sqrt(r1 @ r1 + 1e-18) + c2 * r2 / np.sqrt(r2 @ r2 + 1e-18)

        norm_mid = np.linalg.norm(v_hat_mid)
        x0 = v_hat_mid if norm_mid <= radius else v_hat_mid * (radius / norm_mid)
        scale = radius**2
        constraints = [{"type": "ineq", "fun": lambda x: (scale - x @ x) / scale, "jac": lambda x: -2.0 * x / scale}]
        if constraint is not None:  # the walls' rows G Delta <= h
            G, h = constraint.G, constraint.h
            constraints.append({"type": "ineq", "fun": lambda x: h - G @ x, "jac": lambda x: -G})
        res = scipy.optimize.minimize(
            fun, x0, jac=jac, method="SLSQP", constraints=constraints,
            options={"ftol": 1e-12, "maxiter": 200},
        )
        if not res.success and not (res.status == 8 and np.linalg.norm(res.x) <= radius * (1 + 1e-6)):
            return None, f"slsqp_{res.status}"  # status 8: positive directional derivative at a kink
        if constraint is not None and not np.all(constraint.G @ res.x <= constraint.h + 1e-9):
            return None, "slsqp_walls_infeasible"
        return res.x, "solved"


class SOCPSplitter(VelocitySplitter):
    """c4: eq. 5.17-5.29 with x = [x1, x2, D1, D2]: min c1 x1 + c2 x2 s.t.
    ||lam Delta - hat v_des|| <= x1, ||Delta - hat v_mid|| <= x2, ||Delta|| <= beta |v|,
    each written as s_k = h_k - G_k x in a 3-dim second-order cone (eq. 5.25-5.29), clarabel.

    The clarabel solver is built once and then updated in place (``DefaultSolver.update``: G's
    lambda entries and h), which skips the setup (equilibration, symbolic factorization) and the
    scipy.sparse construction of a fresh solver each step. The update reuses the first problem's
    equilibration, so the result differs from a fresh setup's within clarabel's tolerances (both
    are equally close to the exact optimum).

    v2.3 (``backend="exact"``, ``SplitterConfig.socp_backend``): the same optimum from
    :func:`solve_qcco_on_the_disk` (closed form or Newton along the circle, certified by the KKT
    conditions), clarabel only where that is not certified (~0.1 % of random problems, none seen in
    episodes); ``"clarabel"`` always solves the conic program (v1-v2.2)."""

    name = "c4"

    # x = [x1, x2, D1, D2]; the 9 x 4 G of eq. 5.27-5.29 in CSC form with a fixed pattern: column
    # j holds rows _G_INDICES[_G_INDPTR[j]:_G_INDPTR[j + 1]], all -1 except data[2] = G[1, 2] and
    # data[5] = G[2, 3] = -lam (kept as entries even when lambda = 0, so clarabel's data update
    # applies). The problem is set up once; each step updates these values and h.
    _G_INDICES = np.array([0, 3, 1, 4, 7, 2, 5, 8], dtype=np.int64)
    _G_INDPTR = np.array([0, 1, 2, 5, 8], dtype=np.int64)

    def __init__(self, config: SplitterConfig, limits: RobotLimits, control_dt: float, backend: str | None = None) -> None:
        super().__init__(config, limits, control_dt)
        backend = config.socp_backend if backend is None else backend
        if backend not in ("exact", "clarabel"):
            raise ValueError(f"backend must be 'exact' or 'clarabel', got {backend!r}")
        self.backend = backend
        self._solver = None
        self._G_data = np.full(8, -1.0)
        self._h = np.zeros(9)

    def _setup(self) -> None:
        import clarabel

        c = self.config
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False  # no rows to presolve away here; and it blocks data updates
        settings.input_sparse_dropzeros = False
        G = scipy.sparse.csc_matrix((self._G_data.copy(), self._G_INDICES, self._G_INDPTR), shape=(9, 4))
        self._solver = clarabel.DefaultSolver(
            scipy.sparse.csc_matrix((4, 4)),
            np.array([c.c1, c.c2, 0.0, 0.0]),  # eq. 5.18
            G,
            self._h.copy(),
            [clarabel.SecondOrderConeT(3)] * 3,
            settings,
        )
        self._ok_statuses = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)

    def _solve(self, v_hat_des, v_hat_mid, lam, radius, constraint=None):
        if radius <= 0.0:
            return np.zeros(2), "zero_speed"
        if constraint is not None:
            return self._solve_rows(v_hat_des, v_hat_mid, lam, radius, constraint)
        if self.backend == "exact":
            c = self.config
            des, mid = np.asarray(v_hat_des, dtype=float).tolist(), np.asarray(v_hat_mid, dtype=float).tolist()
            if not math.isfinite(sum(des) + sum(mid) + lam + radius):
                return None, "non_finite_input"
            delta = solve_qcco_on_the_disk(des, mid, float(lam), radius, c.c1, c.c2)
            if delta is not None:
                return np.array(delta), "solved"
        data, h = self._G_data, self._h
        data[2] = data[5] = -lam  # eq. 5.27
        (d0, d1), (m0, m1) = np.asarray(v_hat_des, dtype=float).tolist(), np.asarray(v_hat_mid, dtype=float).tolist()
        h[1], h[2], h[4], h[5], h[6] = -d0, -d1, -m0, -m1, radius  # eq. 5.27-5.29
        try:
            if self._solver is None:
                self._setup()  # the problem is built once; later steps update G's values and h
            else:
                self._solver.update(A=data, b=h)
            solution = self._solver.solve()
        except Exception:
            self._solver = None  # never reuse a solver left in an unknown state
            raise
        if solution.status not in self._ok_statuses:
            self._solver = None  # set up afresh next time
            return None, f"clarabel_{solution.status}"
        x = solution.x
        return np.array([x[2], x[3]]), "solved"

    def _solve_rows(self, v_hat_des, v_hat_mid, lam, radius, constraint: Constraint):
        """The SOCP with a nonnegative cone of extra rows (walls): h_w - [0, 0, G_w] x >= 0; a fresh
        solver each step (the plain problem's solver is untouched)."""
        import clarabel

        c = self.config
        (d0, d1), (m0, m1) = np.asarray(v_hat_des, dtype=float).tolist(), np.asarray(v_hat_mid, dtype=float).tolist()
        m = len(constraint.h)
        G = np.zeros((9 + m, 4))
        G[self._G_INDICES, np.repeat(np.arange(4), np.diff(self._G_INDPTR))] = -1.0  # the pattern above
        G[1, 2] = G[2, 3] = -lam  # eq. 5.27
        G[9:, 2:] = constraint.G
        h = np.zeros(9 + m)
        h[1], h[2], h[4], h[5], h[6] = -d0, -d1, -m0, -m1, radius  # eq. 5.27-5.29
        h[9:] = constraint.h
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        solver = clarabel.DefaultSolver(scipy.sparse.csc_matrix((4, 4)), np.array([c.c1, c.c2, 0.0, 0.0]),
                                        scipy.sparse.csc_matrix(G), h,
                                        [clarabel.SecondOrderConeT(3)] * 3 + [clarabel.NonnegativeConeT(m)], settings)
        solution = solver.solve()
        if solution.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
            return None, f"clarabel_{solution.status}"
        x = solution.x
        return np.array([x[2], x[3]]), "solved"


def make_splitter(config: ClassicalPolicyConfig, reference: bool = False) -> VelocitySplitter:
    """Splitter for ``config.splitter.controller``. With ``reference=True`` every mobile-base
    controller is solved with scipy SLSQP: c2 -> the same LCQP by SLSQP, c3/c4 -> QCCO by SLSQP
    (c4's SOCP has the same optimum as c3's QCCO)."""
    args = (config.splitter, config.limits, config.control_dt)
    controller = config.splitter.controller
    if controller == "c1":
        return FixedBaseSplitter(*args)
    if controller == "c2":
        return LCQPSplitter(*args, backend="slsqp" if reference else None)
    if controller == "c3" or reference:
        return QCCOSplitter(*args)
    return SOCPSplitter(*args)
