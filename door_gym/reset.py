"""Reset placement: put the robot in front of the mechanism with the handle in its hand.

This stands in for the thesis's "navigate" and "grasp" skills (sec. 2.3): sample a base pose
(distance, lateral offset, yaw) and a grasp misalignment, solve the grasp IK (arm joints only),
check feasibility (joint limits with margin, no collision, manipulability floor, the base at least
``WallConfig.placement_margin`` from every wall), close the
fingers and let the contact settle. Infeasible samples are redrawn, at most
``ResetConfig.max_tries`` times.

The IK is a damped least-squares solver projected onto the joint limits (:func:`projected_ik`).
We first used dm_control's ``inverse_kinematics.qpos_from_site_pose``, but it ignores joint limits:
for a straight-on grasp (misalignment 0) every one of its answers left the Panda's limits (joint 6
above 3.75 rad), and each call costs ~5 ms plus ~5 ms to wrap the model in a dm_control
``Physics``, which alone would exceed the 20 ms reset budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from door_gym.config import EnvConfig
from door_gym.model.mechanisms import MechanismDescription
from door_gym.model.robot import PANDA_Q_MAX, PANDA_Q_MIN, PANDA_Q_START, PANDA_TCP_OFFSET
from door_gym.model.scene import CONTACT_ROLES, SceneIndices
from door_gym.model.fastpath import as_slice, cross3, det

# IK seeds [rad]: the two wrist-rolled postures most grasp solutions lie near (measured over all
# families), then the thesis's start pose; two random seeds per try follow.
_IK_SEEDS = (
    np.array([0.0, 0.2, 0.0, -2.3, -1.8, 1.9, -0.6]),
    np.array([0.0, -0.3, 0.0, -2.2, 1.4, 2.4, 0.1]),
    PANDA_Q_START,
)


class PlacementError(RuntimeError):
    """No feasible grasp placement was found within the allowed number of tries."""


@dataclass(frozen=True)
class Placement:
    base_pose: np.ndarray  # (3,) world x, y, yaw
    arm_q: np.ndarray  # (7,)
    misalignment: float  # [rad], signed by the mechanism's convention (:func:`misalignment_side`)
    misalignment_side: str  # "opening", "hinge" or "symmetric"
    tries: int
    distance: float = float("nan")  # [m] handle to base centre along the mechanism's normal (the draw)
    lateral: float = float("nan")  # [m] the base's lateral offset (the draw)
    yaw_offset: float = float("nan")  # [rad] the base's yaw from facing the handle (the draw)


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def grasp_reference(handle_rot: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Frame the hand grasps against (3x3, world): x = the horizontal direction the hand approaches
    against, y = the bar's axis, z = x cross y. For vertical faces this is the handle site frame; for a
    horizontal face (the sliding lid, site x up) the hand approaches horizontally from the robot's side
    (x = the mechanism's outward normal), fingers closing vertically, like on a drawer handle."""
    if abs(handle_rot[2, 0]) < 0.9:
        return handle_rot
    x = np.asarray(normal, dtype=float)
    y = handle_rot[:, 1] - (handle_rot[:, 1] @ x) * x
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, cross3(x, y)])


