"""Reset placement: put the robot in front of the mechanism with the handle in its hand.

This stands in for the thesis's "navigate" and "grasp" skills (sec. 2.3): sample a base pose
(distance, lateral offset, yaw) and a grasp misalignment, solve the grasp IK with dm_control's
``qpos_from_site_pose`` (arm joints only), check feasibility (joint limits with margin, no
collision, manipulability floor), close the fingers and let the contact settle. Infeasible samples
are redrawn, at most ``ResetConfig.max_tries`` times.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.utils import inverse_kinematics

import logging

logging.getLogger("absl").setLevel(logging.ERROR)  # dm_control's IK logs every non-converged try

from door_gym.config import EnvConfig
from door_gym.model.mechanisms import MechanismDescription
from door_gym.model.robot import ARM_JOINTS, PANDA_Q_MAX, PANDA_Q_MIN, PANDA_Q_START
from door_gym.model.scene import SceneIndices

# IK seeds [rad]: the thesis's start pose, and a pose with the hand pointing forward.
_IK_SEEDS = (
    np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, np.pi / 4]),
    PANDA_Q_START,
    np.array([0.0, 0.2, 0.0, -1.8, 0.0, 2.0, -np.pi / 4]),
)


class PlacementError(RuntimeError):
    """No feasible grasp placement was found within the allowed number of tries."""


@dataclass(frozen=True)
class Placement:
    base_pose: np.ndarray  # (3,) world x, y, yaw
    arm_q: np.ndarray  # (7,)
    misalignment: float  # [rad]
    tries: int


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def grasp_rotation(handle_rot: np.ndarray, misalignment: float, flip: bool) -> np.ndarray:
    """Target grasp-frame rotation (world): z = -handle x (approach into the face), y = +-handle z
    (fingers close across the bar), then turned by ``misalignment`` about the fingers' closing axis."""
    x_h, z_h = handle_rot[:, 0], handle_rot[:, 2]
    z = -x_h
    y = -z_h if flip else z_h
    x = np.cross(y, z)
    return np.column_stack([x, y, z]) @ _rot_y(misalignment)


def arm_manipulability(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndices) -> float:
    jp = np.zeros((3, model.nv))
    jr = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, jr, idx.robot.grasp_site)
    j = np.vstack([jp[:, idx.robot.arm_dof], jr[:, idx.robot.arm_dof]])
    return float(np.sqrt(max(np.linalg.det(j @ j.T), 0.0)))


def _robot_env_contact(data: mujoco.MjData, idx: SceneIndices) -> bool:
    n = data.ncon
    if n == 0:
        return False
    g = data.contact.geom[:n]
    dist = data.contact.dist[:n]
    robot1, robot2 = idx.geom_is_robot[g[:, 0]], idx.geom_is_robot[g[:, 1]]
    cross = robot1 ^ robot2
    return bool(np.any(cross & (dist < 0.0)))


