"""Walls, frames and the hallway (issue 12): the ids with walls, their map, collisions, placement."""

import dataclasses

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import door_gym
from door_gym.config import EnvConfig, HallwayConfig, WallConfig
from door_gym.env import DoorEnv
from door_gym.model.walls import WALL_PREFIX
from tests.env_helpers import assert_same, check_random_action_health, rollout

WALL_IDS = sorted(door_gym.WALL_IDS)
HALLWAY = next(i for i in WALL_IDS if "Hallway" in i)  # the current version's


def _wall_geoms(model):
    return [g for g in range(model.ngeom) if model.geom(g).name.startswith(WALL_PREFIX) and model.geom_contype[g]]


# ----------------------------------------------------------------------------- API conformance
@pytest.mark.parametrize("env_id", WALL_IDS)
def test_wall_ids_pass_check_env_and_reset_with_the_handle_grasped(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, width=64, height=48)
    check_env(env.unwrapped)  # render check on (rgb_array, headless)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert info["grasp_contacts"] == 2 and info["slip"] < 1e-3
    assert env.unwrapped.max_episode_time >= 15.0
    assert info["wall_map"]["segments"].ndim == 3 and info["wall_map"]["segments"].shape[1:] == (2, 2)


@pytest.mark.parametrize("env_id", WALL_IDS)
def test_same_seed_same_walls_and_trajectory_other_seed_differs(env_id):
    env = gym.make(env_id)
    a, b = rollout(env, 7, n=25), rollout(env, 7, n=25)
    assert_same([(o, r) for o, r, _ in a], [(o, r) for o, r, _ in b])
    for (_, _, ia), (_, _, ib) in zip(a, b):
        assert_same(ia, ib)  # the reset info, wall map included
    model_a = env.unwrapped.model
    c = rollout(env, 8, n=25)
    assert not np.allclose(a[0][2]["wall_map"]["segments"], c[0][2]["wall_map"]["segments"])
    sizes = [env.unwrapped.model.geom_size[g] for g in _wall_geoms(env.unwrapped.model)]
    assert len(sizes) == len(_wall_geoms(model_a))


def test_standard_ids_have_no_walls_and_no_map():
    for env_id in ("door_gym/RoomDoor-v2", "door_gym/SlidingDoor-v2", "door_gym/AnyMechanism-v2"):
        env = gym.make(env_id)
        _, info = env.reset(seed=0)
        assert "wall_map" not in info
        assert not _wall_geoms(env.unwrapped.model) and env.unwrapped.walls is None
        assert not env.unwrapped.config.walls.enabled and not env.unwrapped.config.hallway.enabled


@pytest.mark.parametrize("env_id", WALL_IDS)
def test_random_actions_no_nan_no_warning(env_id):
    check_random_action_health(gym.make(env_id, max_force=np.inf, max_handle_speed=np.inf).unwrapped, 1, 400)


# ------------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("kwargs, match", [
    (dict(family="drawer", walls=True), "walls.enabled"),
    (dict(family="sliding_door", hallway=True), "hallway.enabled"),
    (dict(family="any", walls=True), "walls.enabled"),
    (dict(family="room_door", walls="yes"), "walls"),
    (dict(family="room_door", walls=True, wall_extent=(2.0, 1.0)), "wall_extent"),
    (dict(family="room_door", walls=True, wall_height=(0.0, 2.0)), "wall_height"),
    (dict(family="room_door", walls=True, wall_thickness="thick"), "wall_thickness"),
    (dict(family="room_door", walls=True, placement_margin=-0.1), "placement_margin"),
    (dict(family="room_door", hallway=True, hallway_width=(1.0, 1.5)), "hallway_width"),
    (dict(family="room_door", hallway=True, hallway_length=(1.0, 3.0)), "hallway_length"),
    (dict(family="room_door", hallway=True, side_wall_thickness=(0.1, 0.05)), "side_wall_thickness"),
])
def test_bad_wall_configuration_raises_value_error_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DoorEnv(**kwargs)


