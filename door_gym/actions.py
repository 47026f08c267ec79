"""Action modes of the env (``EnvConfig.action_mode``): each a documented config class with
``build(env)`` returning the term that turns a normalized action into actuator commands.

| mode | size | components (each +-1 scaled to) | for |
|---|---|---|---|
| ``"joint_velocity"`` | 10 | 7 arm joint velocities (``action_scale`` x qdot_max), base vx, vy, wz (``action_scale`` x ``RobotConfig`` base limits) | the classical policy, residual RL (v1's action) |
| ``"ee_velocity"`` | 9 | the hand's twist (vx, vy, vz, wx, wy, wz at the TCP, base axes; ``EEVelocityConfig`` limits), then base vx, vy, wz | learning agents: a uniform random action keeps the handle in the hand |

Both modes end in the same actuators: the arm's joint impedance (``intvelocity`` + ``velocity``
actuators, eq. 5.51-5.52) and the base's velocity servo. The ee mode is a differential-IK
controller like robosuite's OSC position/orientation deltas and ManiSkill's ``pd_ee_delta_pose``
(targets relative to the *measured* state, their ``use_target=False``), at the control rate:

1. the twist command, in the base's axes, is rotated into the world;
2. with ``twist_frame="odometry"`` (default) it is the hand's velocity relative to the floor: the
   arm subtracts what the commanded base motion does to the hand (J_base v_base, from MuJoCo's
   Jacobian of the grasp site), i.e. the arm compensates the base, and a base command alone leaves
   the hand (and the handle) where it is; with ``"base"`` the twist is relative to the moving base
   (a fixed-base arm controller carried by the base);
3. damped least squares on the 6x7 arm Jacobian of the grasp site, qdot = J^T (J J^T + lambda^2 I)^-1 v;
4. joint limits: each qdot_i is kept in [-qdot_max_i, qdot_max_i] and such that the joint stays
   ``joint_limit_margin`` inside its range over ``limit_horizon`` seconds; saturated joints are fixed
   at their bound and the rest re-solve the remaining twist (the saturation loop of SNS controllers);
5. the impedance setpoint is re-anchored on the measured joints: q_des may lead q by at most
   ``setpoint_lead`` times the joint's torque limit over its stiffness. A blocked direction (the
   handle's constraint) therefore builds up a bounded spring force instead of a random walk of
   q_des (what ends uniform random joint commands within 2 steps in the joint mode).

Why these limits: the default hand speed (0.15 m/s per axis) is 1.5x the thesis's regular pull
speed (sec. 7.1: 0.1 m/s) and 0.26 m/s on a diagonal, below the handle's 0.5 m/s safety limit; the
angular limit (0.5 rad/s) turns the hand by 0.025 rad a control step; the base's (0.15 m/s, 0.3
rad/s) keep the base within what the arm can compensate for a few seconds of a random walk, yet
twice the speed the classical policy uses to follow a door. ``setpoint_lead`` 0.25 bounds the
spring torque of the integrated setpoint at a quarter of each joint's torque limit (22 N m on
joints 1-4, 3 N m on the wrist): tens of newtons at the hand, enough for every family's
friction and springs, within the 100 N force limit.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Protocol

import mujoco
import numpy as np
from gymnasium import spaces

from door_gym.layout import action_scale
from door_gym.model.panda import PANDA_Q_MAX, PANDA_Q_MIN, PANDA_QDOT_MAX
from door_gym.model.fastpath import solve
from door_gym.validation import check_reals


class ActionEnv(Protocol):
    """What an action mode reads and writes of its env (``door_gym.env.DoorEnv`` provides it); a
    protocol, so that this module does not import the env module that imports it."""

    config: Any
    """The env's ``EnvConfig``."""
    model: mujoco.MjModel
    data: mujoco.MjData
    _arrays: Any
    """Views of ``data``'s arrays (``door_gym.model.fastpath.DataArrays``)."""
    _sl: Any
    """The env's qpos/qvel slices (``door_gym.model.scene.SceneIndices``-derived)."""
    _idx: Any
    """The scene's ids (``door_gym.model.scene.SceneIndices``)."""
    _act_adr: Any
    """Activation addresses of the arm's integrating actuators."""

    def measured_wrench(self) -> np.ndarray: ...

