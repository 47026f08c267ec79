"""The Ray Tune sweep of residual training (door_gym_lab/tune_residual.py): grid parsing and
validation, and a 2-trial sweep end to end on a tiny budget (skipped without torch/sb3 or ray)."""

import csv
import json

import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from door_gym_lab import tune_residual as T  # noqa: E402
from door_gym_lab.train_residual import TrainConfig  # noqa: E402

TINY = {"algorithm": dict(net_arch=(16, 16), batch_size=16, learning_starts=20, buffer_size=500, critic_warmup=0),
        "run": dict(checkpoint_freq=0, steps=60, eval_freq=30, eval_episodes=1),
        "env": dict(env_kwargs={"max_episode_steps": 40})}


def test_grid_values_are_parsed_by_field_type_and_validated():
    assert T.parse_assignment("learning_rate=3e-4,1e-3", many=True) == ("learning_rate", (3e-4, 1e-3))
    assert T.parse_assignment("scale=1", many=True) == ("scale", (1.0,))
    assert T.parse_assignment("algorithm.batch_size=64", many=False) == ("algorithm.batch_size", 64)
    assert T.parse_assignment("residual=on,off", many=True) == ("residual", (True, False))
    assert T.parse_assignment("net_arch=[64,64],[256,256]", many=True) == ("net_arch", ([64, 64], [256, 256]))
    assert T.parse_assignment("learning_starts=none", many=False) == ("learning_starts", None)
    assert T.parse_assignment("ent_coef=0.2", many=False) == ("ent_coef", 0.2)
    assert T.parse_assignment("ent_coef=auto_0.1", many=False) == ("ent_coef", "auto_0.1")
    with pytest.raises(ValueError, match="residual_scale"):
        T.parse_assignment("residual_scale=0.1,0.2", many=True)
    with pytest.raises(ValueError, match="batch_size"):
        T.parse_assignment("batch_size=1.5", many=True)
    with pytest.raises(ValueError, match="FIELD=VALUE"):
        T.parse_assignment("learning_rate", many=True)

    sweep = T.SweepConfig(base=TrainConfig().updated({"run.threads": 1}), seeds=(0, 1, 2),
                          grid=(("learning_rate", (3e-4, 1e-3)), ("scale", (0.1, 0.2))))
    trials = sweep.trials()
    assert len(trials) == 12 and len({t.name for t in trials}) == 12
    assert trials[0].name == "s0_learning_rate=0.0003_scale=0.1" and trials[1].seed == 1
    last = trials[-1].config
    assert last.algorithm.learning_rate == 1e-3 and last.env.scale == 0.2 and last.run.seed == 2
    assert all(not t.config.run.progress for t in trials) and sweep.trial_cpus() == 1.0
    assert T.SweepConfig(base=TrainConfig().updated({"n_envs": 2, "threads": 1})).trial_cpus() == 3.0
    dotted = T.SweepConfig(grid=(("algorithm.learning_rate", (1e-3,)),)).trials()
    assert dotted[0].name == "s0_algorithm.learning_rate=0.001" and dotted[0].config.algorithm.learning_rate == 1e-3
    with pytest.raises(ValueError, match=r"unknown TrainConfig field\(s\) \['residual_scale'\]"):
        T.SweepConfig(grid=(("residual_scale", (0.1,)),))
    for name in ("seed", "run.seed"):
        with pytest.raises(ValueError, match="seeds"):
            T.SweepConfig(grid=((name, (0, 1)),))
    with pytest.raises(ValueError, match="appears twice"):
        T.SweepConfig(grid=(("scale", (0.1,)), ("env.scale", (0.2,))))
    with pytest.raises(ValueError, match="no values"):
        T.SweepConfig(grid=(("scale", ()),))
    with pytest.raises(ValueError, match="TrainConfig.algorithm.learning_rate"):
        T.SweepConfig(grid=(("learning_rate", (1e-3, -1.0)),))  # a bad value: TrainConfig's own error
    with pytest.raises(ValueError, match="seeds"):
        T.SweepConfig(seeds=())
    with pytest.raises(ValueError, match="working_dir needs an address"):
        T.SweepConfig(working_dir=".")
    with pytest.raises(SystemExit, match="residual_scale"):
        T.main(["--grid", "residual_scale=0.1,0.2"])
    args = T.build_parser().parse_args(["--seeds", "0,1", "--grid", "scale=0.1,0.2", "--timesteps", "500",
                                        "--eval-episodes", "3", "--set", "batch_size=32", "--address", "auto"])
    sweep = T.sweep_from_args(args)
    assert sweep.seeds == (0, 1) and sweep.grid == (("scale", (0.1, 0.2)),) and sweep.address == "auto"
    b = sweep.base
    assert (b.run.steps, b.run.eval_episodes, b.algorithm.batch_size, b.run.threads) == (500, 3, 32, 1)


@pytest.mark.slow
def test_two_trial_sweep_end_to_end(tmp_path):
    ray = pytest.importorskip("ray")
    from door_gym_lab.train_residual import load_agent

    sweep = T.SweepConfig(base=TrainConfig.from_dict(TINY), seeds=(0,), grid=(("learning_rate", (3e-4, 1e-3)),),
                          out=str(tmp_path / "sweep"), max_concurrent=2, verbose=0)
    res = T.run_sweep(sweep)
    assert not ray.is_initialized()
    out = tmp_path / "sweep"
    assert [r["name"] for r in res.rows] == ["s0_learning_rate=0.0003", "s0_learning_rate=0.001"]
    for r in res.rows:
        assert r["status"] == "ok", r
        assert r["timesteps"] == 60 and 0.0 <= r["success_rate"] <= r["best_success_rate"] <= 1.0
        evals = list(csv.DictReader(open(out / "trials" / r["name"] / "eval.csv")))
        assert [float(e["timesteps"]) for e in evals] == [0.0, 30.0, 60.0]  # start, periodic, end
        assert float(evals[-1]["success_rate"]) == r["success_rate"]
        # Tune got every evaluation, then the final report (with the checkpoint).
        reports = [json.loads(line) for line in open(out / "tune" / "sweep" / r["name"] / "result.json")]
        assert [(p["final"], p["timesteps"]) for p in reports] == [(0, 0.0), (0, 30.0), (0, 60.0), (1, 60.0)]
        assert reports[-1]["torch_threads"] == 1  # no oversubscription
    with open(out / "results.csv") as fh:
        assert [row["name"] for row in csv.DictReader(fh)] == [r["name"] for r in res.rows]
    saved = json.loads((out / "results.json").read_text())
    assert saved["best"]["name"] == res.best["name"] and len(saved["grid_points"]) == 2
    assert "| s0_learning_rate=0.0003 | 0 | 0.0003 | ok |" in (out / "results.md").read_text()
    best = max(res.rows, key=lambda r: (r["success_rate"], r["mean_reward"]))
    assert res.best["name"] == best["name"]
    agent = load_agent(out / "best")  # model.zip + config.json of the best trial
    assert agent.config.algorithm.learning_rate == best["learning_rate"] and agent.config.run.seed == 0
    assert json.loads((out / "best" / "trial.json").read_text())["name"] == best["name"]
    with pytest.raises(FileExistsError, match="--overwrite"):
        T.run_sweep(sweep)