def misalignment_side(model: mujoco.MjModel, data: mujoco.MjData, mech: MechanismDescription,
                      r_ref: np.ndarray, p_handle: np.ndarray) -> tuple[np.ndarray, str]:
    """The world direction a positive misalignment turns the pull axis -z_EE toward, and its name.

    The misalignment turns the approach axis within the plane of the face normal (reference x) and
    the bar axis (reference y), so its side is a direction along the bar axis:

    * ``"opening"``: a slider whose slide axis lies along the bar (sliding door, sliding lid):
      the opening direction. phi > 0: -z_EE already has a component along the opening direction
      (the thesis's e0 = [0, 0, -1] then starts on the right side); phi < 0: toward the closed stop.
    * ``"hinge"``: a hinged panel whose bar is across the hinge axis (room door): toward the hinge.
      The handle's path turns that way as the door opens (its velocity rotates from the normal
      toward the hinge), so phi > 0 is the analogue of the slider's opening side.
    * ``"symmetric"``: the motion has no component along the bar (drawer, a bar parallel to the
      hinge axis: dishwasher, cabinet door); then the side is the reference y axis (the mechanism's
      bar axis as built, i.e. fixed in the mechanism's frame) and both signs are mirror images.
    """
    y_ref = r_ref[:, 1]
    jid = model.joint(mech.joint_name).id
    axis = np.asarray(data.xaxis[jid], dtype=float)
    if mech.joint_type == "slide":
        along = float(axis @ y_ref)
        if abs(along) > 0.5:
            return np.sign(along) * y_ref, "opening"
        return y_ref.copy(), "symmetric"
    to_hinge = np.asarray(data.xanchor[jid], dtype=float) - p_handle
    to_hinge -= (to_hinge @ axis) * axis
    along = float(to_hinge @ y_ref)
    if abs(along) > 0.5 * np.linalg.norm(to_hinge):
        return np.sign(along) * y_ref, "hinge"
    return y_ref.copy(), "symmetric"


def grasp_rotation(handle_rot: np.ndarray, misalignment: float, flip: bool,
                   side: np.ndarray | None = None) -> np.ndarray:
    """Target grasp-frame rotation (world) from a grasp reference frame (:func:`grasp_reference`):
    z = -reference x (approach), y = +-reference z (fingers close across the bar), then turned by
    ``misalignment`` about the fingers' closing axis: for a horizontal bar a turn in the horizontal
    plane, between the approach axis and the door normal (the thesis's definition).

    With ``side`` (a world direction, :func:`misalignment_side`) the sign is the world convention:
    a positive misalignment turns -z_EE toward ``side``, whichever way the fingers are flipped
    (the rotation about y_EE flips its sense with the fingers)."""
    x_h, z_h = handle_rot[:, 0], handle_rot[:, 2]
    z = -x_h
    y = -z_h if flip else z_h
    x = cross3(y, z)
    rot = np.column_stack([x, y, z]) @ _rot_y(misalignment)
    if side is not None and misalignment != 0.0 and (-rot[:, 2] @ side) * misalignment < 0.0:
        rot = np.column_stack([x, y, z]) @ _rot_y(-misalignment)
    return rot


def arm_manipulability(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndices,
                       jac: np.ndarray | None = None) -> float:
    """sqrt(det(J J^T)) of the arm's 6x7 grasp-frame Jacobian (eq. 7.3; the one implementation,
    used by the reset's feasibility check and ``DoorEnv.manipulability``). ``jac``: an optional
    preallocated (6, nv) buffer (needs kinematics and ``mj_comPos`` of ``data``)."""
    jac = np.zeros((6, model.nv)) if jac is None else jac
    mujoco.mj_jacSite(model, data, jac[:3], jac[3:], idx.robot.grasp_site)
    j = jac[:, idx.robot.arm_dof]
    return math.sqrt(max(det(j @ j.T), 0.0))


