"""door_gym.registration: the time limit in seconds (v2, v3), v1 and v2 kept, v3's physics, max_episode_steps still wins."""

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
    assert door_gym.FAMILY_TO_ID["drawer"] == "door_gym/Drawer-v3"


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


#: v3's physics, frozen: 5 ms and the contact settings of door_gym.model.timestep_scaling at 5 ms.
V3_FROZEN = {"timestep": 0.005, "impratio": 25.0, "pad_solref": (0.01, 1.2), "end_stop_solref": (0.01, 1.0),
             "end_stop_solimp": (0.9984, 0.99984, 0.001, 0.5, 2.0)}


def _frozen_spec(stem, entry, kwargs, seconds, version):
    kwargs = {k: (version if v is None else v) for k, v in kwargs.items()}
    if version == "v1":  # v1: a step limit at its 0.05 s control period and v1's reset, bit for bit
        return (f"door_gym/{stem}-v1", entry, {**kwargs, "placement": "ik_search", "settle_time": 0.3,
                                               "finger_gap": 0.003}, int(round(seconds / 0.05)), ())
    physics = V3_FROZEN if version == "v3" else {}
    return (f"door_gym/{stem}-{version}", entry, {**kwargs, "max_episode_time": seconds, **physics}, None,
            ("StepLimitWins",))


def _rounded(value):
    """Floats to 12 significant digits, inside tuples and dicts too (0.9984 computed vs written)."""
    if isinstance(value, float):
        return float(f"{value:.12g}")
    if isinstance(value, tuple):
        return tuple(_rounded(v) for v in value)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return value


def test_registered_ids_their_kwargs_and_order_are_the_frozen_ones():
    from gymnasium.envs.registration import registry

    registered = [(k, s.entry_point, _rounded(s.kwargs), s.max_episode_steps, tuple(w.name for w in s.additional_wrappers))
                  for k, s in registry.items() if k.startswith("door_gym/")]
    expected = [_frozen_spec(*row, version) for version in ("v1", "v2", "v3") for row in FROZEN_IDS]
    # the ood ids (door_gym.ood) exist from v2 on, after the others
    expected += [_frozen_spec(f"OOD{stem}", "door_gym.ood:OODDoorEnv", {"family": family}, seconds, version)
                 for version in ("v2", "v3") for stem, family, seconds in OOD_ROWS]
    assert registered == expected


@pytest.mark.parametrize("version", ["v2", "v3"])
def test_v3_ids_step_at_five_milliseconds_and_v2_ids_at_two(version):
    env = gym.make(f"door_gym/Drawer-{version}")
    env.reset(seed=0)
    m = env.unwrapped.model
    limited = np.flatnonzero(m.jnt_limited)
    if version == "v2":
        assert m.opt.timestep == 0.002 and m.opt.impratio == 10.0 and env.unwrapped._n_substeps == 25
        np.testing.assert_allclose(m.jnt_solref[limited], np.tile((0.004, 1.0), (len(limited), 1)))
    else:
        assert m.opt.timestep == 0.005 and m.opt.impratio == pytest.approx(25.0) and env.unwrapped._n_substeps == 10
        np.testing.assert_allclose(m.jnt_solref[limited], np.tile((0.01, 1.0), (len(limited), 1)))
        np.testing.assert_allclose(m.jnt_solimp[limited], np.tile(V3_FROZEN["end_stop_solimp"], (len(limited), 1)))
    pads = [g for g in range(m.ngeom) if m.geom_priority[g] == 1 and m.geom_condim[g] == 4]
    assert len(pads) == 2
    np.testing.assert_allclose(m.geom_solref[pads], np.tile((0.004, 3.0) if version == "v2" else (0.01, 1.2), (2, 1)))


OOD_ROWS = [("Drawer", "drawer", 15.0), ("SlidingDoor", "sliding_door", 15.0), ("SlidingLid", "sliding_lid", 10.0),
            ("RoomDoor", "room_door", 20.0), ("Dishwasher", "dishwasher", 15.0), ("CabinetDoor", "cabinet_door", 15.0),
            ("AnyMechanism", "any", 20.0)]


def test_family_ids_come_from_the_family_specs():
    from door_gym.model.mechanisms import FAMILY_SPECS
    from door_gym.registration import ENV_IDS

    assert list(ENV_IDS)[:-1] == [spec.id_stem for spec in FAMILY_SPECS.values()]
    assert ENV_IDS["AnyMechanism"] == ("any", 20.0)
    assert all(ENV_IDS[spec.id_stem] == (family, spec.episode_time) for family, spec in FAMILY_SPECS.items())


def test_a_coarse_timestep_without_the_scaled_contacts_warns_and_v3_does_not():
    import warnings

    with pytest.warns(UserWarning, match="clamps a contact's time constant"):
        gym.make("door_gym/Drawer-v2", timestep=0.005)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym.make("door_gym/Drawer-v3")
        gym.make("door_gym/Drawer-v2")
    assert not [w for w in caught if "clamps" in str(w.message)]


@pytest.mark.parametrize("kwargs", [dict(end_stop_solref=(float("inf"), 1.0)), dict(end_stop_solref=(0.004,)),
                                    dict(end_stop_solref=(0.0, 1.0)), dict(end_stop_solimp=(0.99, 0.999, 0.001)),
                                    dict(end_stop_solimp=(1.0, 0.999, 0.001, 0.5, 2.0)),
                                    dict(end_stop_solimp=(0.99, 0.999, float("inf"), 0.5, 2.0)), dict(end_stop_solimp="x")])
def test_bad_end_stop_settings_name_the_field(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        gym.make("door_gym/Drawer-v3", **kwargs)
