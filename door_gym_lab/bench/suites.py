"""Task suites of the door_gym benchmark: fixed lists of (id, seed) pairs (issue 24).

A suite is a tuple of registered ids, the env overrides that define it, and its episodes per id;
its tasks are the pairs ``(id, suite_seed(suite, id, i))`` for ``i < episodes``. The seeds are a
fixed function of the suite's name, the id and the index (:func:`suite_seed`: a SeedSequence hash,
values of 32 bits, redrawn where it would hit a reserved seed), published here and pinned by a test
(the first seeds of every suite), and disjoint from every seed the project tuned or trained on
(:func:`tuning_and_training_seeds`, checked by a test):

| suite | ids | overrides | what it measures |
|---|---|---|---|
| ``standard`` | the six families (``FAMILY_TO_ID``) | - | the training distribution |
| ``variants`` | lever and knob room doors, knob cabinet door, room/sliding door in a wall, room door in a hallway | - | handles that must be turned, walls |
| ``hard`` | ``Hard<Stem>`` of the six families | - | wrench noise, bias and delay, heavier and stiffer mechanisms, +-60 deg grasps |
| ``strict`` | the six families | ``max_force=60`` | a 60 N interaction force limit (standard: 100 N) |
| ``timed`` | the six families | ``max_episode_time`` per family (:data:`TIMED_BUDGETS`) | speed: the budget at which the classical default opens about half (chosen on tuning seeds) |
| ``ood`` | ``OOD<Stem>`` of the six families (``door_gym.ood``) | - | mechanisms outside the training ranges: standard - ood is the generalization gap |
"""

from __future__ import annotations

import functools
import json
import zlib
from dataclasses import dataclass

import numpy as np

from door_gym.registration import FAMILY_TO_ID, HANDLE_IDS, HARD_IDS, OOD_IDS, VERSION, WALL_STEMS

#: Episodes per id of every suite unless a run asks for fewer.
EPISODES_PER_ID = 50
#: The suites' salt: a change of it (or of a suite's name) would be a new suite version.
_SALT = 0xD0065EED


@dataclass(frozen=True)
class SuiteTask:
    """One episode of a suite: a registered id, its env seed, the suite's overrides (JSON object)."""

    env_id: str
    seed: int
    index: int
    env_kwargs: str = "{}"


@dataclass(frozen=True)
class Suite:
    """A named, versioned list of ids with the env overrides that define it."""

    name: str
    description: str
    ids: tuple[str, ...]
    env_kwargs: str = "{}"
    """JSON object of ``gym.make`` overrides applied to every id (e.g. ``{"max_force": 60}``)."""
    id_kwargs: tuple[tuple[str, str], ...] = ()
    """Per-id overrides on top of ``env_kwargs``: (id, JSON object) pairs (``timed``: each id's time budget)."""
    episodes: int = EPISODES_PER_ID
    version: int = 1

    def kwargs_of(self, env_id: str) -> str:
        """The overrides of ``env_id`` in this suite (JSON, keys sorted)."""
        return json.dumps({**json.loads(self.env_kwargs), **json.loads(dict(self.id_kwargs).get(env_id, "{}"))},
                          sort_keys=True)

    def tasks(self, episodes: int | None = None) -> list[SuiteTask]:
        """The first ``episodes`` (default: all) tasks of every id, id-major."""
        n = self.episodes if episodes is None else episodes
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= self.episodes:
            raise ValueError(f"episodes must be an int in [1, {self.episodes}] for suite {self.name!r}, got {episodes!r}")
        return [SuiteTask(env_id, suite_seed(self.name, env_id, i), i, self.kwargs_of(env_id))
                for env_id in self.ids for i in range(n)]


