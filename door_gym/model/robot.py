"""The mobile Panda, built in code with ``mujoco.MjSpec``.

Kinematics follow Franka's published modified (Craig) DH table; joint limits are Franka's datasheet
values; link inertial parameters are the franka_ros ``franka_description`` values as republished in
MuJoCo Menagerie's ``franka_emika_panda/panda.xml`` (Apache-2.0; masses 4.970684 ... 0.735522 kg,
centres of mass and full inertia tensors in the DH link frames). Collision geometry is capsules and
boxes; the base is a Ridgeback-sized box (0.96 x 0.79 x 0.30 m, 135 kg).

Everything here is robot-only: :func:`add_robot` adds the robot to any spec (the env adds the
mechanism beside it) and :func:`build_robot_model` builds a robot-only model, which is also what the
classical policy uses as its own kinematic model (like libfranka's model library).

Frames and names (looked up by name elsewhere):

* ``base`` body: the mobile base, joints ``base_x``, ``base_y`` (world slides) and ``base_yaw``.
  Its frame has z up, x forward; the Panda ``link0`` sits at :attr:`RobotConfig.arm_mount`.
* ``link1`` ... ``link7`` with hinge joints ``joint1`` ... ``joint7`` (DH frames).
* ``hand`` body behind the wrist force/torque site ``ft_site`` (on the flange, hand side).
* ``grasp_site``: the TCP between the fingertips, 0.1034 m beyond the flange. Its z axis is the
  approach axis (out of the hand, into the handle), its y axis the fingers' closing axis.
* ``finger_left`` / ``finger_right`` with slide joints ``finger_joint1`` / ``finger_joint2``
  (0 to 0.04 m each, measured from the centre line), pads ``pad_left`` / ``pad_right``.

Collision bits (contype/conaffinity): environment 1, arm 2, base 4. The arm does not collide with
itself (the real Panda guards self-collision in software); arm and base collide with the world and
each other, except the links adjacent to the mount.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from door_gym.model.end_stops import END_STOP_SOLIMP, END_STOP_SOLREF
from door_gym.validation import check_reals

ARM_JOINTS: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, 8))
BASE_JOINTS: tuple[str, ...] = ("base_x", "base_y", "base_yaw")
FINGER_JOINTS: tuple[str, ...] = ("finger_joint1", "finger_joint2")
ARM_BODIES: tuple[str, ...] = tuple(f"link{i}" for i in range(1, 8))

# Craig DH: (a_{i-1} [m], d_i [m], alpha_{i-1} [rad]) for joints 1..7 and the flange (facts.md).
from door_gym.model.panda import (  # noqa: E402  (the manufacturer's constants live in one place)
    PANDA_DH, PANDA_FLANGE_D, PANDA_KD, PANDA_KP, PANDA_Q_MAX, PANDA_Q_MIN, PANDA_Q_START, PANDA_QDDOT_MAX,
    PANDA_QDOT_MAX, PANDA_TAU_MAX, PANDA_TCP_OFFSET,
)

# franka_description inertials (via MuJoCo Menagerie panda.xml): mass [kg], CoM [m] in the DH link
# frame, full inertia (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2] about the CoM.
PANDA_LINK_INERTIALS: tuple[tuple[float, tuple[float, float, float], tuple[float, ...]], ...] = (
    (4.970684, (3.875e-03, 2.081e-03, -0.1750),
     (7.03370e-01, 7.06610e-01, 9.11700e-03, -1.39000e-04, 6.77200e-03, 1.91690e-02)),
    (0.646926, (-3.141e-03, -2.872e-02, 3.495e-03),
     (7.96200e-03, 2.81100e-02, 2.59950e-02, -3.92500e-03, 1.02540e-02, 7.04000e-04)),
    (3.228604, (2.7518e-02, 3.9252e-02, -6.6502e-02),
     (3.72420e-02, 3.61550e-02, 1.08300e-02, -4.76100e-03, -1.13960e-02, -1.28050e-02)),
    (3.587895, (-5.317e-02, 1.04419e-01, 2.7454e-02),
     (2.58530e-02, 1.95520e-02, 2.83230e-02, 7.79600e-03, -1.33200e-03, 8.64100e-03)),
    (1.225946, (-1.1953e-02, 4.1065e-02, -3.8437e-02),
     (3.55490e-02, 2.94740e-02, 8.62700e-03, -2.11700e-03, -4.03700e-03, 2.29000e-04)),
    (1.666555, (6.0149e-02, -1.4117e-02, -1.0517e-02),
     (1.96400e-03, 4.35400e-03, 5.43300e-03, 1.09000e-04, -1.15800e-03, 3.41000e-04)),
    (7.35522e-01, (1.0517e-02, -4.252e-03, 6.1597e-02),
     (1.25160e-02, 1.00270e-02, 4.81500e-03, -4.28000e-04, -1.19600e-03, -7.41000e-04)),
)

# Collision capsules per link, (fromto in the link frame [m], radius [m]); shaped after the Panda's
# outer shell, slightly slimmer so that neighbouring links never touch in normal poses.
_LINK_CAPSULES: tuple[tuple[tuple[float, ...], float], ...] = (
    ((0, 0, -0.19, 0, 0, -0.05), 0.06),
    ((0, 0, -0.06, 0, -0.12, 0.0), 0.06),
    ((0, 0, -0.15, 0, 0, -0.03), 0.055),
    ((0, 0, -0.02, -0.08, 0.1, 0), 0.055),
    ((0, 0, -0.24, 0, 0.05, -0.08), 0.05),
    ((0, 0, -0.01, 0.08, 0, -0.01), 0.045),
    ((0, 0, -0.02, 0, 0, 0.07), 0.04),
)

COLLIDE_ENV = 1
COLLIDE_ARM = 2
COLLIDE_BASE = 4
#: Geom group of every robot geom (drawn by default, like group 0): the ray-cast sensors
#: (``door_gym.perception``) cast with it off, so the robot never sees itself.
ROBOT_GEOM_GROUP = 2
#: Mast camera (``head_camera``) on the base: position in the base frame [m] and downward pitch [rad].
HEAD_CAMERA_POS = (-0.30, 0.0, 1.40)
HEAD_CAMERA_PITCH = float(np.deg2rad(25.0))
#: Wrist camera (``wrist_camera``) on the hand: position in the hand frame [m], looking along the approach axis.
WRIST_CAMERA_POS = (0.05, 0.0, 0.04)


@dataclass(frozen=True)
class RobotConfig:
    """Robot parameters (SI units). Defaults: Franka Panda + Franka Hand on a Clearpath Ridgeback."""

    grasp_force: float = 70.0
    """Force each finger presses with [N] (Franka Hand: 70 N continuous, 140 N maximum)."""
    finger_friction: tuple[float, float, float] = (1.0, 0.01, 0.0002)
    """Pad friction (sliding, torsional [m], rolling [m]); pads use condim 4."""
    pad_solref: tuple[float, float] = (0.004, 3.0)
    """MuJoCo solref (time constant [s], damping ratio [-]) of the pad contacts. MuJoCo's contact
    damping is b = 2 / (d_max tc) and its stiffness k = d / (d_max tc dampratio)^2: the damping
    ratio 3 gives the pads 1/9 of the stiffness of (0.004, 1) (0.1 mm penetration under the 70 N
    grip, like a rubber pad) with the same damping, which is what the friction directions use, so
    the grip holds as before. v1.1: with (0.004, 1) the box pads on a square bar chattered (one pad
    lost contact for 2-3 substeps, the other finger's 70 N unbalanced, a 100-110 N spike at the
    wrist: 5 of 40 room-door failures on tuning seeds); a softer time constant (0.012, 1) removed
    the chatter but let the bar creep in the grip (the damping is also the friction's). The v3 ids
    (5 ms timestep) set (0.010, 1.2), the same stiffness (``door_gym.model.timestep_scaling``)."""
    base_max_speed: float = 1.1
    """Ridgeback linear speed limit [m/s] for each of vx, vy (action +-1 maps to it)."""
    base_max_yaw_rate: float = 1.0
    """Base yaw rate limit [rad/s]."""
    base_mass: float = 135.0
    """[kg] (Ridgeback)."""
    base_size: tuple[float, float, float] = (0.96, 0.79, 0.30)
    """Footprint length x width x height to the top plate [m]."""
    base_velocity_gain: float = 4000.0
    """Gain of the base's velocity servo [N s/m] (and N m s/rad for yaw); time constant m/kv."""
    base_max_force: float = 1500.0
    """Force limit of the base's drive [N] (and N m for yaw)."""
    arm_mount: tuple[float, float, float] = (0.2, 0.0, 0.45)
    """Panda link0 position in the base frame [m] (the thesis's model; base top 0.30 + riser)."""
    kp: tuple[float, ...] = tuple(PANDA_KP)
    """Joint impedance stiffness [N m/rad], eq. 5.52."""
    kd: tuple[float, ...] = tuple(PANDA_KD)
    """Joint impedance damping [N m s/rad], eq. 5.52."""
    tau_max: tuple[float, ...] = tuple(PANDA_TAU_MAX)
    """Torque limit [N m] applied to the impedance torque (gravity compensation is separate)."""
    armature: float = 0.1
    """Reflected rotor inertia per arm joint [kg m^2]."""

    def __post_init__(self) -> None:
        check_reals(self)
        if not self.grasp_force > 0:
            raise ValueError(f"grasp_force must be > 0 N, got {self.grasp_force}")
        if self.grasp_force > 140.0:
            raise ValueError(f"grasp_force must be <= 140 N (Franka Hand maximum), got {self.grasp_force}")
        for name in ("base_max_speed", "base_max_yaw_rate", "base_mass", "base_velocity_gain", "base_max_force", "armature"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("kp", "kd", "tau_max"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (7,) or np.any(v <= 0):
                raise ValueError(f"{name} must be 7 positive values, got {getattr(self, name)}")
        if len(self.arm_mount) != 3 or len(self.base_size) != 3 or len(self.finger_friction) != 3:
            raise ValueError("arm_mount, base_size and finger_friction must have 3 values each")
        if len(self.pad_solref) != 2 or not all(float(v) > 0 for v in self.pad_solref):
            raise ValueError(f"pad_solref must be 2 values > 0 (time constant [s], damping ratio), got {self.pad_solref!r}")


def _quat_rotx(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0])


def _quat_rotz(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def dh_forward_kinematics(q: np.ndarray) -> np.ndarray:
    """Flange pose (4x4) in the link0 frame from the modified DH table, for tests and checks."""
    t = np.eye(4)
    for (a, d, alpha), qi in zip(PANDA_DH + ((0.0, PANDA_FLANGE_D, 0.0),), list(q) + [0.0]):
        ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(qi), np.sin(qi)
        t = t @ np.array([
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0, 0, 0, 1],
        ])
    return t


def add_robot(spec: mujoco.MjSpec, config: RobotConfig = RobotConfig()) -> None:
    """Add the mobile Panda (bodies, joints, actuators, sensors) to ``spec``.

    Actuators (in this order, names in brackets):

    * base velocity servos [``base_vx``, ``base_vy``, ``base_wz``] on the world-aligned base joints;
      the env rotates the base-frame command into the world once per control step;
    * arm joint impedance, two actuators per joint: ``act_p{i}`` an ``intvelocity`` actuator whose
      activation integrates the commanded joint velocity into ``q_des`` and applies
      ``Kp (q_des - q)``, and ``act_d{i}`` a ``velocity`` actuator applying ``Kd (qdot_cmd - qdot)``;
      their sum is clipped to ``tau_max`` by the joint's ``actfrcrange``; gravity is compensated by
      body ``gravcomp`` (Coriolis by the env, once per control step);
    * fingers [``finger_act1``, ``finger_act2``]: force actuators, ctrl in [-grasp_force, grasp_force]
      (negative closes).
    """
    base = _add_base(spec, config)
    last_link = _add_arm(base, config)
    hand = _add_hand(last_link)
    _add_fingers(hand, config)
    _add_cameras(base, hand)
    for body in [base] + _subtree_bodies(base):
        for geom in body.geoms:
            geom.group = ROBOT_GEOM_GROUP
    # the links next to the mount may touch the base (the mount's own geometry)
    spec.add_exclude(bodyname1="base", bodyname2="link1")
    spec.add_exclude(bodyname1="base", bodyname2="link2")
    spec.add_exclude(bodyname1="link0", bodyname2="link2")

    _add_actuators(spec, config)
    _add_sensors(spec)


def _add_base(spec: mujoco.MjSpec, config: RobotConfig):
    """The base body on its world-aligned joints ``base_x``, ``base_y``, ``base_yaw``: the chassis box
    and, where the arm mount is above it, a riser. Returns the base body."""
    bx, by, bz = config.base_size
    base = spec.worldbody.add_body(name="base", pos=[0, 0, 0])
    base.add_joint(name="base_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], damping=0.0)
    base.add_joint(name="base_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0], damping=0.0)
    base.add_joint(name="base_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], damping=0.0)
    # Box chassis, 2 cm of ground clearance so that it never rubs on the floor (the slides carry it).
    base.add_geom(
        name="base_chassis", type=mujoco.mjtGeom.mjGEOM_BOX, size=[bx / 2, by / 2, (bz - 0.02) / 2],
        pos=[0, 0, 0.02 + (bz - 0.02) / 2], mass=config.base_mass, rgba=[0.85, 0.75, 0.1, 1],
        contype=COLLIDE_BASE, conaffinity=COLLIDE_ENV | COLLIDE_ARM,
    )
    mount = np.asarray(config.arm_mount, dtype=float)
    riser_h = mount[2] - bz
    if riser_h > 1e-3:
        base.add_geom(
            name="base_riser", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, riser_h / 2],
            pos=[mount[0], mount[1], bz + riser_h / 2], mass=5.0, rgba=[0.3, 0.3, 0.3, 1],
            contype=COLLIDE_BASE, conaffinity=COLLIDE_ENV | COLLIDE_ARM,
        )
    return base


def _add_arm(base, config: RobotConfig):
    """``link0`` at the arm mount and ``link1`` ... ``link7`` on their DH frames, with the joints
    (limits, armature, torque limits) and the capsule collision geoms. Returns ``link7``."""
    mount = np.asarray(config.arm_mount, dtype=float)
    link0 = base.add_body(name="link0", pos=mount.tolist())
    link0.add_geom(
        name="link0_col", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.07, 0.07], pos=[-0.04, 0, 0.07],
        mass=2.92, rgba=[0.95, 0.95, 0.95, 1], contype=COLLIDE_BASE, conaffinity=COLLIDE_ENV | COLLIDE_ARM,
    )
    parent = link0
    tau_max = np.asarray(config.tau_max)
    for i, ((a, d, alpha), (mass, com, inertia), (fromto, radius)) in enumerate(
        zip(PANDA_DH, PANDA_LINK_INERTIALS, _LINK_CAPSULES), start=1
    ):
        pos = [a, -np.sin(alpha) * d, np.cos(alpha) * d]
        body = parent.add_body(name=f"link{i}", pos=pos, quat=_quat_rotx(alpha).tolist())
        body.explicitinertial = True
        body.mass = mass
        body.ipos = list(com)
        body.fullinertia = list(inertia)
        body.gravcomp = 1.0
        body.add_joint(
            name=f"joint{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
            range=[PANDA_Q_MIN[i - 1], PANDA_Q_MAX[i - 1]], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            armature=config.armature, damping=0.0,
            solref_limit=list(END_STOP_SOLREF), solimp_limit=list(END_STOP_SOLIMP),
            actfrclimited=mujoco.mjtLimited.mjLIMITED_TRUE, actfrcrange=[-tau_max[i - 1], tau_max[i - 1]],
        )
        body.add_geom(
            name=f"link{i}_col", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=list(fromto), size=[radius, 0, 0],
            mass=0.0, rgba=[0.95, 0.95, 0.95, 1], contype=COLLIDE_ARM, conaffinity=COLLIDE_ENV | COLLIDE_BASE,
        )
        parent = body
    return parent


def _add_hand(flange_link):
    """The ``hand`` body on the flange with the F/T site ``ft_site``, its collision geoms and the TCP
    ``grasp_site``. Returns the hand body."""
    # Flange, wrist F/T sensor frame, hand rotated -pi/4 about z (facts.md).
    hand = flange_link.add_body(name="hand", pos=[0, 0, PANDA_FLANGE_D], quat=_quat_rotz(-np.pi / 4).tolist())
    hand.gravcomp = 1.0
    hand.add_site(name="ft_site", pos=[0, 0, 0], size=[0.01, 0, 0])
    hand.add_geom(
        name="hand_col", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.025, 0.1, 0.025], pos=[0, 0, 0.033],
        mass=0.6, rgba=[0.95, 0.95, 0.95, 1], contype=COLLIDE_ARM, conaffinity=COLLIDE_ENV | COLLIDE_BASE,
    )
    hand.add_geom(
        name="flange_col", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.04, 0.008], pos=[0, 0, 0.008],
        mass=0.05, rgba=[0.3, 0.3, 0.3, 1], contype=COLLIDE_ARM, conaffinity=COLLIDE_ENV | COLLIDE_BASE,
    )
    hand.add_site(name="grasp_site", pos=[0, 0, PANDA_TCP_OFFSET], size=[0.005, 0, 0], rgba=[1, 0, 0, 1])
    return hand


def _add_fingers(hand, config: RobotConfig) -> None:
    """The two fingers on their slide joints, each with a shell and the friction pad that grips."""
    finger_base_z = 0.0584  # [m] finger slide origin above the flange (Franka Hand)
    pad_half = (0.009, 0.004, 0.011)  # pad half sizes: along hand x, thickness along y, along z
    tip_z = PANDA_TCP_OFFSET - finger_base_z
    for side, sign, jname in (("left", 1.0, "finger_joint1"), ("right", -1.0, "finger_joint2")):
        finger = hand.add_body(name=f"finger_{side}", pos=[0, 0, finger_base_z])
        finger.gravcomp = 1.0
        finger.add_joint(
            name=jname, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, sign, 0], range=[0.0, 0.04],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE, damping=100.0,
            # Reflected inertia of the hand's geared drive: large enough that MuJoCo's mass-scaled soft
            # contacts hold the 70 N grip with ~1 mm of penetration.
            armature=1.0, solref_limit=list(END_STOP_SOLREF), solimp_limit=list(END_STOP_SOLIMP),
        )
        # Finger shell (no collision with the handle: only the pads grip).
        finger.add_geom(
            name=f"finger_{side}_col", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.006, 0.02],
            pos=[0, sign * 0.012, 0.022], mass=0.015, rgba=[0.2, 0.2, 0.2, 1],
            contype=COLLIDE_ARM, conaffinity=COLLIDE_BASE,
        )
        finger.add_geom(
            name=f"pad_{side}", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(pad_half),
            pos=[0, sign * pad_half[1], tip_z], mass=0.005, rgba=[0.1, 0.1, 0.1, 1],
            condim=4, friction=list(config.finger_friction), priority=1, solref=list(config.pad_solref),
            contype=COLLIDE_ARM, conaffinity=COLLIDE_ENV | COLLIDE_BASE,
        )


