"""Hard task distributions, on which the classical pipeline is measurably imperfect.

Registered ids (``gym.make(id, **overrides)`` with the same overrides as the standard ids, see
``door_gym/config.py``; they are applied on top of the hard defaults below):

| id | family | max_episode_steps (x 0.05 s) |
|---|---|---|
| ``door_gym/HardAnyMechanism-v1`` | a family drawn per episode | 400 |
| ``door_gym/Hard<Stem>-v1`` for every standard stem (``HardDrawer-v1``, ``HardRoomDoor-v1``, ...) | one family | as the standard id |

What makes them hard (all drawn per episode from ``env.np_random``, so seeded resets are
reproducible):

* **Mechanisms** (:func:`hard_ranges`): heavier panels, more damping and dry friction (the upper
  part of, and beyond, the standard ranges), and a return spring with probability
  ``spring_probability`` (stiffer than the standard range). Sampled with
  :func:`door_gym.model.mechanisms.sample_params` and explicit ranges, so geometry stays valid.
* **Sensors** (:data:`HARD_SENSORS`): white noise, a per-episode bias and a delay on the wrist
  wrench, a little joint encoder noise.
* **Grasp** (:data:`HARD_RESET`): grasp misalignment up to +-60 deg (standard: +-45 deg).

The standard ``EnvConfig.mechanism_overrides`` (fixed values) still apply after the hard sampling.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from door_gym.registration import GENTLE_ID as _GENTLE_ID, HARD_IDS as _HARD_IDS
from door_gym.config import EnvConfig, ResetConfig, SensorConfig
from door_gym.env import DoorEnv
from door_gym.model.mechanisms import FAMILIES, RandomizationRanges, randomization_ranges, sample_params

#: Hard sensor defaults: wrench noise (N, N m), per-episode bias (N, N m), 2-step (0.1 s) delay.
HARD_SENSORS = SensorConfig(wrench_noise_std=(1.0, 0.05), wrench_bias_std=(1.0, 0.05),
                            wrench_delay_steps=2, joint_noise_std=0.0005)
#: Hard reset defaults: grasp misalignment up to +-60 deg.
HARD_RESET = ResetConfig(misalignment=(-np.deg2rad(60), np.deg2rad(60)))
#: Hard mechanism defaults (see :func:`hard_ranges`).
HARD_MECHANISM = dict(mass_scale=1.5, damping_scale=1.5, friction_scale=1.5, spring_scale=1.5,
                      spring_probability=0.7, upper_half=True)


def hard_ranges(family: str, mass_scale: float = 1.5, damping_scale: float = 1.5,
                friction_scale: float = 1.5, spring_scale: float = 1.5, spring_probability: float = 0.7,
                upper_half: bool = True) -> RandomizationRanges:
    """The family's standard ranges with the dynamic parameters pushed up.

    For panel mass, damping and friction loss the new range is ``(mid, hi * scale)`` with ``mid``
    the middle of the standard range (``lo`` if ``upper_half`` is False); the spring range becomes
    ``(lo * spring_scale, hi * spring_scale)`` with probability ``spring_probability``. Geometry
    ranges are unchanged.
    """
    r = randomization_ranges(family)

    def up(lohi: tuple[float, float], scale: float) -> tuple[float, float]:
        lo, hi = lohi
        return (0.5 * (lo + hi) if upper_half else lo, hi * scale)

    return dataclasses.replace(
        r, panel_mass=up(r.panel_mass, mass_scale), damping=up(r.damping, damping_scale),
        frictionloss=up(r.frictionloss, friction_scale),
        spring_stiffness=(r.spring_stiffness[0] * spring_scale, r.spring_stiffness[1] * spring_scale),
        spring_probability=float(spring_probability))


def hard_config(family: str = "any", **overrides: Any) -> EnvConfig:
    """The hard tasks' ``EnvConfig`` (hard sensors and reset), with ``overrides`` applied on top."""
    return EnvConfig(family=family, sensors=HARD_SENSORS, reset=HARD_RESET).with_overrides(**overrides)


