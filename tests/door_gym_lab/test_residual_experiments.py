"""The residual-RL experiments (experiments/residual_rl/): importable from their place, their pure
functions (statistics, configuration of the two agents, the reuse check, the report's pieces) and
short runs of the force-brake and speed-factor reports."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import door_gym  # noqa: F401
from policies.classical import ClassicalPolicy

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

ENV_ID = "door_gym/HardAnyMechanism-v1"
TINY = dict(net_arch=[16, 16], batch_size=16, learning_starts=40, buffer_size=2000, eval_episodes=1, eval_freq=0,
            checkpoint_freq=0, progress=False, threads=1)


def test_experiment_seed_interval_and_summaries():
    from experiments.residual_rl.report import force_stats, per_family, seed_interval

    m, lo, hi = seed_interval([0.9, 0.92, 0.94])
    # Student t, 2 degrees of freedom: 4.303 * 0.02 / sqrt(3)
    assert m == pytest.approx(0.92) and hi - m == pytest.approx(4.3027 * 0.02 / np.sqrt(3), rel=1e-3)
    assert seed_interval([1.0, 0.0])[1:] == (0.0, 1.0)  # clipped to [0, 1]
    assert seed_interval([0.5]) == (0.5, 0.5, 0.5)
    runs = [{"per_family": {"drawer": [2, 3]}, "families": ["drawer"] * 3, "peak_forces": [10.0, 20.0, 30.0]},
            {"per_family": {"drawer": [1, 1]}, "families": ["drawer"], "peak_forces": [float("nan")]}]
    assert per_family(runs) == {"drawer": [3, 4]}
    assert force_stats(runs)["drawer"] == "20 / 29"


def test_experiment_reuses_a_run_saved_before_a_config_field_was_added(tmp_path):
    """experiment.reuse compares configurations through TrainConfig, so a config.json written before a
    field existed (its default keeps the old behaviour), or in the flat layout of before the sections,
    still matches; a real difference does not."""

    from experiments.residual_rl.run import finished_run
    from door_gym_lab.train_residual import resolve_config

    cfg = {"env_id": ENV_ID, "algo": "td3", "residual_mode": "speed", "scale": 1.0, "seed": 2}
    flat = {k: v for section in resolve_config(cfg).to_dict().values() for k, v in section.items()}
    del flat["base_brake"]  # the flat layout, as written before the field existed
    (tmp_path / "config.json").write_text(json.dumps(flat))
    for name in ("train_time.json", "model.zip", "best_model.zip"):
        (tmp_path / name).write_text("{}")
    assert finished_run(tmp_path, cfg)
    assert finished_run(tmp_path, resolve_config(cfg))
    assert not finished_run(tmp_path, {**cfg, "seed": 3})
    assert not finished_run(tmp_path, {**cfg, "base_brake": (60.0, 20.0, 2.0)})
    (tmp_path / "best_model.zip").unlink()
    assert not finished_run(tmp_path, cfg)


def test_paired_counts_and_sign_test_of_the_experiment_report():
    from experiments.residual_rl.report import paired_counts

    ref = {"successes": [True, True, False, False, True, False]}
    runs = [{"successes": [True, False, True, True, True, False]},  # +2 / -1
            {"successes": [True, True, True, False, True, True]}]  # +2 / -0
    counts, p = paired_counts(runs, ref)
    assert counts == [(2, 1), (2, 0)]
    # pooled 4 wins / 1 loss: two-sided binomial P(X <= 1 or X >= 4 | n=5) = 12/32
    assert p == pytest.approx(12 / 32)
    assert paired_counts([ref], ref) == ([(0, 0)], 1.0)


def test_constant_speed_rule_and_discounted_returns():
    """ConstantSpeed(base, k) sends clip(k * base action) every step; the force-brake report's
    discounted return is sum_t gamma^t r_t."""
    from door_gym_lab.train_residual.speed_rules import ConstantSpeed
    from experiments.residual_rl.force_brake import _discounted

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
    for bad in (-0.1, float("inf"), float("nan"), "1"):
        with pytest.raises(ValueError, match="factor"):
            ConstantSpeed(base, bad)
    assert _discounted([1.0, 2.0, 4.0], 0.5) == pytest.approx(1.0 + 1.0 + 1.0)
    assert _discounted([1.0, 2.0, 4.0], 1.0) == pytest.approx(7.0)


def test_residual_speed_report_records_the_held_speed_factor(tmp_path):
    """experiments.residual_rl.residual_speed: per-step speed factors of a trained speed residual, within its
    range and constant within each decision."""
    pytest.importorskip("torch")
    from experiments.residual_rl.residual_speed import speed_factors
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
    from experiments.residual_rl import force_brake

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
    from experiments.residual_rl.report import moving_success

    (tmp_path / "env0.monitor.csv").write_text('#{"t_start": 0}\nr,l,t,is_success\n1.0,3,0.1,True\n-5.0,1,0.3,False\n')
    (tmp_path / "env1.monitor.csv").write_text('#{"t_start": 0}\nr,l,t,is_success\n1.0,2,0.2,True\n')
    steps, ma = moving_success(tmp_path, window=2)
    np.testing.assert_array_equal(steps, [3, 5, 6])  # by time: 3 (t 0.1), 2 (t 0.2), 1 (t 0.3)
    np.testing.assert_allclose(ma, [1.0, 1.0, 0.5])
    assert moving_success(tmp_path / "missing")[0].size == 0


def test_experiment_config_is_base_json_then_files_then_set(tmp_path):
    """configs/base.json holds the values the old command's flags defaulted to (batch 128, train
    every 2 steps, residual penalty 0.5, Gentle v1, 40k steps); a run's file and --set go on top;
    the from-scratch agent drops the residual's fields."""
    from experiments.residual_rl import run as R

    cfg, exp = R.configure()
    assert (cfg.algorithm.batch_size, cfg.algorithm.train_freq, cfg.env.residual_penalty) == (128, 2, 0.5)
    assert (cfg.env.env_id, cfg.run.steps) == ("door_gym/GentleAnyMechanism-v1", 40_000)
    assert exp.seeds == (0, 1, 2) and exp.test_episodes == 100 and exp.doc == "experiments/residual_rl/README.md"
    cfg9, exp9 = R.configure([R.HERE / "configs" / "run9_episode_speed.json"], ["experiment.seeds=[0]"])
    assert (cfg9.algorithm.algo, cfg9.env.residual_mode, cfg9.env.decision_steps) == ("ppo", "speed", 400)
    assert exp9.seeds == (0,) and exp9.scratch_steps == 8000
    agents = R.agent_configs(cfg9, exp9, seed=2)
    res, scr = agents["residual"].resolved(), agents["scratch"].resolved()
    assert res.env.residual and res.algorithm.zero_init and res.run.seed == scr.run.seed == 2
    assert res.run.checkpoint_freq == 1000 and not res.run.progress and res.run.threads == 1
    assert not scr.env.residual and scr.env.residual_penalty == 0.0 and scr.env.decision_steps == 1
    assert scr.env.residual_mode == "additive" and scr.algorithm.critic_warmup == 0 and scr.run.steps == 8000
    assert scr.env.timeout_penalty == res.env.timeout_penalty  # shaping is both agents'
    with pytest.raises(ValueError, match="ExperimentConfig field"):
        R.configure((), ["experiment.seedz=[0]"])
    with pytest.raises(ValueError, match="batch_sise"):
        R.configure((), ["train.algorithm.batch_sise=3"])
    with pytest.raises(ValueError, match="base_brake is a speed rule"):
        R.configure((), ["train.env.base_brake=[60,20,2]"])
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"trian": {}}))
    with pytest.raises(ValueError, match="trian"):
        R.configure([bad])


