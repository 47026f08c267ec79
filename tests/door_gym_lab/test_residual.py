"""Residual RL: wrapper equivalence, short SAC training with save/load, vectorized envs, hard tasks."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import door_gym  # noqa: F401
from door_gym.hard import HardDoorEnv
from door_gym.wrappers import FlatObservation, ResidualWrapper
from policies.classical import ClassicalPolicy

ENV_ID = "door_gym/HardAnyMechanism-v1"
TINY = dict(net_arch=[16, 16], batch_size=16, learning_starts=40, buffer_size=2000, eval_episodes=1, eval_freq=0,
            checkpoint_freq=0, progress=False, threads=1)


def _base_alone(seed: int, n: int):
    env = gym.make(ENV_ID)
    pol = ClassicalPolicy(controller="c2")
    obs, _ = env.reset(seed=seed)
    pol.reset()
    actions, observations = [], [obs]
    for _ in range(n):
        a, _ = pol.predict(obs)
        actions.append(a)
        obs, _, term, trunc, _ = env.step(a)
        observations.append(obs)
        if term or trunc:
            break
    return actions, observations


@pytest.mark.parametrize("seed", [3, 11])
def test_zero_residual_reproduces_base_policy(seed):
    n = 40
    ref_actions, ref_obs = _base_alone(seed, n)
    env = ResidualWrapper(gym.make(ENV_ID), scale=0.3, obs_scale=True)
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs) or obs.shape == env.observation_space.shape
    for t, ref in enumerate(ref_actions):
        np.testing.assert_array_equal(env.base_action, ref)
        obs, _, term, trunc, info = env.step(np.zeros(10, np.float32))
        np.testing.assert_array_equal(info["env_action"], np.clip(ref, -1, 1))
        np.testing.assert_array_equal(info["base_action"], ref)
        for k in ref_obs[t + 1]:
            np.testing.assert_array_equal(env.raw_observation[k], ref_obs[t + 1][k])
        if term or trunc:
            break
    assert obs.shape == (41 + 10 + 3,)


def test_wrapper_observation_layout_and_pickle():
    env = ResidualWrapper(gym.make(ENV_ID), scale=0.1)
    obs, _ = env.reset(seed=0)
    raw = env.raw_observation
    np.testing.assert_array_equal(obs[:7], raw["arm_qpos"])
    np.testing.assert_array_equal(obs[41:51], env.base_action)
    np.testing.assert_array_equal(obs[51:54], env.base_policy.diagnostics["direction_ee"].astype(np.float32))
    # Mid-episode the classical policy holds unpicklable solvers: the clone gets a fresh base policy.
    clone = pickle.loads(pickle.dumps(env))
    clone.step(np.zeros(10, np.float32))
    # A fresh wrapper round-trips: same env state, a working base policy of the same kind.
    fresh = ResidualWrapper(gym.make(ENV_ID), scale=0.1)
    twin = pickle.loads(pickle.dumps(fresh))
    assert type(twin.base_policy) is type(fresh.base_policy)
    o1, _ = fresh.reset(seed=2)
    o2, _ = twin.reset(seed=2)
    np.testing.assert_array_equal(o1[:41], o2[:41])
    a = np.full(10, 0.5, np.float32)
    for _ in range(3):
        fresh.step(a)
        twin.step(a)
    d = ResidualWrapper(gym.make(ENV_ID), flat=False, include_direction=False)
    od, _ = d.reset(seed=0)
    assert set(od) == {k for k in d.observation_space.spaces} and "base_action" in od and "base_direction" not in od
    f = FlatObservation(gym.make(ENV_ID, flat_obs=True))
    of, _ = f.reset(seed=0)
    assert of.shape == (41,) and f.observation_space.shape == (41,)


def test_base_policy_pickle_roundtrip_is_exact():
    """The wrapper's pickling relies on the base policy's: an unpickled ClassicalPolicy must act
    exactly like the original (e.g. RobotKinematics must not lose its Jacobian views)."""
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=2)
    pol = ClassicalPolicy(controller="c2")
    twin = pickle.loads(pickle.dumps(pol))
    for _ in range(3):
        a1, _ = pol.predict(obs)
        a2, _ = twin.predict(obs)
        np.testing.assert_array_equal(a1, a2, err_msg="unpickled ClassicalPolicy differs from the original")
        obs, *_ = env.step(a1)


def test_hard_env_is_seeded_and_harder():
    e1, e2 = gym.make(ENV_ID), gym.make(ENV_ID)
    _, i1 = e1.reset(seed=5)
    _, i2 = e2.reset(seed=5)
    assert i1["mechanism"] == i2["mechanism"]
    assert isinstance(e1.unwrapped, HardDoorEnv)
    cfg = e1.unwrapped.config
    assert cfg.sensors.wrench_delay_steps > 0 and cfg.reset.misalignment[1] > np.deg2rad(59)
    e3 = gym.make("door_gym/HardDrawer-v1", wrench_delay_steps=0)
    _, i3 = e3.reset(seed=1)
    assert i3["family"] == "drawer" and e3.unwrapped.config.sensors.wrench_delay_steps == 0


@pytest.mark.slow
def test_short_sac_training_save_load_and_critic_warmup(tmp_path):
    th = pytest.importorskip("torch")
    from door_gym_lab.train_residual import load_agent, train

    # Critic warm-up longer than the run: the zero-initialized actor must stay bit-for-bit unchanged.
    model = train({**TINY, "steps": 200, "critic_warmup": 10_000, "seed": 1}, tmp_path / "frozen")
    assert model._n_updates > 100
    mu = model.actor.mu
    assert th.count_nonzero(mu.weight) == 0 and th.count_nonzero(mu.bias) == 0
    assert np.allclose(model.actor.log_std.bias.detach().numpy(), np.log(0.1))
    # The same seed rebuilds the initial networks: the actor's hidden layers are unchanged, the critic learned.
    init = type(model)("MlpPolicy", model.env, policy_kwargs=dict(net_arch=[16, 16]), seed=1, device="cpu")
    for a, b in zip(model.actor.latent_pi.parameters(), init.actor.latent_pi.parameters()):
        assert th.equal(a, b)
    assert any(not th.equal(a, b) for a, b in zip(model.critic.parameters(), init.critic.parameters()))

    # The loaded agent consumes raw observations; with a zero residual it is the base policy.
    agent = load_agent(tmp_path / "frozen")
    env = gym.make(ENV_ID)
    base = ClassicalPolicy(controller="c2")
    obs, _ = env.reset(seed=7)
    agent.reset()
    base.reset()
    for _ in range(5):
        a, _ = agent.predict(obs, None, None, True)
        b, _ = base.predict(obs)
        np.testing.assert_allclose(a, b, atol=1e-7)
        obs, *_ = env.step(a)

    # Without warm-up the actor moves; save/load round trip keeps its actions.
    model = train({**TINY, "steps": 200, "critic_warmup": 0, "seed": 2}, tmp_path / "moving")
    assert th.count_nonzero(model.actor.mu.weight) > 0
    agent = load_agent(tmp_path / "moving" / "model.zip")
    wrapped = ResidualWrapper(gym.make(ENV_ID), scale=agent.scale, obs_scale=agent.config.env.obs_scale)
    wobs, _ = wrapped.reset(seed=3)
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=3)
    agent.reset()
    a_agent, _ = agent.predict(obs, deterministic=True)
    a_model, _ = model.predict(wobs, deterministic=True)
    np.testing.assert_allclose(a_agent, np.clip(wrapped.base_action + agent.scale * a_model, -1, 1), atol=1e-6)


@pytest.mark.slow
def test_vectorized_training_and_batched_agent(tmp_path):
    pytest.importorskip("torch")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from door_gym_lab.train_residual import ResidualAgent, load_agent, train

    model = train({**TINY, "steps": 120, "n_envs": 2, "critic_warmup": 0, "seed": 4}, tmp_path / "vec")
    assert model.num_timesteps >= 120 and model.n_envs == 2
    agent = load_agent(tmp_path / "vec")
    venv = DummyVecEnv([lambda: gym.make(ENV_ID)] * 2)
    venv.seed(0)
    obs = venv.reset()
    starts = np.ones(2, bool)
    for _ in range(3):
        a, _ = agent.predict(obs, None, starts, True)
        assert a.shape == (2, 10) and np.all(np.abs(a) <= 1)
        obs, _, dones, _ = venv.step(a)
        starts = dones
    assert isinstance(agent, ResidualAgent)


def test_gentle_benchmark_env_defaults_seeding_and_check_env():
    from gymnasium.utils.env_checker import check_env

    from door_gym.hard import GENTLE_MAX_FORCE, GENTLE_MECHANISM, GentleDoorEnv

    env = gym.make(door_gym.GENTLE_ID)
    u = env.unwrapped
    assert isinstance(u, GentleDoorEnv)
    assert u.config.safety.max_force == GENTLE_MAX_FORCE == 70.0
    assert np.isclose(u.config.reset.misalignment[1], np.deg2rad(75))
    assert u.hard_mechanism["mass_scale"] == GENTLE_MECHANISM["mass_scale"] == 3.0
    assert u.config.sensors.wrench_delay_steps == 2  # the hard sensors stay
    o1, _ = env.reset(seed=5)
    o2, _ = env.reset(seed=5)
    for k in o1:
        np.testing.assert_array_equal(o1[k], o2[k])
    # overrides still apply on top of the gentle defaults
    assert gym.make(door_gym.GENTLE_ID, max_force=80.0).unwrapped.config.safety.max_force == 80.0
    check_env(GentleDoorEnv(family="drawer"), skip_render_check=True)


def test_default_base_policy_is_bound_to_the_env_force_limit():
    env = gym.make(door_gym.GENTLE_ID)
    w = ResidualWrapper(env)
    assert w.base_policy.config.force.force_limit == 70.0
    from door_gym_lab.train_residual import TrainConfig, make_base_policy

    cfg = TrainConfig().updated({"env.env_id": door_gym.GENTLE_ID})
    assert make_base_policy(cfg).config.force.force_limit == 70.0  # a throw-away env binds it


def test_residual_penalty_is_subtracted_from_the_reward():
    plain = ResidualWrapper(gym.make("door_gym/Drawer-v1"), scale=0.05)
    pen = ResidualWrapper(gym.make("door_gym/Drawer-v1"), scale=0.05, residual_penalty=2.0)
    plain.reset(seed=1)
    pen.reset(seed=1)
    a = np.full(10, 0.5, np.float32)
    _, r0, *_ = plain.step(a)
    _, r1, _, _, info = pen.step(a)
    assert info["residual_penalty"] == pytest.approx(2.0 * 0.25)
    assert r1 == pytest.approx(r0 - 0.5)
    with pytest.raises(ValueError, match="residual_penalty"):
        ResidualWrapper(gym.make("door_gym/Drawer-v1"), residual_penalty=-1.0)


@pytest.mark.slow
def test_layer_norm_critic_and_scale_curriculum(tmp_path):
    """TD3 with a LayerNorm critic and a residual-scale ramp: the critic has the LayerNorms, the
    training env's scale follows scale * clip((t - start) / ramp, 0, 1), evaluations during the
    ramp never become the best model, and the saved model loads with its custom policy class."""
    th = pytest.importorskip("torch")
    from door_gym_lab.train_residual import (LayerNormCritic, ScaleCurriculum, TrainConfig, load_agent, train,
                                             warmup_end_step)

    cfg = {**TINY, "algo": "td3", "steps": 160, "critic_warmup": 20, "seed": 5, "critic_layer_norm": True,
           "scale_ramp": 100, "scale": 0.04, "eval_freq": 50}
    model = train(cfg, tmp_path / "ln")
    assert isinstance(model.critic, LayerNormCritic)
    norms = [m for m in model.critic.qf0.modules() if isinstance(m, th.nn.LayerNorm)]
    assert len(norms) == 2  # one per hidden layer
    # learning_starts 40 + critic warm-up 20 gradient steps at 1 per env step -> the ramp runs from step 60 to 160
    assert warmup_end_step(model_cfg := TrainConfig.from_dict(cfg).resolved()) == 60
    assert warmup_end_step(model_cfg.updated({"algorithm.train_freq": 2})) == 80
    wrapper = model.env.envs[0]
    assert np.allclose(wrapper.get_wrapper_attr("scale"), 0.04)
    ramp = ScaleCurriculum(0.04, 60, 100, eval_env=None)
    assert ramp.value(0) == 0.0 and ramp.value(110) == pytest.approx(0.02) and ramp.value(500) == pytest.approx(0.04)
    rows = list(np.load(tmp_path / "ln" / "evaluations.npz")["timesteps"])
    assert rows[0] == 0 and max(rows) >= 160
    # only the full-scale evaluation (at 160 steps) may have written best_model.zip
    best = type(model).load(tmp_path / "ln" / "best_model.zip")
    assert best.num_timesteps >= 160
    agent = load_agent(tmp_path / "ln" / "model.zip")
    assert np.allclose(agent.scale, 0.04)
    with pytest.raises(ValueError, match="scale_ramp"):
        TrainConfig().updated({"residual": False, "scale_ramp": 10})
    with pytest.raises(ValueError, match="critic_layer_norm"):
        TrainConfig().updated({"algo": "ppo", "critic_layer_norm": True})


def test_speed_factor_mapping():
    from door_gym.wrappers import speed_factor

    np.testing.assert_allclose(speed_factor([-1.0, -0.5, 0.0, 0.5, 1.0, 3.0]), [0.0, 0.5, 1.0, 1.125, 1.25, 1.25])
    np.testing.assert_allclose(speed_factor([-1.0, 1.0], scale=0.5, speed_range=(0.2, 2.0)), [0.6, 1.5])
    assert speed_factor(0.0, scale=0.0) == 1.0 and speed_factor(-1.0, scale=0.0) == 1.0


def test_speed_mode_scales_the_base_action_and_reproduces_it_at_zero():
    """mode="speed": one agent value; a zero action is the base policy step for step, -1 stops the
    robot, +1 sends 1.25x the base action; the agent sees the previous step's wrench."""
    seed, n = 3, 30
    ref_actions, ref_obs = _base_alone(seed, n)
    env = ResidualWrapper(gym.make(ENV_ID), mode="speed", scale=1.0, obs_scale=True, include_prev_wrench=True)
    assert env.action_space.shape == (1,)
    obs, _ = env.reset(seed=seed)
    assert obs.shape == (41 + 10 + 3 + 6,) == env.observation_space.shape
    from door_gym.layout import OBS_KEYS

    i0 = sum(n for k, n in OBS_KEYS[:[k for k, _ in OBS_KEYS].index("wrench_ee")])
    np.testing.assert_array_equal(obs[54:60], obs[i0:i0 + 6])  # first step: the previous wrench is the current one
    for t, ref in enumerate(ref_actions):
        np.testing.assert_array_equal(env.base_action, ref)
        prev = np.asarray(env.raw_observation["wrench_ee"], np.float32)
        obs, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        np.testing.assert_array_equal(info["env_action"], np.clip(ref, -1, 1))
        assert info["speed_factor"] == 1.0
        np.testing.assert_allclose(obs[54:60], prev / np.array([20, 20, 20, 2, 2, 2], np.float32), rtol=1e-6)
        if term or trunc:
            break
    base = env.base_action
    _, _, _, _, info = env.step(np.array([1.0], np.float32))
    np.testing.assert_allclose(info["env_action"], np.clip(1.25 * base, -1, 1), rtol=1e-6)
    base = env.base_action
    _, _, _, _, info = env.step(np.array([-1.0], np.float32))
    assert info["speed_factor"] == 0.0 and np.all(info["env_action"] == 0) and np.any(base != 0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(10, np.float32))
    with pytest.raises(ValueError, match="mode"):
        ResidualWrapper(gym.make(ENV_ID), mode="multiply")
    with pytest.raises(ValueError, match="speed_range"):
        ResidualWrapper(gym.make(ENV_ID), mode="speed", scale=1.0, speed_range=(0.5, 0.9))
    with pytest.raises(ValueError, match="scale"):
        ResidualWrapper(gym.make(ENV_ID), mode="speed", scale=1.5)


