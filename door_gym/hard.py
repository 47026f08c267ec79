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
from gymnasium.envs.registration import register

from door_gym import ENV_IDS
from door_gym.config import EnvConfig, ResetConfig, SensorConfig
from door_gym.env import DoorEnv
from door_gym.model.mechanisms import FAMILIES, RANDOMIZATION, RandomizationRanges, sample_params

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
    r = RANDOMIZATION[family]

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


class HardDoorEnv(DoorEnv):
    """:class:`door_gym.env.DoorEnv` with hard mechanism sampling (and hard sensor/reset defaults).

    Args:
        config: a full ``EnvConfig`` (default: :func:`hard_config`); ``overrides`` are applied on top.
        mechanism: keyword arguments of :func:`hard_ranges` (default :data:`HARD_MECHANISM`).
        render_mode, width, height: as for ``DoorEnv``.

    ``reset(options={"mechanism": params})`` or ``options={"family": ...}`` work as for ``DoorEnv``.
    ``info["mechanism"]`` at reset holds the sampled parameters.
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
        self.hard_mechanism = {**HARD_MECHANISM, **(mechanism or {})}
        self._hard_ranges = {f: hard_ranges(f, **self.hard_mechanism) for f in FAMILIES}
        super().__init__(config=config, render_mode=render_mode, width=width, height=height)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        if seed is not None:
            # Seed np_random here (DoorEnv.reset is then called without a seed, so it does not reseed).
            super(DoorEnv, self).reset(seed=seed)
        rng = self.np_random
        if options.get("mechanism") is None:
            family = options.get("family") or self._families[int(rng.integers(len(self._families)))]
            if family not in FAMILIES:
                raise ValueError(f"options['family'] must be one of {FAMILIES}, got {family!r}")
            options["family"] = family
            options["mechanism"] = sample_params(family, rng, self.config.randomization,
                                                 ranges=self._hard_ranges[family])
        return super().reset(seed=None, options=options)


def _register() -> None:
    from gymnasium.envs.registration import registry

    for stem, (family, steps) in ENV_IDS.items():
        env_id = f"door_gym/Hard{stem}-v1"
        if env_id not in registry:
            register(id=env_id, entry_point="door_gym.hard:HardDoorEnv", max_episode_steps=steps,
                     kwargs={"family": family})


#: Hard id per family ("any" -> ``door_gym/HardAnyMechanism-v1``).
HARD_IDS = {fam: f"door_gym/Hard{stem}-v1" for stem, (fam, _) in ENV_IDS.items()}

_register()

__all__ = ["HardDoorEnv", "hard_config", "hard_ranges", "HARD_SENSORS", "HARD_RESET", "HARD_MECHANISM",
           "HARD_IDS"]


def measure_base_policy(env_ids=("door_gym/AnyMechanism-v1", "door_gym/HardAnyMechanism-v1"), episodes: int = 50,
                        seed: int = 10_000, controller: str = "c2") -> dict[str, dict[str, Any]]:
    """Success of ``ClassicalPolicy(controller)`` on seeded episodes (seeds ``seed`` ...) per env id:
    {"success_rate", "per_family": {family: [successes, episodes]}, "outcomes": {reason: count}}."""
    import gymnasium as gym

    from policies.classical import ClassicalPolicy

    out = {}
    for env_id in env_ids:
        env = gym.make(env_id)
        pol = ClassicalPolicy(controller=controller)
        fam: dict[str, list[int]] = {}
        outcomes: dict[str, int] = {}
        wins = 0
        for ep in range(episodes):
            obs, info = env.reset(seed=seed + ep)
            pol.reset()
            done = False
            while not done:
                action, _ = pol.predict(obs)
                obs, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
            ok = bool(info.get("is_success"))
            wins += ok
            f = fam.setdefault(info["family"], [0, 0])
            f[0] += ok
            f[1] += 1
            reason = "success" if ok else (info.get("failure_reason") or "timeout")
            outcomes[reason] = outcomes.get(reason, 0) + 1
        out[env_id] = {"success_rate": wins / episodes, "per_family": dict(sorted(fam.items())), "outcomes": outcomes}
    return out


if __name__ == "__main__":  # python -m door_gym.hard [episodes]: base policy, standard vs hard
    import sys

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    res = measure_base_policy(episodes=n)
    ids = list(res)
    fams = sorted({f for r in res.values() for f in r["per_family"]})
    print(f"ClassicalPolicy(c2), {n} seeded episodes (seeds 10000-{10000 + n - 1}), same seeds for both ids\n")
    print("| family | " + " | ".join(f"`{i}`" for i in ids) + " |")
    print("|---|" + "---|" * len(ids))
    for f in fams:
        print(f"| {f} | " + " | ".join("{}/{}".format(*res[i]["per_family"].get(f, [0, 0])) for i in ids) + " |")
    print("| **all** | " + " | ".join(f"**{res[i]['success_rate']:.2f}**" for i in ids) + " |")
    print("| outcomes | " + " | ".join(", ".join(f"{k} {v}" for k, v in sorted(res[i]["outcomes"].items())) for i in ids) + " |")
