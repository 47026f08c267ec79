"""The door_gym environment: API conformance, determinism, physics health, grasp, reward."""

import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import door_gym
from door_gym.env import DoorEnv
from door_gym.model.kinematics import RobotKinematics
from door_gym.model.robot import PANDA_QDOT_MAX
from door_gym.oracle import OraclePolicy
from door_gym_lab.episode import play_episode
from tests.env_helpers import run_oracle, assert_same, rollout

FAMILIES = door_gym.FAMILIES


def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("door_gym/Drawer-v1")
    check_env(env.unwrapped, skip_render_check=True)
    check_env(DoorEnv(family="room_door", flat_obs=True), skip_render_check=True)


def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(DoorEnv(family="drawer", flat_obs=True), warn=True)
    check_env(DoorEnv(family="cabinet_door"), warn=True)


@pytest.mark.parametrize("env_id", sorted(f"door_gym/{k}-v1" for k in door_gym.ENV_IDS))
def test_registered_ids_make_and_reset(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert info["grasp_contacts"] == 2
    assert info["slip"] < 1e-3
    assert env.spec.max_episode_steps >= 200


def test_same_seed_same_trajectory_other_seed_differs():
    env = gym.make("door_gym/AnyMechanism-v1")
    a = rollout(env, seed=7)
    b = rollout(env, seed=7)
    assert_same([(o, r) for o, r, _ in a], [(o, r) for o, r, _ in b])
    for (_, _, ia), (_, _, ib) in zip(a, b):
        assert_same({k: v for k, v in ia.items()}, {k: v for k, v in ib.items()})
    c = rollout(env, seed=8)
    assert not np.array_equal(a[0][0]["arm_qpos"], c[0][0]["arm_qpos"])


def test_pickle_round_trip_continues_identically():
    env = DoorEnv(family="dishwasher")
    env.reset(seed=1)
    for _ in range(3):
        env.step(np.full(10, 0.01))
    clone = pickle.loads(pickle.dumps(env))
    action = np.linspace(-0.05, 0.05, 10)
    for _ in range(5):
        o1, r1, *_ = env.step(action)
        o2, r2, *_ = clone.step(action)
        assert_same(o1, o2)
        assert r1 == r2


@pytest.mark.parametrize("family", FAMILIES)
def test_random_actions_no_nan_no_warning(family):
    # Physics health under violent commands: the v1 safety limits would end most of these episodes
    # in their first step (they are tested in test_misalignment_safety_limits_and_end_stops.py), so they are switched off here.
    env = DoorEnv(family=family, max_force=np.inf, max_handle_speed=np.inf)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    resets = 0
    for _ in range(2000):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 10))
        assert np.isfinite(r)
        assert all(np.all(np.isfinite(v)) for v in obs.values())
        assert info["failure_reason"] != "physics_unstable"
        assert all(w.number == 0 for w in env.data.warning), [w.number for w in env.data.warning]
        if term or trunc:
            env.reset(seed=int(rng.integers(1 << 30)))
            resets += 1
    assert resets > 0  # random actions do break the grasp


def test_reward_terms_sum_to_reward():
    env = DoorEnv(family="drawer")
    obs, info = env.reset(seed=2)
    oracle = OraclePolicy()
    for _ in range(200):
        obs, r, term, trunc, info = env.step(oracle.act(obs, info))
        assert r == pytest.approx(sum(info["reward_terms"].values()), abs=1e-12)
        if term:
            break
    assert info["is_success"] and info["reward_terms"]["success"] > 0


@pytest.mark.parametrize("family", FAMILIES)
def test_oracle_opens_every_family_with_friction_grasp(family):
    env = gym.make(door_gym.FAMILY_TO_ID[family], randomization=0.0)
    assert env.unwrapped.config.grasp == "friction"
    info = run_oracle(env, seed=0)
    assert info["is_success"], info["failure_reason"]
    assert info["opening_fraction"] >= env.unwrapped.mechanism.params.success_fraction - 1e-9


def test_weld_grasp_ablation_holds_the_handle():
    env = DoorEnv(family="drawer", grasp="weld", grasp_force=10.0)
    outcome = play_episode(env, OraclePolicy(), seed=0, max_steps=200)
    assert outcome.outcome == "success"
    assert outcome.final_info["slip"] < 2e-3


def _pull_back_action(obs, kin, speed):
    """Arm velocity that pulls the hand back along -z_EE (base fixed)."""
    q = np.asarray(obs["arm_qpos"], dtype=float)
    kin.update(q)
    twist = np.concatenate([-speed * kin.ee_rot[:, 2], np.zeros(3)])
    qdot = np.linalg.pinv(kin.jacobian()) @ twist
    return np.concatenate([qdot / PANDA_QDOT_MAX, np.zeros(3)])


