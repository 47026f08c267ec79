"""Fixed speed rules around the base policy: the speed residual's action space with a rule instead
of a learned agent.

The residual agent of ``env.residual_mode="speed"`` (``door_gym.wrappers.ResidualWrapper``) chooses
one speed factor k per step for the whole base action. :class:`ForceBrake` is the same action
space with a hand-written rule, the classical policy braked by its own wrist force:

    F_pred = |F(k)| + lead * max(0, |F(k)| - |F(k-1)|)      (the measured force, extrapolated)
    k      = clip((f_stop - F_pred) / width, k_min, 1)

with F the wrist force of the observation (delayed and noisy on the hard ids); it is also the
residual's base policy with ``env.base_brake`` (the agent then starts at the rule).
:class:`ConstantSpeed` is the simplest rule, a constant k (the whole pipeline uniformly slower).
Their comparison with the base policy alone is ``experiments/force_brake``.
"""

from __future__ import annotations

import math

import numpy as np


class _SpeedRule:
    """Base policy (SB3-style ``predict``) x a speed factor chosen by a rule (:meth:`_factor`) on
    the whole base action; raw observations. ``factor`` is the last step's."""

    def __init__(self, base_policy) -> None:
        self.base_policy = base_policy
        self.factor = 1.0

    def _reset_rule(self) -> None:
        """Forget the rule's memory at an episode start (none by default)."""

    def _factor(self, obs, episode_start) -> float:
        raise NotImplementedError

    def reset(self) -> None:
        self._reset_rule()
        if hasattr(self.base_policy, "reset"):
            self.base_policy.reset()

    @property
    def diagnostics(self):
        """The base policy's diagnostics (its direction estimate for the residual's observation)."""
        return getattr(self.base_policy, "diagnostics", None)

    def set_wall_map(self, wall_map, env_index: int = 0) -> None:
        if hasattr(self.base_policy, "set_wall_map"):
            self.base_policy.set_wall_map(wall_map, env_index)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        action, _ = self.base_policy.predict(obs, state, episode_start, deterministic)
        self.factor = self._factor(obs, episode_start)
        return np.clip(self.factor * np.asarray(action, dtype=np.float64), -1.0, 1.0).astype(np.float32), state


class ForceBrake(_SpeedRule):
    """Base policy x the force-brake speed factor (the module doc's rule); raw observations."""

    def __init__(self, base_policy, f_stop: float, width: float, lead: float = 0.0, k_min: float = 0.0) -> None:
        if not (width > 0 and math.isfinite(width) and math.isfinite(f_stop)):
            raise ValueError(f"f_stop must be finite and width > 0, got {f_stop!r}, {width!r}")
        if not (lead >= 0 and math.isfinite(lead)) or not -1.0 <= k_min <= 1.0:
            raise ValueError(f"lead must be >= 0 and k_min in [-1, 1], got {lead!r}, {k_min!r}")
        super().__init__(base_policy)
        self.f_stop, self.width, self.lead, self.k_min = float(f_stop), float(width), float(lead), float(k_min)
        self._prev: float | None = None

    def _reset_rule(self) -> None:
        self._prev = None
        self.factor = 1.0

    @classmethod
    def parse_rule(cls, rule) -> tuple[float, ...]:
        """``"60,20,2"`` or a sequence -> ``(f_stop, width, lead[, k_min])`` (checked)."""
        values = tuple(float(x) for x in (rule.split(",") if isinstance(rule, str) else rule))
        if len(values) not in (3, 4):
            raise ValueError(f"a force-brake rule is f_stop,width,lead[,k_min] (3 or 4 numbers), got {rule!r}")
        cls(None, *values)  # the value checks
        return values

    def _factor(self, obs, episode_start) -> float:
        f = float(np.linalg.norm(np.asarray(obs["wrench_ee"], dtype=float)[:3]))
        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
            self._prev = None
        f_pred = f if self._prev is None else f + self.lead * max(0.0, f - self._prev)
        self._prev = f
        return min(1.0, max(self.k_min, (self.f_stop - f_pred) / self.width))


class ConstantSpeed(_SpeedRule):
    """Base policy x a constant speed factor ``factor`` >= 0: the speed residual's action space with
    the simplest fixed rule, a uniformly slower (k < 1) or faster (k > 1) pipeline; raw observations.
    (The speed residual's default range reaches 1.25; the ``timed`` experiment searches up to 2.)"""

    def __init__(self, base_policy, factor: float) -> None:
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not (math.isfinite(factor) and factor >= 0.0):
            raise ValueError(f"factor must be a finite speed factor >= 0, got {factor!r}")
        super().__init__(base_policy)
        self.factor = float(factor)

    def _factor(self, obs, episode_start) -> float:
        return self.factor
