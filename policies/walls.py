"""Walls in the base/arm split: the base's footprint kept a margin away from every wall (issue 12).

The robot's map (``info["wall_map"]`` of the door_gym wall ids, what a configured map or a 2-D laser
scan at reset gives) holds wall segments in the odometry frame (the base frame at reset) with the
unit normal toward the free side. Each segment's line is used as a half-plane n . p <= d
(n = -free normal): conservative for walls that are long compared with the base's motion, as
here (the policy never needs to pass a wall's end).

Per control step, with the base pose (x, y, yaw) from odometry, each half-plane is turned into the
base frame (n_b = R(yaw)^T n, d_b = d - n . [x, y]). Every corner c of the footprint (the base's
length x width) must stay ``margin`` inside after the base has moved with v_base for ``horizon``
seconds:

    n_b . (c + v_base T) <= d_b - margin   for every corner c
    <=>  n_b . v_base <= u = s / T,   s = d_b - margin - max_c n_b . c   (the slack [m])

(only the corner farthest along n_b matters: max_c n_b . c = hx |n_bx| + hy |n_by|). u [m/s] is the
largest velocity toward the wall that the margin allows (negative when the base is already
inside the margin: then it must back off). With v_base = v_des - lam Delta (eq. 5.11) this is one
linear row in Delta per wall, G Delta <= h with G = -sgn(lam) n_b and
h = (u - n_b . v_des) / |lam| (the row divided by |lam|): :meth:`WallConstraints.delta_constraint`
returns them as a :class:`Constraint`, like mink's limits, and each splitter adds them to its
problem (c2's polygon rows, c3's SLSQP constraints, c4's cones).

Fallback, documented: for |lam| < ``min_lambda`` the rows would act on v_des itself, which the
split cannot change, and with a wall right next to the base they may also contradict the bound
||Delta|| <= beta |v|. Then the split is solved without them, and afterwards (always, as a final
guard) :meth:`WallConstraints.clip` removes from v_base the component toward each wall beyond u;
the arm takes what the base gives up (v_arm = v_des - v_base, so the hand's velocity is kept).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .config import WallAvoidanceConfig


@dataclass(frozen=True)
class Constraint:
    """Linear inequalities G x <= h (as mink's ``Constraint(G, h)``), here on Delta = [D1, D2]."""

    G: np.ndarray
    """(m, 2)."""
    h: np.ndarray
    """(m,) [m/s]."""


def half_planes(wall_map: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(n (N, 2), d (N,)) of a wall map, the free region being n . p <= d (odometry frame):
    n = -free_normal (unit), d = n . (a segment end point). ``ValueError`` on a malformed map."""
    if not isinstance(wall_map, Mapping) or "segments" not in wall_map or "free_normals" not in wall_map:
        raise ValueError("wall_map must be a mapping with 'segments' (N, 2, 2) and 'free_normals' (N, 2), "
                         f"got {type(wall_map).__name__}")
    seg = np.asarray(wall_map["segments"], dtype=float)
    free = np.asarray(wall_map["free_normals"], dtype=float)
    if seg.ndim != 3 or seg.shape[1:] != (2, 2) or free.shape != (seg.shape[0], 2):
        raise ValueError(f"wall_map: segments must be (N, 2, 2) and free_normals (N, 2), got {seg.shape}, {free.shape}")
    if not (np.isfinite(seg).all() and np.isfinite(free).all()):
        raise ValueError("wall_map: segments and free_normals must be finite")
    norm = np.linalg.norm(free, axis=1)
    if np.any(norm < 1e-9):
        raise ValueError("wall_map: free_normals must be non-zero")
    n = -free / norm[:, None]
    return n, np.einsum("ij,ij->i", n, seg[:, 0])


class WallConstraints:
    """The walls of one episode for the split (see the module docstring).

    Args:
        wall_map: ``{"segments": (N, 2, 2), "free_normals": (N, 2)}`` in the odometry frame [m].
        footprint: (length, width) of the base [m] (centred on the base frame's origin).
        config: margin [m], horizon [s] and the |lambda| threshold of the fallback.
    """

    def __init__(self, wall_map: Mapping[str, Any], footprint: tuple[float, float],
                 config: WallAvoidanceConfig | None = None) -> None:
        self.config = config if config is not None else WallAvoidanceConfig()
        self.normals, self.offsets = half_planes(wall_map)
        length, width = (float(v) for v in footprint)
        if not (length > 0 and width > 0):
            raise ValueError(f"footprint must be (length, width) > 0 m, got {footprint}")
        self.half_extents = (0.5 * length, 0.5 * width)

    def __len__(self) -> int:
        return len(self.offsets)

    def bounds(self, base_pose) -> tuple[np.ndarray, np.ndarray]:
        """(n_b (N, 2), u (N,)) at the base pose (x, y, yaw) [odometry]: n_b . v_base <= u [m/s]
        for every wall (base frame)."""
        x, y, yaw = (float(v) for v in np.asarray(base_pose, dtype=float).reshape(3))
        c, s = math.cos(yaw), math.sin(yaw)
        n = self.normals
        nb = np.column_stack([c * n[:, 0] + s * n[:, 1], -s * n[:, 0] + c * n[:, 1]])  # R^T n
        db = self.offsets - (n[:, 0] * x + n[:, 1] * y)
        hx, hy = self.half_extents
        slack = db - self.config.margin - (hx * np.abs(nb[:, 0]) + hy * np.abs(nb[:, 1]))
        return nb, slack / self.config.horizon

    def delta_constraint(self, nb: np.ndarray, u: np.ndarray, v_des_xy, lam: float) -> Constraint | None:
        """The rows in Delta (v_base = v_des - lam Delta), or None for |lam| < ``min_lambda`` (then
        only :meth:`clip` applies)."""
        if not abs(lam) >= self.config.min_lambda:
            return None
        vx, vy = (float(v) for v in np.asarray(v_des_xy, dtype=float)[:2])
        sign = 1.0 if lam > 0 else -1.0
        return Constraint(G=-sign * nb, h=(u - (nb[:, 0] * vx + nb[:, 1] * vy)) / abs(lam))

    @staticmethod
    def clip(nb: np.ndarray, u: np.ndarray, v_base_xy, sweeps: int = 20) -> np.ndarray:
        """v_base (2,) with its component toward each wall cut to the bound: n_b . v <= u for every
        wall (cyclic projections onto the half-planes; exact for one wall, for parallel and for
        perpendicular walls). If the bounds contradict each other (the base wedged inside the
        margin of two opposite walls) the base stops: zero."""
        v = np.array(v_base_xy, dtype=float)[:2]
        for _ in range(sweeps):
            excess = nb @ v - u
            if not np.any(excess > 0.0):
                return v
            for i in np.flatnonzero(excess > 0.0):
                e = float(nb[i] @ v - u[i])
                if e > 0.0:
                    v = v - e * nb[i] / float(nb[i] @ nb[i])
        return v if np.all(nb @ v - u <= 1e-12) else np.zeros(2)
