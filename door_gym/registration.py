"""The registered Gymnasium ids (entry points as strings: registering imports no env code).

The family ids are derived from ``door_gym.model.mechanisms.FAMILY_SPECS`` (each family's
``id_stem`` and ``episode_time``); the handle and wall variants name their family and take its
episode length from there too.

Every id exists as ``-v3`` (current), ``-v2`` and ``-v1`` (kept, bit for bit, for the results
measured on them). v3 is v2 at a 5 ms physics timestep with the contact settings that keep v2's
contacts there (:data:`V3_PHYSICS`, ``door_gym.model.timestep_scaling``; measured by
``benchmarks.fidelity``, docs/fidelity.md). v2 and v3 end an episode after ``max_episode_time``
seconds at any ``control_dt`` (``gym.make(id, max_episode_steps=N)`` replaces that with N steps);
v1 after the same seconds as a step count at its 0.05 s control period (``max_episode_steps``),
with v1's reset. See CHANGELOG.md.

| id | family | episode [s] (v1: steps x 0.05 s) |
|---|---|---|
| ``door_gym/Drawer-v2`` | drawer in a cabinet | 15 |
| ``door_gym/SlidingDoor-v2`` | sliding door | 15 |
| ``door_gym/SlidingLid-v2`` | sliding container lid | 10 |
| ``door_gym/RoomDoor-v2`` | hinged room door (vertical axis) | 20 |
| ``door_gym/Dishwasher-v2`` | dishwasher door (horizontal axis, opens down) | 15 |
| ``door_gym/CabinetDoor-v2`` | cabinet door (small vertical hinge) | 15 |
| ``door_gym/AnyMechanism-v2`` | a family drawn per episode | 20 |
| ``door_gym/Hard<Stem>-v2`` | the same stems on the hard distribution (``door_gym.hard``) | as above |
| ``door_gym/RoomDoorLever-v2``, ``RoomDoorKnob-v2``, ``CabinetDoorKnob-v2`` | the hinged doors with a lever / knob that must be turned to release a latch | 20, 20, 15 |
| ``door_gym/AnyVariant-v2`` | one of the handle and wall variants per episode (``door_gym.variants``) | 20 |
| ``door_gym/GentleAnyMechanism-v2`` | hard, heavier, wider misalignment, 70 N force limit (``door_gym.hard.GentleDoorEnv``; the residual-RL benchmark) | 20 |
| ``door_gym/RoomDoorWall-v2`` | room door in a wall (``walls=True``, ``WallConfig``) | 20 |
| ``door_gym/SlidingDoorWall-v2`` | sliding door on a track against a wall (``walls=True``) | 15 |
| ``door_gym/RoomDoorHallway-v2`` | room door in a wall at the end of a hallway (``hallway=True``, ``HallwayConfig``) | 20 |

The wall ids' reset ``info`` carries ``wall_map`` (the walls in the odometry frame, see
``DoorEnv.wall_map``); every other id is unchanged by the walls (``walls=False``, the default).
Any id takes ``action_mode="ee_velocity"`` (``door_gym.actions``) for learning agents.
"""

from __future__ import annotations

from gymnasium.envs.registration import WrapperSpec, register, registry
from gymnasium.wrappers import TimeLimit

from door_gym.model.mechanisms import FAMILY_SPECS
from door_gym.model.timestep_scaling import contact_settings

#: The stem and episode length of the id that draws a family per episode (``family="any"``; also
#: ``GentleAnyMechanism`` and ``AnyVariant``).
ANY_STEM = "AnyMechanism"
ANY_EPISODE_TIME = 20.0
#: Registered id stem -> (family, episode length [s]): every family's (``FamilySpec.id_stem``,
#: ``episode_time``, in ``FAMILY_SPECS`` order), then ``AnyMechanism``.
ENV_IDS: dict[str, tuple[str, float]] = {
    **{spec.id_stem: (family, spec.episode_time) for family, spec in FAMILY_SPECS.items()},
    ANY_STEM: ("any", ANY_EPISODE_TIME),
}
#: The current version of every id; the older ones stay registered (see ``VERSIONS``).
VERSION = "v3"
#: What each registered version sets beyond the id's own kwargs. v3: v2 with :data:`V3_PHYSICS`;
#: v2: the time limit in seconds (``EnvConfig.max_episode_time``) and v2's reset (the config's
#: defaults); v1: a step limit (the seconds at its 0.05 s control period) and v1's reset
#: (``placement="ik_search"``, 3 mm finger gap, 0.3 s settle), bit for bit.
VERSIONS = ("v1", "v2", "v3")
_V1_RESET = {"placement": "ik_search", "settle_time": 0.3, "finger_gap": 0.003}
#: v3's physics timestep [s]: 10 substeps of the 0.05 s control period.
V3_TIMESTEP = 0.005
#: v3's ``gym.make`` overrides: the timestep and the pads', friction's and end stops' settings that
#: keep v2's contact behaviour at it (``door_gym.model.timestep_scaling.contact_settings``).
V3_PHYSICS: dict = contact_settings(V3_TIMESTEP)
#: The versions whose ids have no v1 twin but exist from v2 on (the ``OOD`` ids).
OOD_VERSIONS = ("v2", "v3")
CONTROL_DT_V1 = 0.05
#: family (or "any") -> standard id.
FAMILY_TO_ID: dict[str, str] = {fam: f"door_gym/{stem}-{VERSION}" for stem, (fam, _) in ENV_IDS.items()}
#: family (or "any") -> hard id.
HARD_IDS: dict[str, str] = {fam: f"door_gym/Hard{stem}-{VERSION}" for stem, (fam, _) in ENV_IDS.items()}
#: The v1 ids (kept registered for the results measured on them).
FAMILY_TO_ID_V1: dict[str, str] = {fam: f"door_gym/{stem}-v1" for stem, (fam, _) in ENV_IDS.items()}
HARD_IDS_V1: dict[str, str] = {fam: f"door_gym/Hard{stem}-v1" for stem, (fam, _) in ENV_IDS.items()}