def projected_ik(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndices, target_pos: np.ndarray,
                 target_rot: np.ndarray, q_lo: np.ndarray, q_hi: np.ndarray, max_steps: int = 100,
                 damping: float = 1e-4, posture_gain: float = 0.1) -> bool:
    """Damped least-squares IK on the arm joints, projected onto [q_lo, q_hi] after every step.

    While the error is large a null-space term pulls toward the middle of the joint ranges. Gives
    up after 10 steps without progress (stuck against a limit). Returns True on convergence
    (1e-5 m, 1e-4 rad); the arm's qpos in ``data`` holds the result."""
    r = idx.robot
    jp = np.zeros((3, model.nv))
    jr = np.zeros((3, model.nv))
    err = np.zeros(6)
    quat_site, quat_target, quat_err = np.zeros(4), np.zeros(4), np.zeros(4)
    q_mid = 0.5 * (q_lo + q_hi)
    mujoco.mju_mat2Quat(quat_target, target_rot.flatten())
    best, stalled = np.inf, 0
    for _ in range(max_steps):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        err[:3] = target_pos - data.site_xpos[r.grasp_site]
        mujoco.mju_mat2Quat(quat_site, data.site_xmat[r.grasp_site])
        mujoco.mju_negQuat(quat_err, quat_site)
        mujoco.mju_mulQuat(quat_err, quat_target, quat_err)
        mujoco.mju_quat2Vel(err[3:], quat_err, 1.0)
        err_norm = float(np.linalg.norm(err))
        if np.linalg.norm(err[:3]) < 1e-5 and np.linalg.norm(err[3:]) < 1e-4:
            return True
        if err_norm < best - 1e-6:
            best, stalled = err_norm, 0
        else:
            stalled += 1
            if stalled >= 10:  # stuck against the limits: give up on this seed
                return False
        mujoco.mj_jacSite(model, data, jp, jr, r.grasp_site)
        j = np.vstack([jp[:, r.arm_dof], jr[:, r.arm_dof]])
        j_pinv = j.T @ np.linalg.inv(j @ j.T + damping * np.eye(6))
        q = data.qpos[r.arm_qpos]
        # Task step plus a null-space pull toward the middle of the range (keeps off the limits).
        dq = j_pinv @ err
        if err_norm > 1e-3:
            null = np.eye(7) - np.linalg.pinv(j) @ j  # exact null-space projector (no task leak)
            dq += null @ (posture_gain * (q_mid - q))
        norm = np.linalg.norm(dq)
        if norm > 0.5:
            dq *= 0.5 / norm
        data.qpos[r.arm_qpos] = np.clip(data.qpos[r.arm_qpos] + dq, q_lo, q_hi)
    return False


#: q7 values [rad] at which the analytic IK is solved (He & Liu 2021: q7 is the redundancy parameter);
#: 24 values over the joint's range less the placement margin, ordered from the middle out.
_Q7_GRID = np.linspace(PANDA_Q_MIN[6] + 0.1, PANDA_Q_MAX[6] - 0.1, 24)
_Q7_GRID = _Q7_GRID[np.argsort(np.abs(_Q7_GRID - 0.5 * (PANDA_Q_MIN[6] + PANDA_Q_MAX[6])), kind="stable")]


#: The grasp frame (TCP) in the flange frame: the Franka Hand turned -45 deg about z, the TCP
#: ``PANDA_TCP_OFFSET`` beyond the flange (as ``door_gym.model.robot`` builds the hand).
FLANGE_TO_TCP = np.array([[math.cos(-math.pi / 4), -math.sin(-math.pi / 4), 0.0, 0.0],
                          [math.sin(-math.pi / 4), math.cos(-math.pi / 4), 0.0, 0.0],
                          [0.0, 0.0, 1.0, PANDA_TCP_OFFSET], [0.0, 0.0, 0.0, 1.0]])
TCP_TO_FLANGE = np.linalg.inv(FLANGE_TO_TCP)

#: Candidates of the analytic IK kept per grasp orientation (the nearest to the preferred postures),
#: then tried most manipulable first.
_MAX_CANDIDATES = 8


def analytic_ik_candidates(target_link0: np.ndarray, q_lo: np.ndarray, q_hi: np.ndarray,
                           preferred: tuple[np.ndarray, ...] = _IK_SEEDS) -> np.ndarray:
    """Every analytic IK solution (``frankik``, He & Liu 2021) of the grasp-frame pose
    ``target_link0`` (4x4, in the Panda's ``link0`` frame) over the q7 grid that lies within
    [q_lo, q_hi], sorted by distance to the nearest ``preferred`` posture (the postures the
    damped-least-squares search of v1 converged to). (k, 7), possibly empty.

    Frames (checked in tests/door_gym/test_reset.py): ``frankik.fk(q)`` is our grasp site's pose in
    link0 (flange 0.107 m along link7's z, then the hand's -45 deg about z and the TCP 0.1034 m
    beyond), but ``frankik.ik_full`` takes the *flange* pose, so the target is brought back by the
    hand's offset first (:data:`FLANGE_TO_TCP`)."""
    import frankik

    flange = target_link0 @ TCP_TO_FLANGE
    sols = [frankik.ik_full(flange, _IK_SEEDS[0], float(q7)) for q7 in _Q7_GRID]
    q = np.concatenate(sols, axis=0)
    q = q[((q >= q_lo) & (q <= q_hi)).all(axis=1)]  # NaN (no solution) fails the comparisons too
    if not len(q):
        return q
    dist = np.sum((q - preferred[0]) ** 2, axis=1)
    for p in preferred[1:]:
        dist = np.minimum(dist, np.sum((q - p) ** 2, axis=1))
    return q[np.argsort(dist, kind="stable")]


