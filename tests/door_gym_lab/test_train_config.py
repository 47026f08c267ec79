"""The sectioned training configuration (door_gym_lab/train_residual/config.py): one set of
defaults, JSON files, ``--set`` overrides, the flat layout of older config.json files, errors that
name the field, and the command line built on it."""

import dataclasses
import json

import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from door_gym_lab.train_residual import (AlgorithmSection, EnvSection, RunSection, TrainConfig,  # noqa: E402
                                         configure, parse_args, resolve_config)

#: The flat ``config.json`` a run saved before the sections (every field, resolved), as written then.
OLD_FLAT = {
    "env_id": "door_gym/GentleAnyMechanism-v1", "env_kwargs": {"max_force": 60}, "algo": "ppo", "residual": True,
    "scale": 1.0, "residual_mode": "speed", "speed_range": [0.0, 1.25], "include_prev_wrench": False,
    "decision_steps": 300, "base_brake": [], "residual_penalty": 0.0, "peak_force_penalty": 0.0,
    "timeout_penalty": 5.0, "include_base_action": True, "include_direction": True, "obs_scale": "default",
    "base_controller": "c2", "steps": 1500, "n_envs": 1, "seed": 2, "net_arch": [256, 256], "learning_rate": 0.0003,
    "gamma": 0.99, "batch_size": 128, "buffer_size": 300000, "learning_starts": 1000, "train_freq": 2,
    "gradient_steps": 1, "tau": 0.005, "ent_coef": "auto_0.1", "target_entropy": "auto", "zero_init": True,
    "init_std": 0.3, "critic_warmup": 2, "policy_warmup": True, "n_steps": 64, "n_epochs": 10, "ppo_batch_size": 64,
    "action_noise": 0.1, "critic_layer_norm": False, "zero_reg": 0.0, "n_step": 1, "scale_ramp": 0,
    "eval_freq": 250, "eval_episodes": 10, "eval_seed": 100000, "checkpoint_freq": 1000, "device": "cpu",
    "threads": 1, "progress": False, "verbose": 0}


def test_the_sections_hold_todays_defaults_once():
    cfg = TrainConfig()
    assert (cfg.env.env_id, cfg.env.scale, cfg.env.residual_penalty) == ("door_gym/HardAnyMechanism-v1", 0.05, 0.0)
    assert (cfg.algorithm.algo, cfg.algorithm.batch_size, cfg.algorithm.train_freq) == ("sac", 256, 1)
    assert (cfg.run.steps, cfg.run.eval_freq, cfg.run.seed) == (100_000, 10_000, 0)
    n_fields = sum(len(dataclasses.fields(c)) for c in (EnvSection, AlgorithmSection, RunSection))
    # every field of the flat config in exactly one section, plus env.base_speed (added after the sections)
    assert n_fields == len(OLD_FLAT) + 1 == 52
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.run.steps = 5
    res, scratch = resolve_config({"env": {"residual": True}}), resolve_config({"env": {"residual": False}})
    a, b = res.algorithm, scratch.algorithm
    assert (a.zero_init, a.critic_warmup, a.policy_warmup, a.learning_starts) == (True, 5000, True, 1000)
    assert (b.zero_init, b.critic_warmup, b.policy_warmup) == (False, 0, False)


def test_a_config_file_round_trips_and_sets_only_the_fields_it_names(tmp_path):
    cfg = TrainConfig().updated({"algorithm.algo": "td3", "env.residual_mode": "speed", "env.scale": 1.0,
                                 "env.base_brake": (60, 20, 2), "algorithm.net_arch": [64, 64], "run.seed": 3})
    path = tmp_path / "run.json"
    path.write_text(json.dumps(cfg.to_dict()))
    assert TrainConfig.load(path) == cfg and TrainConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.env.base_brake == (60.0, 20.0, 2.0) and cfg.algorithm.net_arch == (64, 64)
    assert set(cfg.to_dict()) == {"env", "algorithm", "run"}
    part = tmp_path / "part.json"
    part.write_text(json.dumps({"algorithm": {"batch_size": 128}, "run": {"steps": 40000}}))
    later = tmp_path / "later.json"
    later.write_text(json.dumps({"run": {"steps": 500}}))
    got = configure([part, later])
    assert (got.algorithm.batch_size, got.run.steps) == (128, 500)  # later files win
    assert dataclasses.replace(got, algorithm=AlgorithmSection(), run=RunSection()) == TrainConfig()
    assert isinstance(TrainConfig.from_dict({"env": {"scale": 1}}).env.scale, float)  # JSON's 1 for 1.0


