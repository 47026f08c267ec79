"""door_gym: a mobile Panda opens unknown articulated mechanisms in MuJoCo.

Environment ids (``gym.make(id, **overrides)``; overrides are fields of :class:`door_gym.EnvConfig`
and its sections, see ``door_gym/config.py``) are listed in :mod:`door_gym.registration`:
``door_gym/<Stem>-v1`` for Drawer, SlidingDoor, SlidingLid, RoomDoor, Dishwasher, CabinetDoor and
AnyMechanism, ``door_gym/Hard<Stem>-v1`` (:mod:`door_gym.hard`), the residual-RL benchmark
``door_gym/GentleAnyMechanism-v1`` and the ids with walls ``door_gym/RoomDoorWall-v1``,
``SlidingDoorWall-v1`` and ``RoomDoorHallway-v1`` (``WALL_IDS``). Importing the package
registers them without importing the env module.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from door_gym.config import (  # noqa: E402
    EnvConfig, HallwayConfig, ResetConfig, RewardConfig, SafetyConfig, SensorConfig, SimConfig, TerminationConfig,
    WallConfig,
)
from door_gym.model.mechanisms import FAMILIES  # noqa: E402
from door_gym.model.robot import RobotConfig  # noqa: E402
from door_gym.registration import ENV_IDS, FAMILY_TO_ID, GENTLE_ID, HARD_IDS, WALL_IDS, register_all  # noqa: E402

register_all()

__all__ = ["EnvConfig", "ResetConfig", "RewardConfig", "SafetyConfig", "SensorConfig", "SimConfig",
           "TerminationConfig", "WallConfig", "HallwayConfig", "RobotConfig", "FAMILIES", "ENV_IDS", "FAMILY_TO_ID",
           "HARD_IDS", "GENTLE_ID", "WALL_IDS"]