def _by_manipulability(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndices, candidates: np.ndarray,
                       base_pose) -> list[np.ndarray]:
    """The candidates, most manipulable first (sqrt(det(J J^T)) from kinematics only: what v1's
    search, pulled toward the middle of the joint ranges, tended to; collisions are checked later)."""
    r = idx.robot
    scored = []
    jac = np.zeros((6, model.nv))  # one buffer for every candidate's Jacobian
    arm_qpos = as_slice(r.arm_qpos)
    data.qpos[:] = model.qpos0
    data.qpos[r.base_qpos] = base_pose
    for q in candidates:
        data.qpos[arm_qpos] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        scored.append((-arm_manipulability(model, data, idx, jac), len(scored), q))
    return [q for _, _, q in sorted(scored, key=lambda t: (t[0], t[1]))]


def _link0_target(base_pose, mount: np.ndarray, p_world: np.ndarray, r_world: np.ndarray) -> np.ndarray:
    """The world grasp pose (p, R) in the link0 frame of a base at ``base_pose`` (x, y, yaw)."""
    c, s = math.cos(base_pose[2]), math.sin(base_pose[2])
    rz_t = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    t = np.eye(4)
    t[:3, :3] = rz_t @ r_world
    t[:3, 3] = rz_t @ (p_world - np.array([base_pose[0], base_pose[1], 0.0])) - mount
    return t


