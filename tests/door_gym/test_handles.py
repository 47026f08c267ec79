"""Lever and knob handles with a latch (door_gym.model.mechanisms) and the policy's unlatching."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import door_gym
from door_gym.config import EnvConfig
from door_gym.model.mechanisms import (TURN_HANDLE_FAMILIES, build_mechanism_only_model, handle_state, nominal_params,
                                       sample_params, sample_turn_handle)
from door_gym.oracle import OraclePolicy
from tests.env_helpers import run_oracle, check_random_action_health
from policies import ClassicalPolicy
from policies.config import UnlatchConfig
from policies.unlatch import HandleUnlatcher

HANDLE_IDS = ["door_gym/RoomDoorLever-v1", "door_gym/RoomDoorKnob-v1", "door_gym/CabinetDoorKnob-v1"]


def _params(family, kind, seed=0):
    rng = np.random.default_rng(seed)
    return sample_turn_handle(sample_params(family, rng, 1.0), kind, rng)


@pytest.mark.parametrize("family", TURN_HANDLE_FAMILIES)
@pytest.mark.parametrize("kind", ["lever", "knob"])
def test_latch_holds_the_panel_until_the_handle_is_turned(family, kind):
    p = _params(family, kind)
    model, desc = build_mechanism_only_model(p)
    data = mujoco.MjData(model)
    door = model.jnt_dofadr[model.joint(desc.joint_name).id]
    hq = model.jnt_qposadr[model.joint(desc.handle_joint_name).id]
    hd = model.jnt_dofadr[model.joint(desc.handle_joint_name).id]
    bolt = model.jnt_qposadr[model.joint(desc.bolt_joint_name).id]
    results = {}
    for turn in (0.0, 0.5 * p.latch_angle, 1.1 * p.latch_angle):
        mujoco.mj_resetData(model, data)
        for _ in range(1500):  # 3 s: a 20 N m opening torque, the handle held at `turn` by a PD torque
            data.qfrc_applied[:] = 0.0
            data.qfrc_applied[door] = 20.0
            data.qfrc_applied[hd] = 50.0 * (turn - data.qpos[hq]) - data.qvel[hd]
            mujoco.mj_step(model, data)
        results[turn] = (float(data.qpos[model.jnt_qposadr[model.joint(desc.joint_name).id]]), float(data.qpos[bolt]))
    (q0, b0), (qh, _), (q1, b1) = results.values()
    assert q0 < desc.latch_catch_opening and qh < desc.latch_catch_opening  # held by the bolt
    assert b0 > -0.1 * p.latch_throw  # the bolt stays out
    assert q1 > 1.0 and b1 < -p.latch_throw  # turned past the latch angle: retracted, the panel swings open


def test_handle_sampling_is_seeded_and_validated():
    a, b = _params("room_door", "lever", 3), _params("room_door", "lever", 3)
    assert a == b and a.handle_type == "lever"
    assert _params("room_door", "lever", 4) != a
    with pytest.raises(ValueError, match="handle_type"):
        sample_turn_handle(nominal_params("drawer"), "knob", np.random.default_rng(0))
    with pytest.raises(ValueError, match="handle_type"):
        nominal_params("drawer").replace(handle_type="lever")
    with pytest.raises(ValueError, match="handle_type"):
        EnvConfig(family="sliding_door", handle_type="knob")
    with pytest.raises(ValueError, match="handle_type"):
        EnvConfig(family="room_door", handle_type="crank")
    with pytest.raises(ValueError, match="latch_angle"):
        nominal_params("room_door").replace(handle_type="knob", latch_angle=3.0)


@pytest.mark.parametrize("env_id", HANDLE_IDS)
def test_handle_ids_check_env_seeding_and_info(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    o1, i1 = env.reset(seed=11)
    o2, i2 = env.reset(seed=11)
    for k in o1:
        np.testing.assert_array_equal(o1[k], o2[k])
    assert i1["latched"] is True and abs(i1["handle_angle"]) < 0.02 and i1["grasp_contacts"] == 2
    assert np.isclose(np.linalg.norm(i1["handle_axis_ee"]), 1.0)
    a = env.action_space.sample()
    _, _, _, _, info = env.step(a)
    assert {"handle_angle", "latched", "handle_axis_ee", "handle_lever_ee"} <= set(info)
    check_env(env.unwrapped, skip_render_check=True)


def test_bar_mechanisms_report_no_handle():
    env = gym.make("door_gym/RoomDoor-v1")
    _, info = env.reset(seed=0)
    assert info["latched"] is False and info["handle_angle"] == 0.0
    assert not np.any(info["handle_axis_ee"])


WALL_VARIANT_IDS = ["door_gym/RoomDoorWall-v1", "door_gym/SlidingDoorWall-v1", "door_gym/RoomDoorHallway-v1"]


@pytest.mark.parametrize("env_id", HANDLE_IDS + WALL_VARIANT_IDS)
def test_oracle_opens_every_variant(env_id):
    """It turns a latched handle about its true hinge first; it keeps the base clear of the walls."""
    env = gym.make(env_id, randomization=0.0)
    info = run_oracle(env, seed=0)
    assert info["is_success"], info["failure_reason"]


def _synthetic_run(torque_of_angle, steps=200, dt=0.05):
    """Drive the unlatcher with a handle whose torque about z depends on the commanded turn."""
    u = HandleUnlatcher(UnlatchConfig(enabled=True), dt)
    angle, cmds = 0.0, []
    for _ in range(steps):
        c, s = np.cos(angle), np.sin(angle)
        r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        cmd = u.step(np.zeros(3), np.array([0.0, 0.0, torque_of_angle(angle)]), r)
        cmds.append(cmd)
        if cmd.done:
            break
        angle += cmd.omega_ee[2] * dt
    return u, angle, cmds


def test_unlatcher_on_a_fixed_handle_tries_both_senses_and_returns():
    u, angle, cmds = _synthetic_run(lambda a: -200.0 * a)  # stiff: any turn is resisted
    assert u.result == "fixed"
    assert abs(angle) < 1e-6  # back where it started
    stages = [c.stage for c in cmds]
    assert "turn+" in stages and "turn-" in stages and len(cmds) < 20


def test_unlatcher_turns_a_free_handle_to_its_stop():
    stop = 0.8
    u, angle, _ = _synthetic_run(lambda a: -0.5 * a - (400.0 * (a - stop) if a > stop else 0.0))
    assert u.result == "released"
    assert stop - 0.02 < u.turned < stop + 0.1


def test_unlatcher_finds_the_free_sense():
    # a lever that only turns the negative way (its rest stop is at 0 on the positive side)
    u, angle, _ = _synthetic_run(lambda a: (-300.0 * a if a > 0 else 0.0) - (300.0 * (a + 0.7) if a < -0.7 else 0.0))
    assert u.result == "released" and u.turned < -0.6


def test_unlatcher_non_finite_input_finishes_without_raising():
    u = HandleUnlatcher(UnlatchConfig(enabled=True), 0.05)
    cmd = u.step(np.array([np.nan, 0, 0]), np.zeros(3), np.eye(3))
    assert cmd.done and u.result == "timeout" and np.all(cmd.omega_ee == 0)


@pytest.mark.parametrize("env_id,seed", [("door_gym/RoomDoorLever-v1", 2), ("door_gym/RoomDoorKnob-v1", 3)])
def test_classical_policy_unlatches_then_opens(env_id, seed):
    env = gym.make(env_id)
    obs, info = env.reset(seed=seed)
    policy = ClassicalPolicy.for_env(env)
    policy.reset()
    phases, latched = [], []
    while True:
        action, _ = policy.predict(obs)
        phases.append(policy.diagnostics["phase"])
        obs, r, term, trunc, info = env.step(action)
        latched.append(info["latched"])
        if term or trunc:
            break
    assert info["is_success"], info["failure_reason"]
    assert phases[0] == "unlatch" and "regular" in phases
    first_pull = phases.index("startup")
    assert not latched[first_pull]  # released before the pull starts
    assert policy._planners[0].unlatcher.result == "released"


def test_classical_policy_skips_unlatching_on_a_bar():
    env = gym.make("door_gym/Drawer-v1")
    obs, _ = env.reset(seed=0)
    policy = ClassicalPolicy.for_env(env)
    policy.reset()
    n = 0
    while policy._planners == [] or policy._planners[0].unlatching:
        action, _ = policy.predict(obs)
        obs, *_ = env.step(action)
        n += 1
        assert n < 20
    assert policy._planners[0].unlatcher.result == "fixed"


def test_any_variant_id_draws_each_variant_reproducibly():
    from gymnasium.utils.env_checker import check_env

    from door_gym.variants import AnyVariantDoorEnv, variant_overrides

    env = gym.make("door_gym/AnyVariant-v1")
    seen = set()
    for s in range(12):
        obs, info = env.reset(seed=s)
        seen.add(info["variant"])
        cfg = env.unwrapped.config
        assert info["family"] == cfg.family == variant_overrides("v1")[info["variant"]]["family"]
        assert ("wall_map" in info) == cfg.walls.enabled
        assert info["latched"] == (cfg.handle_type != "bar")
    assert len(seen) >= 4
    a, ia = env.reset(seed=5)
    b, ib = env.reset(seed=5)
    assert ia["variant"] == ib["variant"] and all(np.array_equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match="variants"):
        AnyVariantDoorEnv(variants=("door_gym/Drawer-v1",))
    check_env(AnyVariantDoorEnv(variants=("door_gym/RoomDoorKnob-v2", "door_gym/RoomDoorHallway-v2"), variant_version="v2"),
              skip_render_check=True)


@pytest.mark.parametrize("env_id", HANDLE_IDS + ["door_gym/AnyVariant-v1"])
def test_handle_ids_random_actions_no_nan_no_warning_and_bad_input(env_id):
    env = gym.make(env_id, max_force=np.inf, max_handle_speed=np.inf).unwrapped
    check_random_action_health(env, 2, 300)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan] + [0.0] * 9))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(9))
