"""Walls in the base/arm split (policies.walls, issue 12): the rows, the clip, each splitter, the policy API."""

import dataclasses

import numpy as np
import pytest

from policies import ClassicalPolicy
from policies.config import ClassicalPolicyConfig, SplitterConfig, WallAvoidanceConfig
from policies.splitting import make_splitter
from policies.walls import WallConstraints, half_planes

FOOTPRINT = (0.96, 0.79)
CFG = WallAvoidanceConfig(margin=0.05, horizon=0.5)
Q = np.array([0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.8])
J = np.array([[0.0, 0.5, 0.0, -0.3, 0.0, 0.1, 0.0],
              [0.6, 0.0, 0.2, 0.0, 0.1, 0.0, 0.0],
              [0.0, -0.4, 0.0, 0.5, 0.0, 0.1, 0.0]])


def wall_ahead(gap: float, yaw: float = 0.0):
    """A wall whose face lies ``gap`` [m] beyond the base's front edge (+x of the base at the origin),
    in an odometry frame in which the base stands at (0, 0, yaw)."""
    c, s = np.cos(yaw), np.sin(yaw)
    x_face = FOOTPRINT[0] / 2 + gap
    a, b = np.array([x_face, -3.0]), np.array([x_face, 3.0])
    rot = np.array([[c, -s], [s, c]])
    return {"segments": np.array([[rot @ a, rot @ b]]), "free_normals": np.array([rot @ [-1.0, 0.0]])}


def splitter(controller: str, reference: bool = False):
    return make_splitter(ClassicalPolicyConfig(splitter=SplitterConfig(controller=controller)), reference=reference)


MOBILE = [("c2", False), ("c2", True), ("c3", False), ("c4", False)]


def test_half_planes_and_bounds_in_the_base_frame():
    n, d = half_planes(wall_ahead(0.3))
    np.testing.assert_allclose(n, [[1.0, 0.0]])
    np.testing.assert_allclose(d, [0.48 + 0.3])
    w = WallConstraints(wall_ahead(0.3), FOOTPRINT, CFG)
    nb, u = w.bounds([0.0, 0.0, 0.0])
    np.testing.assert_allclose(u, [(0.3 - 0.05) / 0.5])  # slack / horizon
    # the base moved 0.1 toward the wall and turned 90 deg: the wall is now to its right (-y),
    # the footprint's half width (0.395) faces it
    nb, u = w.bounds([0.1, 0.0, np.pi / 2])
    np.testing.assert_allclose(nb, [[0.0, -1.0]], atol=1e-12)
    np.testing.assert_allclose(u, [(0.78 - 0.1 - 0.395 - 0.05) / 0.5])


@pytest.mark.parametrize("seed", range(5))
def test_delta_rows_equal_the_base_velocity_bound(seed):
    """G Delta <= h  <=>  n_b . (v_des - lam Delta) <= u, for both signs of lambda."""
    rng = np.random.default_rng(seed)
    w = WallConstraints(wall_ahead(0.2, yaw=rng.uniform(-1, 1)), FOOTPRINT, CFG)
    nb, u = w.bounds(rng.normal(size=3) * 0.1)
    for lam in (0.3, -0.4, 0.06):
        v_des = rng.normal(size=2) * 0.1
        con = w.delta_constraint(nb, u, v_des, lam)
        for delta in rng.normal(size=(50, 2)) * 0.3:
            rows = con.G @ delta <= con.h
            base = nb @ (v_des - lam * delta) <= u
            np.testing.assert_array_equal(rows, base)
    assert w.delta_constraint(nb, u, v_des, 0.01) is None  # |lambda| < min_lambda: clip only


def test_clip_cuts_only_the_component_toward_the_walls():
    nb = np.array([[1.0, 0.0], [0.0, -1.0]])
    u = np.array([0.02, -0.01])  # toward +x at most 0.02; the second wall (at -y) needs +0.01 away
    v = WallConstraints.clip(nb, u, [0.1, -0.05])
    np.testing.assert_allclose(v, [0.02, 0.01])
    np.testing.assert_allclose(WallConstraints.clip(nb, u, [-0.1, 0.3]), [-0.1, 0.3])  # away: untouched
    # contradicting bounds (wedged between two opposite walls inside their margins): stop
    np.testing.assert_allclose(WallConstraints.clip(np.array([[0.0, 1.0], [0.0, -1.0]]), np.array([-0.01, -0.01]),
                                                    [0.05, 0.05]), [0.0, 0.0])


