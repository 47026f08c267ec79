"""Integration: the classical policy opens every mechanism family in the env, friction grasp.

Nominal mechanism parameters, the thesis's 45 deg grasp misalignment, the policy's default
configuration (``ClassicalPolicyConfig()``, the v2 pipeline, bound to the env with
``ClassicalPolicy.for_env`` as the evaluation does), each controller, initial direction estimation off
and on; the episodes run through the project's runner (``door_gym_lab.episode.play_episode``).

The mobile-base controllers (c2, c3, c4) must open all six families. The fixed base (c1) runs out
of room on three of them, as the thesis's fixed-base baseline does more often than its mobile ones:
the room door swings into the base before reaching its 45 deg target (measured at base distances
up to 1.0 m; the env counts it as a failure and the test asserts exactly that), and the sliding
door's 0.5 m travel and the dishwasher's arc leave the arm's workspace (it stops short, or the
force limit trips; not asserted).
"""

import numpy as np
import pytest

import door_gym
from door_gym.env import DoorEnv
from door_gym_lab.episode import play_episode
from policies import ClassicalPolicy

FAMILIES = door_gym.FAMILIES


def run_episode(family: str, controller: str, initial_estimation: bool, max_steps: int = 600):
    env = DoorEnv(family=family, randomization=0.0, placement="ik_search", settle_time=0.3,
                  finger_gap=0.003)  # v1's reset (seed chosen on it)
    assert env.config.grasp == "friction"
    policy = ClassicalPolicy.for_env(env, controller=controller, initial_estimation=initial_estimation)
    outcome = play_episode(env, policy, seed=0, options={"misalignment": np.radians(45.0)}, max_steps=max_steps)
    return outcome, policy


@pytest.mark.slow
@pytest.mark.parametrize("initial_estimation", [False, True], ids=["e0", "probing"])
@pytest.mark.parametrize("controller", ["c1", "c2", "c3", "c4"])
def test_policy_opens_every_family(controller, initial_estimation):
    outcomes = {}
    for family in FAMILIES:
        outcome, policy = run_episode(family, controller, initial_estimation)
        outcomes[family] = outcome.outcome
        if initial_estimation:
            assert policy.diagnostics["initial_direction_ee"] is not None
    expected = {f: "success" for f in FAMILIES}
    if controller == "c1":
        expected["room_door"] = "base_collision"
        for family in ("sliding_door", "dishwasher"):
            del expected[family], outcomes[family]
    assert outcomes == expected