def _add_actuators(spec: mujoco.MjSpec, config: RobotConfig) -> None:
    """The actuators in :func:`add_robot`'s order: base velocity servos, the arm's ``act_p``/``act_d``
    pairs, the finger motors."""
    kp, kd = np.asarray(config.kp), np.asarray(config.kd)
    for jname, aname in zip(BASE_JOINTS, ("base_vx", "base_vy", "base_wz")):
        act = spec.add_actuator(name=aname, target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_velocity(kv=config.base_velocity_gain)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-config.base_max_force, config.base_max_force]
    for i in range(7):
        act = spec.add_actuator(name=f"act_p{i + 1}", target=ARM_JOINTS[i], trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_intvelocity(kp=float(kp[i]))
        act.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.actrange = [PANDA_Q_MIN[i], PANDA_Q_MAX[i]]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-PANDA_QDOT_MAX[i], PANDA_QDOT_MAX[i]]
    for i in range(7):
        act = spec.add_actuator(name=f"act_d{i + 1}", target=ARM_JOINTS[i], trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_velocity(kv=float(kd[i]))
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-PANDA_QDOT_MAX[i], PANDA_QDOT_MAX[i]]
    for j, jname in enumerate(FINGER_JOINTS, start=1):
        act = spec.add_actuator(name=f"finger_act{j}", target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-140.0, 140.0]