#: The action modes (``EnvConfig.action_mode``).
ACTION_MODES = ("joint_velocity", "ee_velocity")
TWIST_FRAMES = ("odometry", "base")


@dataclass(frozen=True)
class JointVelocityConfig:
    """``action_mode="joint_velocity"``: 10 values, 7 arm joint velocities then the base's (vx, vy, wz).

    +-1 maps to ``action_scale`` times the Panda's qdot_max (2.175 rad/s x4, 2.61 rad/s x3) and the
    base limits of ``RobotConfig`` (``base_max_speed`` m/s, ``base_max_yaw_rate`` rad/s)."""

    action_scale: float = 1.0
    """Fraction of the physical limits that +-1 maps to (0, 1]; 1 is v1's action."""

    def __post_init__(self) -> None:
        check_reals(self)
        if not 0.0 < self.action_scale <= 1.0:
            raise ValueError(f"action_scale must be in (0, 1] (a fraction of the joint and base limits), got {self.action_scale!r}")

    def build(self, env: ActionEnv) -> "JointVelocityAction":
        return JointVelocityAction(self, env)


@dataclass(frozen=True)
class EEVelocityConfig:
    """``action_mode="ee_velocity"``: the hand's twist plus the base velocity, 9 values (see the module doc)."""

    max_linear_speed: float = 0.1
    """Hand linear speed per axis at +-1 [m/s]."""
    max_angular_speed: float = 0.5
    """Hand angular speed per axis at +-1 [rad/s]."""
    max_base_speed: float = 0.1
    """Base vx, vy at +-1 [m/s] (at most ``RobotConfig.base_max_speed``)."""
    max_base_yaw_rate: float = 0.2
    """Base wz at +-1 [rad/s] (at most ``RobotConfig.base_max_yaw_rate``)."""
    twist_frame: str = "odometry"
    """``"odometry"``: the twist is the hand's motion relative to the floor (the arm compensates the
    base's motion); ``"base"``: relative to the moving base. Both in the base's axes."""
    damping: float = 0.05
    """lambda of the damped least squares [m] (lambda^2 added to J J^T): below ~0.05 the hand
    tracks exactly; near a singularity it trades accuracy for bounded joint speed."""
    joint_limit_margin: float = 0.05
    """Joints stay this far inside their range [rad]."""
    limit_horizon: float = 0.25
    """A joint may close the gap to its margin at most over this time [s] (slows down near limits)."""
    yield_force: float = 30.0
    """Wrist force [N] above which the hand stops pushing against it and yields (see ``yield_gain``)."""
    yield_torque: float = 3.0
    """Wrist torque [N m] above which the hand stops turning against it and yields."""
    yield_gain: float = 0.002
    """Yield speed per newton beyond ``yield_force`` [m/s/N] (torques: scaled by yield_force/yield_torque)."""
    lead_time: float = 0.06
    """The impedance setpoint leads the measured joints by qdot x lead_time [s] each control step;
    a blocked motion then presses with at most the stiffness times that lead."""

    def __post_init__(self) -> None:
        check_reals(self)
        for name in ("max_linear_speed", "max_angular_speed", "max_base_speed", "max_base_yaw_rate",
                     "limit_horizon", "lead_time", "yield_force", "yield_torque", "yield_gain"):
            value = getattr(self, name)
            if not value > 0 or not math.isfinite(value):
                raise ValueError(f"EEVelocityConfig.{name} must be a positive finite number, got {value!r}")
        if self.twist_frame not in TWIST_FRAMES:
            raise ValueError(f"EEVelocityConfig.twist_frame must be one of {TWIST_FRAMES}, got {self.twist_frame!r}")
        if not 0.0 <= self.damping <= 1.0:
            raise ValueError(f"EEVelocityConfig.damping must be in [0, 1] m, got {self.damping!r}")
        if not 0.0 <= self.joint_limit_margin <= 0.3:
            raise ValueError(f"EEVelocityConfig.joint_limit_margin must be in [0, 0.3] rad, got {self.joint_limit_margin!r}")

    @property
    def scale(self) -> np.ndarray:
        """Physical command per unit action (9,): m/s x3, rad/s x3, m/s x2, rad/s."""
        lin, ang = self.max_linear_speed, self.max_angular_speed
        return np.array([lin, lin, lin, ang, ang, ang, self.max_base_speed, self.max_base_speed, self.max_base_yaw_rate])

    def build(self, env: ActionEnv) -> "EEVelocityAction":
        return EEVelocityAction(self, env)


