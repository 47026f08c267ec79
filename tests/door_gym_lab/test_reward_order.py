"""door_gym_lab.reward_order: the reward ranks the classical policy above idling above a slam.

Pins docs/reward_order.md (seeds 0-2, every family's id of the current version): in the joint mode the full order
classical > idle > slam on every family; in the ee mode classical > idle on every family, and with
limits that let a saturated command slam (``FAST_EE``) most slams end in a failure (the median
below idle; a rare slam opens, more often at v3's 5 ms). (With the default ee
limits a full-scale command is the thesis's pull speed, so the "slam" there opens like the
classical policy on four of six families: docs/environment.md.)"""

import numpy as np
import pytest

from door_gym.registration import ANY_STEM, ENV_IDS, VERSION
from door_gym_lab.reward_order import FAST_EE, episode_return

FAMILIES = [stem for stem in ENV_IDS if stem != ANY_STEM]
SEEDS = (0, 1, 2)


def _mean(stem, mode, policy, **kwargs):
    return float(np.mean([episode_return(f"door_gym/{stem}-{VERSION}", mode, policy, s, **kwargs)[0] for s in SEEDS]))


@pytest.mark.slow
@pytest.mark.parametrize("stem", FAMILIES)
def test_joint_mode_ranks_classical_over_idle_over_slam(stem):
    classical, idle, slam = (_mean(stem, "joint_velocity", p) for p in ("classical", "idle", "slam"))
    assert abs(idle) < 1e-3, idle  # the zero action earns and costs (next to) nothing
    assert classical > 10.0 and slam < -4.0, (classical, idle, slam)  # a slam ends in a failure (-5)


@pytest.mark.slow
@pytest.mark.parametrize("stem", FAMILIES)
def test_ee_mode_ranks_the_classical_motion_over_idle(stem):
    classical, idle = (_mean(stem, "ee_velocity", p) for p in ("classical", "idle"))
    assert abs(idle) < 1e-3 and classical > 1.0, (classical, idle)  # idle: the lid creeps by ~1e-6


@pytest.mark.slow
@pytest.mark.parametrize("stem", FAMILIES)
def test_ee_mode_with_limits_that_can_slam_ends_most_slams_in_a_failure(stem):
    """With FAST_EE limits most slams trip a limit: the median return of seeds 0-5 is below -2. (Not
    every one: a 0.6 m/s slam opened 0-1 of 8 drawers or cabinet doors at 1 ms and 2.5 ms and 2 of 8 at
    5 ms, where the pads' contact damping is lower (docs/environment.md, "Physics timestep and
    contacts"); on v3's seeds 0-2 one such success puts the drawer's and the cabinet door's mean
    above idle: docs/reward_order.md.)"""
    returns = [episode_return(f"door_gym/{stem}-{VERSION}", "ee_velocity", "slam", s, **FAST_EE)[0] for s in range(6)]
    assert float(np.median(returns)) < -2.0, returns