def test_speed_mode_training_and_loaded_agent_match_the_wrapper(tmp_path):
    pytest.importorskip("torch")
    from door_gym_lab.train_residual import load_agent, train

    cfg = {**TINY, "steps": 150, "critic_warmup": 0, "seed": 5, "algo": "td3", "residual_mode": "speed",
           "scale": 1.0, "include_prev_wrench": True}
    model = train(cfg, tmp_path / "speed")
    assert model.action_space.shape == (1,)
    agent = load_agent(tmp_path / "speed" / "model.zip")
    assert agent.mode == "speed" and agent.config.env.include_prev_wrench
    wrapped = ResidualWrapper(gym.make(ENV_ID), mode="speed", scale=1.0, obs_scale=agent.config.env.obs_scale,
                              include_prev_wrench=True)
    wobs, _ = wrapped.reset(seed=3)
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=3)
    agent.reset()
    for _ in range(4):  # the agent rebuilds the wrapper's observation (previous wrench included)
        a_agent, _ = agent.predict(obs, deterministic=True)
        a_model, _ = model.predict(wobs, deterministic=True)
        wobs, _, _, _, info = wrapped.step(a_model)
        np.testing.assert_allclose(a_agent, info["env_action"], atol=1e-6)
        obs, *_ = env.step(a_agent)


