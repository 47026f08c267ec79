"""door_gym.perception: lidar and depth against analytic distances, noise, determinism, RGB, spaces, errors."""

import math
import pickle
from types import SimpleNamespace

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import door_gym  # noqa: F401  (registers the ids)
from door_gym.config import EnvConfig
from door_gym.env import DoorEnv
from door_gym.layout import OBS_SIZE
from door_gym.model.robot import ROBOT_GEOM_GROUP
from door_gym.model.scene import SceneIndices
from door_gym.perception import (DepthCameraConfig, Lidar, LidarConfig, RGBCameraConfig, WristDepth,
                                 lidar_points)

BASE_SIZE = (0.96, 0.79, 0.30)
WALL_X = 2.5  # the test wall's front face [m]


def _stub_scene(base_yaw=0.3, camera_distance=None):
    """A base body (yaw ``base_yaw``) with a chassis in the robot's geom group, a wall whose front
    face is the plane x = WALL_X, and a camera at (0, 0, 1) looking along +x (named like the
    robot's wrist camera). Returns an object with what the sensors read of an env."""
    spec = mujoco.MjSpec()
    base = spec.worldbody.add_body(name="base", pos=[0, 0, 0], quat=[math.cos(base_yaw / 2), 0, 0, math.sin(base_yaw / 2)])
    base.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.48, 0.395, 0.15], pos=[0, 0, 0.15], group=ROBOT_GEOM_GROUP)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 50.0, 5.0], pos=[WALL_X + 0.1, 0, 0.0])
    rot = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # columns x_cam, y_cam, z_cam
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, rot.ravel())
    spec.worldbody.add_camera(name="wrist_camera", pos=[0, 0, 1.0], quat=quat.tolist())
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    robot = SimpleNamespace(base_body=m.body("base").id, wrist_camera=m.camera("wrist_camera").id)
    return SimpleNamespace(model=m, data=d, _idx=SimpleNamespace(robot=robot), np_random=np.random.default_rng(0),
                           config=SimpleNamespace(robot=SimpleNamespace(base_size=BASE_SIZE)))


def test_lidar_ranges_equal_the_analytic_distance_to_a_wall_and_never_see_the_robot():
    yaw = 0.3
    env = _stub_scene(base_yaw=yaw)
    cfg = LidarConfig()
    ranges = Lidar(cfg, BASE_SIZE).observe(env)
    n = cfg.rays_per_scanner
    assert ranges.shape == (2 * n,) and n == 271
    far = cfg.lidar_range[1]
    for k, (mx, my, myaw) in enumerate(cfg.mounts(BASE_SIZE)):
        ox = math.cos(yaw) * mx - math.sin(yaw) * my  # the scanner's x in the world
        a = yaw + myaw + cfg.ray_angles()
        with np.errstate(divide="ignore"):
            expected = np.where(np.cos(a) > 1e-9, (WALL_X - ox) / np.cos(a), np.inf)
        expected = np.where(expected <= far, expected, far)
        np.testing.assert_allclose(ranges[k * n:(k + 1) * n], expected, atol=1e-5)
    # the rear scanner's outermost rays point forward through the chassis (group 2) and reach the wall
    assert (ranges[n:] < far).sum() > 20


def test_lidar_points_invert_the_scan():
    env = _stub_scene(base_yaw=0.0)
    cfg = LidarConfig()
    points, valid = lidar_points(Lidar(cfg, BASE_SIZE).observe(env), cfg, BASE_SIZE)
    assert valid[:cfg.rays_per_scanner].sum() > 100
    np.testing.assert_allclose(points[valid][:, 0], WALL_X, atol=1e-5)
    with pytest.raises(ValueError, match="lidar ranges must have shape"):
        lidar_points(np.zeros(5), cfg, BASE_SIZE)


