"""Residual RL: wrapper equivalence, short SAC training with save/load, vectorized envs, hard tasks."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import door_gym  # noqa: F401
from door_gym.hard import HardDoorEnv
from door_gym.wrappers import FlatObservation, ResidualAgent, ResidualWrapper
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
    wrapped = ResidualWrapper(gym.make(ENV_ID), scale=agent.scale, obs_scale=agent.config.obs_scale)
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

    from door_gym_lab.train_residual import load_agent, train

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


def test_train_config_is_a_validated_frozen_dataclass():
    import dataclasses

    from door_gym_lab.train_residual import TrainConfig, parse_args, resolve_config

    cfg = TrainConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.steps = 5
    with pytest.raises(ValueError, match="stepz"):
        TrainConfig.from_dict({"stepz": 10})
    with pytest.raises(ValueError, match="algo"):
        TrainConfig(algo="dqn")
    with pytest.raises(ValueError, match="steps"):
        TrainConfig(steps=0)
    res, scratch = resolve_config({"residual": True}), resolve_config({"residual": False})
    assert (res.zero_init, res.critic_warmup, res.policy_warmup) == (True, 5000, True)
    assert (scratch.zero_init, scratch.critic_warmup, scratch.policy_warmup) == (False, 0, False)
    assert TrainConfig.from_dict(res.to_dict()) == res  # round trip through config.json
    cfg, out, resume, steps_given = parse_args(["--residual", "off", "--steps", "500", "--net-arch", "64,64"])
    assert cfg.steps == 500 and steps_given and cfg.net_arch == (64, 64) and not cfg.resolved().zero_init
    assert resume is None and "scratch" in out
    cfg, *_ = parse_args(["--algo", "td3", "--critic-layer-norm", "--scale-ramp", "2000"])
    assert cfg.critic_layer_norm and cfg.scale_ramp == 2000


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

    cfg = TrainConfig(env_id=door_gym.GENTLE_ID)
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


def test_experiment_seed_interval_and_summaries():
    from door_gym_lab.residual_experiment import _force_stats, _per_family, seed_interval

    m, lo, hi = seed_interval([0.9, 0.92, 0.94])
    # Student t, 2 degrees of freedom: 4.303 * 0.02 / sqrt(3)
    assert m == pytest.approx(0.92) and hi - m == pytest.approx(4.3027 * 0.02 / np.sqrt(3), rel=1e-3)
    assert seed_interval([1.0, 0.0])[1:] == (0.0, 1.0)  # clipped to [0, 1]
    assert seed_interval([0.5]) == (0.5, 0.5, 0.5)
    runs = [{"per_family": {"drawer": [2, 3]}, "families": ["drawer"] * 3, "peak_forces": [10.0, 20.0, 30.0]},
            {"per_family": {"drawer": [1, 1]}, "families": ["drawer"], "peak_forces": [float("nan")]}]
    assert _per_family(runs) == {"drawer": [3, 4]}
    assert _force_stats(runs)["drawer"] == "20 / 29"


@pytest.mark.slow
def test_layer_norm_critic_and_scale_curriculum(tmp_path):
    """TD3 with a LayerNorm critic and a residual-scale ramp: the critic has the LayerNorms, the
    training env's scale follows scale * clip((t - start) / ramp, 0, 1), evaluations during the
    ramp never become the best model, and the saved model loads with its custom policy class."""
    th = pytest.importorskip("torch")
    import dataclasses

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
    assert warmup_end_step(dataclasses.replace(model_cfg, train_freq=2)) == 80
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
        TrainConfig(residual=False, scale_ramp=10)
    with pytest.raises(ValueError, match="critic_layer_norm"):
        TrainConfig(algo="ppo", critic_layer_norm=True)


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
    assert agent.mode == "speed" and agent.config.include_prev_wrench
    wrapped = ResidualWrapper(gym.make(ENV_ID), mode="speed", scale=1.0, obs_scale=agent.config.obs_scale,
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
        TrainConfig(algo="sac", zero_reg=1.0)
    with pytest.raises(ValueError, match="n_step"):
        TrainConfig(n_step=0)


def test_force_brake_rule_scales_the_base_action_by_the_extrapolated_force():
    from door_gym_lab.force_brake import ForceBrake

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
    from door_gym_lab.force_brake import ForceBrake
    from door_gym_lab.train_residual import TrainConfig, make_base_policy, wrap_env

    cfg = TrainConfig(env_id=ENV_ID, algo="td3", residual_mode="speed", scale=1.0, base_brake=(20.0, 10.0, 2.0))
    assert cfg.base_brake == (20.0, 10.0, 2.0) and cfg.to_dict()["base_brake"] == [20.0, 10.0, 2.0]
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

    cli, *_ = parse_args(["--algo", "td3", "--residual-mode", "speed", "--scale", "1.0", "--base-brake", "60,20,2"])
    assert cli.base_brake == (60.0, 20.0, 2.0) and parse_args([])[0].base_brake == ()
    with pytest.raises(ValueError, match="base_brake"):
        TrainConfig(base_brake=(60.0, 20.0))
    with pytest.raises(ValueError, match="base_brake"):
        TrainConfig(residual=False, base_brake=(60.0, 20.0, 2.0))
    with pytest.raises(ValueError, match="width"):
        ForceBrake.parse_rule("60,0,2")


def test_experiment_reuses_a_run_saved_before_a_config_field_was_added(tmp_path):
    """--reuse compares configurations through TrainConfig, so a config.json written before a field
    existed (its default keeps the old behaviour) still matches; a real difference does not."""
    import json

    from door_gym_lab.residual_experiment import _finished_run
    from door_gym_lab.train_residual import resolve_config

    cfg = {"env_id": ENV_ID, "algo": "td3", "residual_mode": "speed", "scale": 1.0, "seed": 2}
    saved = resolve_config(cfg).to_dict()
    del saved["base_brake"]  # as written before the field existed
    (tmp_path / "config.json").write_text(json.dumps(saved))
    for name in ("train_time.json", "model.zip", "best_model.zip"):
        (tmp_path / name).write_text("{}")
    assert _finished_run(tmp_path, cfg)
    assert not _finished_run(tmp_path, {**cfg, "seed": 3})
    assert not _finished_run(tmp_path, {**cfg, "base_brake": (60.0, 20.0, 2.0)})
    (tmp_path / "best_model.zip").unlink()
    assert not _finished_run(tmp_path, cfg)


def test_paired_counts_and_sign_test_of_the_experiment_report():
    from door_gym_lab.residual_experiment import paired_counts

    ref = {"successes": [True, True, False, False, True, False]}
    runs = [{"successes": [True, False, True, True, True, False]},  # +2 / -1
            {"successes": [True, True, True, False, True, True]}]  # +2 / -0
    counts, p = paired_counts(runs, ref)
    assert counts == [(2, 1), (2, 0)]
    # pooled 4 wins / 1 loss: two-sided binomial P(X <= 1 or X >= 4 | n=5) = 12/32
    assert p == pytest.approx(12 / 32)
    assert paired_counts([ref], ref) == ([(0, 0)], 1.0)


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
        TrainConfig(residual=False, decision_steps=5)
    with pytest.raises(ValueError, match="decision_steps"):
        TrainConfig(decision_steps=0)


def test_constant_speed_rule_and_discounted_returns():
    """ConstantSpeed(base, k) sends clip(k * base action) every step; the force-brake report's
    discounted return is sum_t gamma^t r_t."""
    from door_gym_lab.force_brake import ConstantSpeed, _discounted

    env = gym.make(ENV_ID)
    base, ref = ClassicalPolicy.for_env(env, controller="c2"), ClassicalPolicy.for_env(env, controller="c2")
    rule = ConstantSpeed(base, 0.7)
    obs, _ = env.reset(seed=5)
    rule.reset()
    ref.reset()
    for _ in range(10):
        a, _ = rule.predict(obs)
        b, _ = ref.predict(obs)
        np.testing.assert_allclose(a, np.clip(0.7 * np.asarray(b, np.float64), -1, 1).astype(np.float32))
        obs, *_ = env.step(a)
    for bad in (-0.1, 1.3, float("nan")):
        with pytest.raises(ValueError, match="factor"):
            ConstantSpeed(base, bad)
    assert _discounted([1.0, 2.0, 4.0], 0.5) == pytest.approx(1.0 + 1.0 + 1.0)
    assert _discounted([1.0, 2.0, 4.0], 1.0) == pytest.approx(7.0)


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
        TrainConfig(timeout_penalty=float("nan"))


def test_residual_speed_report_records_the_held_speed_factor(tmp_path):
    """door_gym_lab.residual_speed: per-step speed factors of a trained speed residual, within its
    range and constant within each decision."""
    pytest.importorskip("torch")
    from door_gym_lab.residual_speed import speed_factors
    from door_gym_lab.train_residual import train

    cfg = {**TINY, "steps": 60, "critic_warmup": 0, "seed": 1, "algo": "td3", "residual_mode": "speed",
           "scale": 1.0, "decision_steps": 4, "speed_range": (0.5, 1.25), "zero_init": False}
    train(cfg, tmp_path / "run")
    (rec,) = speed_factors(str(tmp_path / "run"), [7])
    k = np.asarray(rec["k"])
    assert len(k) == rec["length"] > 4 and np.all((k >= 0.5) & (k <= 1.25))
    n = len(k) // 4 * 4
    blocks = k[:n].reshape(-1, 4)
    assert np.all(blocks == blocks[:, :1])
    assert len(np.unique(blocks[:, 0])) > 1  # an untrained, not zero-initialised actor: the factor changes


def test_force_brake_report_pairs_presets_on_the_same_seeds(capsys):
    """``--presets default v2.3``: one base row per preset on the same seeds, the second paired with
    the first (won / lost); on the Gentle 60 N lid of tuning seed 20007 the v2.3 probe loses the
    episode on the force limit and v2.4's (the default) does not."""
    from door_gym.registration import GENTLE_ID_V1 as GENTLE
    from door_gym_lab import force_brake

    r23 = force_brake.run(GENTLE, range(20007, 20008), None, {"max_force": 60.0}, preset="v2.3")
    assert r23["successes"] == [False] and r23["outcomes"] == {"excessive_force": 1}
    with pytest.raises(ValueError, match="preset"):
        force_brake.run(ENV_ID, range(1), None, preset="v9")
    force_brake.main(["--env-kwargs", '{"max_force": 60}', "--seed", "20007", "--episodes", "1",
                      "--presets", "default", "v2.3", "--rules", "--failures"])
    lines = capsys.readouterr().out.splitlines()
    rows = [ln for ln in lines if ln.startswith("| base policy")]
    assert len(rows) == 3 and "preset v2.3" in rows[1] and "preset v2.3" in rows[2]  # 2 rows + 1 failure
    failure = rows[2].split(" | ")
    assert failure[1:4] == ["20007", "sliding_lid", "excessive_force"] and failure[5] == "probing"
    peak, lateral = (float(v) for v in failure[6].split(" / "))
    assert peak > 60.0 and lateral > 0.9 * peak  # the force that ended it lay across the lid's rail
    assert r23["failures"][0]["phase"] == "probing"
    assert rows[0].split(" | ")[1] == "1/1" and rows[1].split(" | ")[1] == "0/1"
    assert rows[1].split(" | ")[-2] == "+0 / -1"