def test_slip_is_detected_when_the_arm_pulls_away():
    env = DoorEnv(family="sliding_door", randomization=0.0, grasp_force=10.0)
    obs, info = env.reset(seed=0, options={"misalignment": 0.0})
    kin = RobotKinematics()
    slips = []
    for _ in range(100):
        obs, r, term, trunc, info = env.step(_pull_back_action(obs, kin, 0.1))
        slips.append(info.get("slip", np.inf))
        if term:
            break
    assert term and info["failure_reason"] == "grasp_lost"
    assert np.nanmax(slips) > env.config.termination.max_slip or info["grasp_contacts"] == 0
    assert r < 0 and info["reward_terms"]["failure"] < 0


def test_wrench_observation_measures_external_force():
    """A known force on the free hand appears in wrench_ee (grasp frame), the hand's weight removed."""
    from door_gym.model.robot import PANDA_Q_START

    env = DoorEnv(family="drawer", randomization=0.0)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs["wrench_ee"], 0.0, atol=0.5)  # squeezing the handle at rest
    m, d, r = env.model, env.data, env._idx.robot
    # Let go of the handle: open the fingers and hold the thesis's start pose, away from the handle.
    d.qpos[r.arm_qpos] = PANDA_Q_START
    d.qpos[r.finger_qpos] = 0.04
    d.qvel[:] = 0.0
    d.act[m.actuator_actadr[r.arm_p_act]] = PANDA_Q_START
    d.ctrl[:] = 0.0
    force_world = np.array([3.0, -2.0, 4.0])
    d.xfrc_applied[r.hand_body, :3] = force_world
    mujoco.mj_step(m, d, nstep=1000)  # 2 s: the impedance settles against the force
    hand_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in (r.hand_body, *np.flatnonzero(m.body_parentid == r.hand_body))]
    assert not any(c.geom[0] in hand_geoms or c.geom[1] in hand_geoms for c in d.contact[:d.ncon])
    w = env._wrench_ee_true()
    rg = d.site_xmat[r.grasp_site].reshape(3, 3)
    np.testing.assert_allclose(w[:3], rg.T @ force_world, atol=0.02)
    lever = d.xipos[r.hand_body] - d.site_xpos[r.grasp_site]
    np.testing.assert_allclose(w[3:], rg.T @ np.cross(lever, force_world), atol=0.02)


def test_bad_inputs_raise_clear_errors():
    env = DoorEnv(family="drawer")
    with pytest.raises(RuntimeError, match="before a successful reset"):
        env.step(np.zeros(10))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(9))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan] + [0.0] * 9))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.inf] + [0.0] * 9))
    obs, *_ = env.step(np.full(10, 5.0))  # out of range: clipped, not an error
    with pytest.raises(ValueError, match="action must be real numbers"):
        env.step(np.zeros(10) + 1j)  # the imaginary part is not dropped
    with pytest.raises(ValueError, match="action must be real numbers"):
        env.step(["a"] * 10)
    with pytest.raises(ValueError, match="family"):
        DoorEnv(family="garage")
    with pytest.raises(ValueError, match="distance"):
        DoorEnv(distance=(0.9, 0.5))
    with pytest.raises(ValueError, match="unknown configuration field"):
        DoorEnv(grasp_strength=3)
    with pytest.raises(ValueError, match="timestep"):
        DoorEnv(timestep=0.01)


def test_a_reset_that_raises_leaves_no_episode_to_step():
    env = DoorEnv(family="drawer")
    env.reset(seed=0)
    env.step(np.zeros(10))
    with pytest.raises(ValueError, match="misalignment"):
        env.reset(seed=1, options={"misalignment": 3.0})
    with pytest.raises(RuntimeError, match="the last reset raised"):
        env.step(np.zeros(10))
    env.reset(seed=2)
    env.step(np.zeros(10))  # a successful reset makes it steppable again


def test_overrides_reach_the_model():
    env = DoorEnv(family="drawer", control_dt=0.1, grasp_force=50.0)
    env.reset(seed=0)
    assert env.config.sim.n_substeps == 50
    assert env.data.ctrl[env._idx.robot.finger_act[0]] == -50.0


def test_async_vector_env_runs():
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("door_gym/Drawer-v1") for _ in range(2)])
    try:
        obs, info = envs.reset(seed=[0, 1])
        assert obs["arm_qpos"].shape == (2, 7)
        for _ in range(5):
            obs, r, term, trunc, info = envs.step(np.zeros((2, 10)))
        assert r.shape == (2,)
    finally:
        envs.close()


