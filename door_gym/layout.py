"""The observation/action contract of door_gym: one source for the layout every module uses.

Light on purpose (numpy only): ``policies`` and the wrappers import it without importing the env.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from door_gym.model.panda import PANDA_QDOT_MAX  # numpy only, like this module

#: Order and sizes of the observation's keys; ``flat_obs=True`` concatenates them in this order.
OBS_KEYS: tuple[tuple[str, int], ...] = (
    ("arm_qpos", 7), ("arm_qvel", 7), ("arm_torque", 7), ("base_pose", 3), ("base_velocity", 3),
    ("ee_pos_base", 3), ("ee_quat_base", 4), ("wrench_ee", 6), ("gripper_opening", 1),
)
OBS_SIZE: int = sum(n for _, n in OBS_KEYS)
"""Length of the flat observation (41)."""


def _slices() -> dict[str, slice]:
    out, i = {}, 0
    for key, n in OBS_KEYS:
        out[key] = slice(i, i + n)
        i += n
    return out


#: key -> slice of the flat observation.
OBS_SLICE: dict[str, slice] = _slices()
ACTION_SIZE: int = 10
"""Action: 7 arm joint velocities, then base (vx, vy, wz), each normalized to [-1, 1]."""


def split_flat(flat: Any) -> dict[str, np.ndarray]:
    """A flat observation (..., 41) as its ``Dict`` form (views, ``OBS_KEYS`` order)."""
    flat = np.asarray(flat)
    if flat.shape[-1:] != (OBS_SIZE,):
        raise ValueError(f"flat observation must have {OBS_SIZE} values in its last axis, got shape {flat.shape}")
    return {key: flat[..., s] for key, s in OBS_SLICE.items()}


def join_flat(obs: dict[str, Any]) -> np.ndarray:
    """The ``Dict`` observation as one flat array (``OBS_KEYS`` order)."""
    return np.concatenate([np.asarray(obs[k]) for k, _ in OBS_KEYS], axis=-1)


def action_scale(robot_config: Any) -> np.ndarray:
    """Physical command per unit of normalized action (10,): the Panda's qdot_max [rad/s] for the
    arm joints, then the base's speed limits (vx, vy [m/s], wz [rad/s]) from ``RobotConfig``."""
    rc = robot_config
    return np.concatenate([PANDA_QDOT_MAX, [rc.base_max_speed, rc.base_max_speed, rc.base_max_yaw_rate]])