def suite_seed(suite: str, env_id: str, index: int) -> int:
    """The env seed of task ``index`` of ``env_id`` in ``suite``: a 32-bit SeedSequence hash of
    (salt, suite, id, index), redrawn (with an attempt counter) while it is one of
    :func:`tuning_and_training_seeds`. The id's version suffix is part of the id, so a new env
    version gets new seeds."""
    key = [_SALT, zlib.crc32(suite.encode()), zlib.crc32(env_id.encode()), int(index)]
    reserved = _reserved_seeds()
    for attempt in range(100):
        ss = np.random.SeedSequence(key if attempt == 0 else [*key, attempt])
        seed = int(ss.generate_state(1, dtype=np.uint32)[0])
        if seed not in reserved:
            return seed
    raise RuntimeError("no free suite seed in 100 attempts")  # pragma: no cover  (p ~ 1e-400)


def _ids_of(stems) -> tuple[str, ...]:
    return tuple(f"door_gym/{stem}-{VERSION}" for stem in stems)


_FAMILY_IDS = tuple(v for k, v in FAMILY_TO_ID.items() if k != "any")
#: The ``timed`` suite's budgets [s] per family: the classical default's median time to open on the
#: tuning seeds ``episode_seed(7, family, i)``, i < 40, rounded up to a control period, produced by
#: ``python -m experiments.timed_budgets.run --episodes 40`` (experiments/timed_budgets/results/budgets.json, v2).
#: On v3 the same command gives 4.55, 8.45, 4.75, 8.2, 7.95 and 5.1 s (``budgets_v3.json``: within 0.15 s of
#: these); the v2 budgets are kept, so that the timed suite asks the same of every version.
TIMED_BUDGETS: dict[str, float] = {"drawer": 4.5, "sliding_door": 8.45, "sliding_lid": 4.6, "room_door": 8.15,
                                   "dishwasher": 7.85, "cabinet_door": 5.1}
SUITES: dict[str, Suite] = {
    "standard": Suite("standard", "the six mechanism families, the training distribution", _FAMILY_IDS),
    "variants": Suite("variants", "handles that must be turned (lever, knob) and doors in walls and a hallway",
                      _ids_of(list(HANDLE_IDS) + list(WALL_STEMS))),
    "hard": Suite("hard", "wrench noise, bias and delay, heavier and stiffer mechanisms, +-60 deg grasps",
                  tuple(v for k, v in HARD_IDS.items() if k != "any")),
    "strict": Suite("strict", "the six families with a 60 N interaction force limit", _FAMILY_IDS,
                    env_kwargs=json.dumps({"max_force": 60.0})),
    "timed": Suite("timed", "the six families with a time budget at which the classical default opens about half",
                   _FAMILY_IDS, id_kwargs=tuple((FAMILY_TO_ID[f], json.dumps({"max_episode_time": t}))
                                                for f, t in TIMED_BUDGETS.items())),
    "ood": Suite("ood", "the six families with mechanisms outside the training ranges (door_gym.ood)",
                 tuple(v for k, v in OOD_IDS.items() if k != "any")),
}


def get_suite(name: str) -> Suite:
    """The suite called ``name`` (``ValueError`` naming the known ones otherwise)."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; known suites: {sorted(SUITES)}")
    return SUITES[name]


@functools.lru_cache(maxsize=1)
def _reserved_seeds() -> frozenset[int]:
    return frozenset(tuning_and_training_seeds())


def tuning_and_training_seeds() -> set[int]:
    """Every env seed the project tuned a policy on, trained or validated an agent on, or reported
    a development result on, as far as the code and docs record them:

    * plain ``reset(seed=...)`` seeds below 200,000: the tuning seeds of the classical policy
      (0-49 and the like), the residual-RL tuning and validation seeds (20000-20099, 13000-13099,
      100000-...), the learnability validation (90000-90009) and test (100000-100049) seeds;
    * ``door_gym_lab.specs.episode_seed(base, family, i)`` for the evaluation base seeds used in
      docs and tuning (0-20, 500, 1000, 2500, 4000, 5000, 7000, 13000, 20000) and i < 200, every
      family; and their placement retries are derived from them.
    """
    from door_gym.model.mechanisms import FAMILIES
    from door_gym_lab.specs import episode_seed

    seeds = set(range(200_000))
    for base in list(range(21)) + [500, 1000, 2500, 4000, 5000, 7000, 13000, 20000]:
        for family in FAMILIES:
            seeds.update(episode_seed(base, family, i) for i in range(200))
    return seeds