class JointVelocityAction:
    """Joint velocities to the impedance actuators, the base command rotated into the world."""

    size = 10

    def __init__(self, config: JointVelocityConfig, env: ActionEnv) -> None:
        self.config = config
        self.scale = action_scale(env.config.robot) * config.action_scale
        self.space = spaces.Box(-1.0, 1.0, shape=(self.size,), dtype=np.float32)

    def apply(self, env: ActionEnv, action: np.ndarray) -> None:
        cmd = action * self.scale
        _command(env, cmd[:7], cmd[7], cmd[8], cmd[9])

    def from_joint_command(self, env: ActionEnv, joint_action: np.ndarray) -> np.ndarray:
        """A joint-mode action (10,) of ``action_scale`` 1 in this mode's units (clipped to +-1)."""
        return np.clip(np.asarray(joint_action, float) * action_scale(env.config.robot) / self.scale, -1.0, 1.0)


class EEVelocityAction:
    """Differential IK from the hand's twist (see the module doc), once per control step."""

    size = 9

    def __init__(self, config: EEVelocityConfig, env: ActionEnv) -> None:
        rc = env.config.robot
        if config.max_base_speed > rc.base_max_speed or config.max_base_yaw_rate > rc.base_max_yaw_rate:
            raise ValueError(f"EEVelocityConfig.max_base_speed/max_base_yaw_rate must be within RobotConfig's "
                             f"base limits ({rc.base_max_speed} m/s, {rc.base_max_yaw_rate} rad/s), got "
                             f"{config.max_base_speed}, {config.max_base_yaw_rate}")
        self.config = config
        self.scale = config.scale
        self.space = spaces.Box(-1.0, 1.0, shape=(self.size,), dtype=np.float32)
        self._q_lo = (PANDA_Q_MIN + config.joint_limit_margin).tolist()
        self._q_hi = (PANDA_Q_MAX - config.joint_limit_margin).tolist()
        self._qdot_max = PANDA_QDOT_MAX.tolist()
        # Python floats for the Python-float arithmetic below (a numpy float32 given in the config
        # would otherwise make it float32)
        self._horizon = float(config.limit_horizon)
        self._lead_time = float(config.lead_time)
        self._yield_squares = (float((0.999 * config.yield_force) ** 2), float((0.999 * config.yield_torque) ** 2))
        self._lam2 = config.damping ** 2
        self._jac = None

    # ------------------------------------------------------------------ the controller
    def joint_velocity(self, env: ActionEnv, twist_base: np.ndarray, base_cmd: np.ndarray) -> np.ndarray:
        """Arm joint velocities (7,) [rad/s] for a hand twist (6,) in the base's axes [m/s, rad/s]
        and a base command (vx, vy [m/s] in the base frame, wz [rad/s])."""
        m, d, sl, r = env.model, env._arrays, env._sl, env._idx.robot
        if self._jac is None or self._jac.shape[1] != m.nv:
            self._jac = np.zeros((6, m.nv))
        jac = self._jac
        mujoco.mj_jacSite(m, env.data, jac[:3], jac[3:], r.grasp_site)
        yaw = d.qpos[sl.base_qpos][2]
        c, s = math.cos(yaw), math.sin(yaw)
        # Python floats: the same arithmetic as on float64 arrays, cheaper
        tx, ty, tz, rx, ry, rz = np.asarray(twist_base, dtype=np.float64).tolist()
        bx, by, bz = np.asarray(base_cmd, dtype=np.float64).tolist()
        v = np.array((c * tx - s * ty, s * tx + c * ty, tz, c * rx - s * ry, s * rx + c * ry, rz))
        vb = np.array((c * bx - s * by, s * bx + c * by, bz))
        self._limit_force(env, v)
        if self.config.twist_frame == "odometry":
            v -= jac[:, sl.base_dof] @ vb  # the arm cancels what the base's motion does to the hand
        # "base": the twist is relative to the base, the arm alone makes it (the base carries the hand)
        # The velocity box, joint by joint in Python floats (numpy's elementwise arithmetic, without
        # its per-call cost): max(-qdot_max, (q_lo - q) / h) capped at 0 and min(qdot_max,
        # (q_hi - q) / h) kept >= 0 (a joint already past its margin may stay or move back, never
        # further out).
        h = self._horizon
        lo, hi = [], []
        for q, q_lo, q_hi, qd in zip(d.qpos[sl.arm_qpos].tolist(), self._q_lo, self._q_hi, self._qdot_max):
            lo.append(min(max((q_lo - q) / h, -qd), 0.0))
            hi.append(max(min((q_hi - q) / h, qd), 0.0))
        return saturated_dls(jac[:, sl.arm_dof], v, lo, hi, self._lam2)

    def _limit_force(self, env: ActionEnv, v: np.ndarray) -> None:
        """Force limiting on the wrist F/T reading (in place on the world twist ``v``): above
        ``yield_force`` the part of the linear command that pushes against the measured force is
        removed (fully at twice that) and the hand yields along the force at ``yield_gain`` m/s per
        N beyond it; the same for torques with ``yield_torque``."""
        cfg = self.config
        w = env.measured_wrench()
        # below both thresholds (the common case) nothing changes; the margin keeps the rotated
        # vectors' rounding from ever deciding differently than the full check below
        w0, w1, w2, w3, w4, w5 = w.tolist()
        force_sq, torque_sq = self._yield_squares  # (0.999 yield_force)^2, (0.999 yield_torque)^2
        if w0 * w0 + w1 * w1 + w2 * w2 < force_sq and w3 * w3 + w4 * w4 + w5 * w5 < torque_sq:
            return
        rg = env._arrays.site_xmat[env._idx.robot.grasp_site].reshape(3, 3)
        for part, limit, gain in ((slice(0, 3), cfg.yield_force, cfg.yield_gain),
                                  (slice(3, 6), cfg.yield_torque, cfg.yield_gain * cfg.yield_force / cfg.yield_torque)):
            f = rg @ w[part]
            mag = math.sqrt(f @ f)
            if mag <= limit:
                continue
            u = f / mag
            push = float(v[part] @ u)
            if push < 0.0:
                v[part] -= min(1.0, (mag - limit) / limit) * push * u
            v[part] += gain * (mag - limit) * u

    def apply(self, env: ActionEnv, action: np.ndarray) -> None:
        cmd = action * self.scale
        qdot = self.joint_velocity(env, cmd[:6], cmd[6:])
        d, sl = env._arrays, env._sl
        # The impedance setpoint, re-anchored on the measured joints: q_des = q + qdot lead_time,
        # held over the step (no integration, no velocity feed-forward: the damping acts on qdot).
        lead = self._lead_time
        d.act[env._act_adr] = [q + qd * lead for q, qd in zip(d.qpos[sl.arm_qpos].tolist(), qdot.tolist())]
        _command(env, _ZERO_ARM, cmd[6], cmd[7], cmd[8])

    def from_joint_command(self, env: ActionEnv, joint_action: np.ndarray) -> np.ndarray:
        """A joint-mode action (10,) of ``action_scale`` 1 as this mode's action (9,): the hand's twist
        it produces (J qdot + the base's part, per ``twist_frame``) and its base command, normalized
        and clipped to +-1. Lets a joint-space policy (the classical pipeline) drive this mode."""
        m, d, sl, r = env.model, env.data, env._sl, env._idx.robot
        cmd = np.asarray(joint_action, float) * action_scale(env.config.robot)
        jac = np.zeros((6, m.nv))
        mujoco.mj_jacSite(m, d, jac[:3], jac[3:], r.grasp_site)
        yaw = d.qpos[sl.base_qpos][2]
        c, s = math.cos(yaw), math.sin(yaw)
        vb = np.array([c * cmd[7] - s * cmd[8], s * cmd[7] + c * cmd[8], cmd[9]])
        v = jac[:, sl.arm_dof] @ cmd[:7]
        if self.config.twist_frame == "odometry":
            v = v + jac[:, sl.base_dof] @ vb
        rot_t = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        out = np.concatenate([rot_t @ v[:3], rot_t @ v[3:], cmd[7:10]])
        return np.clip(out / self.scale, -1.0, 1.0)


