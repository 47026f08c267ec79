"""Linear speed profile |v|(t) of the EE (sec. 5.1, eq. 5.2-5.4), t in iterations."""

from __future__ import annotations

import math

from .config import VelocityProfileConfig


class VelocityProfile:
    """Two arctan segments joined continuously at t0 (eq. 5.2):

    |v|(t) = v1 (2/pi) atan(alpha_init t)                          for t < t0
    |v|(t) = a1 (2/pi) atan(alpha_regular (t - T_init)) + a2       for t >= t0

    with a1 (eq. 5.3) and a2 = v2 - a1 (eq. 5.4) chosen for continuity at t0 and
    |v| -> v2 as t -> inf. T_init = N_start-up, t0 = floor(T_init / 3) (sec. 7.1); alpha_init = rate_init dt and
    alpha_regular = rate_regular dt per iteration."""

    def __init__(self, config: VelocityProfileConfig, t_init: int, control_dt: float) -> None:
        if not isinstance(t_init, int) or t_init < 0:
            raise ValueError(f"t_init must be an int >= 0, got {t_init!r}")
        if not (control_dt > 0 and math.isfinite(control_dt)):
            raise ValueError(f"control_dt must be a finite number > 0, got {control_dt!r}")
        self.config = config
        self.t_init = t_init
        self.t0 = t_init // 3
        #: eq. 5.2's rates per iteration (the config's rates [1/s] x dt)
        self.alpha_init = config.rate_init * control_dt
        self.alpha_regular = config.rate_regular * control_dt
        c = config
        start_at_t0 = c.v1 * (2.0 / math.pi) * math.atan(self.alpha_init * self.t0)
        # Denominator lies in (0, 2): atan(.) < pi/2 for any finite argument.
        self.a1 = (c.v2 - start_at_t0) / (1.0 - (2.0 / math.pi) * math.atan(self.alpha_regular * (self.t0 - t_init)))  # 5.3
        self.a2 = c.v2 - self.a1  # eq. 5.4

    def __call__(self, t: float) -> float:
        """|v|(t) [m/s] at iteration t >= 0."""
        if t < self.t0:
            return self.config.v1 * (2.0 / math.pi) * math.atan(self.alpha_init * t)
        return self.a1 * (2.0 / math.pi) * math.atan(self.alpha_regular * (t - self.t_init)) + self.a2