def _add_sensors(spec: mujoco.MjSpec) -> None:
    """The wrist force/torque sensors ``ft_force``, ``ft_torque`` at ``ft_site``."""
    spec.add_sensor(name="ft_force", type=mujoco.mjtSensor.mjSENS_FORCE, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="ft_site")
    spec.add_sensor(name="ft_torque", type=mujoco.mjtSensor.mjSENS_TORQUE, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="ft_site")


def _subtree_bodies(body) -> list:
    out = []
    for child in body.bodies:
        out.append(child)
        out.extend(_subtree_bodies(child))
    return out


def _add_cameras(base, hand) -> None:
    """The mast camera ``head_camera`` (base frame, pitched ``HEAD_CAMERA_PITCH`` down) and the hand
    camera ``wrist_camera`` (looking along the approach axis +z_hand, image up = +x_hand). A MuJoCo
    camera looks along its -z with y up; no camera changes the dynamics."""
    cp, sp = math.cos(HEAD_CAMERA_PITCH), math.sin(HEAD_CAMERA_PITCH)
    head = np.array([[0.0, sp, -cp], [-1.0, 0.0, 0.0], [0.0, cp, sp]])  # columns: x_cam, y_cam, z_cam
    wrist = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    for body, name, pos, rot in ((base, "head_camera", HEAD_CAMERA_POS, head), (hand, "wrist_camera", WRIST_CAMERA_POS, wrist)):
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, rot.ravel())
        body.add_camera(name=name, pos=list(pos), quat=quat.tolist(), fovy=58.0)


