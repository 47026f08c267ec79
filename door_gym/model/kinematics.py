"""The robot's own model, as a controller on the real robot has it (like libfranka's model library).

:class:`RobotKinematics` owns a robot-only ``MjModel``/``MjData`` (no mechanism, no world) and never
steps a simulator: given arm joint positions (and velocities) it returns the grasp-frame pose,
Jacobian, mass matrix and bias torques in the **base frame** (the base sits at the origin of its own
model). Used by the oracle and by the classical policy.

``update`` computes only what the pose, the Jacobian and the bias torques need (``mj_kinematics``,
``mj_comPos``, ``mj_comVel``, ``mj_rne``: about a third of ``mj_fwdPosition`` + ``mj_fwdVelocity``,
the same values); the mass matrix and the gravity-compensation torques run the full
``mj_fwdPosition`` + ``mj_fwdVelocity`` on first use after an update.
"""

from __future__ import annotations

import mujoco
import numpy as np

from door_gym.model.fastpath import as_slice
from door_gym.model.robot import RobotConfig, RobotIndices, build_robot_model


class RobotKinematics:
    """Kinematics and dynamics of the arm in the base frame, from the robot description."""

    def __init__(self, config: RobotConfig = RobotConfig()) -> None:
        self.model = build_robot_model(config)
        self.data = mujoco.MjData(self.model)
        self.idx = RobotIndices.from_model(self.model)
        self._jac = np.zeros((6, self.model.nv))  # [linear; angular] rows, filled by mj_jacSite
        self._mass = np.zeros((self.model.nv, self.model.nv))
        self._qpos = as_slice(self.idx.arm_qpos)
        self._dof = as_slice(self.idx.arm_dof)
        self._site = int(self.idx.grasp_site)
        self._complete = True  # mj_fwdPosition/mj_fwdVelocity ran for the current state
        self._make_views()

    def _make_views(self) -> None:
        """Views into data and _jac used every update (MjData's arrays never move). Not pickled:
        a pickled view would come back as a copy, so __setstate__ makes them again."""
        d = self.data
        if not (isinstance(self._qpos, slice) and isinstance(self._dof, slice)):  # build_robot_model's are
            raise ValueError("RobotKinematics needs the arm joints contiguous in qpos and qvel")
        self._v = {
            "qpos": d.qpos[self._qpos], "qvel": d.qvel, "qvel_arm": d.qvel[self._dof], "bias": d.qfrc_bias,
            "bias_arm": d.qfrc_bias[self._dof], "site_xpos": d.site_xpos[self._site],
            "site_xmat": d.site_xmat[self._site].reshape(3, 3), "jp": self._jac[:3], "jr": self._jac[3:],
            "jac_arm": self._jac[:, self._dof],
        }

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_v"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._make_views()

    def update(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        """Set the arm state (7,) [rad], (7,) [rad/s] and recompute kinematics and dynamics terms."""
        m, d, v = self.model, self.data, self._v
        v["qpos"][:] = q
        v["qvel"][:] = 0.0
        if qdot is not None:
            v["qvel_arm"][:] = qdot
        # The subset of mj_fwdPosition + mj_fwdVelocity that site_xpos/xmat, mj_jacSite (cdof,
        # subtree_com) and qfrc_bias (mj_rne: cinert, cvel, cdof_dot) depend on.
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, v["bias"])
        self._complete = False

    def _complete_update(self) -> None:
        if not self._complete:
            mujoco.mj_fwdPosition(self.model, self.data)
            mujoco.mj_fwdVelocity(self.model, self.data)
            self._complete = True

    @property
    def ee_pos(self) -> np.ndarray:
        """Grasp-frame origin in the base frame (3,) [m]."""
        return self._v["site_xpos"].copy()

    @property
    def ee_rot(self) -> np.ndarray:
        """Grasp-frame rotation in the base frame (3, 3)."""
        return self._v["site_xmat"].copy()

    def jacobian(self) -> np.ndarray:
        """Grasp-frame Jacobian (6, 7) [linear; angular] in the base frame, arm joints only."""
        v = self._v
        mujoco.mj_jacSite(self.model, self.data, v["jp"], v["jr"], self._site)
        return v["jac_arm"].copy()

    def bias_torque(self) -> np.ndarray:
        """Coriolis + gravity torques b + g (7,) [N m] of the arm (eq. 5.51)."""
        return self._v["bias_arm"].copy()

    def gravity_torque(self) -> np.ndarray:
        """Gravity torques g (7,) [N m] (what the robot's gravity compensation cancels)."""
        self._complete_update()
        return self.data.qfrc_gravcomp[self._dof].copy()

    def mass_matrix(self) -> np.ndarray:
        """Arm mass matrix (7, 7) [kg m^2]."""
        self._complete_update()
        mujoco.mj_fullM(self.model, self.data, self._mass)  # MuJoCo 4: (m, d, dst); MjData has no qM
        dof = self.idx.arm_dof
        return self._mass[np.ix_(dof, dof)].copy()
