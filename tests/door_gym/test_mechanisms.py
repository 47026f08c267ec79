"""Tests of the procedural mechanisms (the package door_gym/model/mechanisms/)."""
import dataclasses
import math
import os
import sys

import mujoco
import numpy as np
import pytest

try:
    from door_gym.model import mechanisms as M
except ImportError:  # repository not installed: import from the checkout
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from door_gym.model import mechanisms as M

N_SAMPLES = 20


def _ids(model, desc):
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, desc.joint_name)
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, desc.handle_site_name)
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, desc.handle_body_name)
    assert min(jid, sid, bid) >= 0
    return jid, sid, bid, model.jnt_qposadr[jid]


def _all_params():
    out = []
    for fam in M.FAMILIES:
        out.append(M.nominal_params(fam))
        if fam == "cabinet_door":
            out.append(M.nominal_params(fam, mount="wall"))
        rng = np.random.default_rng(1234 + M.FAMILIES.index(fam))
        out += [M.sample_params(fam, rng) for _ in range(N_SAMPLES)]
    return out


ALL_PARAMS = _all_params()
POSE = (np.array([0.4, -0.3, 0.0]), 0.7)


@pytest.fixture(scope="module")
def built():
    return [(p, *M.build_mechanism_only_model(p, *POSE)) for p in ALL_PARAMS]


def test_families_and_names(built):
    assert M.FAMILIES == ("drawer", "sliding_door", "sliding_lid", "room_door", "dishwasher", "cabinet_door")
    for p, model, desc in built:
        _ids(model, desc)
        assert desc.handle_geom_name.endswith("handle_bar")
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, desc.handle_geom_name)
        assert model.geom_bodyid[gid] == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, desc.handle_body_name)
        assert desc.joint_type == ("slide" if p.family in M.SLIDE_FAMILIES else "hinge")
        assert desc.success_position == pytest.approx(p.joint_range[1] * p.success_fraction)
        for name in desc.fixed_geom_names + desc.moving_geom_names:
            g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            assert g >= 0 and model.geom_contype[g] == 1 and model.geom_conaffinity[g] == 1
        jid = _ids(model, desc)[0]
        assert model.jnt_limited[jid] and tuple(model.jnt_range[jid]) == pytest.approx(p.joint_range)
        mass = model.body_subtreemass[_ids(model, desc)[2]]
        assert mass == pytest.approx(p.panel_mass + p.handle_mass, rel=1e-6)


def test_rest_stable_no_warnings(built):
    for p, model, desc in built:
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        _, sid, _, qadr = _ids(model, desc)
        x0 = data.site_xpos[sid].copy()
        for _ in range(500):  # 1 s
            mujoco.mj_step(model, data)
        q = data.qpos[qadr]
        tol = 1e-3 if desc.joint_type == "slide" else math.radians(0.5)
        assert abs(q) < tol, (p.family, q, p)
        assert np.linalg.norm(data.site_xpos[sid] - x0) < 2e-3, p
        assert data.ncon == 0, (p.family, [(data.contact[i].geom1, data.contact[i].geom2) for i in range(data.ncon)])
        assert data.warning.number.sum() == 0, p


def test_sampling_deterministic_and_varied():
    for fam in M.FAMILIES:
        a = [M.sample_params(fam, np.random.default_rng(7)) for _ in range(2)]
        assert a[0] == a[1]
        b = M.sample_params(fam, np.random.default_rng(8))
        assert b != a[0]
        zero = M.sample_params(fam, np.random.default_rng(9), randomization=0.0)
        assert zero == M.nominal_params(fam)
        samples = [M.sample_params(fam, np.random.default_rng(s)) for s in range(40)]
        sides = {s.hinge_side for s in samples}
        if M.RANDOMIZATION[fam].flip_probability > 0:
            assert sides == {"left", "right"}
        assert any(s.spring_stiffness > 0 for s in samples) and any(s.spring_stiffness == 0 for s in samples)
        r = M.RANDOMIZATION[fam]
        for s in samples:
            assert r.damping[0] - 1e-9 <= s.damping <= r.damping[1] + 1e-9
            assert r.panel_mass[0] - 1e-9 <= s.panel_mass <= r.panel_mass[1] + 1e-9


