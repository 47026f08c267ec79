"""v1 of the environment: misalignment with a world meaning, controlled-opening success (force and
speed limits), stiff end stops, observations inside their space, headless conformance, bad input."""

import dataclasses

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import door_gym
from door_gym.config import ResetConfig
from door_gym.env import FAILURE_REASONS, DoorEnv
from door_gym.model.end_stops import END_STOP_SOLIMP, END_STOP_SOLREF
from door_gym.model.mechanisms import FAMILIES, add_mechanism, nominal_params
from policies import ClassicalPolicy
from policies.config import ClassicalPolicyConfig, ForceRegulationConfig, UnlatchConfig

#: the shipped pipeline without its unlatching phase and compliance terms: the slam below scales the
#: pull, not a x30 turn of the hand on a bar or a x30 reaction to the force (those only lose the
#: grasp, whatever the limits)
PULL_ONLY = ClassicalPolicyConfig(unlatch=UnlatchConfig(enabled=False),
                                  force=ForceRegulationConfig(lateral_gain=0.0, torque_gain=0.0))


def _minus_z_ee_world(env):
    d, idx = env.unwrapped.data, env.unwrapped._idx
    return -d.site_xmat[idx.robot.grasp_site].reshape(3, 3)[:, 2]


# ----------------------------------------------------------------- misalignment
@pytest.mark.parametrize("family", ["sliding_door", "sliding_lid"])
def test_positive_misalignment_turns_the_pull_toward_the_opening_side(family):
    env = DoorEnv(family=family)
    for seed in range(6):  # the finger flip is drawn per reset: the sign must hold for both flips
        for phi in (0.5, -0.5):
            _, info = env.reset(seed=seed, options={"misalignment": phi})
            along = float(_minus_z_ee_world(env) @ info["true_direction_world"])
            assert info["misalignment"] == pytest.approx(phi) and info["misalignment_side"] == "opening"
            assert np.sign(along) == np.sign(phi), (seed, phi, along)
            assert abs(along) == pytest.approx(np.sin(0.5), abs=0.02)


def test_positive_misalignment_turns_a_room_door_pull_toward_the_hinge():
    env = DoorEnv(family="room_door")
    for seed in range(6):
        for phi in (0.5, -0.5):
            _, info = env.reset(seed=seed, options={"misalignment": phi})
            u, d = env.unwrapped, env.unwrapped.data
            jid = u._idx.mech_joint
            to_hinge = d.xanchor[jid] - d.site_xpos[u._idx.handle_site]
            to_hinge -= (to_hinge @ d.xaxis[jid]) * d.xaxis[jid]
            assert info["misalignment_side"] == "hinge"
            assert np.sign(_minus_z_ee_world(env) @ to_hinge) == np.sign(phi)


@pytest.mark.parametrize("side, sign", [("open", 1.0), ("closed", -1.0)])
def test_one_sided_misalignment_draws(side, sign):
    env = DoorEnv(family="sliding_lid", misalignment_side=side)
    for seed in range(5):
        _, info = env.reset(seed=seed)
        along = float(_minus_z_ee_world(env) @ info["true_direction_world"])
        assert np.sign(info["misalignment"]) == sign and np.sign(along) == sign


def test_two_sided_draw_is_the_default():
    assert ResetConfig().misalignment_side == "both"
    signs = {np.sign(DoorEnv(family="drawer").reset(seed=s)[1]["misalignment"]) for s in range(12)}
    assert signs == {-1.0, 1.0}


# ---------------------------------------------------------- controlled opening
def _run(env, seed, act):
    obs, info = env.reset(seed=seed)
    for t in range(400):
        obs, r, term, trunc, info = env.step(act(obs, t))
        if term or trunc:
            break
    return info


