"""Angular velocity planner (sec. 5.2, eq. 5.5-5.6): align z_EE with -n (n = estimate)."""

from __future__ import annotations

import numpy as np

from .config import AngularPlannerConfig

Z_EE = np.array([0.0, 0.0, 1.0])


def misalignment_angle(direction_ee: np.ndarray, theta_des: float = 0.0) -> float:
    """theta [rad] = arccos(<-n_EE, z_EE>) - theta_des (eq. 5.5); n normalized, the cosine
    clipped to [-1, 1] so rounding never leaves arccos's domain."""
    n = np.asarray(direction_ee, dtype=float)
    norm = np.linalg.norm(n)
    if norm <= 1e-12:
        return 0.0
    return float(np.arccos(np.clip(-(n @ Z_EE) / norm, -1.0, 1.0))) - theta_des


def plan_angular_velocity(direction_ee: np.ndarray, config: AngularPlannerConfig) -> np.ndarray:
    """omega_EE (3,) [rad/s], EE frame (eq. 5.6):

    omega = k (arccos(<-n, z>) - theta_des) (z x (-n)),

    direction_ee (3,) = the unconstrained-direction estimate n (EE frame). As in the thesis
    the axis z x (-n) is not normalized (its norm is sin of the angle), so omega vanishes both
    when aligned and when n = +z (antiparallel: no unique rotation axis; we command none).
    The caller zeroes omega during the start-up period."""
    n = np.asarray(direction_ee, dtype=float)
    norm = np.linalg.norm(n)
    if norm <= 1e-12:
        return np.zeros(3)
    n = n / norm
    theta = misalignment_angle(n, config.theta_des)
    return config.k * theta * np.cross(Z_EE, -n)