def test_set_overrides_take_dotted_or_bare_names_parsed_by_type():
    cfg = configure((), ["algorithm.batch_size=128", "train_freq=2", "env.residual=off", "learning_starts=none",
                         "env.env_kwargs={\"max_force\": 60}", "net_arch=[32,32]", "ent_coef=auto_0.2"])
    a = cfg.algorithm
    assert (a.batch_size, a.train_freq, a.learning_starts, a.net_arch, a.ent_coef) == (128, 2, None, (32, 32), "auto_0.2")
    assert cfg.env.residual is False and cfg.env.env_kwargs == {"max_force": 60}
    assert cfg.resolved().algorithm.critic_warmup == 0


def test_an_old_flat_config_json_loads_into_the_sections(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps(OLD_FLAT))
    cfg = TrainConfig.load(tmp_path / "config.json")
    assert cfg.env.env_kwargs == {"max_force": 60} and cfg.env.decision_steps == 300
    assert (cfg.algorithm.algo, cfg.algorithm.n_steps, cfg.algorithm.init_std) == ("ppo", 64, 0.3)
    assert (cfg.run.steps, cfg.run.eval_freq, cfg.run.seed) == (1500, 250, 2)
    for name, value in OLD_FLAT.items():
        section = next(s for s in ("env", "algorithm", "run") if name in cfg.to_dict()[s])
        assert cfg.to_dict()[section][name] == value, name
    partial = {k: v for k, v in OLD_FLAT.items() if k != "base_brake"}  # written before base_brake existed
    assert TrainConfig.from_dict(partial) == cfg


def test_bad_keys_and_values_raise_value_errors_naming_the_field():
    with pytest.raises(ValueError, match="stepz"):
        TrainConfig.from_dict({"stepz": 10})
    with pytest.raises(ValueError, match=r"'env.steps' \(steps is run.steps\)"):
        TrainConfig.from_dict({"env": {"steps": 10}})
    with pytest.raises(ValueError, match="section.*'runs'"):
        TrainConfig.from_dict({"runs": {"steps": 10}, "env": {}})
    with pytest.raises(ValueError, match="algorithm.batch_sise"):
        configure((), ["algorithm.batch_sise=3"])
    with pytest.raises(ValueError, match=r"TrainConfig.algorithm.batch_size: cannot read '1.5'"):
        configure((), ["batch_size=1.5"])
    with pytest.raises(ValueError, match="TrainConfig.algorithm.algo"):
        TrainConfig().updated({"algo": "dqn"})
    with pytest.raises(ValueError, match="TrainConfig.run.steps"):
        TrainConfig().updated({"run.steps": 0})
    with pytest.raises(ValueError, match="TrainConfig.env.scale"):
        TrainConfig.from_dict({"env": {"scale": -1}})
    with pytest.raises(ValueError, match="FIELD=VALUE"):
        configure((), ["batch_size"])


def test_command_line_reads_config_files_then_set_and_lists_every_field(tmp_path, capsys):
    path = tmp_path / "run.json"
    path.write_text(json.dumps({"env": {"residual": False}, "run": {"steps": 900}}))
    cfg, out, resume = parse_args(["--config", str(path), "--set", "run.steps=500", "--set", "net_arch=[64,64]"])
    assert cfg.run.steps == 500 and cfg.algorithm.net_arch == (64, 64) and not cfg.resolved().algorithm.zero_init
    assert resume is None and out == "results/residual/HardAnyMechanism-v1_sac_scratch_s0"
    # --resume: the run's saved configuration, with --set on top (the budget raised)
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(OLD_FLAT))
    cfg, _, resume = parse_args(["--out", str(run), "--resume", "--set", "run.steps=3000"])
    assert resume == "auto" and cfg.run.steps == 3000 and cfg.algorithm.algo == "ppo"
    with pytest.raises(SystemExit):
        parse_args(["--help"])
    text = capsys.readouterr().out
    for flag in ("--config FILE", "--set FIELD=VALUE", "--resume", "--out"):
        assert flag in text, flag
    for line in ("algorithm.batch_size = 256", "env.residual_penalty = 0.0", "run.steps = 100000",
                 "algorithm.critic_warmup = null"):
        assert line in text, line