def test_peak_force_penalty_charges_each_new_peak_above_half_the_limit_once():
    from door_gym.wrappers import PeakForcePenalty

    raw = gym.make("door_gym/GentleAnyMechanism-v1")
    env = PeakForcePenalty(gym.make(raw.spec.id), weight=5.0)
    f_max = raw.unwrapped.config.safety.max_force
    assert env.f_max == f_max and env.f0 == 0.5 * f_max
    pol_a, pol_b = ClassicalPolicy.for_env(raw, controller="c2"), ClassicalPolicy.for_env(raw, controller="c2")
    o1, _ = raw.reset(seed=4)
    o2, _ = env.reset(seed=4)
    total = 0.0
    for _ in range(60):
        a1, _ = pol_a.predict(o1)
        # a push along the base action's direction, 3x, drives the force up (a deliberate peak)
        o1, r1, t1, u1, i1 = raw.step(np.clip(3 * a1, -1, 1))
        a2, _ = pol_b.predict(o2)
        o2, r2, t2, u2, i2 = env.step(np.clip(3 * a2, -1, 1))
        assert i2["peak_force_penalty"] >= 0.0
        assert r1 - r2 == pytest.approx(i2["peak_force_penalty"], abs=1e-9)
        total += i2["peak_force_penalty"]
        if t1 or u1:
            break
    expected = 5.0 * (max(i2["peak_force"], env.f0) - env.f0) / (f_max - env.f0)
    assert total == pytest.approx(expected, rel=1e-9)
    assert i2["peak_force"] > env.f0, "the test should reach a peak above half the limit"
    with pytest.raises(ValueError, match="weight"):
        PeakForcePenalty(gym.make(raw.spec.id), weight=-1.0)


