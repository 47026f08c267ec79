"""Angular velocity planner (sec. 5.2, eq. 5.5-5.6): align z_EE with -n (n = estimate)."""

from __future__ import annotations

import math

import numpy as np

from .config import AngularPlannerConfig

Z_EE = np.array([0.0, 0.0, 1.0])


def _misalignment(x: float, y: float, z: float, theta_des: float) -> float:
    norm = math.sqrt(x * x + y * y + z * z)
    if norm <= 1e-12:
        return 0.0
    cosine = -z / norm  # <-n, z_EE> / |n|
    if cosine != cosine:  # nan stays nan (as np.arccos(np.clip(nan)))
        return math.nan
    return math.acos(min(1.0, max(-1.0, cosine))) - theta_des


def misalignment_angle(direction_ee: np.ndarray, theta_des: float = 0.0) -> float:
    """theta [rad] = arccos(<-n_EE, z_EE>) - theta_des (eq. 5.5); n normalized, the cosine
    clipped to [-1, 1] so rounding never leaves arccos's domain."""
    x, y, z = np.asarray(direction_ee, dtype=float).tolist()
    return _misalignment(x, y, z, theta_des)


def plan_angular_velocity(direction_ee: np.ndarray, config: AngularPlannerConfig) -> np.ndarray:
    """omega_EE (3,) [rad/s], EE frame (eq. 5.6):

    omega = k (arccos(<-n, z>) - theta_des) (z x (-n)),

    direction_ee (3,) = the unconstrained-direction estimate n (EE frame). As in the thesis
    the axis z x (-n) is not normalized (its norm is sin of the angle), so omega vanishes both
    when aligned and when n = +z (antiparallel: no unique rotation axis; we command none).
    The caller zeroes omega during the start-up period."""
    x, y, z = np.asarray(direction_ee, dtype=float).tolist()
    norm = math.sqrt(x * x + y * y + z * z)
    if norm <= 1e-12:
        return np.zeros(3)
    x, y, z = x / norm, y / norm, z / norm
    gain = config.k * _misalignment(x, y, z, config.theta_des)  # theta of eq. 5.5
    return np.array([gain * y, gain * -x, 0.0])  # z x (-n) = (n_y, -n_x, 0)