def test_true_direction_matches_handle_motion(built):
    eps = 1e-5
    for p, model, desc in built:
        data = mujoco.MjData(model)
        _, sid, _, qadr = _ids(model, desc)
        for q in (0.0, 0.3 * desc.joint_range[1], 0.8 * desc.joint_range[1]):
            data.qpos[qadr] = q
            mujoco.mj_kinematics(model, data)
            d = M.true_direction_world(model, data, desc)
            x0 = data.site_xpos[sid].copy()
            assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-9)
            data.qpos[qadr] = q + eps
            mujoco.mj_kinematics(model, data)
            fd = (data.site_xpos[sid] - x0)
            fd /= np.linalg.norm(fd)
            assert float(fd @ d) > 0.999, (p.family, q, fd, d)
        # at rest the opening direction points toward the robot (+x of the root) or sideways for sliders
        data.qpos[qadr] = 0.0
        mujoco.mj_kinematics(model, data)
        d = M.true_direction_world(model, data, desc)
        root_x = np.array([math.cos(POSE[1]), math.sin(POSE[1]), 0.0])
        if p.family in ("sliding_door", "sliding_lid"):
            assert abs(d @ root_x) < 1e-9 and abs(d[2]) < 1e-9
        else:
            assert d @ root_x == pytest.approx(1.0)


def test_site_frame_convention(built):
    for p, model, desc in built:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        _, sid, _, _ = _ids(model, desc)
        R = data.site_xmat[sid].reshape(3, 3)
        yaw = POSE[1]
        root_x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        root_y = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        if p.family == "sliding_lid":
            np.testing.assert_allclose(R[:, 0], [0, 0, 1], atol=1e-9)
            # Nominal lid bar lies along the slide axis (root y), graspable from the robot's side.
            np.testing.assert_allclose(R[:, 1], root_y if p.handle_vertical else root_x, atol=1e-9)
        else:
            np.testing.assert_allclose(R[:, 0], root_x, atol=1e-9)
            np.testing.assert_allclose(R[:, 1], root_y, atol=1e-9)
            np.testing.assert_allclose(R[:, 2], [0, 0, 1], atol=1e-9)


def test_handle_site_position(built):
    for p, model, desc in built:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        _, sid, _, _ = _ids(model, desc)
        x = data.site_xpos[sid]
        if p.family == "sliding_lid":
            h = p.support_height + p.body_size[2] + M.GAP + p.panel_size[0] + p.handle_standoff + p.handle_radius
            assert x[2] == pytest.approx(h, abs=1e-9)
        else:
            assert x[2] == pytest.approx(p.handle_position[1], abs=1e-9)
            # the bar axis is standoff + radius in front of the closed face (root x = 0)
            rel = x - POSE[0]
            root_x = np.array([math.cos(POSE[1]), math.sin(POSE[1]), 0.0])
            assert rel @ root_x == pytest.approx(p.handle_standoff + p.handle_radius, abs=1e-9)
        np.testing.assert_allclose(
            x, POSE[0] + np.array([[math.cos(POSE[1]), -math.sin(POSE[1]), 0], [math.sin(POSE[1]), math.cos(POSE[1]), 0],
                                   [0, 0, 1]]) @ np.array(desc.handle_pos_root), atol=1e-9)
    assert M.nominal_params("drawer").handle_position[1] == 0.596
    assert M.nominal_params("room_door").handle_position == (0.7, 0.85)


def test_nominal_handle_clearance():
    for fam in M.FAMILIES:
        p = M.nominal_params(fam)
        assert p.handle_standoff >= 0.05
        assert 0.015 <= 2 * p.handle_radius <= 0.025


def test_force_along_true_direction_opens(built):
    force = 30.0
    for p, model, desc in built[:: 3]:
        data = mujoco.MjData(model)
        _, sid, bid, qadr = _ids(model, desc)
        for _ in range(int(2.0 / model.opt.timestep)):
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            d = M.true_direction_world(model, data, desc)
            F = force * d
            arm = data.site_xpos[sid] - data.xipos[bid]
            data.xfrc_applied[bid, :3] = F
            data.xfrc_applied[bid, 3:] = np.cross(arm, F)
            mujoco.mj_step(model, data)
            if data.qpos[qadr] >= desc.success_position:
                break
        assert data.qpos[qadr] >= desc.success_position, (p.family, data.qpos[qadr], p)
        assert M.opening_fraction(data.qpos[qadr], desc) >= p.success_fraction
        assert data.warning.number.sum() == 0


