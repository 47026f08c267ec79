"""The registered Gymnasium ids (entry points as strings: registering imports no env code).

| id | family | max_episode_steps (x 0.05 s) |
|---|---|---|
| ``door_gym/Drawer-v1`` | drawer in a cabinet | 300 |
| ``door_gym/SlidingDoor-v1`` | sliding door | 300 |
| ``door_gym/SlidingLid-v1`` | sliding container lid | 200 |
| ``door_gym/RoomDoor-v1`` | hinged room door (vertical axis) | 400 |
| ``door_gym/Dishwasher-v1`` | dishwasher door (horizontal axis, opens down) | 300 |
| ``door_gym/CabinetDoor-v1`` | cabinet door (small vertical hinge) | 300 |
| ``door_gym/AnyMechanism-v1`` | a family drawn per episode | 400 |
| ``door_gym/Hard<Stem>-v1`` | the same stems on the hard distribution (``door_gym.hard``) | as above |
| ``door_gym/RoomDoorLever-v1``, ``RoomDoorKnob-v1``, ``CabinetDoorKnob-v1`` | the hinged doors with a lever / knob that must be turned to release a latch | 400, 400, 300 |
| ``door_gym/AnyVariant-v1`` | one of the handle and wall variants per episode (``door_gym.variants``) | 400 |
| ``door_gym/GentleAnyMechanism-v1`` | hard, heavier, wider misalignment, 70 N force limit (``door_gym.hard.GentleDoorEnv``; the residual-RL benchmark) | 400 |
| ``door_gym/RoomDoorWall-v1`` | room door in a wall (``walls=True``, ``WallConfig``) | 400 |
| ``door_gym/SlidingDoorWall-v1`` | sliding door on a track against a wall (``walls=True``) | 300 |
| ``door_gym/RoomDoorHallway-v1`` | room door in a wall at the end of a hallway (``hallway=True``, ``HallwayConfig``) | 400 |

The wall ids' reset ``info`` carries ``wall_map`` (the walls in the odometry frame, see
``DoorEnv.wall_map``); every other id is unchanged by the walls (``walls=False``, the default).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

#: Registered id stem -> (family, default max_episode_steps).
ENV_IDS: dict[str, tuple[str, int]] = {
    "Drawer": ("drawer", 300),
    "SlidingDoor": ("sliding_door", 300),
    "SlidingLid": ("sliding_lid", 200),
    "RoomDoor": ("room_door", 400),
    "Dishwasher": ("dishwasher", 300),
    "CabinetDoor": ("cabinet_door", 300),
    "AnyMechanism": ("any", 400),
}
VERSION = "v1"
#: family (or "any") -> standard id.
FAMILY_TO_ID: dict[str, str] = {fam: f"door_gym/{stem}-{VERSION}" for stem, (fam, _) in ENV_IDS.items()}
#: family (or "any") -> hard id.
HARD_IDS: dict[str, str] = {fam: f"door_gym/Hard{stem}-{VERSION}" for stem, (fam, _) in ENV_IDS.items()}

#: Handle variants: id stem -> (family, handle_type, max_episode_steps).
HANDLE_IDS: dict[str, tuple[str, str, int]] = {
    "RoomDoorLever": ("room_door", "lever", 400),
    "RoomDoorKnob": ("room_door", "knob", 400),
    "CabinetDoorKnob": ("cabinet_door", "knob", 300),
}

#: The residual-RL benchmark distribution (door_gym.hard.GentleDoorEnv).
GENTLE_ID = f"door_gym/GentleAnyMechanism-{VERSION}"

#: The ids with walls (issue 12): id -> (family, max_episode_steps, the env kwargs that turn walls on).
WALL_IDS: dict[str, tuple[str, int, dict]] = {
    f"door_gym/RoomDoorWall-{VERSION}": ("room_door", 400, {"walls": True}),
    f"door_gym/SlidingDoorWall-{VERSION}": ("sliding_door", 300, {"walls": True}),
    f"door_gym/RoomDoorHallway-{VERSION}": ("room_door", 400, {"walls": True, "hallway": True}),
}

#: One of the handle and wall variants drawn per episode (door_gym.variants.AnyVariantDoorEnv).
ANY_VARIANT_ID = f"door_gym/AnyVariant-{VERSION}"


def register_all() -> None:
    """Register every id once (idempotent)."""
    for stem, (family, steps) in ENV_IDS.items():
        for env_id, entry in ((f"door_gym/{stem}-{VERSION}", "door_gym.env:DoorEnv"),
                              (f"door_gym/Hard{stem}-{VERSION}", "door_gym.hard:HardDoorEnv")):
            if env_id not in registry:
                register(id=env_id, entry_point=entry, max_episode_steps=steps, kwargs={"family": family})
    for stem, (family, handle, steps) in HANDLE_IDS.items():
        env_id = f"door_gym/{stem}-{VERSION}"
        if env_id not in registry:
            register(id=env_id, entry_point="door_gym.env:DoorEnv", max_episode_steps=steps,
                     kwargs={"family": family, "handle_type": handle})
    if GENTLE_ID not in registry:
        register(id=GENTLE_ID, entry_point="door_gym.hard:GentleDoorEnv", max_episode_steps=400, kwargs={"family": "any"})
    for env_id, (family, steps, kwargs) in WALL_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point="door_gym.env:DoorEnv", max_episode_steps=steps,
                     kwargs={"family": family, **kwargs})
    if ANY_VARIANT_ID not in registry:
        register(id=ANY_VARIANT_ID, entry_point="door_gym.variants:AnyVariantDoorEnv", max_episode_steps=400)