def test_every_run_config_of_the_readme_loads():
    from experiments.residual_rl import run as R

    files = sorted((R.HERE / "configs").glob("*.json"))
    assert len(files) >= 2
    for path in files:
        R.configure([path])


def test_the_leaderboards_residual_agent_config_is_run_9_seed_0():
    """configs/agents/run9_residual_seed0.json (the training command of the leaderboard's residual
    agent) is exactly the configuration run 9 trains for its residual agent of seed 0."""
    from door_gym_lab.train_residual import TrainConfig
    from experiments.residual_rl import run as R

    cfg, exp = R.configure([R.HERE / "configs" / "run9_episode_speed.json"])
    assert TrainConfig.load(R.HERE / "configs" / "agents" / "run9_residual_seed0.json") == R.agent_configs(cfg, exp, 0)["residual"]


def test_hard_baseline_measures_the_base_policy_per_env_id():
    from experiments.residual_rl.episodes import outcome
    from experiments.residual_rl.hard_baseline import measure_base_policy

    res = measure_base_policy(env_ids=("door_gym/HardDrawer-v1",), episodes=1)
    r = res["door_gym/HardDrawer-v1"]
    assert set(r) == {"success_rate", "per_family", "outcomes"} and r["per_family"]["drawer"][1] == 1
    assert outcome({"is_success": True}) == "success" and outcome({"failure_reason": "excessive_force"}) == "excessive_force"
    assert outcome({}) == "not_opened"  # the runner's name for the time limit