class HardMechanismSampler:
    """The hard mechanism distribution as a sampler for ``DoorEnv(mechanism_sampler=...)``:
    ``sample_params`` with :func:`hard_ranges` (keyword arguments ``mechanism``, default
    :data:`HARD_MECHANISM`). Picklable."""

    def __init__(self, **mechanism: Any) -> None:
        self.mechanism = {**HARD_MECHANISM, **mechanism}
        self.ranges = {f: hard_ranges(f, **self.mechanism) for f in FAMILIES}

    def __call__(self, family: str, rng: np.random.Generator, randomization: float):
        return sample_params(family, rng, randomization, ranges=self.ranges[family])


class HardDoorEnv(DoorEnv):
    """:class:`door_gym.env.DoorEnv` on the hard distribution: hard sensor/reset defaults
    (:func:`hard_config`) and the :class:`HardMechanismSampler`. Nothing else differs.

    Args:
        config: a full ``EnvConfig`` (default: :func:`hard_config`); ``overrides`` are applied on top.
        mechanism: keyword arguments of :func:`hard_ranges` (default :data:`HARD_MECHANISM`).
        render_mode, width, height: as for ``DoorEnv``.
    """

    def __init__(self, config: EnvConfig | None = None, mechanism: dict[str, Any] | None = None,
                 render_mode: str | None = None, width: int = 640, height: int = 480,
                 family: str | None = None, **overrides: Any) -> None:
        if config is None:
            config = hard_config(family or "any")
        elif family is not None:
            overrides["family"] = family
        if overrides:
            config = config.with_overrides(**overrides)
        sampler = HardMechanismSampler(**(mechanism or {}))
        self.hard_mechanism = sampler.mechanism
        super().__init__(config=config, render_mode=render_mode, width=width, height=height,
                         mechanism_sampler=sampler)


#: Gentle-handling defaults: the hard mechanisms three times heavier, more damped and stiffer in dry
#: friction, misalignment up to +-75 deg, and a fixture that tolerates only 70 N at the handle.
GENTLE_MECHANISM = dict(HARD_MECHANISM, mass_scale=3.0, damping_scale=3.0, friction_scale=3.0)
GENTLE_RESET = ResetConfig(misalignment=(-np.deg2rad(75), np.deg2rad(75)))
GENTLE_MAX_FORCE = 70.0


class GentleDoorEnv(HardDoorEnv):
    """The residual-RL benchmark distribution (``door_gym/GentleAnyMechanism-v1``): the hard task
    (delayed, noisy wrist force; large grasp misalignment, :data:`GENTLE_RESET`) on heavier,
    stiffer mechanisms (:data:`GENTLE_MECHANISM`: mass, damping and friction x 3) with
    ``SafetyConfig.max_force`` = :data:`GENTLE_MAX_FORCE`, so that a policy fails mostly by exceeding
    the force limit, the failure a residual agent can learn to avoid. How the classical policy's
    releases do on it: docs/residual_rl.md and experiments/residual_rl/README.md. Arguments as for
    :class:`HardDoorEnv`; ``overrides`` apply on top."""

    def __init__(self, config: EnvConfig | None = None, mechanism: dict[str, Any] | None = None,
                 render_mode: str | None = None, width: int = 640, height: int = 480,
                 family: str | None = None, **overrides: Any) -> None:
        if config is None:
            config = hard_config(family or "any", reset=GENTLE_RESET, max_force=GENTLE_MAX_FORCE)
            family = None
        super().__init__(config=config, mechanism={**GENTLE_MECHANISM, **(mechanism or {})}, render_mode=render_mode,
                         width=width, height=height, family=family, **overrides)


#: Hard id per family ("any" -> ``door_gym/HardAnyMechanism-v1``).
HARD_IDS = _HARD_IDS
GENTLE_ID = _GENTLE_ID

__all__ = ["HardDoorEnv", "GentleDoorEnv", "GENTLE_MECHANISM", "GENTLE_RESET", "GENTLE_MAX_FORCE", "GENTLE_ID", "HardMechanismSampler", "hard_config", "hard_ranges", "HARD_SENSORS", "HARD_RESET",
           "HARD_MECHANISM", "HARD_IDS"]