@pytest.mark.slow
def test_td3_zero_regularisation_and_n_step_returns(tmp_path):
    """zero_reg (TD3+BC-style pull toward the zero residual) keeps the actor's output near zero
    where the plain TD3 actor loss lets it follow the critic; n_step > 1 uses SB3's n-step buffer."""
    pytest.importorskip("torch")
    from stable_baselines3.common.buffers import NStepReplayBuffer

    from door_gym_lab.train_residual import TrainConfig, train

    base = {**TINY, "steps": 160, "critic_warmup": 0, "seed": 6, "algo": "td3", "learning_rate": 3e-3}
    plain = train(base, tmp_path / "plain")
    reg = train({**base, "zero_reg": 1e-3, "n_step": 3}, tmp_path / "reg")
    assert isinstance(reg.replay_buffer, NStepReplayBuffer) and reg.replay_buffer.n_steps == 3
    assert not isinstance(plain.replay_buffer, NStepReplayBuffer)
    obs = plain.replay_buffer.observations[:100, 0]
    mag_plain = float(np.abs(plain.predict(obs, deterministic=True)[0]).mean())
    mag_reg = float(np.abs(reg.predict(obs, deterministic=True)[0]).mean())
    assert mag_reg < 0.5 * mag_plain, (mag_reg, mag_plain)
    with pytest.raises(ValueError, match="zero_reg"):
        TrainConfig().updated({"algo": "sac", "zero_reg": 1.0})
    with pytest.raises(ValueError, match="n_step"):
        TrainConfig().updated({"algorithm.n_step": 0})