def configure_options(spec: mujoco.MjSpec, timestep: float = 0.002, impratio: float = 10.0) -> None:
    """Physics options shared by every door_gym model (implicitfast, elliptic cones)."""
    spec.compiler.degree = False  # all angles in radians
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = impratio
    spec.option.gravity = [0, 0, -9.81]


def build_robot_model(config: RobotConfig = RobotConfig(), timestep: float = 0.002) -> mujoco.MjModel:
    """A robot-only model (no floor, no mechanism): the controller's own kinematic/dynamic model."""
    spec = mujoco.MjSpec()
    spec.modelname = "door_gym_robot"
    configure_options(spec, timestep)
    add_robot(spec, config)
    return spec.compile()


@dataclass(frozen=True)
class RobotIndices:
    """Ids and address arrays of the robot in a compiled model, looked up once by name."""

    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    base_qpos: np.ndarray
    base_dof: np.ndarray
    finger_qpos: np.ndarray
    finger_dof: np.ndarray
    base_act: np.ndarray
    arm_p_act: np.ndarray
    arm_d_act: np.ndarray
    finger_act: np.ndarray
    grasp_site: int
    ft_site: int
    hand_body: int
    base_body: int
    link0_body: int
    ft_force_adr: int
    ft_torque_adr: int
    pad_geoms: np.ndarray
    base_geoms: np.ndarray
    hand_subtree_mass: float = field(default=0.0)
    head_camera: int = -1
    wrist_camera: int = -1

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "RobotIndices":
        def jq(names):
            return np.array([model.jnt_qposadr[model.joint(n).id] for n in names])

        def jd(names):
            return np.array([model.jnt_dofadr[model.joint(n).id] for n in names])

        def act(names):
            return np.array([model.actuator(n).id for n in names])

        hand = model.body("hand").id
        return cls(
            arm_qpos=jq(ARM_JOINTS), arm_dof=jd(ARM_JOINTS),
            base_qpos=jq(BASE_JOINTS), base_dof=jd(BASE_JOINTS),
            finger_qpos=jq(FINGER_JOINTS), finger_dof=jd(FINGER_JOINTS),
            base_act=act(("base_vx", "base_vy", "base_wz")),
            arm_p_act=act([f"act_p{i}" for i in range(1, 8)]),
            arm_d_act=act([f"act_d{i}" for i in range(1, 8)]),
            finger_act=act(("finger_act1", "finger_act2")),
            grasp_site=model.site("grasp_site").id, ft_site=model.site("ft_site").id,
            hand_body=hand, base_body=model.body("base").id, link0_body=model.body("link0").id,
            ft_force_adr=int(model.sensor_adr[model.sensor("ft_force").id]),
            ft_torque_adr=int(model.sensor_adr[model.sensor("ft_torque").id]),
            pad_geoms=np.array([model.geom("pad_left").id, model.geom("pad_right").id]),
            base_geoms=np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in
                                 (model.body("base").id, model.body("link0").id)]),
            hand_subtree_mass=float(model.body_subtreemass[hand]),
            head_camera=model.camera("head_camera").id, wrist_camera=model.camera("wrist_camera").id,
        )