def test_depth_is_the_z_depth_of_a_plane_facing_the_camera():
    env = _stub_scene()
    cfg = DepthCameraConfig(depth_range=(0.07, 4.0))
    depth = WristDepth(cfg).observe(env)
    assert depth.shape == (48, 64) and depth.dtype == np.float32
    np.testing.assert_allclose(depth, WALL_X, atol=1e-5)  # z-depth, not the ray's length
    far = WristDepth(DepthCameraConfig(depth_range=(0.07, 2.0))).observe(env)
    assert np.all(far == 0.0)  # beyond the range: no return


def test_pixel_rays_span_the_field_of_view():
    cfg = DepthCameraConfig(depth_width=4, depth_height=2, depth_fovy=math.radians(60))
    rays = cfg.pixel_rays().reshape(2, 4, 3)
    assert rays[0, 0, 1] > 0 > rays[1, 0, 1] and rays[0, 0, 0] < 0 < rays[0, 3, 0]  # row 0 at the top, x right
    f = 1.0 / math.tan(math.radians(30))  # half height (1 pixel) over the focal length
    assert math.atan2(rays[0, 0, 1], -rays[0, 0, 2]) == pytest.approx(math.atan(0.5 / f), rel=1e-9)


def test_robot_geoms_and_only_they_are_in_the_robot_group():
    env = DoorEnv(family="room_door", walls=True)
    env.reset(seed=0)
    idx = SceneIndices.from_model(env.model, env.mechanism)
    in_group = env.model.geom_group == ROBOT_GEOM_GROUP
    np.testing.assert_array_equal(in_group, idx.geom_is_robot)


def test_noise_off_by_default_and_seeded_scans_are_deterministic():
    kw = dict(perception=("lidar", "wrist_depth"))
    quiet = DoorEnv(**kw)
    obs, _ = quiet.reset(seed=3)
    again = [quiet._perception[i].observe(quiet) for i in range(2)]
    np.testing.assert_array_equal(obs["lidar"], again[0])  # noise-free: the same scan twice
    np.testing.assert_array_equal(obs["wrist_depth"], again[1])
    noisy = dict(kw, lidar_noise_std=0.02, lidar_dropout=0.1, depth_noise=0.01, depth_dropout=0.1)
    runs = []
    for _ in range(2):
        env = DoorEnv(**noisy)
        o, _ = env.reset(seed=3)
        o2, *_ = env.step(np.zeros(10))
        runs.append((o, o2))
    for key in ("lidar", "wrist_depth"):
        np.testing.assert_array_equal(runs[0][0][key], runs[1][0][key])
        np.testing.assert_array_equal(runs[0][1][key], runs[1][1][key])
        assert not np.array_equal(runs[0][0][key], obs[key])  # the noise is on
    far = LidarConfig().lidar_range[1]
    dropped = (runs[0][0]["lidar"] == far) & (obs["lidar"] < far)
    assert 0 < dropped.sum() < 0.25 * dropped.size


def test_perception_leaves_the_rest_of_the_episode_unchanged():
    """The sensors draw nothing without noise: proprioception, rewards and infos are those of the env without them."""
    a, b = DoorEnv(), DoorEnv(perception=("lidar", "wrist_depth"))
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(10):
        act = rng.uniform(-0.05, 0.05, 10)
        oa, ra, ta, *_ = a.step(act)
        ob, rb, tb, *_ = b.step(act)
        assert ra == rb and ta == tb
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
        if ta:
            break


def test_rgb_renders_headless():
    env = DoorEnv(perception=("rgb",), rgb_width=64, rgb_height=48)
    obs, _ = env.reset(seed=0)
    for key in ("head_rgb", "wrist_rgb"):
        img = obs[key]
        assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 5  # not a blank frame
        assert env.observation_space[key].contains(img)
    obs2, *_ = env.step(np.zeros(10))
    assert obs2["head_rgb"].shape == (48, 64, 3)
    clone = pickle.loads(pickle.dumps(env))  # the renderer is not pickled, it is rebuilt
    clone.reset(seed=0)
    env.close()