def test_force_brake_rule_scales_the_base_action_by_the_extrapolated_force():
    from door_gym_lab.train_residual.speed_rules import ForceBrake

    class Constant:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.full(10, 0.5, np.float32), state

    brake = ForceBrake(Constant(), f_stop=60.0, width=20.0, lead=2.0)
    brake.reset()
    for f, k in [(30.0, 1.0), (40.0, 0.0), (40.0, 1.0), (50.0, 0.0), (45.0, 0.75)]:
        # F_pred = |F| + 2 max(0, |F| - |F_prev|); k = clip((60 - F_pred) / 20, 0, 1)
        action, _ = brake.predict({"wrench_ee": np.array([0.0, f, 0.0, 0.0, 0.0, 0.0])})
        assert brake.factor == pytest.approx(k) and np.allclose(action, 0.5 * k)
    with pytest.raises(ValueError, match="width"):
        ForceBrake(Constant(), f_stop=60.0, width=0.0)


def test_braked_base_policy_is_the_zero_residual_of_the_speed_mode():
    """TrainConfig.base_brake wraps the base policy in the ForceBrake rule: the zero residual
    reproduces the braked pipeline step for step and the agent still observes the pipeline's own
    direction estimate."""
    from door_gym_lab.train_residual.speed_rules import ForceBrake
    from door_gym_lab.train_residual import TrainConfig, make_base_policy, wrap_env

    cfg = TrainConfig().updated({"env_id": ENV_ID, "algo": "td3", "residual_mode": "speed", "scale": 1.0,
                                 "base_brake": (20.0, 10.0, 2.0)})
    assert cfg.env.base_brake == (20.0, 10.0, 2.0) and cfg.to_dict()["env"]["base_brake"] == [20.0, 10.0, 2.0]
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg
    env = wrap_env(gym.make(ENV_ID), cfg)
    assert isinstance(env.base_policy, ForceBrake)
    ref_env = gym.make(ENV_ID)
    ref = make_base_policy(cfg, ref_env)
    assert isinstance(ref, ForceBrake) and isinstance(ref.base_policy, ClassicalPolicy)
    obs, _ = env.reset(seed=3)
    ref_obs, _ = ref_env.reset(seed=3)
    ref.reset()
    braked = 0
    for _ in range(40):
        a_ref, _ = ref.predict(ref_obs)
        braked += ref.factor < 1.0
        d = np.asarray(ref.base_policy.diagnostics["direction_ee"], np.float32)
        np.testing.assert_array_equal(obs[51:54], d)  # the pipeline's direction, through the brake
        obs, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        np.testing.assert_array_equal(info["env_action"], a_ref)
        ref_obs, *_ = ref_env.step(a_ref)
        if term or trunc:
            break
    assert braked > 0, "with f_stop 20 N the rule should brake within 40 steps"
    assert np.any(obs[51:54] != 0)
    from door_gym_lab.train_residual import parse_args

    cli, *_ = parse_args(["--set", "algo=td3", "--set", "residual_mode=speed", "--set", "scale=1.0",
                          "--set", "env.base_brake=[60,20,2]"])
    assert cli.env.base_brake == (60.0, 20.0, 2.0) and parse_args([])[0].env.base_brake == ()
    with pytest.raises(ValueError, match="base_brake"):
        TrainConfig().updated({"base_brake": (60.0, 20.0)})
    with pytest.raises(ValueError, match="base_brake"):
        TrainConfig().updated({"residual": False, "base_brake": (60.0, 20.0, 2.0)})
    with pytest.raises(ValueError, match="width"):
        ForceBrake.parse_rule("60,0,2")