@pytest.mark.parametrize("family", ["drawer", "sliding_lid", "dishwasher"])
def test_slamming_does_not_succeed(family):
    """The shipped policy's action scaled x30 (clipped) yanks the mechanism open: v0 counted that
    as success within ~12 steps; v1 ends it as a failure (speed, force or the grasp)."""
    env = DoorEnv(family=family)
    for seed in range(3):
        pol = ClassicalPolicy(PULL_ONLY, controller="c2")
        pol.reset()
        info = _run(env, seed, lambda o, t: np.clip(30.0 * pol.predict(o)[0], -1, 1))
        assert not info["is_success"], (seed, info["opening_fraction"])
        assert info["failure_reason"] in FAILURE_REASONS


def test_disabled_limits_let_the_slam_through():
    """The same slam with the limits switched off opens the drawer: the limits, not the slam
    itself failing, are what stops it above."""
    env = DoorEnv(family="drawer", max_force=np.inf, max_handle_speed=np.inf)
    pol = ClassicalPolicy(PULL_ONLY, controller="c2")
    pol.reset()
    info = _run(env, 0, lambda o, t: np.clip(30.0 * pol.predict(o)[0], -1, 1))
    assert info["is_success"] and info["peak_handle_speed"] > 0.5


def test_force_limit_terminates_with_excessive_force():
    env = DoorEnv(family="drawer", max_force=5.0)
    info = _run(env, 0, lambda o, t: np.r_[np.zeros(7), -0.05, 0.0, 0.0])  # base backs off, hand pulls
    assert info["failure_reason"] == "excessive_force" and info["peak_force"] > 5.0
    assert not info["is_success"]


def test_shipped_policy_opens_a_drawer_within_the_limits():
    env = DoorEnv(family="drawer")
    pol = ClassicalPolicy(controller="c2")
    pol.reset()
    info = _run(env, 0, lambda o, t: pol.predict(o)[0])
    assert info["is_success"], info["failure_reason"]
    assert 0 < info["peak_force"] <= env.config.safety.max_force
    assert 0 < info["peak_handle_speed"] <= env.config.safety.max_handle_speed


