"""door_gym.actions: the joint and ee action modes (spaces, differential IK, limits, conformance)."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

import door_gym
from door_gym.actions import EEVelocityConfig, saturated_dls
from door_gym.env import DoorEnv
from door_gym.model.panda import PANDA_Q_MAX, PANDA_Q_MIN
from tests.env_helpers import assert_same

MODES = ("joint_velocity", "ee_velocity")


def _rollout(env, seed, n=25, scale=1.0):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(scale * rng.uniform(-1, 1, env.action_space.shape))
        out.append((obs, r, info["failure_reason"]))
        if term or trunc:
            break
    return out


def test_action_spaces_of_both_modes():
    assert DoorEnv().action_space.shape == (10,)
    env = DoorEnv(action_mode="ee_velocity")
    assert env.action_space.shape == (9,) and env.action_space.dtype == np.float32
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(9,\)"):
        env.step(np.zeros(10))


@pytest.mark.parametrize("mode", MODES)
def test_gymnasium_and_sb3_check_env_in_both_modes(mode):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(DoorEnv(family="drawer", action_mode=mode, render_mode="rgb_array", width=64, height=48))
    sb3_check_env(DoorEnv(family="sliding_lid", action_mode=mode, flat_obs=True), warn=True)


@pytest.mark.parametrize("mode", MODES)
def test_same_seed_same_trajectory_in_both_modes(mode):
    a = _rollout(gym.make("door_gym/AnyMechanism-v2", action_mode=mode), 3, scale=0.3)
    b = _rollout(gym.make("door_gym/AnyMechanism-v2", action_mode=mode), 3, scale=0.3)
    assert_same(a, b)


def test_ee_mode_pickles_and_continues_identically():
    env = DoorEnv(family="room_door", action_mode="ee_velocity")
    env.reset(seed=4)
    for _ in range(3):
        env.step(np.full(9, 0.3))
    copy = pickle.loads(pickle.dumps(env))
    a = [env.step(np.full(9, -0.2))[0] for _ in range(3)]
    b = [copy.step(np.full(9, -0.2))[0] for _ in range(3)]
    assert_same(a, b)


def test_ee_twist_moves_the_hand_as_commanded_in_free_space():
    """Without the mechanism's constraint (the weld off, the grasp's friction removed by opening the
    fingers is not possible here, so: a small twist along the drawer's free axis) the hand's
    measured velocity follows the command in the base frame: a +x command of 0.5 moves the TCP by
    ~0.05 m/s along the base's x."""
    env = DoorEnv(family="drawer", action_mode="ee_velocity", randomization=0.0)
    obs, _ = env.reset(seed=0, options={"misalignment": 0.0})
    p0 = obs["ee_pos_base"].copy()
    a = np.zeros(9)
    a[0] = -0.5  # pull: toward the base, the drawer's free direction
    for _ in range(20):
        obs, *_ = env.step(a)
    moved = obs["ee_pos_base"] - p0
    assert -0.06 < moved[0] < -0.03, moved  # 20 steps x 0.05 s x 0.05 m/s = 0.05 m, minus the start-up lag
    assert np.abs(moved[1:]).max() < 0.01, moved


def test_odometry_twist_compensates_the_base_and_base_twist_does_not():
    """twist_frame="odometry": for a base command alone the arm's joint velocities cancel what the
    base does to the hand (J_arm qdot + J_base v_base = 0: the hand stays put in the world);
    "base": the arm does nothing (the base carries the hand)."""
    import mujoco

    for frame in ("odometry", "base"):
        env = DoorEnv(family="drawer", action_mode="ee_velocity", twist_frame=frame)
        env.reset(seed=1)
        base_cmd = np.array([0.05, -0.08, 0.15])  # base frame vx, vy [m/s], wz [rad/s]
        qdot = env._action.joint_velocity(env, np.zeros(6), base_cmd)
        jac = np.zeros((6, env.model.nv))
        mujoco.mj_jacSite(env.model, env.data, jac[:3], jac[3:], env._idx.robot.grasp_site)
        yaw = env.data.qpos[env._idx.robot.base_qpos][2]
        c, s_ = np.cos(yaw), np.sin(yaw)
        vb = np.array([c * base_cmd[0] - s_ * base_cmd[1], s_ * base_cmd[0] + c * base_cmd[1], base_cmd[2]])
        hand = jac[:, env._idx.robot.arm_dof] @ qdot + jac[:, env._idx.robot.base_dof] @ vb
        if frame == "odometry":
            carried = np.linalg.norm(jac[:, env._idx.robot.base_dof] @ vb)
            # damped least squares (lambda 0.05 m): within a few per cent of exact away from singularities
            assert np.linalg.norm(hand) < 0.05 * carried, (hand, carried)
            assert np.abs(qdot).max() > 0.05
        else:
            np.testing.assert_array_equal(qdot, 0.0)


def test_saturated_dls_solves_exactly_inside_the_box_and_respects_it_outside():
    rng = np.random.default_rng(0)
    jac = rng.normal(size=(6, 7))
    v = rng.normal(size=6) * 0.1
    big = np.full(7, 100.0)
    q = saturated_dls(jac, v, -big, big, 0.0)
    np.testing.assert_allclose(jac @ q, v, atol=1e-9)
    lo, hi = np.full(7, -0.05), np.full(7, 0.05)
    q = saturated_dls(jac, 20 * v, lo, hi, 1e-4)
    assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)
    # the bounds as lists of floats (what the ee controller passes) give the same numbers
    np.testing.assert_array_equal(saturated_dls(jac, 20 * v, lo.tolist(), hi.tolist(), 1e-4), q)
    np.testing.assert_array_equal(saturated_dls(jac, v, (-big).tolist(), big.tolist(), 0.0),
                                  saturated_dls(jac, v, -big, big, 0.0))