def test_base_speed_is_the_zero_residual_of_the_speed_mode_and_binds_to_the_scored_env():
    """TrainConfig.env.base_speed puts the constant rule ConstantSpeed(base, k) under the residual:
    the zero residual sends clip(k x the classical action) step for step, in the wrapper and in a
    loaded agent rebound to another env; bad values name the field."""
    from door_gym_lab.train_residual import TrainConfig, make_base_policy, wrap_env
    from door_gym_lab.train_residual.agent import ResidualAgent
    from door_gym_lab.train_residual.speed_rules import ConstantSpeed

    cfg = TrainConfig().updated({"env_id": ENV_ID, "algo": "ppo", "residual_mode": "speed", "scale": 1.0,
                                 "speed_range": (0.0, 1.5), "base_speed": 1.4})
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg and TrainConfig().env.base_speed == 1.0
    env = wrap_env(gym.make(ENV_ID), cfg)
    assert isinstance(env.base_policy, ConstantSpeed) and env.base_policy.factor == 1.4
    ref_env = gym.make(ENV_ID)
    ref = ClassicalPolicy.for_env(ref_env, controller="c2")
    agent_env = gym.make(ENV_ID)

    class _Zero:
        def predict(self, obs, deterministic=True):
            return np.zeros((1,) if np.ndim(obs) == 1 else (len(obs), 1), np.float32), None

    agent = ResidualAgent(_Zero(), base_policy=make_base_policy(cfg, agent_env), scale=1.0, mode="speed",
                          speed_range=(0.0, 1.5), include_prev_wrench=False, obs_scale="default")
    obs, _ = env.reset(seed=4)
    ref_obs, _ = ref_env.reset(seed=4)
    agent_obs, _ = agent_env.reset(seed=4)
    ref.reset()
    agent.reset()
    faster = 0
    for t in range(30):
        b, _ = ref.predict(ref_obs)
        want = np.clip(1.4 * np.asarray(b, np.float64), -1, 1).astype(np.float32)
        faster += bool(np.any(np.abs(want) > np.abs(b)))
        obs, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        np.testing.assert_array_equal(info["env_action"], want)
        got, _ = agent.predict(agent_obs, episode_start=np.array([t == 0]))
        np.testing.assert_array_equal(got, want)
        ref_obs, *_ = ref_env.step(want)
        agent_obs, *_ = agent_env.step(got)
        if term or trunc:
            break
    assert faster > 0
    for bad in (-0.5, float("nan"), "fast"):
        with pytest.raises(ValueError, match="base_speed"):
            TrainConfig().updated({"base_speed": bad})
    with pytest.raises(ValueError, match="base_speed needs residual"):
        TrainConfig().updated({"residual": False, "base_speed": 1.2})
    from door_gym_lab.train_residual.speed_rules import ForceBrake

    both = make_base_policy(TrainConfig().updated({"env_id": ENV_ID, "residual_mode": "speed", "base_speed": 1.8,
                                                   "base_brake": (60.0, 30.0, 2.0)}), ref_env)
    assert isinstance(both, ConstantSpeed) and both.factor == 1.8 and isinstance(both.base_policy, ForceBrake)