def test_opening_fraction():
    p = M.nominal_params("drawer")
    _, desc = M.build_mechanism_only_model(p, np.zeros(3), 0.0)
    assert M.opening_fraction(0.0, desc) == 0.0
    assert M.opening_fraction(0.24, desc) == pytest.approx(0.5)
    assert M.opening_fraction(1.0, desc) == 1.0
    assert M.opening_fraction(-0.01, desc) == 0.0


@pytest.mark.parametrize("field,value", [
    ("joint_range", (0.0, -0.3)),
    ("joint_range", (-0.1, 0.3)),
    ("family", "fridge"),
    ("damping", -1.0),
    ("panel_mass", 0.0),
    ("hinge_side", "up"),
    ("success_fraction", 1.5),
    ("handle_position", (5.0, 0.85)),
    ("mount", "wall"),
    ("handle_shape", "sphere"),
])
def test_invalid_params_raise(field, value):
    p = M.nominal_params("room_door")
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(p, **{field: value})


def test_unknown_family_raises():
    with pytest.raises(ValueError, match="family"):
        M.nominal_params("fridge")
    with pytest.raises(ValueError, match="family"):
        M.sample_params("fridge", np.random.default_rng(0))


def test_two_mechanisms_in_one_spec():
    spec = mujoco.MjSpec()
    d1 = M.add_mechanism(spec, M.nominal_params("drawer"), np.array([2.0, 0, 0]), 0.0, prefix="a/")
    d2 = M.add_mechanism(spec, M.nominal_params("room_door"), np.array([-2.0, 0, 0]), math.pi, prefix="b/")
    model = spec.compile()
    assert model.njnt == 2 and d1.joint_name != d2.joint_name


def test_families_are_data():
    """Every family is one FamilySpec: the family lists, ranges and nominal values derive from it."""
    from door_gym.model import mechanisms as M

    assert M.FAMILIES == tuple(M.FAMILY_SPECS)
    assert set(M.SLIDE_FAMILIES) | set(M.HINGE_FAMILIES) == set(M.FAMILIES)
    assert not set(M.SLIDE_FAMILIES) & set(M.HINGE_FAMILIES)
    for fam, spec in M.FAMILY_SPECS.items():
        assert M.randomization_ranges(fam) is spec.ranges
        p = M.nominal_params(fam)
        assert p.panel_size == tuple(spec.nominal["panel_size"])
        _, desc = M.build_mechanism_only_model(p)
        assert desc.joint_type == spec.joint and desc.handle_body_name.endswith(spec.moving_body)
        for mount in spec.mounts:
            M.nominal_params(fam, mount=mount)  # every declared mount builds
    with pytest.raises(ValueError, match="mount"):
        M.nominal_params("drawer", mount="wall")


def test_family_lists_are_derived_from_the_family_specs():
    from door_gym.model import mechanisms as M
    from door_gym.model import walls

    specs = M.FAMILY_SPECS
    assert M.TURN_HANDLE_FAMILIES == ("room_door", "cabinet_door")
    assert M.TURN_HANDLE_FAMILIES == tuple(f for f in specs if specs[f].turn_handles)
    assert walls.WALL_FAMILIES == M.WALL_FAMILIES == ("sliding_door", "room_door")
    assert walls.HALLWAY_FAMILIES == M.HALLWAY_FAMILIES == ("room_door",)
    # the thesis's order m1 ... m6 (the evaluation's tables)
    assert M.REPORT_ORDER == ("dishwasher", "drawer", "room_door", "sliding_door", "sliding_lid", "cabinet_door")
    assert M.THESIS_FAMILIES == M.REPORT_ORDER[:5]
    assert sorted(spec.symbol for spec in specs.values()) == [f"m{i}" for i in range(1, 7)]