def test_rgb_array_render():
    env = DoorEnv(family="room_door", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert img.std() > 5  # not a blank frame
    env.close()
    assert env._renderer is None


def test_minimal_step_info_holds_the_outcome_and_leaves_the_episode_unchanged():
    full = gym.make("door_gym/AnyMechanism-v2", action_mode="ee_velocity", flat_obs=True)
    minimal = gym.make("door_gym/AnyMechanism-v2", action_mode="ee_velocity", flat_obs=True, step_info="minimal")
    rng = np.random.default_rng(0)
    _, info_full = full.reset(seed=4)
    _, info_min = minimal.reset(seed=4)
    assert info_min.keys() == info_full.keys()  # the reset's info is full either way
    for _ in range(40):
        a = rng.uniform(-1, 1, full.action_space.shape)
        o1, r1, te1, tr1, i1 = full.step(a)
        o2, r2, te2, tr2, i2 = minimal.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert (r1, te1, tr1) == (r2, te2, tr2)
        assert set(i2) == {"is_success", "failure_reason", "opening_fraction"}
        assert all(i2[k] == i1[k] for k in i2)
        if te1 or tr1:
            break


def test_step_info_names_its_values():
    with pytest.raises(ValueError, match="step_info must be one of"):
        gym.make("door_gym/Drawer-v2", step_info="none")


@pytest.mark.parametrize("joint_std, wrench_std", [(0.0005, (1.0, 0.05)), (0.0, (0.0, 0.05)), (0.001, (0.0, 0.0))])
def test_observation_noise_in_one_draw_equals_generator_normal_per_part(joint_std, wrench_std):
    """The sensors' white noise is drawn in one call; its numbers are those of one
    ``Generator.normal(0, std, n)`` per part, in the order joint positions, joint velocities,
    force, torque (the draws the v1/v2 episodes were made with), on the documented entries."""
    from door_gym.config import EnvConfig, SensorConfig, SimConfig
    from door_gym.env import _ObservationNoise
    from door_gym.layout import OBS_SLICE

    config = EnvConfig(sensors=SensorConfig(joint_noise_std=joint_std, wrench_noise_std=wrench_std),
                       sim=SimConfig(control_dt=0.02))
    noise = _ObservationNoise(config)
    one = noise.draw(np.random.default_rng(11))
    rng = np.random.default_rng(11)
    parts, entries = [], []
    if joint_std > 0:
        parts += [rng.normal(0.0, joint_std, 7), rng.normal(0.0, joint_std / 0.02 / 10.0, 7)]
        entries += [OBS_SLICE["arm_qpos"], OBS_SLICE["arm_qvel"]]
    if max(wrench_std) > 0:
        parts += [rng.normal(0.0, wrench_std[0], 3), rng.normal(0.0, wrench_std[1], 3)]
        w = OBS_SLICE["wrench_ee"]
        entries += [slice(w.start, w.start + 3), slice(w.start + 3, w.stop)]
    np.testing.assert_array_equal(one, np.concatenate(parts))
    flat = np.zeros(41)
    noise.add_to(flat, np.random.default_rng(11))
    expected = np.zeros(41)
    for part, entry in zip(parts, entries):
        expected[entry] = part
    np.testing.assert_array_equal(flat, expected)


def test_the_steps_array_views_belong_to_the_current_data_after_resets_and_pickling():
    """The step reads ``MjData`` arrays through views fetched once per ``MjData``
    (``fastpath.DataArrays``): after resets across structures (new and reused ``MjData``) and
    after unpickling they are views of the env's current ``data``, never of an old one."""
    from door_gym.model.fastpath import DataArrays

    env = DoorEnv(family="any")
    for seed in range(8):
        env.reset(seed=seed)
        for name in DataArrays.NAMES:
            assert np.shares_memory(getattr(env._arrays, name), getattr(env.data, name)), (seed, name)
    copy = pickle.loads(pickle.dumps(env))
    for name in DataArrays.NAMES:
        assert np.shares_memory(getattr(copy._arrays, name), getattr(copy.data, name)), name
        assert not np.shares_memory(getattr(copy._arrays, name), getattr(env.data, name)), name


def test_the_step_follows_a_config_changed_between_episodes():
    """``door_gym.variants`` swaps ``env.config`` before each episode's scene: what the step takes
    of the config (sensor noise, substeps, the velocity limit) is taken at each episode's start."""
    env = DoorEnv(family="drawer")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["arm_qpos"], env.data.qpos[env._idx.robot.arm_qpos].astype(np.float32))
    env.config = env.config.with_overrides(joint_noise_std=0.01, max_qvel=1e-9)
    obs, _ = env.reset(seed=1)
    assert np.abs(obs["arm_qpos"] - env.data.qpos[env._idx.robot.arm_qpos]).max() > 1e-4  # noisy now
    *_, info = env.step(np.zeros(10))
    assert info["failure_reason"] == "physics_unstable"  # any motion exceeds the new limit