def test_training_curve_and_episode_count_from_the_monitor_csvs(tmp_path):
    """moving_success reads every Monitor CSV of a run (episodes sorted by time): cumulative steps,
    moving-average success (the experiment's count of training episodes is the length of these)."""
    from door_gym_lab.residual_experiment import moving_success

    (tmp_path / "env0.monitor.csv").write_text('#{"t_start": 0}\nr,l,t,is_success\n1.0,3,0.1,True\n-5.0,1,0.3,False\n')
    (tmp_path / "env1.monitor.csv").write_text('#{"t_start": 0}\nr,l,t,is_success\n1.0,2,0.2,True\n')
    steps, ma = moving_success(tmp_path, window=2)
    np.testing.assert_array_equal(steps, [3, 5, 6])  # by time: 3 (t 0.1), 2 (t 0.2), 1 (t 0.3)
    np.testing.assert_allclose(ma, [1.0, 1.0, 0.5])
    assert moving_success(tmp_path / "missing")[0].size == 0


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


def test_train_residual_help_shows_on_off_flags_as_typed(capsys):
    from door_gym_lab.train_residual import parse_args

    with pytest.raises(SystemExit):
        parse_args(["--help"])
    text = capsys.readouterr().out
    for flag in ("--residual {on,off}", "--zero-init {on,off}", "--policy-warmup {on,off}"):
        assert flag in text, flag
    assert "(default: on)" in text
