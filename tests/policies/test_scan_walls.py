"""policies.scan_walls: line extraction from the base lidar, and the policy's walls from its own scan."""

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import door_gym  # noqa: F401  (registers the ids)
from door_gym.perception import LidarConfig
from policies import ClassicalPolicy
from policies.config import ClassicalPolicyConfig, ScanWallConfig, WallAvoidanceConfig
from policies.scan_walls import walls_from_points, walls_from_scan
from policies.walls import half_planes

FOOTPRINT = (0.96, 0.79)
BASE_SIZE = (0.96, 0.79, 0.30)


def _scan_of_segments(segments, origin=(0.48, 0.0), n=400, noise=0.0, seed=0):
    """Ranges of one 360 deg scanner at ``origin`` against wall segments (exact ray-segment hits)."""
    rng = np.random.default_rng(seed)
    angles = -math.pi + 2 * math.pi * np.arange(n) / n
    o = np.asarray(origin, float)
    pts, ok = np.zeros((n, 2)), np.zeros(n, bool)
    for i, a in enumerate(angles):
        u = np.array([math.cos(a), math.sin(a)])
        best = np.inf
        for p, q in segments:
            p, q = np.asarray(p, float), np.asarray(q, float)
            m = np.column_stack([u, p - q])
            if abs(np.linalg.det(m)) < 1e-12:
                continue
            t, s = np.linalg.solve(m, p - o)
            if t > 0 and 0 <= s <= 1:
                best = min(best, t)
        if np.isfinite(best):
            pts[i], ok[i] = o + (best + rng.normal(0, noise)) * u, True
    spacing = np.linalg.norm(pts - o, axis=1) * (2 * math.pi / n)
    return pts, ok, np.zeros(n, int), o[None], spacing


def _lines(wall_map):
    n, d = half_planes(wall_map)
    return sorted((round(float(a), 3), round(float(b), 3), round(float(c), 3)) for (a, b), c in zip(n, d))


def test_a_corner_gives_two_walls_with_their_free_sides():
    walls = [((1.5, -2.0), (1.5, 1.2)), ((1.5, 1.2), (-2.0, 1.2))]  # ahead (x = 1.5) and to the left (y = 1.2)
    wm = walls_from_points(*_scan_of_segments(walls), FOOTPRINT)
    n, d = half_planes(wm)
    assert len(d) == 2
    ahead = np.argmax(n[:, 0])
    # within 1 mm (the corner's sample joins one of the two pieces)
    np.testing.assert_allclose(n[ahead], [1, 0], atol=1e-3)
    assert d[ahead] == pytest.approx(1.5, abs=1e-3)
    np.testing.assert_allclose(n[1 - ahead], [0, 1], atol=1e-3)
    assert d[1 - ahead] == pytest.approx(1.2, abs=1e-3)
    np.testing.assert_allclose(-n, wm["free_normals"], atol=1e-12)  # free side: toward the scanner


def test_short_pieces_and_lines_through_the_base_are_not_walls():
    walls = [((1.5, -0.15), (1.5, 0.15)),  # a 0.3 m post: shorter than min_length
             ((0.2, 0.8), (0.2, 3.0))]     # a face whose line passes through the footprint
    wm = walls_from_points(*_scan_of_segments(walls), FOOTPRINT)
    assert wm["segments"].shape == (0, 2, 2)


def test_noisy_wall_is_found_within_the_noise():
    walls = [((1.2, -2.0), (1.2, 2.0))]
    wm = walls_from_points(*_scan_of_segments(walls, noise=0.01, n=720), FOOTPRINT)
    n, d = half_planes(wm)
    assert len(d) >= 1
    near = int(np.argmin(d))
    assert abs(d[near] - 1.2) < 0.03 and n[near][0] > math.cos(math.radians(3))


def test_the_same_wall_seen_twice_is_merged_keeping_the_nearer():
    walls = [((1.5, -2.0), (1.5, 2.0))]
    p1, ok1, _, o1, s1 = _scan_of_segments(walls, origin=(0.48, 0.0))
    p2, ok2, _, o2, s2 = _scan_of_segments([((1.52, -2.0), (1.52, 2.0))], origin=(-0.48, 0.0))
    wm = walls_from_points(np.vstack([p1, p2]), np.concatenate([ok1, ok2]), np.repeat([0, 1], len(p1)),
                           np.vstack([o1, o2]), np.concatenate([s1, s2]), FOOTPRINT)
    assert _lines(wm) == [(1.0, 0.0, 1.5)]


def test_scan_config_errors_name_the_field():
    with pytest.raises(ValueError, match="min_points"):
        ScanWallConfig(min_points=1)
    with pytest.raises(ValueError, match="split_tolerance"):
        ScanWallConfig(split_tolerance=0.0)
    with pytest.raises(ValueError, match="source"):
        WallAvoidanceConfig(source="camera")


def _first_step(source, perception=("lidar",), flat=False, hand_over_map=True):
    env = gym.make("door_gym/RoomDoorHallway-v2", perception=perception, flat_obs=flat)
    cfg = ClassicalPolicyConfig()
    cfg = dataclasses.replace(cfg, walls=dataclasses.replace(cfg.walls, source=source))
    policy = ClassicalPolicy.for_env(env, cfg)
    obs, info = env.reset(seed=11)
    policy.reset()
    if hand_over_map:
        policy.set_wall_map(info["wall_map"])
    action, _ = policy.predict(obs)
    return policy, info, obs, action


def test_policy_takes_its_walls_from_the_first_scan_and_they_match_the_map():
    policy, info, obs, _ = _first_step("auto")
    used = policy.wall_map_of(0)
    assert used is not None and used is not info["wall_map"]
    np.testing.assert_array_equal(used["segments"], walls_from_scan(obs["lidar"], LidarConfig(), BASE_SIZE)["segments"])
    n_map, d_map = half_planes(info["wall_map"])
    for n, d in zip(*half_planes(used)):  # every wall of the scan is a wall of the map (or the closed panel in front of it)
        match = (n_map @ n > math.cos(math.radians(3))) & (d_map - d > -0.01) & (d_map - d < 0.07)
        assert match.any(), (n, d)
    for n, d in zip(n_map, d_map):  # and every wall of the map is seen
        assert any(n @ m > math.cos(math.radians(3)) and abs(d - e) < 0.07 for m, e in zip(*half_planes(used)))


def test_wall_source_map_ignores_the_scan_and_scan_ignores_the_map():
    policy, info, _, _ = _first_step("map")
    assert policy.wall_map_of(0) is info["wall_map"]
    policy, _, _, _ = _first_step("scan", perception=(), hand_over_map=True)
    assert policy.wall_map_of(0) is None
    policy, _, _, _ = _first_step("auto", hand_over_map=False)
    assert policy.wall_map_of(0) is not None  # no set_wall_map call needed


def test_flat_observation_with_lidar_gives_the_same_action():
    _, _, _, a_dict = _first_step("auto")
    policy, _, obs, a_flat = _first_step("auto", flat=True)
    np.testing.assert_array_equal(a_dict, a_flat)
    with pytest.raises(ValueError, match="flat observation must have"):
        policy.predict(obs[:-3])
    with pytest.raises(ValueError, match="observation\\['lidar'\\] must have shape"):
        policy.reset()
        bad = dict(policy._as_dict(obs), lidar=np.zeros(7))
        policy.predict(bad)