def saturated_dls(jac: np.ndarray, v: np.ndarray, lo: np.ndarray, hi: np.ndarray, lam2: float) -> np.ndarray:
    """Damped least squares qdot = J^T (J J^T + lam2 I)^-1 v within the box [lo, hi].

    Joints whose solution leaves the box are fixed at the violated bound, one pass at a time (the
    worst violation first), and the free joints re-solve the twist that remains (the saturation
    loop of SNS); at most one pass per joint. ``jac`` (6, n), ``v`` (6,), bounds (n,) (lists of
    floats, arrays or scalars, as float64), lo <= 0 <= hi."""
    n = jac.shape[1]
    if type(lo) is not list or len(lo) != n:  # arrays, scalars: as (n,) floats (numpy's broadcasting)
        lo = np.broadcast_to(np.asarray(lo, dtype=np.float64), (n,)).tolist()
    if type(hi) is not list or len(hi) != n:
        hi = np.broadcast_to(np.asarray(hi, dtype=np.float64), (n,)).tolist()
    eye = _damping_eye(jac.shape[0], lam2)
    jf = np.asfortranarray(jac)  # the layout of every later pass's jac[:, free] (BLAS rounds by memory layout)
    qdot = jf.T @ solve(jf @ jf.T + eye, v)  # the unconstrained solution: the common case
    for q, q_lo, q_hi in zip(qdot.tolist(), lo, hi):  # inside the box (to 1e-12)?
        if not (q - q_hi <= 1e-12 and q_lo - q <= 1e-12):
            break
    else:
        return qdot
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    over = np.maximum(qdot - hi, lo - qdot)
    worst = int(np.argmax(over))
    free = np.ones(n, dtype=bool)
    for _ in range(n):
        qdot[worst] = hi[worst] if qdot[worst] > hi[worst] else lo[worst]
        free[worst] = False
        if not free.any():
            break
        jf = jac[:, free]
        qdot[free] = jf.T @ solve(jf @ jf.T + eye, v - jac[:, ~free] @ qdot[~free])
        over = np.maximum(qdot - hi, lo - qdot)
        over[~free] = 0.0
        worst = int(np.argmax(over))
        if over[worst] <= 1e-12:
            return qdot
    return np.clip(qdot, lo, hi)


