"""Force regulation of the pull (v2; not in the thesis): the control laws of
:class:`policies.config.ForceRegulationConfig`.

* :func:`speed_factor`: |v|(k) scaled down as the interaction force approaches the env's limit,
  factor = clip((stop - |F|) / (stop - slow), min_factor, 1) with slow/stop the fractions of
  ``force_limit``.
* :func:`lateral_velocity`: lateral compliance (v2.1), the hand moves along the measured force's
  component across the estimate beyond a deadband.
* :func:`turn_rate`: rotational compliance (v2.1), the hand turns about the measured torque beyond
  a deadband.

Each law is off (None) where its gain is 0 or the input is below its deadband.
"""

from __future__ import annotations

import math

import numpy as np

from .config import ForceRegulationConfig


def speed_factor(config: ForceRegulationConfig, force_norm: float) -> float:
    """The factor in [min_factor, 1] on |v|(k) at the force magnitude ``force_norm`` [N]."""
    slow, stop = config.slow_fraction * config.force_limit, config.stop_fraction * config.force_limit
    f = (stop - force_norm) / (stop - slow)
    return max(config.min_factor, min(1.0, f))


def lateral_velocity(config: ForceRegulationConfig, force_ee, e_ee) -> np.ndarray | None:
    """The lateral-compliance velocity (3,) [m/s] in the frame of force and estimate (unit e),
    v = lateral_gain (|F_lat| - lateral_deadband) F_lat/|F_lat| bounded by ``max_lateral_speed``,
    or None when off or below the deadband."""
    if config.lateral_gain <= 0.0:
        return None
    fx, fy, fz = (float(v) for v in force_ee)
    ex, ey, ez = (float(v) for v in e_ee)
    along = fx * ex + fy * ey + fz * ez
    return _beyond_deadband((fx - along * ex, fy - along * ey, fz - along * ez), config.lateral_gain,
                            config.lateral_deadband, config.max_lateral_speed)


def turn_rate(config: ForceRegulationConfig, torque_ee) -> np.ndarray | None:
    """The rotational-compliance angular velocity (3,) [rad/s] in the torque's frame,
    omega = torque_gain (|T| - torque_deadband) T/|T| bounded by ``max_turn_rate``, or None when
    off or below the deadband."""
    if config.torque_gain <= 0.0:
        return None
    tx, ty, tz = (float(v) for v in torque_ee)
    return _beyond_deadband((tx, ty, tz), config.torque_gain, config.torque_deadband, config.max_turn_rate)


def _beyond_deadband(vec: tuple[float, float, float], gain: float, deadband: float, limit: float) -> np.ndarray | None:
    """gain (|vec| - deadband) vec/|vec| bounded by ``limit``, None at or below the deadband: the
    compliance law of :func:`lateral_velocity` and :func:`turn_rate`."""
    x, y, z = vec
    n = math.sqrt(x * x + y * y + z * z)
    excess = n - deadband
    if excess <= 0.0:
        return None
    return np.array([x, y, z]) * (min(limit, gain * excess) / n)
