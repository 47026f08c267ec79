"""Unlatching before the pull (v2; not in the thesis): turn the handle under torque sensing.

The policy knows nothing of the handle. It turns the hand about an axis a, starting at its
approach axis z_EE (a lever's or a knob's axis is the face normal, which the approach follows up to
the grasp misalignment), and lets the handle guide it: the hand translates along the measured
force change (an admittance, so a lever's grip can swing about its pivot), and a tilts away from
the torque the handle puts up across it (turning about a blocked axis twists the grip: that
torque points along the blocked axis), a <- unit(a + gain s tau_perp), so it settles on the
handle's own axis. The torque about a tells what happened:

* it rises (above ``block_torque``) before the hand has turned ``free_angle``: nothing turns this
  way (a fixed bar, or a lever's rest stop) -> turn back to the start and try the other sense; so
  does a torque about a above ``early_torque + max_stiffness * turn`` once the axis has had
  ``settle_time`` to adapt and before ``free_angle`` (a bar twisted in the grip: a light slider's
  bar turns a little with the mechanism, but against ~1 N m from the start, where a handle's return
  spring gives <= 0.5 N m over its first 10 deg);
  blocked both ways -> a fixed handle: done, nothing changed;
* the hand turned past ``free_angle`` and the torque rises again: the handle reached its end stop
  (past its latch angle) -> done, holding it turned for the pull; so is a turn of ``max_angle``.

States: "turn" (sense s), "back" (return to the start), then done. Never raises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import UnlatchConfig


@dataclass(frozen=True)
class UnlatchCommand:
    velocity_ee: np.ndarray
    """(3,) [m/s] hand velocity, EE frame."""
    omega_ee: np.ndarray
    """(3,) [rad/s] hand angular velocity, EE frame."""
    done: bool
    stage: str
    """"turn+", "turn-", "back", "released", "fixed" or "timeout"."""


def _turn_about(r0: np.ndarray, r: np.ndarray, axis: np.ndarray) -> float:
    """Signed turn [rad] of the hand since R0 about ``axis`` (EE frame at R0): the rotation
    vector of R0^T R projected on the axis."""
    rel = r0.T @ r
    c = max(-1.0, min(1.0, 0.5 * (rel[0, 0] + rel[1, 1] + rel[2, 2] - 1.0)))
    w = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
    s = 0.5 * float(np.linalg.norm(w))
    angle = math.atan2(s, c)
    if s < 1e-12:
        return 0.0
    return angle * float(w @ axis) / (2.0 * s)


class HandleUnlatcher:
    """One episode's unlatching (see the module doc); ``step`` once per control period."""

    def __init__(self, config: UnlatchConfig, dt: float) -> None:
        self.config, self.dt = config, float(dt)
        self.reset()

    def reset(self) -> None:
        self.sense = 1.0
        self.stage = "turn"
        self.result: str | None = None  # "released" | "fixed" | "timeout" once done
        self.turned = 0.0                # measured turn at the end [rad]
        self._r0 = None
        self._w0 = None
        self._cmd = 0.0                  # integrated commanded turn [rad]
        self._t = 0.0
        self._tried = 0
        self._turn_t = 0.0               # time turning in the current sense [s]
        self._wf = None                  # low-passed wrench change
        self.axis = np.array([0.0, 0.0, 1.0])  # turning axis, EE frame at the start
        self._cos_tilt = math.cos(self.config.max_tilt)

    @property
    def done(self) -> bool:
        return self.result is not None

    def step(self, force_ee, torque_ee, r_world_ee) -> UnlatchCommand:
        c = self.config
        f = np.asarray(force_ee, dtype=float)
        tau = np.asarray(torque_ee, dtype=float)
        r = np.asarray(r_world_ee, dtype=float)
        if self._r0 is None:
            self._r0, self._w0 = r.copy(), np.concatenate([f, tau])
        self._t += self.dt
        raw = np.concatenate([f, tau]) - self._w0
        # a two-step average: the stiff grasp rings at the control rate (alternating readings)
        self._wf = raw if self._wf is None else self._wf + self.config.filter_gain * (raw - self._wf)
        df, dtau = self._wf[:3], self._wf[3:]
        angle = _turn_about(self._r0, r, self.axis)
        if not (np.all(np.isfinite(df)) and np.all(np.isfinite(dtau)) and math.isfinite(angle)):
            return self._finish("timeout")
        if self._t > c.max_time:
            return self._finish("timeout")
        wz = 0.0
        # the handle's torque in the hand frame at the start (the hand has turned little)
        tau0 = self._r0.T @ (r @ dtau)
        along = float(tau0 @ self.axis)
        if self.stage == "turn":
            moved = self.sense * angle
            self._turn_t += self.dt
            resisted = self.sense * along < -c.block_torque  # the handle pushes back
            # ... or, once the axis has settled, twists back harder than any return spring would
            if self._turn_t > c.settle_time and moved < c.free_angle:
                resisted |= self.sense * along < -(c.early_torque + c.max_stiffness * max(moved, 0.0))
            across = tau0 - along * self.axis
            a = self.axis + c.axis_gain * self.sense * across
            a /= float(np.linalg.norm(a))
            if a[2] < self._cos_tilt:  # stay in the cone about the approach axis
                xy = math.hypot(a[0], a[1])
                k = math.sin(c.max_tilt) / xy if xy > 0 else 0.0
                a = np.array([a[0] * k, a[1] * k, self._cos_tilt])
            self.axis = a
            if moved >= c.max_angle or (resisted and moved >= c.free_angle):
                self.turned = angle
                return self._finish("released")
            if resisted:
                self._tried += 1
                self.stage = "back"
            else:
                wz = self.sense * c.turn_rate
        if self.stage == "back":
            if self.sense * self._cmd <= 0.0:
                if self._tried >= 2:
                    return self._finish("fixed")
                self.sense, self.stage, self._cmd, self._turn_t = -self.sense, "turn", 0.0, 0.0
                wz = self.sense * c.turn_rate
            else:
                wz = -self.sense * min(2.0 * c.turn_rate, abs(self._cmd) / self.dt)  # back along its own path
        self._cmd += wz * self.dt
        # admittance: follow the handle's force, bounded
        v = df / c.force_damping
        n = float(np.linalg.norm(v))
        if n > c.max_speed:
            v *= c.max_speed / n
        w = r.T @ (self._r0 @ (wz * self.axis))  # the axis is fixed to the start frame
        return UnlatchCommand(v, w, False, ("turn+" if self.sense > 0 else "turn-") if self.stage == "turn" else "back")

    def _finish(self, result: str) -> UnlatchCommand:
        self.result = result
        return UnlatchCommand(np.zeros(3), np.zeros(3), True, result)
