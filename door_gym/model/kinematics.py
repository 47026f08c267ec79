"""The robot's own model, as a controller on the real robot has it (like libfranka's model library).

:class:`RobotKinematics` owns a robot-only ``MjModel``/``MjData`` (no mechanism, no world) and never
steps a simulator: given arm joint positions (and velocities) it returns the grasp-frame pose,
Jacobian, mass matrix and bias torques in the **base frame** (the base sits at the origin of its own
model). Used by the oracle and by the classical policy.
"""

from __future__ import annotations

import mujoco
import numpy as np

from door_gym.model.robot import RobotConfig, RobotIndices, build_robot_model


class RobotKinematics:
    """Kinematics and dynamics of the arm in the base frame, from the robot description."""

    def __init__(self, config: RobotConfig = RobotConfig()) -> None:
        self.model = build_robot_model(config)
        self.data = mujoco.MjData(self.model)
        self.idx = RobotIndices.from_model(self.model)
        self._jp = np.zeros((3, self.model.nv))
        self._jr = np.zeros((3, self.model.nv))
        self._mass = np.zeros((self.model.nv, self.model.nv))

    def update(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        """Set the arm state (7,) [rad], (7,) [rad/s] and recompute kinematics and dynamics terms."""
        d, r = self.data, self.idx
        d.qpos[r.arm_qpos] = q
        d.qvel[:] = 0.0
        if qdot is not None:
            d.qvel[r.arm_dof] = qdot
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_fwdVelocity(self.model, d)

    @property
    def ee_pos(self) -> np.ndarray:
        """Grasp-frame origin in the base frame (3,) [m]."""
        return self.data.site_xpos[self.idx.grasp_site].copy()

    @property
    def ee_rot(self) -> np.ndarray:
        """Grasp-frame rotation in the base frame (3, 3)."""
        return self.data.site_xmat[self.idx.grasp_site].reshape(3, 3).copy()

    def jacobian(self) -> np.ndarray:
        """Grasp-frame Jacobian (6, 7) [linear; angular] in the base frame, arm joints only."""
        mujoco.mj_jacSite(self.model, self.data, self._jp, self._jr, self.idx.grasp_site)
        dof = self.idx.arm_dof
        return np.vstack([self._jp[:, dof], self._jr[:, dof]])

    def bias_torque(self) -> np.ndarray:
        """Coriolis + gravity torques b + g (7,) [N m] of the arm (eq. 5.51)."""
        return self.data.qfrc_bias[self.idx.arm_dof].copy()

    def gravity_torque(self) -> np.ndarray:
        """Gravity torques g (7,) [N m] (what the robot's gravity compensation cancels)."""
        return self.data.qfrc_gravcomp[self.idx.arm_dof].copy()

    def mass_matrix(self) -> np.ndarray:
        """Arm mass matrix (7, 7) [kg m^2]."""
        mujoco.mj_fullM(self.model, self._mass, self.data.qM)
        dof = self.idx.arm_dof
        return self._mass[np.ix_(dof, dof)].copy()
