"""Out-of-distribution mechanisms: the ``ood`` benchmark suite's task distribution (issue 24).

Every parameter below is drawn from a band **outside** the family's training range
(``door_gym.model.mechanisms.RANDOMIZATION``, which the standard ids and every training run use
and which stays as it is), so that standard - ood success is a generalization gap:

| parameter | training range (lo, hi) | ood band |
|---|---|---|
| size scale (width, height, depth) | (lo, hi) | (hi, hi + 0.6 (hi - lo)): larger mechanisms |
| panel mass, joint damping | (lo, hi) | (hi, 1.8 hi) |
| dry friction | (lo, hi) | (hi, 1.5 hi) |
| return spring | probability 0.3, (lo, hi) | probability 0.6, (hi, 1.6 hi) |
| handle height (fraction of the panel) | (lo, hi) | the band of the same width just below lo (just above hi where that leaves the panel) |
| handle radius, standoff | (lo, hi) | (hi, 1.4 hi): thicker bars further from the panel |

The rest (travel, handle length and lateral position, world pose, grasp misalignment, sensors) is
drawn as in the standard ids. Registered as ``door_gym/OOD<Stem>-v2`` for every family (and
``OODAnyMechanism-v2``), same time limits as the standard ids.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from door_gym.env import DoorEnv
from door_gym.model.mechanisms import FAMILIES, RandomizationRanges, randomization_ranges, sample_params


def _above(lohi: tuple[float, float], factor: float) -> tuple[float, float]:
    lo, hi = lohi
    return (hi, hi * factor)


def _height_band(lohi: tuple[float, float]) -> tuple[float, float]:
    lo, hi = lohi
    width = max(hi - lo, 0.05)
    return (lo - width, lo) if lo - width >= 0.02 else (hi, min(hi + width, 0.98))


def ood_ranges(family: str) -> RandomizationRanges:
    """The family's ranges moved outside the training ranges (see the module docstring)."""
    r = randomization_ranges(family)
    lo, hi = r.size_scale
    spring = r.spring_stiffness if r.spring_stiffness[1] > 0 else (0.0, 0.0)
    return dataclasses.replace(
        r, size_scale=(hi, hi + 0.6 * (hi - lo)), panel_mass=_above(r.panel_mass, 1.8), damping=_above(r.damping, 1.8),
        frictionloss=_above(r.frictionloss, 1.5), spring_probability=0.6, spring_stiffness=_above(spring, 1.6),
        handle_height_frac=_height_band(r.handle_height_frac), handle_radius=_above(r.handle_radius, 1.4),
        handle_standoff=_above(r.handle_standoff, 1.4))


class OODMechanismSampler:
    """The ood distribution as a ``mechanism_sampler``: ``sample_params`` with :func:`ood_ranges`. Picklable."""

    def __init__(self) -> None:
        self.ranges = {f: ood_ranges(f) for f in FAMILIES}

    def __call__(self, family: str, rng: np.random.Generator, randomization: float):
        return sample_params(family, rng, randomization, ranges=self.ranges[family])


class OODDoorEnv(DoorEnv):
    """:class:`door_gym.env.DoorEnv` on the ood mechanisms (:class:`OODMechanismSampler`); everything
    else as the standard ids. Arguments as for ``DoorEnv``."""

    def __init__(self, config: Any = None, render_mode: str | None = None, width: int = 640, height: int = 480,
                 **overrides: Any) -> None:
        super().__init__(config=config, render_mode=render_mode, width=width, height=height,
                         mechanism_sampler=OODMechanismSampler(), **overrides)
