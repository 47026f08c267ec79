"""Blocked-pull detection and direction recovery by force-limited probing (v2; beyond the thesis).

The thesis's haptic update (eq. 4.2) turns the estimate away from the force *across* it. A pull
that goes straight into an end stop (a slider grasped with the approach turned toward its closed
side: e0 = -z_EE has a component into the stop) meets a reaction *along* the pull: no signal, the
estimate stays, the force builds until the grasp slips (v0: 1 of ~90 such episodes opened).

:class:`BlockedPullRecovery` watches the pull; when it is blocked (little progress along the
estimate over a window while the environment pushes back, :class:`policies.config.RecoveryConfig`)
it takes over: back off until the force is released, settle, then probe candidate axes with the
hand (a real 1-2 cm movement each, force-limited) and measure how far the hand actually went.
The mechanism's free axis lets the hand move (along its projection), the blocked ones stop it at
the force limit; the measured displacement of a free probe is the new estimate. Everything is in
the world (odometry) frame: positions from odometry + forward kinematics, the wrench rotated by the
EE orientation.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from .config import RecoveryConfig

_TINY = 1e-9


@dataclass(frozen=True)
class RecoveryCommand:
    """One step of the recovery: EE linear velocity (world frame) [m/s]; when ``done`` the
    search is over and ``direction_world`` holds the direction to pull in (unit)."""

    velocity_world: np.ndarray
    done: bool
    stage: str
    direction_world: np.ndarray | None = None


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return v / n if n > _TINY else None


class BlockedPullRecovery:
    """Monitor (``observe`` every online step) and probing state machine (``step`` while active)."""

    def __init__(self, config: RecoveryConfig, control_dt: float) -> None:
        self.config = config
        self.dt = float(control_dt)
        self._window = max(2, int(round(config.window / control_dt)))
        self.reset()

    def reset(self) -> None:
        self._history: deque[tuple[np.ndarray, float]] = deque(maxlen=self._window + 1)
        self._pull_start: np.ndarray | None = None  # EE position where the current pull began
        self._origin: np.ndarray | None = None  # EE position at the episode's first step
        self._commanded = 0.0
        self._grace = 0
        self.count = 0
        self.active = False
        self.initial = False  # the active search is the one before the first pull (probe_at_start)
        self.stage = "idle"
        self.last_result: dict | None = None

    def set_origin(self, p_world: np.ndarray) -> None:
        """The EE position at the episode's first step (before any unlatching or pulling); kept
        until ``reset``. The mechanism starts closed (against its closed stop), so the hand's net
        displacement since then is how far, and which way, the mechanism has opened."""
        if self._origin is None:
            self._origin = np.array(p_world, dtype=float)

    # ------------------------------------------------------------------ monitor
    def observe(self, p_world: np.ndarray, e_world: np.ndarray, speed: float, force_world: np.ndarray,
                finger_axis_world: np.ndarray) -> bool:
        """Log one pulling step (EE position, pull direction, commanded speed [m/s], force of the
        environment on the EE [N], the fingers' closing axis y_EE; world frame). Returns True (and
        activates) when blocked."""
        c = self.config
        p = np.asarray(p_world, dtype=float).tolist()  # floats: this runs every control step
        if self._pull_start is None:
            self._pull_start = np.array(p)
        self._commanded += speed * self.dt
        self._history.append((p, self._commanded))
        if self._grace > 0:
            self._grace -= 1
            return False
        if not c.enabled or self.count >= c.max_recoveries or len(self._history) <= self._window:
            return False
        (ox, oy, oz), cmd_old = self._history[0]
        commanded = self._commanded - cmd_old
        ex, ey, ez = np.asarray(e_world, dtype=float).tolist()
        fx, fy, fz = np.asarray(force_world, dtype=float).tolist()
        progress = (p[0] - ox) * ex + (p[1] - oy) * ey + (p[2] - oz) * ez
        against = -(fx * ex + fy * ey + fz * ez)
        if (commanded > 0.0 and progress < c.min_progress * commanded and progress < c.max_progress
                and against > c.block_force):
            self._start(np.asarray(p_world, dtype=float), np.asarray(e_world, dtype=float),
                        np.asarray(finger_axis_world, dtype=float), np.asarray(force_world, dtype=float))
            return True
        return False

    def start_probe(self, p_world: np.ndarray, e_world: np.ndarray, force_world: np.ndarray,
                    finger_axis_world: np.ndarray) -> None:
        """Start the probing search before the online loop (``RecoveryConfig.probe_at_start``):
        the same search as after a blocked pull, with the pull ``e_world`` itself as the first
        candidate (free on most mechanisms: the search then ends after one 1-2 cm pull whose
        measured displacement is the new estimate). Not counted in ``count``."""
        self._start(np.asarray(p_world, dtype=float), np.asarray(e_world, dtype=float),
                    np.asarray(finger_axis_world, dtype=float), np.asarray(force_world, dtype=float), initial=True)

    def _start(self, p_world: np.ndarray, e_world: np.ndarray, finger_axis: np.ndarray, force_world: np.ndarray,
               initial: bool = False) -> None:
        p_world = np.asarray(p_world, dtype=float)
        self.active = True
        self.initial = initial
        if not initial:
            self.count += 1
        self._e = e_world / max(_TINY, float(np.linalg.norm(e_world)))
        # The hand moves along the fingers' closing axis y_EE almost freely (both fingers press with
        # the same force, so the hand slides between them within their stroke): a probe along it
        # would look free whatever the mechanism. Candidates and measured displacements therefore
        # live in the plane across y_EE, which holds the free axis at the grasp (the face normal and
        # the bar axis; see door_gym's grasp convention).
        y = finger_axis / max(_TINY, float(np.linalg.norm(finger_axis)))
        self._y = y
        w = _unit(self._e - (self._e @ y) * y)
        if w is None:
            w = self._e
        u1 = _unit(np.cross(y, w))
        if u1 is None:
            u1 = _unit(np.cross(w, np.array([0.0, 0.0, 1.0]))) or np.array([1.0, 0.0, 0.0])
        # how the mechanism has opened (across the fingers): a probe that goes back against it
        # would only close the mechanism again (seen: a heavy sliding door that had opened 3 mm was
        # "free" back toward its stop), so such candidates are skipped. Measured from the episode's
        # first step (the mechanism starts at its closed stop), not from the start of this pull: a
        # pull into the stop pushes a mechanism that the unlatching phase had nudged open by 1-4 mm
        # back shut, and that closing motion read as "opened" removed the free candidates (v2.1:
        # 2 of 3 lost sliding lids on tuning seeds 7/0-29)
        g = p_world - (self._origin if self._origin is not None else self._pull_start)
        g = g - (g @ y) * y
        self._opened = _unit(g) if float(np.linalg.norm(g)) > self.config.opened_distance else None
        # candidates at 90 and 135 deg from the pull, both sides: an oblique probe hardly moves a
        # slider (the arm's stiffness across the constraint holds it), so the free axis must lie
        # within ~25 deg of a candidate; a closed-side start puts it 135 +- 10 deg from e0
        diag = [_unit(u1 - w), _unit(-u1 - w)]
        cands = [u1, -u1] + [d for d in diag if d is not None]
        if self._opened is not None:
            cands = [d for d in cands if float(d @ self._opened) > -0.3]
        if initial:  # before the first pull: the pull itself first, then the same candidates
            cands = [w] + cands
        self._candidates = cands
        self._results: list[tuple[float, np.ndarray]] = []
        self._f_min = float(np.linalg.norm(force_world))
        self._index = 0
        self.stage = "release"
        self._steps = 0
        self._p0 = p_world.copy()

    # ------------------------------------------------------------------ probing
    def step(self, p_world: np.ndarray, force_world: np.ndarray) -> RecoveryCommand:
        """The command of one recovery step (only while ``active``)."""
        c = self.config
        p = np.asarray(p_world, dtype=float)
        f_norm = float(np.linalg.norm(force_world))
        zero = np.zeros(3)
        self._steps += 1
        if self.stage == "release":  # back off along -e until the force is released
            if (f_norm < c.release_force or f_norm > self._f_min + 2.0
                    or self._steps * self.dt >= c.release_time):  # released, past its minimum, or timed out
                return self._next("settle", zero)
            self._f_min = min(self._f_min, f_norm)
            return RecoveryCommand(-c.probe_speed * self._e, False, self.stage)
        if self.stage == "settle":
            if self._steps * self.dt >= c.settle_time:
                if self._index >= len(self._candidates):
                    return self._finish()
                self._p0 = p.copy()
                self._f0 = np.array(force_world, dtype=float)
                return self._next("probe", zero)
            return RecoveryCommand(zero, False, self.stage)
        d = self._candidates[self._index]
        if self.stage == "probe":
            displacement = p - self._p0
            displacement = displacement - (displacement @ self._y) * self._y  # across the fingers
            moved = float(displacement @ d)
            if self.initial and self._index == 0 and moved > 0.0:
                # the first pull: a slider grasped at phi to its axis moves along its axis, at
                # 90 - phi to the pull, so what counts is how far the hand went, not how far along d
                moved = float(np.linalg.norm(displacement))
            timeout = self._steps * self.dt >= 2.0 * c.probe_distance / c.probe_speed
            # force the probe raised; its first steps are skipped: a velocity step meets the joint
            # impedance's damping (Kd (qdot_cmd - qdot)) before the hand moves, a transient of
            # ~35 N at 0.05 m/s that says nothing about the mechanism
            pushed = float(np.linalg.norm(np.asarray(force_world, dtype=float) - self._f0)) if self._steps > 2 else 0.0
            if moved >= c.probe_distance or pushed > c.probe_force or timeout:
                self._results.append((moved, displacement))
                if moved >= self._free_ratio() * c.probe_distance:  # free: go on from here
                    return self._finish()
                return self._next("return", zero)
            return RecoveryCommand(c.probe_speed * d, False, self.stage)
        # return to the probe's start point
        back = self._p0 - p
        dist = float(np.linalg.norm(back))
        if dist < 0.002 or self._steps * self.dt >= 2.0 * c.probe_distance / c.probe_speed:
            self._index += 1
            return self._next("settle", zero)
        return RecoveryCommand(min(c.probe_speed, dist / self.dt) * back / dist, False, self.stage)

    def _free_ratio(self) -> float:
        """Fraction of ``probe_distance`` that makes the current probe free: ``start_free_ratio``
        for the first pull of the search before the online loop, else ``free_ratio``."""
        c = self.config
        return c.start_free_ratio if (self.initial and self._index == 0) else c.free_ratio

    def _next(self, stage: str, velocity: np.ndarray) -> RecoveryCommand:
        self.stage = stage
        self._steps = 0
        return RecoveryCommand(velocity, False, stage)

    def _finish(self) -> RecoveryCommand:
        c = self.config
        results = self._results
        if self._opened is not None:
            results = [r for r in results if float(r[1] @ self._opened) >= 0.0]
        ranked = sorted(results, key=lambda r: r[0], reverse=True)
        best_moved, best_disp = ranked[0] if ranked else (0.0, None)
        second, second_disp = ranked[1] if len(ranked) > 1 else (0.0, None)
        # Free (moved the full ratio), or clearly the freest: it moved a measurable distance and
        # several times as far as any other axis (a heavy mechanism that a force-limited probe only
        # starts to move), or the two freest moved the same way (two probes on either side of the
        # free axis both move the mechanism along it). Its measured displacement is the
        # mechanism's own direction.
        agree = False
        if second_disp is not None and second >= c.min_displacement:
            u, v = _unit(best_disp), _unit(second_disp)
            agree = u is not None and v is not None and float(u @ v) > 0.9
        # (a free first pull of the search before the online loop, >= start_free_ratio, is the only
        # result then and passes the min_displacement rule below)
        accept = best_disp is not None and (best_moved >= c.free_ratio * c.probe_distance
                                            or (best_moved >= c.min_displacement
                                                and (best_moved >= 3.0 * max(second, 0.0) or agree)))
        direction = _unit(best_disp) if accept else None
        if direction is None:
            direction = self._e  # nothing moved: keep pulling as before (the estimator decides)
        self.last_result = {"moved": [r[0] for r in self._results], "direction_world": direction.copy(),
                            "probes": len(self._results), "initial": self.initial}
        self.active = False
        self.stage = "idle"
        # nothing moved: the pull was right but slow (a heavy mechanism); give it longer
        self._grace = max(1, int(round((c.grace_time if accept else 3.0 * c.grace_time) / self.dt)))
        self._history.clear()
        self._pull_start = None
        return RecoveryCommand(np.zeros(3), True, "done", direction)