class _Recorder(gym.Wrapper):
    """Records every action the inner env receives."""

    def __init__(self, env):
        super().__init__(env)
        self.actions = []

    def step(self, action):
        self.actions.append(np.asarray(action, np.float32).copy())
        return self.env.step(action)


class _VaryingModel:
    """A stand-in for an SB3 model whose action changes every step (so that holding it matters)."""

    def predict(self, obs, deterministic=True):
        obs = np.asarray(obs, np.float64)
        return np.tanh(np.sin(1e3 * obs.sum(axis=-1, keepdims=True))).astype(np.float32) * 0.5, None


def test_decision_steps_hold_the_agent_action_and_the_loaded_agent_does_the_same():
    """decision_steps d: one wrapper step is d env steps with the agent's action held, the base
    policy run on each; the reward is their sum; with a zero action it is the base policy step for
    step; ResidualAgent(decision_steps=d) sends the same env actions control step by control step."""
    from door_gym.wrappers import check_decision_steps
    from door_gym_lab.train_residual import ResidualAgent

    seed, d = 3, 3
    ref_actions, _ = _base_alone(seed, 12)
    rec = _Recorder(gym.make(ENV_ID))
    env = ResidualWrapper(rec, mode="speed", scale=1.0, obs_scale=True, include_prev_wrench=True, decision_steps=d)
    env.reset(seed=seed)
    for _ in range(4):
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        assert info["env_steps"] == d and not (term or trunc)
    np.testing.assert_array_equal(np.array(rec.actions), np.clip(np.array(ref_actions), -1, 1))
    # the reward is the sum over the held steps, and the observation the last one's
    single = ResidualWrapper(gym.make(ENV_ID), mode="speed", scale=1.0, obs_scale=True, include_prev_wrench=True)
    held = ResidualWrapper(gym.make(ENV_ID), mode="speed", scale=1.0, obs_scale=True, include_prev_wrench=True,
                           decision_steps=d)
    single.reset(seed=seed)
    held.reset(seed=seed)
    a = np.array([-0.4], np.float32)
    outs = [single.step(a) for _ in range(d)]
    obs_d, r_d, *_ = held.step(a)
    np.testing.assert_array_equal(obs_d, outs[-1][0])
    assert r_d == pytest.approx(sum(o[1] for o in outs), rel=1e-12)
    # the agent holds its model's action between decisions exactly like the wrapper
    rec = _Recorder(gym.make(ENV_ID))
    env = ResidualWrapper(rec, mode="speed", scale=1.0, obs_scale=True, include_prev_wrench=True, decision_steps=d)
    model = _VaryingModel()
    wobs, _ = env.reset(seed=seed)
    for _ in range(4):
        wobs, *_ = env.step(model.predict(wobs)[0])
    agent = ResidualAgent(model, base_policy=ClassicalPolicy.for_env(gym.make(ENV_ID), controller="c2"), scale=1.0,
                          obs_scale=True, mode="speed", include_prev_wrench=True, decision_steps=d)
    raw = gym.make(ENV_ID)
    obs, _ = raw.reset(seed=seed)
    agent.reset()
    sent, held = [], []
    for t in range(4 * d):
        act, _ = agent.predict(obs, episode_start=np.array([t == 0]))
        sent.append(act)
        held.append(float(agent._held[0, 0]))
        obs, *_ = raw.step(act)
    np.testing.assert_allclose(np.array(sent), np.array(rec.actions), atol=1e-6)
    blocks = np.array(held).reshape(4, d)
    assert np.all(blocks == blocks[:, :1]) and len(set(blocks[:, 0])) == 4  # held within, new at each decision
    for bad in (0, -2, 1.5, True):
        with pytest.raises(ValueError, match="decision_steps"):
            check_decision_steps(bad)
    from door_gym_lab.train_residual import TrainConfig

    with pytest.raises(ValueError, match="decision_steps"):
        TrainConfig().updated({"residual": False, "decision_steps": 5})
    with pytest.raises(ValueError, match="decision_steps"):
        TrainConfig().updated({"decision_steps": 0})


