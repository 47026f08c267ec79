"""Unconstrained-direction estimation: initial probing (ch. 3) and online estimation (ch. 4).

Frames and signs
----------------
* EE frame: the grasp frame; z_EE points from the hand into the handle, so pulling toward the
  robot is -z_EE and the fixed initial estimate is e0 = [0, 0, -1].
* ``force_ee`` is the force the ENVIRONMENT exerts on the end effector, in the EE frame (a wrist
  F/T reading compensated for the hand). The thesis's haptic update (eq. 4.1-4.3) uses the force
  the robot exerts ON the environment, i.e. ``-force_ee``; the negation is done here, once.
* Positions for the fixed-grasp (PCA) estimator are EE positions in the world (odometry) frame;
  the PCA direction is rotated into the EE frame with the given R_world_ee.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack as _lapack

from .config import InitialEstimationConfig, OnlineEstimationConfig

_TINY = 1e-12
E0_EE = np.array([0.0, 0.0, -1.0])
"""Fixed initial estimate e0 (sec. 7.1), EE frame."""
_EYE3 = np.eye(3)


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    norm = math.sqrt(float(v @ v)) if v.ndim == 1 else float(np.linalg.norm(v))
    return v / norm if norm > _TINY else np.array(fallback, dtype=float)


def _unit3(x: float, y: float, z: float, fallback: list[float]) -> list[float]:
    """_unit on a 3-vector of Python floats (the hot path works on floats, not small arrays)."""
    norm = math.sqrt(x * x + y * y + z * z)
    return [x / norm, y / norm, z / norm] if norm > _TINY else list(fallback)


def projection(n: np.ndarray) -> np.ndarray:
    """bar P(n) = I - n n^T (eq. 3.7), (3, 3); projects onto the plane with normal n.

    n (3,) is normalized first (zero n gives the identity)."""
    n = np.asarray(n, dtype=float)
    norm = np.linalg.norm(n)
    if norm <= _TINY:
        return np.eye(3)
    n = n / norm
    return _EYE3 - np.outer(n, n)


# --------------------------------------------------------------------------- ch. 3


def candidate_directions(n_x: int, n_y: int) -> np.ndarray:
    """Candidate initial directions D (eq. 3.1-3.2), EE frame, shape (N, 3), unit rows, z <= 0.

    Grid x_i = i dx, y_j = j dy with dx = 2/(N_x-1), dy = 2/(N_y-1) (eq. 3.1), kept where
    x^2 + y^2 <= 1, completed with z = -sqrt(1 - x^2 - y^2). N_x = N_y = 5 gives 13 vectors."""
    for name, value in (("n_x", n_x), ("n_y", n_y)):
        if not isinstance(value, (int, np.integer)) or value < 3 or value % 2 == 0:
            raise ValueError(f"{name} must be an odd int >= 3, got {value!r}")
    xs = np.linspace(-1.0, 1.0, n_x)
    ys = np.linspace(-1.0, 1.0, n_y)
    rows = []
    for x in xs:
        for y in ys:
            r2 = x * x + y * y
            if r2 <= 1.0 + 1e-12:
                rows.append((x, y, -np.sqrt(max(0.0, 1.0 - r2))))
    return np.array(rows)


def initial_direction_from_probes(
    candidates: np.ndarray,
    force_start_norms: np.ndarray,
    force_end_norms: np.ndarray,
    gravity_dir_ee: np.ndarray,
    force_reference: str = "start",
) -> np.ndarray:
    """d_init (3,), EE frame, unit (eqs. 3.3-3.8).

    ``force_reference="start"`` is eq. 3.3 as printed: w_i = max(0, 1 - |F_end,i| / |F_start,i|).
    It presumes a standing force at the grasp that a free movement relaxes. With a gravity-
    compensated wrench that reads ~0 N at rest (our simulator, and a well-calibrated real sensor),
    every probe raises |F| and all weights vanish. ``"max_end"`` (our variant, documented in
    docs/policy.md) keeps the thesis's idea — directions that meet less resistance weigh more — with
    the largest end force over all probes as the reference: w_i = max(0, 1 - |F_end,i| / max_j |F_end,j|).

    candidates (N, 3); force_start_norms, force_end_norms (N,) [N] = |F| before/after each
    forth movement; gravity_dir_ee (3,) the gravity axis in the EE frame (sign irrelevant).
    w_i = max(0, 1 - |F_end|/|F_start|) (3.3), p = w / sum w (3.4), (x*, y*) = E_p[(x, y)] (3.5),
    d* = [x*, y*, -sqrt(1 - x*^2 - y*^2)] (3.6), d_init = P(n) d* (3.8), normalized here (3.8
    leaves it shorter than 1; the online estimator needs a unit vector).

    Fallbacks: a probe with |F_start| ~ 0 gets weight 0; if every weight is 0 (no movement
    lowered the force) d* = e0 = [0, 0, -1]; if P(n) d* ~ 0 (d* along gravity) d* is returned."""
    candidates = np.asarray(candidates, dtype=float)
    start = np.asarray(force_start_norms, dtype=float)
    end = np.asarray(force_end_norms, dtype=float)
    if candidates.ndim != 2 or candidates.shape[1] != 3 or start.shape != (len(candidates),) or end.shape != start.shape:
        raise ValueError("candidates must be (N, 3) and the force norms (N,)")
    if force_reference == "start":
        reference = start
    elif force_reference == "max_end":
        reference = np.full_like(end, end.max() if end.size else 0.0)
    else:
        raise ValueError(f"force_reference must be 'start' or 'max_end', got {force_reference!r}")
    ratio = np.divide(end, reference, out=np.ones_like(end), where=reference > _TINY)
    weights = np.maximum(0.0, 1.0 - ratio)  # eq. 3.3
    total = weights.sum()
    if total <= _TINY:
        d_star = E0_EE.copy()
    else:
        xy = (weights / total) @ candidates[:, :2]  # eq. 3.4-3.5
        d_star = np.array([xy[0], xy[1], -np.sqrt(max(0.0, 1.0 - xy @ xy))])  # eq. 3.6
    return _unit(projection(gravity_dir_ee) @ d_star, d_star)  # eq. 3.8


@dataclass(frozen=True)
class ProberOutput:
    """One step of the prober: the EE-frame linear velocity to command [m/s] (3,); when
    ``done`` it is zero and ``direction_ee`` holds d_init (3,)."""

    velocity_ee: np.ndarray
    done: bool
    direction_ee: np.ndarray | None = None


class InitialDirectionProber:
    """Algorithm 1 as a per-control-step state machine (base fixed).

    For candidate i, call 2 N_m i records |F_start| and starts V d_i for N_m steps; call
    2 N_m i + N_m records |F_end| and starts -V d_i for N_m steps. The call after the last back
    movement returns ``done`` and d_init (eqs. 3.3-3.8). Total motion: 2 N_m N_d steps."""

    def __init__(self, config: InitialEstimationConfig, control_dt: float = 0.05) -> None:
        self.config = config
        #: N_m [iterations] of each forth and each back movement (``probe_time`` / dt)
        self.probe_steps = config.probe_steps(control_dt)
        #: zero-command steps before each probe (``settle_time``; thesis: 0)
        self.settle_steps = int(round(config.settle_time / control_dt))
        self.candidates = candidate_directions(config.n_x, config.n_y)
        self.reset()

    def reset(self) -> None:
        n = len(self.candidates)
        self.force_start = np.zeros(n)
        self.force_end = np.zeros(n)
        self._calls = 0
        self._result: np.ndarray | None = None

    @property
    def total_motion_steps(self) -> int:
        return (2 * self.probe_steps + self.settle_steps) * len(self.candidates)

    @property
    def done(self) -> bool:
        return self._result is not None

    def step(self, force_norm: float, gravity_dir_ee: np.ndarray) -> ProberOutput:
        """force_norm [N] = |force_ee| now; gravity_dir_ee (3,) gravity axis in the EE frame."""
        if self._result is not None:
            return ProberOutput(np.zeros(3), True, self._result.copy())
        n_m, n_s = self.probe_steps, self.settle_steps
        index, within = divmod(self._calls, 2 * n_m + n_s)
        if within < n_s and index < len(self.candidates):  # settle: the last back-movement's transient decays
            self._calls += 1
            return ProberOutput(np.zeros(3), False)
        within -= n_s
        if index >= len(self.candidates):
            self._result = initial_direction_from_probes(
                self.candidates, self.force_start, self.force_end, gravity_dir_ee, self.config.force_reference
            )
            return ProberOutput(np.zeros(3), True, self._result.copy())
        if within == 0:
            self.force_start[index] = force_norm
        elif within == n_m:
            self.force_end[index] = force_norm
        sign = 1.0 if within < n_m else -1.0
        self._calls += 1
        return ProberOutput(sign * self.config.probe_speed * self.candidates[index], False)


# --------------------------------------------------------------------------- ch. 4


def butterworth_coefficients(cutoff_hz: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """2nd-order low-pass Butterworth by bilinear transform with pre-warping (eq. 4.11-4.18).

    Returns (b, a), each (3,), in scipy.signal convention (a[0] = 1):
    y[k] = b0 x[k] + b1 x[k-1] + b2 x[k-2] - a1 y[k-1] - a2 y[k-2], i.e. the thesis's
    b = b_-2 = b[0] = b[2], b_-1 = b[1], a_-1 = -a[1], a_-2 = -a[2] (eq. 4.10).
    psi = tan(pi f_c dt) (eq. 4.12). NOTE: eq. 4.15-4.18 as printed have the denominator
    psi^2 + psi^2 sqrt(2) + 1 (and 4.18's numerator psi^2 - psi^2 sqrt(2) + 1); the correct
    bilinear transform of eq. 4.11 gives psi^2 + sqrt(2) psi + 1 (and psi^2 - sqrt(2) psi + 1)."""
    if not (dt > 0):
        raise ValueError(f"dt must be > 0, got {dt!r}")
    if not (0 < cutoff_hz < 0.5 / dt):
        raise ValueError(f"cutoff_hz must lie in (0, 1/(2 dt)) = (0, {0.5 / dt}), got {cutoff_hz!r}")
    psi = np.tan(np.pi * cutoff_hz * dt)
    den = psi**2 + np.sqrt(2.0) * psi + 1.0
    b = np.array([psi**2, 2.0 * psi**2, psi**2]) / den  # eq. 4.15-4.16
    a = np.array([1.0, (2.0 * psi**2 - 2.0) / den, (psi**2 - np.sqrt(2.0) * psi + 1.0) / den])  # -(4.17), -(4.18)
    return b, a


class ButterworthFilter:
    """Eq. 4.10 applied component-wise to 3-vectors; starts in steady state at ``initial``."""

    def __init__(self, cutoff_hz: float, dt: float, initial: np.ndarray | None = None) -> None:
        self.b, self.a = butterworth_coefficients(cutoff_hz, dt)
        self._coef = (float(self.b[0]), float(self.b[1]), float(self.b[2]), float(self.a[1]), float(self.a[2]))
        self.reset(np.zeros(3) if initial is None else initial)

    def reset(self, initial: np.ndarray) -> None:
        value = np.array(initial, dtype=float)
        v = value.ravel().tolist()
        # x[k-1], x[k-2], y[k-1], y[k-2] as lists of floats (never mutated in place)
        self._x1, self._x2, self._y1, self._y2 = v, v, v, v

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.array(self.step_list(x.ravel().tolist())).reshape(x.shape)

    def step_list(self, x: list[float]) -> list[float]:
        """``__call__`` on a flat list of floats (same arithmetic, left to right as in eq. 4.10)."""
        b0, b1, b2, a1, a2 = self._coef
        x1, x2, y1, y2 = self._x1, self._x2, self._y1, self._y2
        if len(x) == 3 == len(x1):  # the estimator's case, unrolled
            y = [b0 * x[0] + b1 * x1[0] + b2 * x2[0] - a1 * y1[0] - a2 * y2[0],
                 b0 * x[1] + b1 * x1[1] + b2 * x2[1] - a1 * y1[1] - a2 * y2[1],
                 b0 * x[2] + b1 * x1[2] + b2 * x2[2] - a1 * y1[2] - a2 * y2[2]]
        else:
            y = [b0 * xi + b1 * xa + b2 * xb - a1 * ya - a2 * yb for xi, xa, xb, ya, yb in zip(x, x1, x2, y1, y2)]
        self._x1, self._x2 = list(x), x1
        self._y1, self._y2 = y, y1
        return y


def _principal_direction(points: np.ndarray) -> list[float] | None:
    """pca_direction on an (L >= 2, 3) float array, as a list of floats (or None)."""
    centered = points - points.sum(axis=0) / len(points)  # eq. 4.7 (same arithmetic as .mean)
    return _top_direction(centered, points[0].tolist(), points[-1].tolist())


def _top_direction(centered: np.ndarray, first: list[float], last: list[float]) -> list[float] | None:
    """First principal direction of the centered points (L, 3), oriented from first to last.

    It is the top eigenvector of the 3x3 scatter matrix X^T X (X = U S V^T gives
    X^T X = V S^2 V^T: the first right singular vector of eq. 4.8, at a fraction of the cost of
    the L x 3 SVD)."""
    w, v, info = _lapack.dsyev(centered.T @ centered)  # eq. 4.8; eigenvalues ascending
    if info != 0:  # LAPACK failed to converge (never seen): the SVD of eq. 4.8
        _, sigma, vt = np.linalg.svd(centered, full_matrices=False)
        top, v1 = float(sigma[0]), vt[0].tolist()
    else:
        top, v1 = math.sqrt(max(0.0, float(w[2]))), v[:, 2].tolist()
    if not top > _TINY:
        return None
    alignment = v1[0] * (last[0] - first[0]) + v1[1] * (last[1] - first[1]) + v1[2] * (last[2] - first[2])  # eq. 4.9
    if abs(alignment) <= _TINY:
        return None
    sign = 1.0 if alignment > 0 else -1.0
    return [sign * v1[0], sign * v1[1], sign * v1[2]]


def pca_direction(buffer: np.ndarray) -> np.ndarray | None:
    """Fixed-grasp estimate (eq. 4.7-4.9): first principal direction of the points (L, 3),
    oriented from the first (oldest) toward the last point. Same frame as the points.

    Returns None when there are fewer than 2 points, no spread, or the orientation is
    ambiguous (<v1, last - first> = 0, where sgn would give the zero vector)."""
    points = np.asarray(buffer, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
        return None
    direction = _principal_direction(points)
    return None if direction is None else np.array(direction)


class OnlineDirectionEstimator:
    """Algorithm 2 (eqs. 4.1-4.19): haptic update, PCA mixing after start-up, Butterworth filter.

    State: the filter history and a cyclic buffer of L_buff = N_start-up world-frame EE
    positions. The estimate e_EE (3,) is a unit vector in the EE frame."""

    def __init__(self, config: OnlineEstimationConfig, control_dt: float, n_startup: int,
                 buffer_length: int | None = None) -> None:
        self.config = config
        self.n_startup = int(n_startup)
        self.filter = ButterworthFilter(config.cutoff, control_dt)
        self._alpha = config.haptic_step(control_dt)  # eq. 4.3's alpha per iteration
        self._force_ref = float(config.haptic_force_ref)
        length = self.n_startup if buffer_length is None else int(buffer_length)
        self.buffer: deque[np.ndarray] = deque(maxlen=max(2, length))
        # The same points as a ring buffer array (the scatter of eq. 4.7-4.8 does not depend on
        # their order), as (x, y, z) tuples, and their running sum (for the mean: an error d in
        # the mean changes the scatter only by L d d^T, far below rounding).
        self._points = np.zeros((self.buffer.maxlen, 3))
        self.reset()

    def reset(self, e0: np.ndarray | None = None) -> None:
        """Restart with e^0 = e0 (EE frame; default [0, 0, -1])."""
        self.estimate = _unit(np.asarray(E0_EE if e0 is None else e0, dtype=float), E0_EE)
        self.filter.reset(self.estimate)
        self.buffer.clear()
        self._ring: list[tuple[float, float, float] | None] = [None] * len(self._points)
        self._next = 0  # ring index of the next point (= of the oldest once full)
        self._count = 0
        self._sum = [0.0, 0.0, 0.0]
        self.last_haptic = self.estimate.copy()
        self.last_pca_ee = None
        self.last_lateral_force = 0.0

    # last_haptic / last_pca_ee (diagnostics) are kept as lists on the hot path and become arrays
    # when read.
    @property
    def last_haptic(self) -> np.ndarray:
        """The haptic estimate e_hat of the last update (eq. 4.4), EE frame (3,)."""
        value = self._last_haptic
        if type(value) is list:
            value = self._last_haptic = np.array(value)
        return value

    @last_haptic.setter
    def last_haptic(self, value) -> None:
        self._last_haptic = value

    @property
    def last_pca_ee(self) -> np.ndarray | None:
        """The PCA estimate of the last update in the EE frame (3,), or None (start-up, no spread)."""
        value = self._last_pca_ee
        if type(value) is list:
            value = self._last_pca_ee = np.array(value)
        return value

    @last_pca_ee.setter
    def last_pca_ee(self, value) -> None:
        self._last_pca_ee = value

    def _log_point(self, p: np.ndarray, point: tuple[float, float, float]) -> None:
        self.buffer.append(p)
        i, total = self._next, self._sum
        old = self._ring[i]
        if old is not None:  # full: the oldest point leaves
            total[0] -= old[0]
            total[1] -= old[1]
            total[2] -= old[2]
        else:
            self._count += 1
        total[0] += point[0]
        total[1] += point[1]
        total[2] += point[2]
        self._ring[i] = point
        self._points[i] = p
        self._next = (i + 1) % len(self._ring)

    def _pca(self) -> list[float] | None:
        """pca_direction of the buffer (None with fewer than 2 points)."""
        n = self._count
        if n < 2:
            return None
        ring, newest = self._ring, self._next - 1
        first = ring[self._next] if n == len(ring) else ring[0]
        points = self._points if n == len(ring) else self._points[:n]
        sx, sy, sz = self._sum
        return _top_direction(points - np.array([sx / n, sy / n, sz / n]), first, ring[newest])  # eq. 4.7-4.9

    def update(
        self,
        k: int,
        force_ee: np.ndarray,
        p_world_ee: np.ndarray,
        R_world_ee: np.ndarray,
        gravity_dir_ee: np.ndarray,
    ) -> np.ndarray:
        """One iteration; returns e^{k+1}_EE (3,), unit, EE frame.

        k: online iteration index (0-based); force_ee (3,) [N] force of the environment on the
        EE, EE frame; p_world_ee (3,) [m] EE position, world frame; R_world_ee (3, 3) EE->world
        rotation; gravity_dir_ee (3,) the gravity axis n_EE in the EE frame."""
        # 3-vector arithmetic on Python floats: numpy's per-call overhead dominates at this size.
        p = np.array(p_world_ee, dtype=float)
        point = tuple(p.tolist())
        last = self._ring[self._next - 1] if self._count else None
        if last is None:
            self._log_point(p, point)  # eq. 4.5
        else:
            dx, dy, dz = point[0] - last[0], point[1] - last[1], point[2] - last[2]
            if math.sqrt(dx * dx + dy * dy + dz * dz) > self.config.buffer_epsilon:
                self._log_point(p, point)  # eq. 4.5

        ex, ey, ez = self.estimate.tolist()
        fx, fy, fz = np.asarray(force_ee, dtype=float).tolist()
        fx, fy, fz = -fx, -fy, -fz  # thesis's F^k_EE: the force on the environment
        # eq. 4.2: P(e) P(n) F with P(u) = I - u u^T / |u|^2 (identity for u ~ 0)
        gx, gy, gz = np.asarray(gravity_dir_ee, dtype=float).tolist()
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        if norm > _TINY:
            gx, gy, gz = gx / norm, gy / norm, gz / norm
            dot = gx * fx + gy * fy + gz * fz
            fx, fy, fz = fx - gx * dot, fy - gy * dot, fz - gz * dot
        norm = math.sqrt(ex * ex + ey * ey + ez * ez)
        if norm > _TINY:
            nx, ny, nz = ex / norm, ey / norm, ez / norm
            dot = nx * fx + ny * fy + nz * fz
            fx, fy, fz = fx - nx * dot, fy - ny * dot, fz - nz * dot
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        self.last_lateral_force = norm
        if norm > _TINY:  # eq. 4.3
            alpha = self._alpha
            if self._force_ref > 0.0:  # v2: a step proportional to the lateral force, saturating at F_ref
                alpha *= min(1.0, norm / self._force_ref)
            hx, hy, hz = ex - alpha * fx / norm, ey - alpha * fy / norm, ez - alpha * fz / norm
        else:
            hx, hy, hz = ex, ey, ez
        e_hat = _unit3(hx, hy, hz, [ex, ey, ez])  # eq. 4.4
        self._last_haptic = e_hat

        self._last_pca_ee = None
        if k > self.n_startup:
            pca_world = self._pca()
            if pca_world is not None:
                (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(R_world_ee, dtype=float).tolist()
                wx, wy, wz = pca_world
                qx = r00 * wx + r10 * wy + r20 * wz  # R_world_ee^T pca_world
                qy = r01 * wx + r11 * wy + r21 * wz
                qz = r02 * wx + r12 * wy + r22 * wz
                self._last_pca_ee = [qx, qy, qz]
                m = self.config.mixing
                mc = 1.0 - m
                e_hat = _unit3(m * e_hat[0] + mc * qx, m * e_hat[1] + mc * qy, m * e_hat[2] + mc * qz, e_hat)  # eq. 4.19

        # The filter keeps its raw outputs as state (linear filter); the estimate handed on
        # is its output normalized to a unit vector.
        y = self.filter.step_list(e_hat)
        self.estimate = np.array(_unit3(y[0], y[1], y[2], e_hat))
        return self.estimate.copy()