def test_ee_mode_keeps_the_joints_inside_their_margins_under_random_actions():
    env = DoorEnv(family="cabinet_door", action_mode="ee_velocity", max_force=np.inf, max_handle_speed=np.inf,
                  max_slip=1.0, max_contact_loss_steps=10**6)
    margin = env.config.ee.joint_limit_margin
    rng = np.random.default_rng(2)
    env.reset(seed=2)
    for _ in range(300):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 9))
        q = obs["arm_qpos"]
        assert np.all(q > PANDA_Q_MIN + 0.5 * margin) and np.all(q < PANDA_Q_MAX - 0.5 * margin)
        assert info["failure_reason"] != "physics_unstable"
        assert all(w.number == 0 for w in env.data.warning)
        if term or trunc:
            env.reset(seed=int(rng.integers(1000)))


@pytest.mark.slow
@pytest.mark.parametrize("mode", MODES)
def test_observations_stay_in_the_observation_space_for_ten_thousand_steps(mode):
    env = gym.make("door_gym/AnyMechanism-v2", action_mode=mode, flat_obs=True)
    space = env.observation_space
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    for _ in range(10_000):
        assert space.contains(obs), obs
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        if term or trunc:
            obs, _ = env.reset()


@pytest.mark.parametrize("mode", MODES)
def test_dm_env_adapter_episode_in_both_modes(mode):
    from door_gym.dm_env_adapter import make_dm_env

    env = make_dm_env("door_gym/Drawer-v2", seed=0, action_mode=mode, max_episode_steps=5)
    spec = env.action_spec()
    assert spec.shape == ((9,) if mode == "ee_velocity" else (10,))
    ts = env.reset()
    n = 0
    while not ts.last():
        ts = env.step(np.zeros(spec.shape, spec.dtype))
        n += 1
    assert n == 5 and ts.discount == 1.0


def test_bad_action_configuration_raises_value_errors_naming_the_field():
    with pytest.raises(ValueError, match="action_mode"):
        DoorEnv(action_mode="torque")
    with pytest.raises(ValueError, match="action_scale"):
        DoorEnv(action_scale=0.0)
    with pytest.raises(ValueError, match="action_scale"):
        DoorEnv(action_scale=-1.0)
    with pytest.raises(ValueError, match="max_linear_speed"):
        EEVelocityConfig(max_linear_speed=0.0)
    with pytest.raises(ValueError, match="twist_frame"):
        DoorEnv(action_mode="ee_velocity", twist_frame="world")
    with pytest.raises(ValueError, match="max_base_speed"):
        DoorEnv(action_mode="ee_velocity", max_base_speed=5.0)
    with pytest.raises(ValueError, match="sensors must be a SensorConfig"):
        gym.make("door_gym/Drawer-v2", sensors=("lidar",))
    with pytest.raises(ValueError, match="ee must be a EEVelocityConfig"):
        DoorEnv(ee={"max_linear_speed": 0.1})


def test_joint_action_scale_scales_the_command():
    full = DoorEnv(family="drawer")
    half = DoorEnv(family="drawer", action_scale=0.5)
    for env in (full, half):
        env.reset(seed=0)
    a = np.zeros(10)
    a[0] = 0.2
    full.step(a)
    half.step(2 * a)
    np.testing.assert_allclose(full.data.ctrl, half.data.ctrl)


@pytest.mark.slow
def test_uniform_random_ee_actions_keep_episodes_alive():
    """The ee mode's purpose: uniform random actions hold the handle for many steps on every family
    (median >= 20 steps; the joint mode's median is 1-2). 6 episodes per family here; the benchmark
    (benchmarks/env_speed.py) measures more."""
    for stem in ("Drawer", "SlidingDoor", "SlidingLid", "RoomDoor", "Dishwasher", "CabinetDoor"):
        env = gym.make(f"door_gym/{stem}-v2", action_mode="ee_velocity")
        rng = np.random.default_rng(7)
        lengths = []
        for ep in range(6):
            env.reset(seed=500 + ep)
            for n in range(1, 10**4):
                _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 9))
                if term or trunc:
                    break
            lengths.append(n)
        assert np.median(lengths) >= 20, (stem, lengths)


def test_a_float32_config_value_acts_as_its_value():
    """The ee controller's Python-float arithmetic takes config values as Python floats: a numpy
    float32 in the config gives the episode of its value as a float (float64 arithmetic, as numpy's
    float64 arrays gave before), not float32 arithmetic."""
    values = {"lead_time": np.float32(0.06), "limit_horizon": np.float32(0.25), "max_qvel": np.float32(3.0)}
    runs = []
    for kwargs in (values, {k: float(v) for k, v in values.items()}):
        env = DoorEnv(family="drawer", action_mode="ee_velocity", **kwargs)
        env.reset(seed=3)
        rng = np.random.default_rng(0)
        runs.append([env.step(rng.uniform(-0.5, 0.5, 9))[0]["arm_qpos"] for _ in range(30)])
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))
