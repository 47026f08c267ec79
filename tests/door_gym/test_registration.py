"""door_gym.registration: v2's time limit in seconds, v1 kept, max_episode_steps still wins."""

import gymnasium as gym
import numpy as np
import pytest

import door_gym
from door_gym.env import DoorEnv


def _length(env, action=None):
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape) if action is None else action
    for n in range(1, 10**6):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            return n, trunc


@pytest.mark.parametrize("control_dt", [0.01, 0.05, 0.1])
def test_time_limit_is_in_seconds_at_any_control_period(control_dt):
    env = gym.make("door_gym/SlidingLid-v2", control_dt=control_dt)  # 10 s
    n, truncated = _length(env)
    assert truncated and n == int(round(10.0 / control_dt))
    assert env.unwrapped.max_episode_time == pytest.approx(10.0)


def test_max_episode_steps_given_to_make_wins_over_the_time_limit():
    short = gym.make("door_gym/SlidingLid-v2", max_episode_steps=7)
    assert _length(short) == (7, True)
    long = gym.make("door_gym/SlidingLid-v2", control_dt=0.1, max_episode_steps=150)  # 15 s > the 10 s limit
    assert _length(long) == (150, True)
    assert long.unwrapped.max_episode_time is None


def test_max_episode_time_override_and_none():
    env = gym.make("door_gym/Drawer-v2", max_episode_time=0.5)
    assert _length(env) == (10, True)
    plain = DoorEnv(family="drawer")  # the dataclass default: no limit of the env's own
    assert plain.max_episode_time is None


def test_bad_max_episode_time_raises():
    for bad in (0.0, -1.0, float("nan"), "15"):
        with pytest.raises(ValueError, match="max_episode_time"):
            DoorEnv(max_episode_time=bad)


def test_v1_ids_stay_registered_with_their_step_limits_and_reset():
    env = gym.make("door_gym/Drawer-v1")
    assert env.spec.max_episode_steps == 300
    cfg = env.unwrapped.config
    assert cfg.reset.placement == "ik_search" and cfg.reset.settle_time == 0.3 and cfg.reset.finger_gap == 0.003
    assert cfg.max_episode_time is None
    assert door_gym.FAMILY_TO_ID["drawer"] == "door_gym/Drawer-v2"


def test_every_v2_id_resets_with_the_handle_grasped_and_a_time_limit():
    from gymnasium.envs.registration import registry

    ids = sorted(i for i in registry if i.startswith("door_gym/") and i.endswith("-v2"))
    assert len(ids) >= 20
    for env_id in ids:
        env = gym.make(env_id)
        _, info = env.reset(seed=1)
        assert info["grasp_contacts"] == 2, env_id
        assert env.unwrapped.max_episode_time in (10.0, 15.0, 20.0), env_id


#: Every registered door_gym id of one version, in registration order, frozen before issue 23's
#: refactor derived the family ids from FAMILY_SPECS: (stem, entry point, the id's own kwargs, episode [s]).
_ENV, _HARD = "door_gym.env:DoorEnv", "door_gym.hard:HardDoorEnv"
FROZEN_IDS = [
    ("Drawer", _ENV, {"family": "drawer"}, 15.0), ("HardDrawer", _HARD, {"family": "drawer"}, 15.0),
    ("SlidingDoor", _ENV, {"family": "sliding_door"}, 15.0), ("HardSlidingDoor", _HARD, {"family": "sliding_door"}, 15.0),
    ("SlidingLid", _ENV, {"family": "sliding_lid"}, 10.0), ("HardSlidingLid", _HARD, {"family": "sliding_lid"}, 10.0),
    ("RoomDoor", _ENV, {"family": "room_door"}, 20.0), ("HardRoomDoor", _HARD, {"family": "room_door"}, 20.0),
    ("Dishwasher", _ENV, {"family": "dishwasher"}, 15.0), ("HardDishwasher", _HARD, {"family": "dishwasher"}, 15.0),
    ("CabinetDoor", _ENV, {"family": "cabinet_door"}, 15.0), ("HardCabinetDoor", _HARD, {"family": "cabinet_door"}, 15.0),
    ("AnyMechanism", _ENV, {"family": "any"}, 20.0), ("HardAnyMechanism", _HARD, {"family": "any"}, 20.0),
    ("RoomDoorLever", _ENV, {"family": "room_door", "handle_type": "lever"}, 20.0),
    ("RoomDoorKnob", _ENV, {"family": "room_door", "handle_type": "knob"}, 20.0),
    ("CabinetDoorKnob", _ENV, {"family": "cabinet_door", "handle_type": "knob"}, 15.0),
    ("GentleAnyMechanism", "door_gym.hard:GentleDoorEnv", {"family": "any"}, 20.0),
    ("RoomDoorWall", _ENV, {"family": "room_door", "walls": True}, 20.0),
    ("SlidingDoorWall", _ENV, {"family": "sliding_door", "walls": True}, 15.0),
    ("RoomDoorHallway", _ENV, {"family": "room_door", "walls": True, "hallway": True}, 20.0),
    ("AnyVariant", "door_gym.variants:AnyVariantDoorEnv", {"variant_version": None}, 20.0),
]


def _frozen_spec(stem, entry, kwargs, seconds, version):
    kwargs = {k: (version if v is None else v) for k, v in kwargs.items()}
    if version == "v1":  # v1: a step limit at its 0.05 s control period and v1's reset, bit for bit
        return (f"door_gym/{stem}-v1", entry, {**kwargs, "placement": "ik_search", "settle_time": 0.3,
                                               "finger_gap": 0.003}, int(round(seconds / 0.05)), ())
    return (f"door_gym/{stem}-v2", entry, {**kwargs, "max_episode_time": seconds}, None, ("StepLimitWins",))


def test_registered_ids_their_kwargs_and_order_are_the_frozen_ones():
    from gymnasium.envs.registration import registry

    registered = [(k, s.entry_point, s.kwargs, s.max_episode_steps, tuple(w.name for w in s.additional_wrappers))
                  for k, s in registry.items() if k.startswith("door_gym/")]
    expected = [_frozen_spec(*row, version) for version in ("v1", "v2") for row in FROZEN_IDS]
    # the ood ids (issue 24, door_gym.ood) exist in v2 only, after the others
    expected += [_frozen_spec(f"OOD{stem}", "door_gym.ood:OODDoorEnv", {"family": family}, seconds, "v2")
                 for stem, family, seconds in OOD_ROWS]
    assert registered == expected


OOD_ROWS = [("Drawer", "drawer", 15.0), ("SlidingDoor", "sliding_door", 15.0), ("SlidingLid", "sliding_lid", 10.0),
            ("RoomDoor", "room_door", 20.0), ("Dishwasher", "dishwasher", 15.0), ("CabinetDoor", "cabinet_door", 15.0),
            ("AnyMechanism", "any", 20.0)]


def test_family_ids_come_from_the_family_specs():
    from door_gym.model.mechanisms import FAMILY_SPECS
    from door_gym.registration import ENV_IDS

    assert list(ENV_IDS)[:-1] == [spec.id_stem for spec in FAMILY_SPECS.values()]
    assert ENV_IDS["AnyMechanism"] == ("any", 20.0)
    assert all(ENV_IDS[spec.id_stem] == (family, spec.episode_time) for family, spec in FAMILY_SPECS.items())
