"""Walls from the base lidar (issue 25): the policy's free-region constraints without a map.

At the first step of an episode the policy turns the ``lidar`` observation into a wall map of the
form ``policies.walls`` takes (``{"segments": (N, 2, 2), "free_normals": (N, 2)}``, odometry frame
= the base frame at reset), so the split keeps the base ``WallAvoidanceConfig.margin`` from every
wall as with the env's ``info["wall_map"]``:

1. **Points**: each return as a point in the base frame (``door_gym.perception.lidar_points``: the
   scanners' mounts and ray angles are the robot's description, not the world's).
2. **Runs**: per scanner, consecutive returns (in angle order) farther apart than
   ``ScanWallConfig.gap`` (or 3 ray spacings at their range) start a new run: edges, openings.
3. **Split** (split-and-merge, Nguyen et al. 2005): a run is split at the point farthest from
   its end-to-end chord while that distance exceeds ``split_tolerance``, recursively.
4. **Fit**: each piece with at least ``min_points`` returns gets its total-least-squares line;
   its extent is that of its points projected on the line; pieces shorter than ``min_length``
   (handles, frame posts, wall ends) are dropped.
5. **Free side**: the normal pointing toward the scanner that saw it. A line that would cut the
   base's footprint at reset is dropped (a wall cannot pass through the robot, and the split
   uses each segment's whole line, ``policies.walls``).
6. **Merge**: two lines within ``merge_angle`` and ``merge_offset`` are one wall (front and rear
   scanners see the same one): the one nearer the robot is kept.

Why only the first scan: the scan also sees the mechanism (the door panel, the cabinet front),
and a panel that swings toward the robot would become a wall in its way. At reset it is closed
and lies (within its thickness) on the wall's line, so the first scan's walls are the walls; the
panel only makes the door wall's line a few centimetres more conservative than the map's.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from door_gym.perception import lidar_points

from .config import ScanWallConfig


def _runs(points: np.ndarray, spacing: np.ndarray, gap: float) -> list[np.ndarray]:
    """Index runs of consecutive points (no jump above max(gap, 3 x the ray spacing))."""
    if len(points) == 0:
        return []
    jump = np.linalg.norm(np.diff(points, axis=0), axis=1)
    breaks = np.flatnonzero(jump > np.maximum(gap, 3.0 * spacing[1:])) + 1
    return [r for r in np.split(np.arange(len(points)), breaks) if len(r)]


def _split(points: np.ndarray, tolerance: float, min_points: int) -> list[np.ndarray]:
    """Split-and-merge's split: index pieces of ``points`` (ordered) that each lie within
    ``tolerance`` of their chord."""
    out: list[np.ndarray] = []
    stack = [np.arange(len(points))]
    while stack:
        idx = stack.pop()
        if len(idx) < max(min_points, 3):
            if len(idx) >= min_points:
                out.append(idx)
            continue
        a, b = points[idx[0]], points[idx[-1]]
        chord = b - a
        length = math.hypot(*chord)
        if length < 1e-9:
            continue
        rel = points[idx] - a
        dist = np.abs(chord[0] * rel[:, 1] - chord[1] * rel[:, 0]) / length
        k = int(np.argmax(dist))
        if dist[k] > tolerance and 0 < k < len(idx) - 1:
            stack.append(idx[k:])
            stack.append(idx[:k + 1])
        else:
            out.append(idx)
    return out


def _fit(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Total least squares: (centroid, unit direction, the extreme points projected on the line (2, 2))."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=False)
    u = vt[0]
    t = (points - c) @ u
    return c, u, np.stack([c + t.min() * u, c + t.max() * u])


def walls_from_points(points: np.ndarray, valid: np.ndarray, scanner_of: np.ndarray, origins: np.ndarray,
                      spacing: np.ndarray, footprint: tuple[float, float],
                      config: ScanWallConfig | None = None) -> dict[str, np.ndarray]:
    """The wall map of one scan (see the module docstring).

    Args:
        points: (n, 2) returns in the base frame [m], each scanner's in angle order.
        valid: (n,) which rays returned.
        scanner_of: (n,) index of the scanner of each ray.
        origins: (n_scanners, 2) the scanners' positions in the base frame [m].
        spacing: (n,) distance between neighbouring rays at each return's range [m].
        footprint: (length, width) of the base [m], centred on the base frame's origin.
    """
    cfg = config if config is not None else ScanWallConfig()
    hx, hy = 0.5 * float(footprint[0]), 0.5 * float(footprint[1])
    lines: list[tuple[np.ndarray, np.ndarray, float, float]] = []  # (segment, free normal, offset d, length)
    for k, origin in enumerate(np.asarray(origins, dtype=float)):
        sel = np.flatnonzero((scanner_of == k) & valid)
        pts = points[sel]
        for run in _runs(pts, spacing[sel], cfg.gap):
            for piece in _split(pts[run], cfg.split_tolerance, cfg.min_points):
                p = pts[run][piece]
                c, u, seg = _fit(p)
                length = float(np.linalg.norm(seg[1] - seg[0]))
                if length < cfg.min_length:
                    continue
                normal = np.array([-u[1], u[0]])
                if normal @ (origin - c) < 0:  # toward the scanner: the free side
                    normal = -normal
                n = -normal  # the free region is n . p <= d
                d = float(n @ c)
                if d - (hx * abs(n[0]) + hy * abs(n[1])) < 0.0:  # the line cuts the footprint
                    continue
                lines.append((seg, normal, d, length))
    kept: list[tuple[np.ndarray, np.ndarray, float, float]] = []
    for line in sorted(lines, key=lambda item: item[2]):  # nearest first: it wins a merge
        if not any(float(line[1] @ other[1]) > math.cos(cfg.merge_angle) and abs(line[2] - other[2]) < cfg.merge_offset
                   for other in kept):
            kept.append(line)
    if not kept:
        return {"segments": np.zeros((0, 2, 2)), "free_normals": np.zeros((0, 2))}
    return {"segments": np.stack([k[0] for k in kept]), "free_normals": np.stack([k[1] for k in kept])}


def walls_from_scan(ranges: Any, lidar: Any, base_size: tuple[float, float, float],
                    config: ScanWallConfig | None = None) -> dict[str, np.ndarray]:
    """The wall map of a ``lidar`` observation taken at the odometry origin (the first of an
    episode): ``lidar`` is the env's ``door_gym.perception.LidarConfig``, ``base_size`` the robot's."""
    points, valid = lidar_points(ranges, lidar, base_size)
    mounts = lidar.mounts(base_size)
    n = lidar.rays_per_scanner
    scanner_of = np.repeat(np.arange(len(mounts)), n)
    rel = np.linalg.norm(points - np.repeat(mounts[:, :2], n, axis=0), axis=1)
    return walls_from_points(points, valid, scanner_of, mounts[:, :2], rel * lidar.lidar_resolution,
                             (float(base_size[0]), float(base_size[1])), config)
