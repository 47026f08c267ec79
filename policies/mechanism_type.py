"""Online decision prismatic vs revolute from the measured EE path (v2; not in the thesis).

With the handle in the hand, the grasp point moves on a straight line when the joint is prismatic
and on a circle about the hinge axis when it is revolute. The classifier keeps the recent EE
positions (world/odometry frame, one point per ``point_spacing`` of motion), fits a circle in their
best-fit plane (algebraic least squares, Kasa) and decides by the fitted radius (see
:class:`policies.config.MechanismTypeConfig`). Undecided until ``min_path`` of chord.
"""

from __future__ import annotations

import math

import numpy as np

from .config import MechanismTypeConfig

KINDS = ("unknown", "prismatic", "revolute")


def fit_circle(points: np.ndarray, with_axis: bool = False):
    """(radius [m], rms distance from the best line [m], rms distance from the circle [m]) of (N, 3)
    points, fitted in their best-fit plane. A radius of inf means collinear points. With
    ``with_axis`` also the unit normal of the plane, signed so that the path (first -> last point)
    turns positively about it (the rotation axis of a hinge), or None for collinear points."""
    pts = np.asarray(points, dtype=float)
    centered = pts - pts.mean(axis=0)
    n = len(pts)
    # plane by the 3x3 scatter's eigenvectors (the first right singular vectors of the centered
    # points, at a fraction of an SVD's cost); eigenvalues ascending
    w, v = np.linalg.eigh(centered.T @ centered)
    u1, u2 = v[:, 2], v[:, 1]
    line_rms = math.sqrt(max(0.0, float(w[0] + w[1])) / n)
    a, b = centered @ u1, centered @ u2
    design = np.column_stack([2.0 * a, 2.0 * b, np.ones(n)])
    rhs = a * a + b * b
    try:  # least squares by the 3x3 normal equations (well conditioned: centred coordinates)
        xc, yc, c = np.linalg.solve(design.T @ design, design.T @ rhs)
    except np.linalg.LinAlgError:
        xc = yc = c = math.nan
    r2 = c + xc * xc + yc * yc
    sigma3 = max(0.0, float(w[0]))
    if not (r2 > 0 and math.isfinite(r2)):
        return (math.inf, line_rms, line_rms, None) if with_axis else (math.inf, line_rms, line_rms)
    radius = math.sqrt(r2)
    circle_rms = math.sqrt(float(np.mean((np.hypot(a - xc, b - yc) - radius) ** 2)) + sigma3 / n)
    if not with_axis:
        return radius, line_rms, circle_rms
    # sense of rotation in the plane (u = vt[0], v = vt[1]): sign of (p0 - c) x (p_last - c)
    turn = (a[0] - xc) * (b[-1] - yc) - (b[0] - yc) * (a[-1] - xc)
    axis = np.cross(u1, u2) * (1.0 if turn >= 0 else -1.0)
    return radius, line_rms, circle_rms, axis


class MechanismTypeClassifier:
    """Keeps the path and the current decision (``kind``: "unknown", "prismatic" or "revolute")."""

    def __init__(self, config: MechanismTypeConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._points: list[tuple[float, float, float]] = []
        self._rotations: list[np.ndarray | None] = []  # hand orientation (world) at each point
        self._since_fit = 0
        self.kind = "unknown"
        self.locked = False  # a prismatic decision over MechanismTypeConfig.prismatic_lock_path
        self.radius = math.nan
        self.line_rms = math.nan
        self.axis_world: np.ndarray | None = None  # hinge axis (unit, world) once revolute

    def update(self, p_world: np.ndarray, R_world: np.ndarray | None = None) -> str:
        """Log the EE position (3,) [m] (and orientation ``R_world`` (3, 3), for
        ``MechanismTypeConfig.rotation_ratio``) if it moved ``point_spacing`` since the last point;
        refit every third new point. Returns the current decision."""
        c = self.config
        if self.locked:
            return self.kind
        x, y, z = (float(v) for v in p_world)
        pts = self._points
        if pts:
            lx, ly, lz = pts[-1]
            if (x - lx) ** 2 + (y - ly) ** 2 + (z - lz) ** 2 < c.point_spacing ** 2:
                return self.kind
        pts.append((x, y, z))
        if c.rotation_ratio is not None:
            self._rotations.append(None if R_world is None else np.array(R_world, dtype=float))
        if len(pts) > c.window_points:
            pts.pop(0)
            if self._rotations:
                self._rotations.pop(0)
        self._since_fit += 1
        if self._since_fit < 3 or len(pts) < 5:
            return self.kind
        self._since_fit = 0
        fx, fy, fz = pts[0]
        chord = math.sqrt((x - fx) ** 2 + (y - fy) ** 2 + (z - fz) ** 2)
        if chord < c.min_path:
            return self.kind
        previous = self.radius
        self.radius, self.line_rms, circle_rms, axis = fit_circle(np.array(pts), with_axis=True)
        if self.line_rms < c.line_tolerance or self.radius > c.prismatic_min_radius:
            self.kind = "prismatic"
            self.locked = c.prismatic_lock_path is not None and chord >= c.prismatic_lock_path
        elif (c.revolute_min_radius < self.radius < c.revolute_max_radius
              and abs(self.radius - previous) < c.radius_consistency * self.radius
              and self.line_rms > c.residual_ratio * circle_rms
              and self._hand_turns_with_the_arc(chord, axis)):
            # ... and the circle explains the path much better than a line (with measurement
            # noise both residuals are the noise on a straight path, whatever radius the fit finds)
            # a hinge's arc gives the same radius fit after fit; a slider's path bent once (the
            # handle settling in the grip) gives a radius that grows as the straight part lengthens
            self.kind = "revolute"
            self.axis_world = axis
        return self.kind

    def _hand_turns_with_the_arc(self, chord: float, axis) -> bool:
        """``rotation_ratio`` test: the hand's rotation about the fitted axis (first to last kept
        point) is at least ``rotation_ratio`` x the arc's angle 2 asin(chord / 2R). True when off
        or without orientations."""
        ratio = self.config.rotation_ratio
        if ratio is None or axis is None or not self._rotations or self._rotations[0] is None or self._rotations[-1] is None:
            return True
        arc = 2.0 * math.asin(min(1.0, chord / (2.0 * self.radius)))
        return hand_rotation_about(self._rotations[0], self._rotations[-1], axis) >= ratio * arc


def hand_rotation_about(R_first: np.ndarray, R_last: np.ndarray, axis: np.ndarray) -> float:
    """Angle [rad] of the world-frame rotation R_last R_first^T projected on the unit ``axis``
    (its rotation vector's component along it)."""
    Rr = np.asarray(R_last, dtype=float) @ np.asarray(R_first, dtype=float).T
    w = np.array([Rr[2, 1] - Rr[1, 2], Rr[0, 2] - Rr[2, 0], Rr[1, 0] - Rr[0, 1]])
    angle = math.acos(max(-1.0, min(1.0, 0.5 * (float(np.trace(Rr)) - 1.0))))
    s = math.sin(angle)
    vec = w * (0.5 if s < 1e-9 else angle / (2.0 * s))
    return float(vec @ np.asarray(axis, dtype=float))

