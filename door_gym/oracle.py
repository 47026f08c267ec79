"""A privileged oracle: an upper-bound baseline that reads the true direction from ``info``.

With walls (``info["wall_map"]`` at reset) the base's velocity toward each wall is clipped so that
every corner of its footprint stays ``wall_margin`` clear (within a 0.5 s horizon).

A lever or knob that still latches (``info["latched"]``) is turned first, about its true hinge
(``info["handle_axis_ee"]``/``handle_lever_ee``), past the latch. It then moves the
handle along ``info["true_direction_ee"]`` at ``speed``, turns the hand with the
handle (angular velocity from the change of the true direction), lets the base carry the hand
(the base keeps the grasp frame at its initial position in the base frame and yaws with the
handle) and uses the arm for the vertical part and for small corrections (damped least squares
with a null-space pull toward the initial posture). Not a real-robot policy: it needs ``info``.
"""

from __future__ import annotations

import numpy as np

from door_gym.model.kinematics import RobotKinematics
from door_gym.layout import action_scale
from door_gym.model.robot import RobotConfig


class OraclePolicy:
    """Privileged policy: ``act(obs, info) -> action`` in the env's normalized action space."""

    def __init__(self, speed: float = 0.1, ramp_steps: int = 10, control_dt: float = 0.05,
                 robot: RobotConfig = RobotConfig(), base_gain: float = 2.0, arm_gain: float = 1.0,
                 null_gain: float = 0.5, use_base: bool = True, wall_margin: float = 0.08) -> None:
        if speed <= 0 or control_dt <= 0:
            raise ValueError("speed and control_dt must be positive")
        self.speed, self.ramp_steps, self.dt = speed, ramp_steps, control_dt
        self.base_gain, self.arm_gain, self.null_gain, self.use_base = base_gain, arm_gain, null_gain, use_base
        self.kin = RobotKinematics(robot)
        self.wall_margin = float(wall_margin)
        self._half = 0.5 * np.array(robot.base_size[:2], dtype=float)
        self.scale = action_scale(robot)
        self.reset()

    def reset(self) -> None:
        self._walls = None
        self._k = 0
        self._p0 = None
        self._q0 = None
        self._prev_dir_base = None

    def act(self, obs: dict, info: dict) -> np.ndarray:
        if "wall_map" in info:
            self._walls = (np.asarray(info["wall_map"]["segments"], dtype=float)[:, 0],
                           np.asarray(info["wall_map"]["free_normals"], dtype=float))
        q = np.asarray(obs["arm_qpos"], dtype=float)
        self.kin.update(q)
        p = self.kin.ee_pos
        r_be = self.kin.ee_rot
        if info.get("latched"):
            return self._turn_handle(info, r_be)
        if self._p0 is None:
            self._p0, self._q0 = p.copy(), q.copy()
        d_base = r_be @ np.asarray(info["true_direction_ee"], dtype=float)
        ramp = min(1.0, (self._k + 1) / self.ramp_steps)
        v_des = self.speed * ramp * d_base
        # Angular velocity of the handle (base frame), from the true direction's change.
        omega = np.zeros(3)
        if self._prev_dir_base is not None:
            omega = np.cross(self._prev_dir_base, d_base) / self.dt
        self._prev_dir_base = d_base
        self._k += 1
        if self.use_base:
            wz = float(omega[2])
            r_xy = p[:2]
            v_base = v_des[:2] - wz * np.array([-r_xy[1], r_xy[0]]) + self.base_gain * (p[:2] - self._p0[:2])
            v_arm = np.array([0.0, 0.0, v_des[2]])
            omega_arm = omega - np.array([0.0, 0.0, wz])
        else:
            wz, v_base = 0.0, np.zeros(2)
            v_arm, omega_arm = v_des, omega
        j = self.kin.jacobian()
        twist = np.concatenate([v_arm, omega_arm])
        lam = 1e-3
        j_pinv = j.T @ np.linalg.inv(j @ j.T + lam * np.eye(6))
        qdot = j_pinv @ twist + (np.eye(7) - j_pinv @ j) @ (self.null_gain * (self._q0 - q))
        if self._walls is not None:
            v_base = self._clip_to_walls(np.asarray(obs["base_pose"], dtype=float), np.asarray(v_base, dtype=float))
        base_cmd = np.array([v_base[0], v_base[1], wz])
        action = np.concatenate([qdot, base_cmd]) / self.scale
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def _clip_to_walls(self, pose: np.ndarray, v_base: np.ndarray, horizon: float = 0.5) -> np.ndarray:
        """The base velocity (base frame) with its part toward any wall cut so that no footprint corner
        comes closer than ``wall_margin`` within ``horizon`` [s] (odometry-frame map)."""
        c, s = np.cos(pose[2]), np.sin(pose[2])
        rot = np.array([[c, -s], [s, c]])
        v = rot @ v_base[:2]
        corners = pose[:2] + (rot @ (self._half * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])).T).T
        points, normals = self._walls
        for p0, n in zip(points, normals):
            gap = float(np.min((corners - p0) @ n)) - self.wall_margin   # clearance of the closest corner
            least = -max(gap, 0.0) / horizon                             # slowest allowed approach
            if float(n @ v) < least:
                v = v + (least - float(n @ v)) * n
        return rot.T @ v

    def _turn_handle(self, info: dict, r_be: np.ndarray, rate: float = 0.25) -> np.ndarray:
        """Arm twist that turns the grasp about the handle's hinge (base fixed)."""
        omega = rate * (r_be @ np.asarray(info["handle_axis_ee"], dtype=float))
        v = np.cross(omega, r_be @ np.asarray(info["handle_lever_ee"], dtype=float))
        j = self.kin.jacobian()
        j_pinv = j.T @ np.linalg.inv(j @ j.T + 1e-3 * np.eye(6))
        qdot = j_pinv @ np.concatenate([v, omega])
        action = np.concatenate([qdot, np.zeros(3)]) / self.scale
        return np.clip(action, -1.0, 1.0).astype(np.float32)