def _position_and_contacts(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """What the feasibility checks read of ``mj_forward``: kinematics, the com-based quantities of
    ``mj_jacSite`` and the contacts (the same numbers, ~3x cheaper than the whole forward pass)."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_collision(model, data)


def _robot_env_contact(data: mujoco.MjData, idx: SceneIndices) -> bool:
    """Whether a contact between a robot geom and a non-robot geom penetrates (distance < 0)."""
    if data.ncon == 0:
        return False
    roles, robot = idx.geom_contact_roles, CONTACT_ROLES["robot"]
    for (g1, g2), dist in zip(data.contact.geom.tolist(), data.contact.dist.tolist()):
        if (roles[g1] ^ roles[g2]) & robot and dist < 0.0:
            return True
    return False


def _base_near_wall(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndices, base_pose, margin: float) -> bool:
    """Whether any base geom at world ``base_pose`` (x, y, yaw) lies closer than ``margin`` [m] to a wall."""
    data.qpos[idx.robot.base_qpos] = base_pose
    mujoco.mj_kinematics(model, data)
    limit = margin + 0.01
    return any(mujoco.mj_geomDistance(model, data, int(g), int(w), limit, None) < margin
               for g in idx.robot.base_geoms for w in idx.wall_geoms)


def place_robot(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndices, mech: MechanismDescription,
                config: EnvConfig, rng: np.random.Generator, misalignment: float | None = None) -> Placement:
    """Sample placements until one is feasible; leaves ``data`` settled with the handle grasped."""
    rc = config.reset
    r = idx.robot
    mujoco.mj_kinematics(model, data)
    p_h = data.site_xpos[idx.handle_site].copy()
    r_h = data.site_xmat[idx.handle_site].reshape(3, 3).copy()
    # The mechanism root's x axis points out of its face toward the robot (horizontal).
    root_rot = data.xmat[model.body(mech.root_body_name).id].reshape(3, 3)
    normal = np.array([root_rot[0, 0], root_rot[1, 0], 0.0])
    if np.linalg.norm(normal) < 1e-6:
        raise PlacementError("mechanism has no horizontal outward normal")
    normal /= np.linalg.norm(normal)
    side = np.array([-normal[1], normal[0], 0.0])  # z x normal
    r_ref = grasp_reference(r_h, normal)
    side_dir, side_name = misalignment_side(model, data, mech, r_ref, p_h)
    margin = rc.joint_margin
    lo, hi = PANDA_Q_MIN + margin, PANDA_Q_MAX - margin
    mount = np.asarray(config.robot.arm_mount, dtype=float)
    last_reason = "no try"
    for attempt in range(1, rc.max_tries + 1):
        phi = rc.draw_misalignment(rng) if misalignment is None else float(misalignment)
        dist = rng.uniform(*rc.distance)
        lateral = rng.uniform(*rc.lateral)
        yaw_off = rng.uniform(*rc.yaw)
        flip_first = bool(rng.integers(2))
        # The base faces the mechanism (thesis: "base placed facing the mechanism"), yawed by
        # yaw_off, with the handle at (dist, lateral) ahead of it; the hand approaches the handle
        # turned by the misalignment phi from the door normal.
        base_xy = p_h[:2] + dist * normal[:2] + lateral * side[:2]
        base_yaw = float(np.arctan2(-normal[1], -normal[0]) + yaw_off)
        analytic = rc.placement == "analytic"
        seeds = () if analytic else _IK_SEEDS + tuple(rng.uniform(lo, hi) for _ in range(2))
        if idx.wall_geoms.size and _base_near_wall(model, data, idx, (base_xy[0], base_xy[1], base_yaw),
                                                   config.walls.placement_margin):
            last_reason = f"base within {config.walls.placement_margin} m of a wall"
            continue
        found = None
        for flip in (flip_first, not flip_first):
            target_rot = grasp_rotation(r_ref, phi, flip, side_dir)
            if analytic:
                seeds = analytic_ik_candidates(_link0_target((base_xy[0], base_xy[1], base_yaw), mount, p_h, target_rot),
                                               lo, hi)[:_MAX_CANDIDATES]
                if not len(seeds):
                    last_reason = "IK found no solution within the joint limits"
                seeds = _by_manipulability(model, data, idx, seeds, (base_xy[0], base_xy[1], base_yaw))
            for seed in seeds:
                data.qpos[:] = model.qpos0
                data.qpos[r.base_qpos] = [base_xy[0], base_xy[1], base_yaw]
                data.qpos[r.arm_qpos] = seed
                data.qpos[r.finger_qpos] = 0.04
                if not analytic and not projected_ik(model, data, idx, p_h, target_rot, lo, hi):
                    last_reason = "IK found no solution within the joint limits"
                    continue
                _position_and_contacts(model, data)
                # both checks must pass; the collision first, as it rejects most candidates at large misalignments
                if _robot_env_contact(data, idx):
                    last_reason = "robot in collision"
                    continue
                if arm_manipulability(model, data, idx) < rc.min_manipulability:
                    last_reason = "manipulability below the floor"
                    continue
                found = data.qpos[r.arm_qpos].copy()
                break
            if found is not None:
                break
        if found is None:
            continue
        if not _close_and_settle(model, data, idx, mech, config):
            last_reason = "fingers did not close on the handle"
            continue
        data.time = 0.0
        mujoco.mj_forward(model, data)
        return Placement(np.array([base_xy[0], base_xy[1], base_yaw]), found, phi, side_name, attempt,
                         float(dist), float(lateral), float(yaw_off))
    raise PlacementError(f"no feasible placement in {rc.max_tries} tries (last: {last_reason})")


def _close_and_settle(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndices,
                      mech: MechanismDescription, config: EnvConfig) -> bool:
    """Close the fingers with the grasp force and let the contact settle (arm holds q)."""
    r = idx.robot
    grip = getattr(mech.params, "handle_radius", 0.0125)
    # v1 opened the fingers 3 mm wider than the handle and let them close over 0.3 s; since v2 the
    # pads start 0.2 mm from the handle's faces and the grip settles in a few physics steps.
    data.qpos[r.finger_qpos] = min(0.04, grip + config.reset.finger_gap)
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