def test_timeout_penalty_charges_only_a_truncation_without_success():
    from door_gym.wrappers import TimeoutPenalty

    plain = gym.make(ENV_ID, max_episode_steps=3)
    shaped = TimeoutPenalty(gym.make(ENV_ID, max_episode_steps=3), 5.0)
    plain.reset(seed=2)
    shaped.reset(seed=2)
    zero = np.zeros(10, np.float32)
    for t in range(3):
        _, r0, te0, tr0, i0 = plain.step(zero)
        _, r1, te1, tr1, i1 = shaped.step(zero)
        assert (te0, tr0) == (te1, tr1) == (False, t == 2)
        assert r1 == pytest.approx(r0 - (5.0 if t == 2 else 0.0), abs=1e-12)
        assert ("timeout_penalty" in i1) == (t == 2)
    with pytest.raises(ValueError, match="timeout penalty"):
        TimeoutPenalty(gym.make(ENV_ID), -1.0)
    from door_gym_lab.train_residual import TrainConfig

    with pytest.raises(ValueError, match="timeout_penalty"):
        TrainConfig().updated({"env.timeout_penalty": float("nan")})


def test_train_warns_when_the_budget_ends_before_the_actor_trains(capsys):
    """A SAC run whose steps end inside learning_starts + critic warm-up trains nothing: a warning
    says so (a 4k-step run used to save its untrained start silently)."""
    from door_gym_lab.train_residual import check_budget, resolve_config, warmup_end_step

    cfg = resolve_config({"algo": "sac", "steps": 4000, "learning_starts": 1000, "critic_warmup": 5000})
    assert warmup_end_step(cfg) >= 4000
    with pytest.warns(UserWarning, match="ends before the actor trains"):
        check_budget(cfg)
    assert "WARNING" in capsys.readouterr().out
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_budget(resolve_config({"algo": "sac", "steps": 50000, "learning_starts": 1000, "critic_warmup": 0}))
        check_budget(resolve_config({"algo": "ppo", "steps": 100}))