# ------------------------------------------------------------------- end stops
def _stop_yield(family: str, force: float, end: str) -> float:
    """Penetration [m, at the handle] of the joint past its limit under a steady push there."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    desc = add_mechanism(spec, nominal_params(family), np.zeros(3), 0.0)
    m = spec.compile()
    d = mujoco.MjData(m)
    jid = m.joint(desc.joint_name).id
    qadr, dof = m.jnt_qposadr[jid], m.jnt_dofadr[jid]
    lo, hi = m.jnt_range[jid]
    d.qpos[qadr] = lo if end == "closed" else hi
    sid, bid = m.site(desc.handle_site_name).id, m.body(desc.handle_body_name).id
    jp = np.zeros((3, m.nv))
    sign = -1.0 if end == "closed" else 1.0
    for _ in range(1500):  # 3 s: settled
        mujoco.mj_forward(m, d)
        mujoco.mj_jacSite(m, d, jp, None, sid)
        lever = np.linalg.norm(jp[:, dof])
        f = sign * force * jp[:, dof] / lever
        d.xfrc_applied[bid, :3] = f
        d.xfrc_applied[bid, 3:] = np.cross(d.site_xpos[sid] - d.xipos[bid], f)
        mujoco.mj_step(m, d)
    past = (lo - d.qpos[qadr]) if end == "closed" else (d.qpos[qadr] - hi)
    return float(past * lever)


@pytest.mark.parametrize("family", FAMILIES)
def test_end_stops_yield_under_a_millimetre_at_100_n(family):
    for end in ("closed", "open"):
        y = _stop_yield(family, 100.0, end)
        assert 0.0 <= y < 0.5e-3, (family, end, y)   # v0: lid 67 mm, sliding door 1.7 mm


def test_every_joint_limit_uses_the_stiff_stop():
    env = DoorEnv(family="sliding_lid")
    env.reset(seed=0)
    m = env.unwrapped.model
    limited = np.flatnonzero(m.jnt_limited)
    assert len(limited) >= 7 + 2 + 1
    np.testing.assert_allclose(m.jnt_solref[limited], np.tile(END_STOP_SOLREF, (len(limited), 1)))
    np.testing.assert_allclose(m.jnt_solimp[limited], np.tile(END_STOP_SOLIMP, (len(limited), 1)))


# ----------------------------------------------------------- observation space
@pytest.mark.slow
def test_observations_stay_inside_the_space_random_and_policy():
    """10^4 steps of random actions and of the classical policy, all families."""
    env = gym.make(door_gym.FAMILY_TO_ID["drawer"].replace("Drawer", "AnyMechanism"))
    rng = np.random.default_rng(0)
    steps, episode = 0, 0
    while steps < 10_000:
        obs, _ = env.reset(seed=episode)
        assert env.observation_space.contains(obs)
        pol = ClassicalPolicy(controller="c2") if episode % 2 else None
        if pol is not None:
            pol.reset()
        scale = (0.05, 0.3, 1.0)[episode % 3]
        for _ in range(400):
            a = pol.predict(obs)[0] if pol is not None else rng.uniform(-scale, scale, 10).astype(np.float32)
            obs, _, term, trunc, _ = env.step(a)
            steps += 1
            bad = {k: v for k, v in obs.items() if not env.observation_space[k].contains(v)}
            assert not bad, (episode, bad)
            if term or trunc:
                break
        episode += 1


# --------------------------------------------------------- headless conformance
def test_check_env_with_the_render_check_headless(monkeypatch):
    from gymnasium.utils.env_checker import check_env

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make(door_gym.FAMILY_TO_ID["cabinet_door"], width=64, height=48)
    assert env.metadata["render_modes"] == ["rgb_array"]
    check_env(env.unwrapped)  # render check on: renders rgb_array, skips the display-less "human"


def test_human_render_without_a_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="no display"):
        gym.make(door_gym.FAMILY_TO_ID["drawer"], render_mode="human")


def test_mujoco_env_conventions():
    env = gym.make(door_gym.FAMILY_TO_ID["drawer"], control_dt=0.02)
    u = env.unwrapped
    assert u.dt == pytest.approx(0.02)
    assert isinstance(u.model, mujoco.MjModel) and isinstance(u.data, mujoco.MjData)  # before reset
    assert u.metadata["render_fps"] == int(round(1.0 / u.dt))
    m0 = u.model
    env.reset(seed=0)
    assert u.model is not m0 and u.data.time == 0.0
    t0 = u.data.time
    env.step(np.zeros(10))
    assert u.data.time - t0 == pytest.approx(u.dt)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("options, match", [
    ({"famliy": "drawer"}, "famliy"),
    ("drawer", "options must be a dict"),
    ({"misalignment": "big"}, "misalignment"),
    ({"misalignment": 3.0}, "misalignment"),
    ({"family": "window"}, "family"),
    ({"mechanism": {"family": "drawer"}}, "mechanism"),
    ({"family": "drawer", "mechanism": nominal_params("room_door")}, "mechanism"),
])
def test_bad_reset_options_raise_value_error(options, match):
    env = DoorEnv(family="any")
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize("kwargs, match", [
    ({"flat_obs": "no"}, "flat_obs"),
    ({"flat_obs": 1}, "flat_obs"),
    ({"width": 0}, "width"),
    ({"height": -5}, "height"),
    ({"width": 64.5}, "width"),
    ({"control_dt": "0.1"}, "control_dt"),
    ({"grasp_force": "70"}, "grasp_force"),
    ({"max_force": 0.0}, "max_force"),
    ({"misalignment_side": "left"}, "misalignment_side"),
    ({"misalignment": "45deg"}, "misalignment"),
])
def test_bad_constructor_arguments_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DoorEnv(family="drawer", **kwargs)