_ZERO_ARM = np.zeros(7)
_ZERO_ARM.flags.writeable = False


@functools.lru_cache(maxsize=8)
def _damping_eye(n: int, lam2: float) -> np.ndarray:
    eye = lam2 * np.eye(n)
    eye.flags.writeable = False
    return eye


def _command(env: ActionEnv, qdot_cmd: np.ndarray, vx: float, vy: float, wz: float) -> None:
    """Arm joint velocities to both impedance actuators, the base-frame base command rotated into
    the world, and the Coriolis compensation held over the control period (gravity: gravcomp)."""
    d, sl = env._arrays, env._sl
    d.ctrl[sl.arm_p_act] = qdot_cmd
    d.ctrl[sl.arm_d_act] = qdot_cmd
    yaw = d.qpos[sl.base_qpos][2]
    c, s = math.cos(yaw), math.sin(yaw)
    d.ctrl[sl.base_act] = (c * vx - s * vy, s * vx + c * vy, wz)
    d.qfrc_applied[sl.arm_dof] = d.qfrc_bias[sl.arm_dof] - d.qfrc_gravcomp[sl.arm_dof]


def action_config(mode: str, action_scale: float, ee: EEVelocityConfig) -> Any:
    """The config of ``mode`` (``EnvConfig.action_mode``) with its parameters."""
    if mode == "joint_velocity":
        return JointVelocityConfig(action_scale=action_scale)
    return ee