@pytest.mark.parametrize("controller, reference", MOBILE)
@pytest.mark.parametrize("gap", [0.06, 0.02])  # 1 cm of slack; already 3 cm inside the margin
def test_the_split_never_commands_the_base_through_a_wall(controller, reference, gap):
    """A wall right next to the base, v_des straight at it: the base's velocity toward the wall is at
    most what the margin allows (slack / horizon; negative inside the margin), the arm takes the rest."""
    sp = splitter(controller, reference)
    v_des = np.array([0.1, 0.02, 0.01])
    free = sp.split(v_des, np.array([0.7, 0.0, 0.8]), J, Q, 0.1)
    assert free.v_base_base[0] > 0.05  # without the wall the base would drive into it
    sp.walls = WallConstraints(wall_ahead(gap), FOOTPRINT, CFG)
    for yaw, p_ee in ((0.0, [0.7, 0.0, 0.8]), (0.4, [0.3, 0.2, 0.8]), (-0.3, [8.0, 0.0, 0.8])):
        res = sp.split(v_des, np.array(p_ee), J, Q, 0.1, base_pose=np.array([0.0, 0.0, yaw]))
        nb, u = sp.walls.bounds([0.0, 0.0, yaw])
        assert nb[0] @ res.v_base_base[:2] <= u[0] + 1e-7, (res.status, res.v_base_base, u)
        np.testing.assert_allclose(res.v_arm_base + res.v_base_base, v_des, atol=1e-12)  # eq. 5.7 still holds
        assert res.ok and res.v_base_base[2] == 0.0


@pytest.mark.parametrize("controller, reference", MOBILE)
def test_feasible_wall_rows_are_solved_inside_the_problem(controller, reference):
    """With a large lambda (EE far from the base) the rows can be met by Delta within beta |v|: the
    splitter's own problem satisfies them (no relaxation, no clip) and the backends agree."""
    sp, ref = splitter(controller, reference), splitter("c2", reference=True)
    walls = WallConstraints(wall_ahead(0.085), FOOTPRINT, CFG)  # u = 0.07 m/s toward the wall
    sp.walls = ref.walls = walls
    v_des, p_ee, pose = np.array([0.1, 0.0, 0.0]), np.array([10.0, 0.0, 0.8]), np.zeros(3)
    res = sp.split(v_des, p_ee, J, Q, 0.1, base_pose=pose)
    nb, u = walls.bounds(pose)
    assert res.status == "solved", res.status
    assert nb[0] @ res.v_base_base[:2] <= u[0] + 1e-6
    assert nb[0] @ res.v_base_base[:2] == pytest.approx(u[0], abs=1e-4)  # the row is active
    if controller == "c2":  # same QP: the same optimum as the SLSQP reference
        np.testing.assert_allclose(res.delta, ref.split(v_des, p_ee, J, Q, 0.1, base_pose=pose).delta, atol=1e-5)


@pytest.mark.parametrize("controller", ["c1", "c2", "c3", "c4"])
def test_no_walls_is_the_plain_split_bit_for_bit(controller):
    rng = np.random.default_rng(3)
    a, b = splitter(controller), splitter(controller)
    for _ in range(20):
        v_des, p = rng.normal(size=3) * 0.1, np.r_[rng.uniform(0.2, 0.9, 2), 0.8]
        ra = a.split(v_des, p, J, Q, 0.08)
        rb = b.split(v_des, p, J, Q, 0.08, base_pose=rng.normal(size=3))  # a pose without walls changes nothing
        for f in ("v_arm_base", "v_base_base", "delta"):
            np.testing.assert_array_equal(getattr(ra, f), getattr(rb, f))
        assert ra.status == rb.status and ra.lam == rb.lam


def test_policy_set_wall_map_api():
    pol = ClassicalPolicy()
    pol.set_wall_map(wall_ahead(0.1), env_index=2)  # batched: grows to 3 envs
    assert pol._planners[2].splitter.walls is not None and pol._planners[0].splitter.walls is None
    pol.reset()
    assert pol._planners[2].splitter.walls is not None  # the map belongs to the env: kept across reset
    pol.set_wall_map(None, env_index=2)
    assert pol._planners[2].splitter.walls is None
    pol.set_wall_map({"segments": np.zeros((0, 2, 2)), "free_normals": np.zeros((0, 2))})
    assert pol._planners[0].splitter.walls is None  # an empty map is no map
    off = ClassicalPolicy(dataclasses.replace(ClassicalPolicyConfig(), walls=WallAvoidanceConfig(enabled=False)))
    off.set_wall_map(wall_ahead(0.1))
    assert off._planners[0].splitter.walls is None
    for bad, match in (({"segments": np.zeros((1, 3))}, "wall_map"),
                       ({"segments": np.zeros((1, 2, 2)), "free_normals": np.zeros((1, 2))}, "non-zero"),
                       ({"segments": np.full((1, 2, 2), np.nan), "free_normals": np.ones((1, 2))}, "finite"),
                       ("walls", "mapping")):
        with pytest.raises(ValueError, match=match):
            pol.set_wall_map(bad)
    with pytest.raises(ValueError, match="env_index"):
        pol.set_wall_map(None, env_index=-1)


@pytest.mark.parametrize("kwargs, match", [(dict(margin=-0.01), "margin"), (dict(horizon=0.0), "horizon"),
                                           (dict(min_lambda=1.0), "min_lambda"), (dict(enabled="yes"), "enabled")])
def test_wall_avoidance_config_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        WallAvoidanceConfig(**kwargs)