def test_bool_shortcuts_and_field_overrides_reach_the_sections():
    cfg = EnvConfig(family="room_door").with_overrides(hallway=True, hallway_width=(1.7, 1.8), wall_extent=(1.0, 1.2))
    assert cfg.hallway == HallwayConfig(enabled=True, hallway_width=(1.7, 1.8))
    assert cfg.walls == WallConfig(enabled=True, wall_extent=(1.0, 1.2))  # the hallway implies the door wall
    env = gym.make(HALLWAY, hallway_width=(1.7, 1.75))
    env.reset(seed=2)
    assert 1.7 <= env.unwrapped.walls.hallway_width <= 1.75
    # every wall/hallway field has one owner ("enabled" is set by the bool shortcuts) and none
    # shadows DoorEnv's own keyword arguments (width/height are the render size)
    names = [f.name for s in EnvConfig._SECTIONS for f in dataclasses.fields(getattr(EnvConfig(), s))]
    assert sorted(n for n in set(names) if names.count(n) > 1) == ["enabled"]
    assert not {"width", "height", "render_mode", "config", "mechanism_sampler"} & set(names)
    with pytest.raises(ValueError, match="several sections"):
        EnvConfig(family="room_door").with_overrides(enabled=True)


# ------------------------------------------------------------------------------------ geometry
def _box_local(model, data, g, p_world):
    return data.geom_xmat[g].reshape(3, 3).T @ (p_world - data.geom_xpos[g])


@pytest.mark.parametrize("env_id", WALL_IDS)
def test_map_segments_are_the_compiled_wall_faces_in_the_odometry_frame(env_id):
    env = gym.make(env_id)
    for seed in range(4):
        obs, info = env.reset(seed=seed)
        u = env.unwrapped
        m, d = u.model, u.data
        assert np.allclose(obs["base_pose"], 0.0, atol=1e-6)  # odometry starts at the reset pose
        x0, y0, yaw0 = d.qpos[u._idx.robot.base_qpos]  # the base's world pose at reset
        c, s = np.cos(yaw0), np.sin(yaw0)
        rot = np.array([[c, -s], [s, c]])  # odometry -> world
        seg, free = info["wall_map"]["segments"], info["wall_map"]["free_normals"]
        assert len(seg) == len(free) >= 2
        np.testing.assert_allclose(np.linalg.norm(free, axis=1), 1.0)
        geoms = _wall_geoms(m)
        for (a, b), n in zip(seg, free):
            ends = [np.r_[rot @ p + [x0, y0], 0.5] for p in (a, b)]  # world, at base height
            mid, n_w = 0.5 * (ends[0] + ends[1]), np.r_[rot @ n, 0.0]
            # some wall box has this segment on the face whose outward normal is the free normal
            owners = [g for g in geoms
                      if all(np.all(np.abs(_box_local(m, d, g, p)) <= m.geom_size[g] + 1e-9) for p in ends)
                      and np.all(np.abs(_box_local(m, d, g, mid - 0.01 * n_w)) < m.geom_size[g])
                      and not np.all(np.abs(_box_local(m, d, g, mid + 0.01 * n_w)) <= m.geom_size[g])]
            assert owners, (seed, a, b, n)
            # nothing of any wall lies on the free side right next to the face
            assert not any(np.all(np.abs(_box_local(m, d, g, mid + 0.01 * n_w)) <= m.geom_size[g]) for g in geoms)