def place_robot(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndices, mech: MechanismDescription,
                config: EnvConfig, rng: np.random.Generator, misalignment: float | None = None) -> Placement:
    """Sample placements until one is feasible; leaves ``data`` settled with the handle grasped."""
    rc = config.reset
    r = idx.robot
    physics = dm_mujoco.Physics.from_model(dm_mujoco.wrapper.MjModel(model))
    pdata = physics.data.ptr
    mujoco.mj_kinematics(model, pdata)
    p_h = pdata.site_xpos[idx.handle_site].copy()
    r_h = pdata.site_xmat[idx.handle_site].reshape(3, 3).copy()
    # The mechanism root's x axis points out of its face toward the robot (horizontal).
    root_rot = pdata.xmat[model.body(mech.root_body_name).id].reshape(3, 3)
    normal = np.array([root_rot[0, 0], root_rot[1, 0], 0.0])
    if np.linalg.norm(normal) < 1e-6:
        raise PlacementError("mechanism has no horizontal outward normal")
    normal /= np.linalg.norm(normal)
    margin = rc.joint_margin
    last_reason = "no try"
    for attempt in range(1, rc.max_tries + 1):
        phi = float(rng.uniform(*rc.misalignment)) if misalignment is None else float(misalignment)
        dist = rng.uniform(*rc.distance)
        lateral = rng.uniform(*rc.lateral)
        yaw_off = rng.uniform(*rc.yaw)
        flip_first = bool(rng.integers(2))
        # Stand along the (horizontal) reverse of the approach axis, facing the handle.
        r_target0 = grasp_rotation(r_h, phi, False)
        approach = r_target0[:, 2]
        back = -np.array([approach[0], approach[1], 0.0])
        back = back / np.linalg.norm(back) if np.linalg.norm(back) > 0.3 else normal
        side = np.cross([0.0, 0.0, 1.0], back)
        base_xy = p_h[:2] + dist * back[:2] + lateral * side[:2]
        base_yaw = float(np.arctan2(-back[1], -back[0]) + yaw_off)
        found = None
        for flip in (flip_first, not flip_first):
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, grasp_rotation(r_h, phi, flip).flatten())
            for seed in _IK_SEEDS:
                physics.data.qpos[:] = model.qpos0
                physics.data.qpos[r.base_qpos] = [base_xy[0], base_xy[1], base_yaw]
                physics.data.qpos[r.arm_qpos] = seed
                physics.data.qpos[r.finger_qpos] = 0.04
                res = inverse_kinematics.qpos_from_site_pose(
                    physics, "grasp_site", target_pos=p_h, target_quat=quat, joint_names=list(ARM_JOINTS),
                    tol=1e-10, max_steps=60, inplace=True,
                )
                q = physics.data.qpos[r.arm_qpos].copy()
                if not res.success:
                    last_reason = "IK did not converge"
                    continue
                if np.any(q < PANDA_Q_MIN + margin) or np.any(q > PANDA_Q_MAX - margin):
                    last_reason = "IK solution violates joint limits"
                    continue
                mujoco.mj_forward(model, pdata)
                if arm_manipulability(model, pdata, idx) < rc.min_manipulability:
                    last_reason = "manipulability below the floor"
                    continue
                if _robot_env_contact(pdata, idx):
                    last_reason = "robot in collision"
                    continue
                found = q
                break
            if found is not None:
                break
        if found is None:
            continue
        if not _close_and_settle(model, pdata, idx, mech, config):
            last_reason = "fingers did not close on the handle"
            continue
        data.qpos[:] = pdata.qpos
        data.qvel[:] = pdata.qvel
        data.act[:] = pdata.act
        data.ctrl[:] = pdata.ctrl
        data.time = 0.0
        mujoco.mj_forward(model, data)
        return Placement(np.array([base_xy[0], base_xy[1], base_yaw]), found, phi, attempt)
    raise PlacementError(f"no feasible placement in {rc.max_tries} tries (last: {last_reason})")


def _close_and_settle(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndices,
                      mech: MechanismDescription, config: EnvConfig) -> bool:
    """Close the fingers with the grasp force and let the contact settle (arm holds q)."""
    r = idx.robot
    grip = getattr(mech.params, "handle_radius", 0.0125)
    data.qpos[r.finger_qpos] = min(0.04, grip + 0.003)
    data.qvel[:] = 0.0
    data.act[:] = 0.0
    mujoco.mj_forward(model, data)
    act_ids = r.arm_p_act
    data.act[model.actuator_actadr[act_ids]] = data.qpos[r.arm_qpos]
    data.ctrl[:] = 0.0
    data.ctrl[r.finger_act] = -config.robot.grasp_force
    n = max(1, int(round(config.reset.settle_time / model.opt.timestep)))
    mujoco.mj_step(model, data, nstep=n)
    if not np.all(np.isfinite(data.qpos)):
        return False
    g = data.contact.geom[: data.ncon]
    pads = set()
    for a, b in g:
        if idx.geom_is_pad[a] and idx.geom_is_handle[b]:
            pads.add(int(a))
        elif idx.geom_is_pad[b] and idx.geom_is_handle[a]:
            pads.add(int(b))
    return len(pads) == 2