#: Handle variants: id stem -> (family, handle_type, episode length [s]).
HANDLE_IDS: dict[str, tuple[str, str, float]] = {
    FAMILY_SPECS[family].id_stem + suffix: (family, handle, FAMILY_SPECS[family].episode_time)
    for family, handle, suffix in (("room_door", "lever", "Lever"), ("room_door", "knob", "Knob"),
                                   ("cabinet_door", "knob", "Knob"))
}

#: The residual-RL benchmark distribution (door_gym.hard.GentleDoorEnv).
GENTLE_ID = f"door_gym/GentleAnyMechanism-{VERSION}"
GENTLE_ID_V1 = "door_gym/GentleAnyMechanism-v1"

#: The wall stems: stem -> (family, episode length [s], the env kwargs that turn walls on).
WALL_STEMS: dict[str, tuple[str, float, dict]] = {
    FAMILY_SPECS[family].id_stem + suffix: (family, FAMILY_SPECS[family].episode_time, kwargs)
    for family, suffix, kwargs in (("room_door", "Wall", {"walls": True}), ("sliding_door", "Wall", {"walls": True}),
                                   ("room_door", "Hallway", {"walls": True, "hallway": True}))
}
#: The ids with walls (issue 12): id -> (family, episode length [s], kwargs), current version.
WALL_IDS: dict[str, tuple[str, float, dict]] = {f"door_gym/{stem}-{VERSION}": v for stem, v in WALL_STEMS.items()}

#: Mechanisms outside the training ranges (door_gym.ood; the ``ood`` benchmark suite), current version only.
OOD_IDS: dict[str, str] = {fam: f"door_gym/OOD{stem}-{VERSION}" for stem, (fam, _) in ENV_IDS.items()}

#: One of the handle and wall variants drawn per episode (door_gym.variants.AnyVariantDoorEnv).
ANY_VARIANT_ID = f"door_gym/AnyVariant-{VERSION}"

#: Applied by ``gym.make`` outside its ``TimeLimit``: a ``max_episode_steps`` given to ``gym.make``
#: replaces the env's own time limit (the step limit wins).
_STEP_LIMIT_WINS = WrapperSpec("StepLimitWins", "door_gym.registration:step_limit_wins", {})


def step_limit_wins(env):
    """If ``gym.make`` put a ``TimeLimit`` around the env (``max_episode_steps=N``), turn the env's
    own time limit off so that the N steps decide; returns ``env`` itself (no wrapper is added)."""
    inner = env
    while hasattr(inner, "env"):
        if isinstance(inner, TimeLimit):
            env.unwrapped.use_step_limit()
            break
        inner = inner.env
    return env


def _register(env_id: str, entry: str, seconds: float, kwargs: dict) -> None:
    if env_id in registry:
        return
    if env_id.endswith("-v1"):
        register(id=env_id, entry_point=entry, max_episode_steps=int(round(seconds / CONTROL_DT_V1)),
                 kwargs={**kwargs, **_V1_RESET})
    elif env_id.endswith("-v3"):
        register(id=env_id, entry_point=entry, max_episode_steps=None,
                 kwargs={**kwargs, "max_episode_time": seconds, **V3_PHYSICS}, additional_wrappers=(_STEP_LIMIT_WINS,))
    else:
        register(id=env_id, entry_point=entry, max_episode_steps=None, kwargs={**kwargs, "max_episode_time": seconds},
                 additional_wrappers=(_STEP_LIMIT_WINS,))


def register_all() -> None:
    """Register every id of every version once (idempotent)."""
    for version in VERSIONS:
        for stem, (family, seconds) in ENV_IDS.items():
            _register(f"door_gym/{stem}-{version}", "door_gym.env:DoorEnv", seconds, {"family": family})
            _register(f"door_gym/Hard{stem}-{version}", "door_gym.hard:HardDoorEnv", seconds, {"family": family})
        for stem, (family, handle, seconds) in HANDLE_IDS.items():
            _register(f"door_gym/{stem}-{version}", "door_gym.env:DoorEnv", seconds,
                      {"family": family, "handle_type": handle})
        _register(f"door_gym/Gentle{ANY_STEM}-{version}", "door_gym.hard:GentleDoorEnv", ANY_EPISODE_TIME,
                  {"family": "any"})
        for stem, (family, seconds, kwargs) in WALL_STEMS.items():
            _register(f"door_gym/{stem}-{version}", "door_gym.env:DoorEnv", seconds, {"family": family, **kwargs})
        _register(f"door_gym/AnyVariant-{version}", "door_gym.variants:AnyVariantDoorEnv", ANY_EPISODE_TIME,
                  {"variant_version": version})
    for version in OOD_VERSIONS:  # new in v2: no v1 twin
        for stem, (family, seconds) in ENV_IDS.items():
            _register(f"door_gym/OOD{stem}-{version}", "door_gym.ood:OODDoorEnv", seconds, {"family": family})
