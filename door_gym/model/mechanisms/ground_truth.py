"""Ground-truth queries on a built mechanism: its opening direction and fraction, success, and the
state of a lever/knob and its latch (:class:`~door_gym.model.mechanisms.build.MechanismDescription`)."""
from __future__ import annotations

import math

import mujoco
import numpy as np

from door_gym.model.mechanisms.build import MechanismDescription


def true_direction_world(model: mujoco.MjModel, data: mujoco.MjData, desc: MechanismDescription,
                         joint_id: int | None = None, site_id: int | None = None) -> np.ndarray:
    """Unit vector along which the handle moves when opening (needs kinematics of ``data``):
    the slide axis for prismatic mechanisms, the panel's outward normal (= handle site x axis,
    rotating with the panel) for hinged ones. ``joint_id``/``site_id``: the mechanism joint's and
    the handle site's ids, when known (else looked up by name)."""
    if desc.joint_type == "slide":
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, desc.joint_name) if joint_id is None else joint_id
        v = np.array(data.xaxis[jid], dtype=float)
    else:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, desc.handle_site_name) if site_id is None else site_id
        v = np.array(data.site_xmat[sid].reshape(3, 3)[:, 0], dtype=float)
    return v / math.sqrt(v.dot(v))  # np.linalg.norm's numbers


def opening_fraction(qpos_joint: float, desc: MechanismDescription) -> float:
    """(q - lo) / (hi - lo), clipped to [0, 1]."""
    lo, hi = desc.joint_range
    return min(1.0, max(0.0, (float(qpos_joint) - lo) / (hi - lo)))


def is_success(qpos_joint: float, desc: MechanismDescription) -> bool:
    return float(qpos_joint) >= desc.success_position


def turn_handle_indices(model: mujoco.MjModel, desc: MechanismDescription) -> tuple[int, int, int, int] | None:
    """(handle joint id, its qpos address, the bolt's qpos address, the panel's qpos address) of a
    lever/knob mechanism, looked up once per compiled model; None for a fixed bar."""
    if desc.handle_joint_name is None:
        return None
    jid = model.joint(desc.handle_joint_name).id
    return (jid, int(model.jnt_qposadr[jid]), int(model.jnt_qposadr[model.joint(desc.bolt_joint_name).id]),
            int(model.jnt_qposadr[model.joint(desc.joint_name).id]))


def handle_axis(model: mujoco.MjModel, data: mujoco.MjData, desc: MechanismDescription,
                ids: tuple[int, int, int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(axis, pivot) of a lever/knob's hinge in the world (positive turn = unlatching); zeros for a
    bar. ``ids``: :func:`turn_handle_indices` (looked up here when not given)."""
    ids = ids if ids is not None else turn_handle_indices(model, desc)
    if ids is None:
        return np.zeros(3), np.zeros(3)
    return np.array(data.xaxis[ids[0]], dtype=float), np.array(data.xanchor[ids[0]], dtype=float)


def handle_state(model: mujoco.MjModel, data: mujoco.MjData, desc: MechanismDescription,
                 ids: tuple[int, int, int, int] | None = None) -> tuple[float, bool]:
    """(handle angle [rad], latched) of a lever/knob mechanism; (0.0, False) for a fixed bar.
    Latched: the bolt still reaches past the panel's edge (retracted by less than the throw) and the
    panel is closed enough for it to meet the strike. ``ids`` as for :func:`handle_axis`."""
    ids = ids if ids is not None else turn_handle_indices(model, desc)
    if ids is None:
        return 0.0, False
    _, handle_adr, bolt_adr, door_adr = ids
    angle, bolt, door = float(data.qpos[handle_adr]), float(data.qpos[bolt_adr]), float(data.qpos[door_adr])
    latched = bolt > -desc.params.latch_throw + 1e-4 and door < desc.latch_catch_opening
    return angle, bool(latched)