@pytest.mark.parametrize("env_id", WALL_IDS)
def test_the_panel_never_touches_a_wall_up_to_success(env_id):
    """Swing / slide the mechanism through its range up to the success position (the hallway) or the
    whole range (in a wall): the panel's geoms never penetrate a wall (the GAP/overlay construction)."""
    env = gym.make(env_id)
    for seed in range(5):
        env.reset(seed=seed)
        u = env.unwrapped
        m, d, idx = u.model, mujoco.MjData(u.model), u._idx
        top = u.mechanism.success_position if env_id == HALLWAY else u.mechanism.joint_range[1]
        moving = np.flatnonzero(idx.geom_is_handle)
        for q in np.linspace(0.0, top, 25):
            d.qpos[:] = u.data.qpos
            d.qpos[idx.mech_qpos] = q
            mujoco.mj_forward(m, d)
            for w in idx.wall_geoms:
                dist = min(mujoco.mj_geomDistance(m, d, int(g), int(w), 0.05, None) for g in moving)
                assert dist >= 0.0, (seed, q, m.geom(int(w)).name, dist)


@pytest.mark.parametrize("kwargs", [{}, dict(hallway_width=(1.4, 1.45), placement_margin=0.12)])
def test_hallway_reset_keeps_the_base_clear_of_the_walls(kwargs):
    env = gym.make(HALLWAY, **kwargs)
    margin = env.unwrapped.config.walls.placement_margin
    lo, hi = env.unwrapped.config.hallway.hallway_width
    tries = []
    for seed in range(12):
        _, info = env.reset(seed=seed)
        clearance, touch = env.unwrapped.base_wall_clearance()
        assert clearance >= margin - 1e-9 and not touch, (seed, clearance)
        assert lo <= env.unwrapped.walls.hallway_width <= hi
        tries.append(info["reset_tries"])
    assert np.mean(tries) < 5  # the hallway's offset draw leaves the base room: few redraws


def test_driving_the_base_into_a_hallway_wall_is_base_collision():
    # grasp loss is checked first: let the hand slip freely so that the base reaches the wall
    env = gym.make(HALLWAY, max_slip=10.0, max_contact_loss_steps=10**6, max_force=np.inf, max_handle_speed=np.inf)
    for seed in (0, 1):
        obs, info = env.reset(seed=seed)
        seg, free = info["wall_map"]["segments"], info["wall_map"]["free_normals"]
        side = int(np.argmax(np.abs(free[:, 1])))  # a side wall (normal across the hallway)
        toward = -free[side]  # odometry frame = base frame at reset (the base does not turn: wz = 0)
        action = np.r_[np.zeros(7), 0.3 * toward / np.max(np.abs(toward)), 0.0]
        clearance0, _ = env.unwrapped.base_wall_clearance()
        for t in range(200):
            obs, r, term, trunc, info = env.step(action)
            if term:
                break
        assert info["failure_reason"] == "base_collision", (seed, info["failure_reason"])
        clearance, touch = env.unwrapped.base_wall_clearance()
        assert touch and clearance <= 0.0 < clearance0
        u = env.unwrapped
        g = u.data.contact.geom[:u.data.ncon]
        base, mech = u._idx.geom_is_base, u._idx.geom_is_mech
        assert not ((base[g[:, 0]] & mech[g[:, 1]]) | (base[g[:, 1]] & mech[g[:, 0]])).any()  # the wall, not the door


def test_arm_touching_a_wall_is_not_a_failure():
    """Arm-wall contacts are physical (as arm-mechanism contacts are): only the base's fail."""
    env = gym.make(HALLWAY, hallway_width=(1.6, 1.6), max_slip=10.0, max_contact_loss_steps=10**6,
                   max_force=np.inf, max_handle_speed=np.inf)
    obs, info = env.reset(seed=0)
    u = env.unwrapped
    m, d, r = u.model, u.data, u._idx.robot
    seg, free = info["wall_map"]["segments"], info["wall_map"]["free_normals"]
    sides = np.flatnonzero(np.abs(free[:, 1]) > 0.7)  # the side walls
    side = sides[np.argmin([-(free[i] @ seg[i, 0]) for i in sides])]  # the nearer one (base at the origin)
    toward = -free[side]  # base frame (= odometry frame at reset)
    q = np.array([np.arctan2(toward[1], toward[0]), 1.5, 0.0, -0.1, 0.0, 1.6, 0.0])  # arm stretched toward the wall
    d.qpos[r.arm_qpos] = q
    d.qpos[r.finger_qpos] = 0.04
    d.qvel[:] = 0.0
    d.act[m.actuator_actadr[r.arm_p_act]] = q  # the impedance holds the stretched arm
    obs, rew, term, trunc, info = env.step(np.zeros(10))
    wall, robot, base = u._idx.geom_is_wall, u._idx.geom_is_robot, u._idx.geom_is_base
    g = d.contact.geom[:d.ncon]
    arm_on_wall = ((robot[g[:, 0]] & ~base[g[:, 0]] & wall[g[:, 1]]) | (robot[g[:, 1]] & ~base[g[:, 1]] & wall[g[:, 0]])).any()
    assert arm_on_wall
    assert not term and info["failure_reason"] is None


