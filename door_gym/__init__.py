"""door_gym: a mobile Panda opens unknown articulated mechanisms in MuJoCo.

Environment ids (``gym.make(id, **overrides)``; overrides are fields of :class:`door_gym.EnvConfig`
and its sections, see ``door_gym/config.py``):

| id | family | max_episode_steps (x 0.05 s) |
|---|---|---|
| ``door_gym/Drawer-v1`` | drawer in a cabinet | 300 |
| ``door_gym/SlidingDoor-v1`` | sliding door | 300 |
| ``door_gym/SlidingLid-v1`` | sliding container lid | 200 |
| ``door_gym/RoomDoor-v1`` | hinged room door (vertical axis) | 400 |
| ``door_gym/Dishwasher-v1`` | dishwasher door (horizontal axis, opens down) | 300 |
| ``door_gym/CabinetDoor-v1`` | cabinet door (small vertical hinge) | 300 |
| ``door_gym/AnyMechanism-v1`` | a family drawn per episode | 400 |
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from gymnasium.envs.registration import register  # noqa: E402

from door_gym.config import EnvConfig, ResetConfig, RewardConfig, SensorConfig, SimConfig, TerminationConfig  # noqa: E402
from door_gym.model.mechanisms import FAMILIES  # noqa: E402
from door_gym.model.robot import RobotConfig  # noqa: E402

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
FAMILY_TO_ID = {fam: f"door_gym/{stem}-v1" for stem, (fam, _) in ENV_IDS.items()}

for _stem, (_family, _steps) in ENV_IDS.items():
    register(
        id=f"door_gym/{_stem}-v1",
        entry_point="door_gym.env:DoorEnv",
        max_episode_steps=_steps,
        kwargs={"family": _family},
    )

__all__ = ["EnvConfig", "ResetConfig", "RewardConfig", "SensorConfig", "SimConfig", "TerminationConfig",
           "RobotConfig", "FAMILIES", "ENV_IDS", "FAMILY_TO_ID"]
from door_gym import hard as _hard  # noqa: E402,F401  (registers the hard tasks)
