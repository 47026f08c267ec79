"""door_gym: a mobile Panda opens unknown articulated mechanisms in MuJoCo.

Environment ids (``gym.make(id, **overrides)``; overrides are fields of :class:`door_gym.EnvConfig`
and its sections, see ``door_gym/config.py``) are listed in :mod:`door_gym.registration`:
``door_gym/<Stem>-v1`` for Drawer, SlidingDoor, SlidingLid, RoomDoor, Dishwasher, CabinetDoor and
AnyMechanism, ``door_gym/Hard<Stem>-v1`` (:mod:`door_gym.hard`) and the residual-RL benchmark
``door_gym/GentleAnyMechanism-v1``. Importing the package
registers them without importing the env module.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from door_gym.config import (  # noqa: E402
    EnvConfig, ResetConfig, RewardConfig, SafetyConfig, SensorConfig, SimConfig, TerminationConfig,
)
from door_gym.model.mechanisms import FAMILIES  # noqa: E402
from door_gym.model.robot import RobotConfig  # noqa: E402
from door_gym.registration import ENV_IDS, FAMILY_TO_ID, GENTLE_ID, HARD_IDS, register_all  # noqa: E402

register_all()

__all__ = ["EnvConfig", "ResetConfig", "RewardConfig", "SafetyConfig", "SensorConfig", "SimConfig",
           "TerminationConfig", "RobotConfig", "FAMILIES", "ENV_IDS", "FAMILY_TO_ID", "HARD_IDS", "GENTLE_ID"]