# --------------------------------------------------------------------------- the policy with the map
def test_the_evaluation_runner_gives_the_policy_the_map_and_the_base_keeps_off_the_walls():
    """A narrow hallway (1.4-1.5 m; seed 8: the base follows the handle toward the hinge-side wall).
    Without the map the classical policy drives the base's corner onto the wall; with it (passed by
    the evaluation runner at reset) the base stays about its margin away."""
    import json

    from door_gym_lab.evaluate import EpisodeTask, classical_spec, run_episode
    from policies import ClassicalPolicy

    from door_gym.registration import _V1_RESET

    # seed 8 is a v1 scenario: with v2's reset (another arm posture) no seed of 0-29 brings the blind
    # base within 1 cm of a wall in 200 steps, so the test keeps v1's reset
    kwargs = {"hallway_width": [1.4, 1.5], **_V1_RESET}
    env = gym.make(HALLWAY, **kwargs)
    obs, info = env.reset(seed=8)
    pol = ClassicalPolicy.for_env(env, controller="c2")  # no set_wall_map: blind to the walls
    pol.reset()
    closest = np.inf
    for _ in range(200):
        obs, r, term, trunc, info = env.step(pol.predict(obs)[0])
        closest = min(closest, env.unwrapped.base_wall_clearance()[0])
        if term or trunc:
            break
    assert closest < 0.01
    task = EpisodeTask(classical_spec("c2"), "room_door", 0, 8, env_kwargs=json.dumps(kwargs), max_steps=200,
                       save_series=False, variant="Hallway")
    record, _ = run_episode(task)
    margin = pol.config.walls.margin
    assert record["base_wall_contact_steps"] == 0
    assert record["min_base_wall_clearance"] > margin - 0.01, record["min_base_wall_clearance"]


def test_wall_map_method_pickle_and_the_residual_wrapper():
    import pickle

    from door_gym.wrappers import ResidualWrapper

    env = gym.make(HALLWAY)
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.wall_map()
    with pytest.raises(RuntimeError, match="walls"):
        DoorEnv(family="room_door").wall_map()
    obs, info = env.reset(seed=4)
    assert_same(env.unwrapped.wall_map(), info["wall_map"])
    for _ in range(3):
        env.unwrapped.step(np.full(10, 0.01))
    clone = pickle.loads(pickle.dumps(env.unwrapped))  # the episode's walls travel with the env
    for _ in range(5):
        o1, r1, *_ = env.unwrapped.step(np.full(10, -0.02))
        o2, r2, *_ = clone.step(np.full(10, -0.02))
        assert_same(o1, o2)
        assert r1 == r2
    wrapped = ResidualWrapper(gym.make(HALLWAY))
    wrapped.reset(seed=4)
    walls = wrapped.base_policy._planners[0].splitter.walls
    assert walls is not None and len(walls) == len(info["wall_map"]["segments"])
    wrapped = ResidualWrapper(gym.make("door_gym/RoomDoor-v1"))  # no walls: the map is cleared
    wrapped.base_policy.set_wall_map(info["wall_map"])
    wrapped.reset(seed=4)
    assert wrapped.base_policy._planners[0].splitter.walls is None
