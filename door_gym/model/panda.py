"""Franka Emika Panda: the manufacturer's published constants (shared/reference/facts.md), the one
source for the env's model (``door_gym.model.robot``) and the policy's limits (``policies.config``).
Numpy only."""

import numpy as np

PANDA_DH: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
)
PANDA_FLANGE_D = 0.107  # [m] flange along z of link7
PANDA_TCP_OFFSET = 0.1034  # [m] TCP beyond the flange
PANDA_Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
PANDA_Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
PANDA_QDOT_MAX = np.array([2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100])
PANDA_QDDOT_MAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
PANDA_TAU_MAX = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
PANDA_KP = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])  # eq. 5.52
PANDA_KD = np.array([50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0])  # eq. 5.52
#: The thesis's arm start configuration (facts.md) [rad].
PANDA_Q_START = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