def test_observation_space_and_flat_rules():
    env = DoorEnv(perception=("lidar",), flat_obs=True)
    n = 2 * LidarConfig().rays_per_scanner
    assert env.observation_space.shape == (OBS_SIZE + n,)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    dict_env = DoorEnv(perception=("lidar",))
    dobs, _ = dict_env.reset(seed=0)
    np.testing.assert_array_equal(obs[OBS_SIZE:], dobs["lidar"])
    with pytest.raises(ValueError, match="flat_obs=True cannot hold images"):
        DoorEnv(perception=("wrist_depth",), flat_obs=True)
    assert EnvConfig(perception=["rgb", "lidar"]).perception == ("lidar", "rgb")  # canonical order


@pytest.mark.parametrize("kwargs, field", [
    ({"perception": ("sonar",)}, "perception"),
    ({"perception": "lidar"}, "perception"),
    ({"perception": ("lidar", "lidar")}, "perception"),
    ({"depth_width": 0}, "depth_width"),
    ({"depth_height": 2.5}, "depth_height"),
    ({"rgb_width": 1000}, "rgb_width"),
    ({"lidar_range": (-1.0, 10.0)}, "lidar_range"),
    ({"depth_range": (0.5, 0.1)}, "depth_range"),
    ({"lidar_resolution": 0.0}, "lidar_resolution"),
    ({"lidar_noise_std": -0.1}, "lidar_noise_std"),
    ({"depth_dropout": 1.0}, "depth_dropout"),
    ({"rgb_cameras": ("ceiling",)}, "rgb_cameras"),
    ({"lidar_mounts": ((0.0, 0.0),)}, "lidar_mounts"),
    ({"lidar": ("front",)}, "lidar must be a LidarConfig"),
])
def test_bad_perception_configuration_is_a_value_error_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        DoorEnv(**kwargs)


def test_check_env_with_the_sensors_on():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("door_gym/RoomDoorWall-v2", perception=("lidar", "wrist_depth", "rgb"), rgb_width=32, rgb_height=24)
    check_env(env.unwrapped, skip_render_check=True)
    flat = gym.make("door_gym/Drawer-v2", perception=("lidar",), flat_obs=True)
    check_env(flat.unwrapped)


def test_dm_env_adapter_covers_the_sensor_keys():
    from door_gym.dm_env_adapter import DmEnvAdapter

    env = DmEnvAdapter(gym.make("door_gym/Drawer-v2", perception=("lidar", "wrist_depth")), seed=0)
    spec = env.observation_spec()
    assert spec["wrist_depth"].shape == (48, 64) and spec["lidar"].shape == (542,)
    ts = env.reset()
    for key in ("lidar", "wrist_depth"):
        spec[key].validate(ts.observation[key])
    ts = env.step(np.zeros(10, np.float32))
    spec["lidar"].validate(ts.observation["lidar"])


def test_physics_unstable_observation_has_every_key():
    env = DoorEnv(perception=("lidar", "wrist_depth"))
    env.reset(seed=0)
    zero = env._zero_observation()
    assert set(zero) == set(env.observation_space.spaces)
    assert env.observation_space.contains(zero)


def test_depth_image_observation_is_an_sb3_image_space():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    from stable_baselines3.common.preprocessing import is_image_space

    from door_gym.wrappers import DepthImageObservation

    env = DepthImageObservation(gym.make("door_gym/Drawer-v2", action_mode="ee_velocity", perception=("wrist_depth",)),
                                obs_scale=True)
    assert is_image_space(env.observation_space["depth"]) and env.observation_space["state"].shape == (OBS_SIZE,)
    obs, _ = env.reset(seed=0)
    raw = env.unwrapped._perception[0].observe(env.unwrapped)
    np.testing.assert_array_equal(obs["depth"][..., 0], np.clip(np.rint(raw * 255 / 2.0), 0, 255).astype(np.uint8))
    sb3_check_env(env, warn=False)
    with pytest.raises(ValueError, match="needs a Dict observation with 'wrist_depth'"):
        DepthImageObservation(gym.make("door_gym/Drawer-v2"))
