"""What the evaluation runs: the policy (:class:`PolicySpec`), one episode (:class:`EpisodeTask`),
the episode seeds (:func:`episode_seed`) and the task variants (:func:`variant_env_id`). Picklable
and hashable: they travel to the worker processes (``door_gym_lab.pool``)."""

from __future__ import annotations

import dataclasses
import importlib
import json
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from door_gym_lab.names import CONTROLLERS


def episode_seed(base_seed: int, family: str, episode: int) -> int:
    """The env seed of episode ``episode`` of ``family``: a function of (base seed, family, index)
    only, never of the controller or policy, so all of them start from the same configurations."""
    ss = np.random.SeedSequence([int(base_seed) & 0xFFFFFFFF, zlib.crc32(family.encode()), int(episode)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


#: Task variants: "" the standard ids, "Hard" ``door_gym/Hard<Stem>-v1``, "Wall" and "Hallway" the
#: ids with walls ``door_gym/<Stem>Wall-v1`` / ``<Stem>Hallway-v1`` (``door_gym.WALL_IDS``: room
#: door and sliding door in a wall, room door at the end of a hallway).
VARIANTS: tuple[str, ...] = ("", "Hard", "Wall", "Hallway")


def variant_env_id(family: str, variant: str = "") -> str:
    """The registered id of ``family`` in ``variant`` (``ValueError`` where there is none)."""
    from door_gym.registration import FAMILY_TO_ID, WALL_IDS

    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    base = FAMILY_TO_ID[family]
    if variant in ("", "Hard"):
        return base.replace("door_gym/", "door_gym/" + variant)
    env_id = base.replace(f"-{base.rpartition('-')[2]}", f"{variant}-{base.rpartition('-')[2]}")
    if env_id not in WALL_IDS:
        raise ValueError(f"{family} has no {variant!r} variant; the wall ids are {sorted(WALL_IDS)}")
    return env_id


def _load_callable(path: str) -> Callable:
    """``"package.module:attr"`` (or ``"package.module.attr"``) -> the object."""
    if ":" in path:
        mod, _, attr = path.partition(":")
    else:
        mod, _, attr = path.rpartition(".")
    if not mod or not attr:
        raise ValueError(f"expected 'module:callable', got {path!r}")
    obj: Any = importlib.import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


# --------------------------------------------------------------------------------------------------
# Specifications (picklable, hashable: they travel to the worker processes)
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PolicySpec:
    """What to run. ``kind``: "classical" (``ClassicalPolicy``), "oracle" (``OraclePolicy``, which
    reads ``info``) or "factory" (``factory`` = "module:callable" returning an object with
    ``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)`` like an
    SB3 model, or ``act(obs, info) -> action``; ``reset()``, ``diagnostics`` and ``wrap_env(env)``
    are used when present)."""

    kind: str = "classical"
    label: str = "c2"
    controller: str | None = "c2"
    initial_estimation: bool | None = None
    """Algorithm 1 (ch. 3) on/off; None: the preset's own choice (``real_robot``: on, the others: off)."""
    preset: str = "default"
    """Base ``ClassicalPolicyConfig``: "default" (``ClassicalPolicyConfig()``) or the name of one of
    its classmethod presets (e.g. "tuned", "real_robot"); the overrides below apply on top."""
    mixing: float | None = None
    """m of eq. 4.19 (``online.mixing``); None keeps the policy default."""
    cutoff_scale: float | None = None
    """f_c / f0 with f0 = 1 / (50 control_dt), or / the preset's ``cutoff_hz`` (``online.cutoff_scale``)."""
    beta: float | None = None
    """beta of eq. 5.15 (``splitter.beta``)."""
    c1c2_ratio: float | None = None
    """c1 / c2 of eq. 5.16/5.30: sets ``splitter.c1 = ratio * splitter.c2``."""
    n_total: int | None = None
    """N_total [iterations] (``ClassicalPolicyConfig.with_total_iterations``: the thesis presets also take N_start-up = floor(N_total / 10)); None keeps the preset's."""
    factory: str | None = None
    factory_args: tuple[str, ...] = ()
    """Positional arguments for ``factory`` (``--policy-arg``, e.g. a model path)."""
    factory_kwargs: str = "{}"
    """JSON object of keyword arguments for ``factory``."""
    wrapper: str | None = None
    """"module:callable" applied to the env (``env = wrapper(env)``) before the episode."""

    def __post_init__(self) -> None:
        if self.kind not in ("classical", "oracle", "factory"):
            raise ValueError(f"PolicySpec.kind must be 'classical', 'oracle' or 'factory', got {self.kind!r}")
        if self.kind == "classical" and self.controller not in CONTROLLERS:
            raise ValueError(f"PolicySpec.controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.kind == "factory" and not self.factory:
            raise ValueError("PolicySpec.kind='factory' needs factory='module:callable'")
        json.loads(self.factory_kwargs)

    def key(self) -> tuple:
        """Identity of the behaviour (everything but the label). A classical spec is identified by
        its resolved configuration, so an override equal to the default (for example the nominal
        m = 0.5 of a parameter sweep) is the same run as no override."""
        if self.kind == "classical":
            return ("classical", repr(self.classical_config()), self.wrapper)
        d = dataclasses.asdict(self)
        d.pop("label")
        return tuple(sorted(d.items()))

    def classical_config(self):
        """The ``ClassicalPolicyConfig`` of a classical spec (policy defaults + the overrides)."""
        from policies.config import ClassicalPolicyConfig

        if self.preset == "default":
            cfg = ClassicalPolicyConfig()
        else:
            make = getattr(ClassicalPolicyConfig, self.preset, None)
            if not callable(make):
                raise ValueError(f"unknown ClassicalPolicyConfig preset {self.preset!r}")
            cfg = make()
        rep = dataclasses.replace
        splitter = rep(cfg.splitter, controller=self.controller or cfg.splitter.controller)
        if self.beta is not None:
            splitter = rep(splitter, beta=float(self.beta))
        if self.c1c2_ratio is not None:
            splitter = rep(splitter, c1=float(self.c1c2_ratio) * splitter.c2)
        online = cfg.online
        if self.mixing is not None:
            online = rep(online, mixing=float(self.mixing))
        if self.cutoff_scale is not None:  # f_c / f0, or / the preset's cutoff_hz (OnlineEstimationConfig.cutoff_scale)
            online = rep(online, cutoff_scale=float(self.cutoff_scale))
        # None keeps the preset's own choice (it used to force False: --preset real_robot lost its ch. 8 probing)
        initial = cfg.initial if self.initial_estimation is None else rep(cfg.initial, enabled=bool(self.initial_estimation))
        cfg = rep(cfg, splitter=splitter, online=online, initial=initial)
        if self.n_total is not None:
            cfg = cfg.with_total_iterations(int(self.n_total))
        return cfg


def classical_spec(controller: str, label: str | None = None, **overrides: Any) -> PolicySpec:
    return PolicySpec(kind="classical", label=label or controller, controller=controller, **overrides)


@dataclass(frozen=True)
class EpisodeTask:
    """One episode: a policy on a family with a seed (and optional reset options)."""

    policy: PolicySpec
    family: str
    episode: int
    seed: int
    env_kwargs: str = "{}"
    """JSON object of ``gym.make`` overrides (``EnvConfig`` fields), e.g. {"randomization": 0.0}."""
    max_steps: int | None = None
    """``max_episode_steps`` override (None: the registration's)."""
    misalignment: float | tuple[float, float] | None = None
    """Grasp misalignment [rad] passed to ``reset(options=...)``; a (lo, hi) range is drawn from a
    generator seeded by the episode seed (same draw for every policy); None: the env's own draw."""
    save_series: bool = True
    video: str | None = None
    """Path of an mp4 to record this episode into (None: no rendering)."""
    video_size: tuple[int, int] = (480, 360)
    """(width, height) of the video frames."""
    variant: str = ""
    """Which registered id (:func:`variant_env_id`): "" (the standard ``door_gym/<Stem>-v1``), "Hard",
    "Wall" or "Hallway"."""
    env_id: str | None = None
    """Any registered id, instead of ``family`` + ``variant`` (then ``family`` is a label)."""

    @property
    def run_id(self) -> str:
        if self.env_id is not None:
            return f"{self.policy.label}/{self.env_id.split('/')[-1]}/{self.episode:03d}"
        return f"{self.policy.label}/{self.family}/{self.episode:03d}"

    def resolved_env_id(self) -> str:
        """The id this task makes: ``env_id``, or the family's id in ``variant``."""
        return self.env_id if self.env_id is not None else variant_env_id(self.family, self.variant)

    def key(self) -> tuple:
        key = (self.policy.key(), self.family, self.seed, self.env_kwargs, self.max_steps, self.misalignment, self.variant)
        key = key if self.env_id is None else (*key, self.env_id)
        return key if self.video is None else (*key, self.video, tuple(self.video_size))

    def misalignment_value(self, seed: int | None = None) -> float | None:
        if self.misalignment is None:
            return None
        if isinstance(self.misalignment, (tuple, list)):
            lo, hi = self.misalignment
            rng = np.random.default_rng(np.random.SeedSequence([self.seed if seed is None else seed, 0x6D6973]))
            return float(rng.uniform(lo, hi))
        return float(self.misalignment)

