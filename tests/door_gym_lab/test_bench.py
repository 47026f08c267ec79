"""door_gym_lab.bench: suites, policy specs, score cards, the bench command."""

import json

import gymnasium as gym
import numpy as np
import pytest

import door_gym  # noqa: F401  (registers the ids)
from door_gym_lab.bench.policy_specs import resolve_policy
from door_gym_lab.bench.run import main, run_bench
from door_gym_lab.bench.scorecard import (SCHEMA_VERSION, load_scorecard, save_scorecard, scorecard_markdown,
                                          wilson_interval)
from door_gym_lab.bench.suites import SUITES, get_suite, suite_seed, tuning_and_training_seeds

#: The first seeds of the first two ids of every suite, as published: a change is a new suite version.
#: The v3 ids (the seeds hash the id, version included).
PINNED = {"standard": [2840815031, 3314659411], "variants": [960478335, 4083247822],
          "hard": [616615144, 1190800008], "strict": [3441921558, 2871008672], "timed": [1909216108, 3409450250],
          "ood": [663501748, 3400835506]}
#: The v2 ids' first seeds, as published for v2 (the leaderboard and cards measured on v2 used them).
PINNED_V2 = {"standard": [4031046449, 4095072027], "variants": [152069186, 2557953745],
             "hard": [613375364, 3485141351], "strict": [693266463, 1950752832], "timed": [1168318790, 2400890511],
             "ood": [518947230, 886856366]}


def test_the_v2_ids_keep_their_published_seeds():
    for name, suite in SUITES.items():
        v2_ids = [i.rsplit("-", 1)[0] + "-v2" for i in suite.ids[:2]]
        assert [suite_seed(name, i, 0) for i in v2_ids] == PINNED_V2[name]


def test_suites_are_registered_ids_with_pinned_seeds():
    for name, suite in SUITES.items():
        for env_id in suite.ids:
            gym.spec(env_id)  # registered
        tasks = suite.tasks()
        assert len(tasks) == len(suite.ids) * suite.episodes == len(suite.ids) * 50
        assert [suite_seed(name, i, 0) for i in suite.ids[:2]] == PINNED[name]
        assert len({(t.env_id, t.seed) for t in tasks}) == len(tasks)  # no repeated pair
    assert json.loads(get_suite("strict").env_kwargs) == {"max_force": 60.0}
    timed = get_suite("timed")
    assert json.loads(timed.kwargs_of("door_gym/Drawer-v3")) == {"max_episode_time": 4.5}
    assert {json.loads(t.env_kwargs)["max_episode_time"] for t in timed.tasks(1)} == {4.5, 8.45, 4.6, 8.15, 7.85, 5.1}
    assert all(i.startswith("door_gym/OOD") for i in get_suite("ood").ids)
    with pytest.raises(ValueError, match="unknown suite 'nope'"):
        get_suite("nope")
    with pytest.raises(ValueError, match="episodes must be an int in"):
        get_suite("standard").tasks(0)


def test_suite_seeds_are_disjoint_from_every_tuning_and_training_seed():
    used = tuning_and_training_seeds()
    assert 0 in used and 100_049 in used and len(used) > 200_000  # the registry holds what it says
    for suite in SUITES.values():
        assert not used & {t.seed for t in suite.tasks()}, suite.name


def test_wilson_interval():
    lo, hi = wilson_interval(50, 50)
    assert hi == 1.0 and lo == pytest.approx(0.9287, abs=1e-4)
    lo, hi = wilson_interval(25, 50)
    assert lo == pytest.approx(0.3664, abs=1e-4) and hi == pytest.approx(0.6336, abs=1e-4)
    assert all(np.isnan(wilson_interval(0, 0)))


@pytest.mark.parametrize("spec, kind, label", [
    ("classical", "classical", "classical-c2"), ("classical:c4", "classical", "classical-c4"),
    ("classical:thesis", "classical", "classical-thesis-c2"), ("classical:thesis:c1", "classical", "classical-thesis-c1"),
    ("oracle", "oracle", "oracle"), ("random", "factory", "random"), ("idle", "factory", "idle"),
    ("tests.door_gym_lab.test_bench:make_idle", "factory", "make_idle"),
])
def test_policy_specs(spec, kind, label):
    ps, kwargs = resolve_policy(spec)
    assert (ps.kind, ps.label, kwargs) == (kind, label, {})


@pytest.mark.parametrize("spec, message", [
    ("classical:nopreset", "unknown ClassicalPolicyConfig preset 'nopreset'"),
    ("missing/model.zip", "no such file"), ("sac", "is none of"), ("", "non-empty"),
])
def test_bad_policy_specs_name_the_problem(spec, message):
    with pytest.raises(ValueError, match=message):
        resolve_policy(spec)


def make_idle():
    from door_gym_lab.bench.policy_specs import IdlePolicy

    return IdlePolicy()


def make_always_raising():
    raise ImportError("no such policy module")


def test_a_policy_that_raises_is_an_episode_outcome_and_the_card_is_complete(tmp_path):
    card = run_bench("tests.door_gym_lab.test_bench:make_always_raising", "strict", episodes=2, workers=1, progress=False)
    assert card["overall"]["episodes"] == 12 and card["overall"]["successes"] == 0
    assert card["overall"]["failures"] == {"policy_error": 12}
    assert all(e["env_id"] in SUITES["strict"].ids for e in card["episodes"])
    assert all("no such policy module" in e["error"] for e in card["episodes"])


def test_the_command_checks_policy_out_and_counts_before_the_first_episode(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for argv, message in (
        (["--policy", "nosuchmod:func", "--suite", "strict", "--out", str(tmp_path / "x")], "cannot load 'nosuchmod:func'"),
        (["--policy", "idle", "--suite", "strict", "--out", str(a_file)], "is a file"),
        (["--policy", "idle", "--suite", "strict", "--out", str(a_file / "child")], "not a writable directory"),
        (["--policy", "idle", "--suite", "strict", "--workers", "0"], "--workers must be >= 1"),
        (["--policy", "idle", "--suite", "strict", "--episodes", "0", "--out", str(tmp_path / "y")], "episodes must be"),
    ):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2 and message in capsys.readouterr().err, argv
    out = tmp_path / "card"
    assert main(["--policy", "idle", "--suite", "strict", "--episodes", "1", "--workers", "1", "--out", str(out),
                 "--no-progress"]) == 0
    before = (out / "scorecard.json").read_text()
    with pytest.raises(SystemExit):  # another episode count into the same folder: refused, the card kept
        main(["--policy", "idle", "--suite", "strict", "--episodes", "2", "--workers", "1", "--out", str(out), "--no-progress"])
    assert "holds the card of another run" in capsys.readouterr().err and (out / "scorecard.json").read_text() == before
    assert main(["--policy", "idle", "--suite", "strict", "--episodes", "2", "--workers", "1", "--out", str(out),
                 "--no-progress", "--overwrite"]) == 0
    assert load_scorecard(out / "scorecard.json")["suite"]["episodes_per_id"] == 2


def test_classical_scorecard_of_a_short_suite_round_trips(tmp_path):
    card = run_bench("classical", "standard", episodes=1, workers=2, progress=False)
    assert card["schema_version"] == SCHEMA_VERSION and card["suite"]["name"] == "standard"
    assert list(card["per_id"]) == list(SUITES["standard"].ids) and card["overall"]["episodes"] == 6
    first = card["episodes"][0]
    assert first["seed"] == PINNED["standard"][0] and first["env_id"] == "door_gym/Drawer-v3"
    assert card["overall"]["successes"] == sum(e["success"] for e in card["episodes"])
    for c in card["per_id"].values():
        if c["successes"]:
            assert c["median_time_to_open_s"] > 0
    json_path, md_path = save_scorecard(card, tmp_path)
    assert load_scorecard(json_path) == json.loads(json.dumps(card))
    assert "| **all** |" in md_path.read_text() and scorecard_markdown(card) == md_path.read_text()
    bad = dict(card, schema_version=SCHEMA_VERSION + 1)
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="schema_version"):
        load_scorecard(tmp_path / "bad.json")


def test_records_are_the_same_in_one_process_and_in_a_pool():
    one = run_bench("random", "strict", episodes=1, workers=1, progress=False)
    two = run_bench("random", "strict", episodes=1, workers=2, progress=False)
    assert one["episodes"] == two["episodes"]
    assert all(e["steps"] >= 1 for e in one["episodes"])  # the random policy ran (it trips a limit within a few steps)


@pytest.fixture(scope="module")
def tiny_sb3_model(tmp_path_factory):
    from stable_baselines3 import PPO

    env = gym.make("door_gym/Drawer-v2", action_mode="ee_velocity", flat_obs=True)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, verbose=0)
    model.learn(64)
    path = tmp_path_factory.mktemp("sb3") / "tiny_ppo.zip"
    model.save(str(path))
    return path


def test_sb3_zip_gets_its_observation_format_and_action_mode(tiny_sb3_model, tmp_path, capsys):
    spec, kwargs = resolve_policy(str(tiny_sb3_model))
    assert kwargs == {"flat_obs": True, "action_mode": "ee_velocity"} and spec.kind == "factory"
    assert main(["--policy", str(tiny_sb3_model), "--suite", "standard", "--episodes", "1", "--workers", "1",
                 "--out", str(tmp_path), "--no-progress"]) == 0
    card = load_scorecard(tmp_path / "scorecard.json")
    assert card["policy"]["env_kwargs"] == {"action_mode": "ee_velocity", "flat_obs": True}
    assert card["overall"]["episodes"] == 6
    assert "| **all** |" in capsys.readouterr().out


def test_a_model_of_another_task_is_refused(tmp_path):
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", gym.make("CartPole-v1"), n_steps=32, batch_size=32, n_epochs=1, verbose=0)
    path = tmp_path / "cartpole.zip"
    model.save(str(path))
    with pytest.raises(ValueError, match="observation space"):
        resolve_policy(str(path))


def test_list_prints_every_suite(capsys):
    assert main(["--list"]) == 0
    out = capsys.readouterr().out
    for name in SUITES:
        assert out.count(f"{name} (v1") == 1


@pytest.mark.slow
def test_ray_backend_gives_the_same_records():
    pytest.importorskip("ray")
    local = run_bench("idle", "standard", episodes=1, workers=2, progress=False)
    ray = run_bench("idle", "standard", episodes=1, workers=2, backend="ray", progress=False)
    assert local["episodes"] == ray["episodes"]


def test_leaderboard_table_from_cards():
    from door_gym_lab.bench.leaderboard import leaderboard_markdown

    def card(k, n):
        return {"overall": {"successes": k, "episodes": n, "success_rate": k / n, "wilson95": list(wilson_interval(k, n))}}

    cards = {"classical-c2": {"standard": card(10, 10), "ood": card(7, 10)}, "idle": {"standard": card(0, 10), "ood": card(0, 10)}}
    text = leaderboard_markdown(cards, ["standard", "ood"], 10, "python -m door_gym_lab.bench.leaderboard --episodes 10", 1.0)
    assert "| policy | `standard` | `ood` | gap standard - ood |" in text
    row = next(line for line in text.splitlines() if line.startswith("| `classical-c2`"))
    assert "**100 %** (72-100)" in row and "**70 %** (40-89)" in row and "+30 pp" in row
    assert text.index("`idle`") < text.index("`classical-c2`")  # the LEADERBOARD order


@pytest.mark.slow
def test_a_residual_run_is_scored_with_its_base_policy_bound_to_the_scored_env(tmp_path):
    from door_gym_lab.train_residual import train
    from tests.door_gym_lab.test_residual import TINY

    train({**TINY, "steps": 120, "seed": 1, "env_kwargs": {"max_force": 60.0}}, tmp_path / "run")
    spec, kwargs = resolve_policy(str(tmp_path / "run"))
    assert spec.factory.endswith(":residual_policy") and kwargs == {} and spec.label == "run"
    from door_gym_lab.bench.policy_specs import residual_policy

    pol = residual_policy(str(tmp_path / "run"))
    assert pol.agent.base_policy.config.force.force_limit == 60.0  # bound to the training env
    pol.wrap_env(gym.make("door_gym/Drawer-v2"))
    assert pol.agent.base_policy.config.force.force_limit == 100.0  # rebound to the scored env
    card = run_bench(str(tmp_path / "run"), "standard", episodes=1, workers=1, progress=False)
    assert card["overall"]["episodes"] == 6


def _card_of(successes: dict[tuple[str, int], bool], suite: str = "timed", spec: str = "p") -> dict:
    s = SUITES[suite]
    rows = [{"env_id": i, "seed": sd, "index": n, "success": ok, "outcome": "success" if ok else "not_opened",
             "steps": 1, "time_s": 0.05, "peak_force": 1.0} for n, ((i, sd), ok) in enumerate(successes.items())]
    return {"suite": {"name": s.name, "version": s.version, "env_kwargs": json.loads(s.env_kwargs),
                      "id_kwargs": {i: json.loads(k) for i, k in s.id_kwargs}},
            "policy": {"spec": spec}, "episodes": rows}


def test_sign_test_is_the_exact_two_sided_binomial():
    from scipy.stats import binomtest

    from door_gym_lab.bench.compare import sign_test_p

    assert sign_test_p(10, 0) == pytest.approx(2 / 2 ** 10)  # 10 of 10 discordant pairs one way
    assert sign_test_p(0, 10) == sign_test_p(10, 0)
    assert sign_test_p(5, 5) == 1.0 and sign_test_p(0, 0) == 1.0
    assert sign_test_p(20, 8) == pytest.approx(binomtest(20, 28, 0.5).pvalue)
    assert sign_test_p(20, 8) < 0.05 < sign_test_p(18, 10)
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="wins"):
            sign_test_p(bad, 3)


def test_paired_comparison_counts_discordant_episodes_per_id():
    from door_gym_lab.bench.compare import compare_scorecards, comparison_markdown

    a_ids = ["door_gym/Drawer-v2"] * 4 + ["door_gym/RoomDoor-v2"] * 2
    keys = [(i, n) for n, i in enumerate(a_ids)]
    a = _card_of(dict(zip(keys, [True, True, False, True, True, False])), spec="a")
    b = _card_of(dict(zip(keys, [True, False, False, False, False, True])), spec="b")
    c = compare_scorecards(a, b)
    assert (c.overall.wins, c.overall.losses, c.overall.both, c.overall.neither) == (3, 1, 1, 1)
    assert c.overall.a_success_rate == pytest.approx(4 / 6) and c.overall.b_success_rate == pytest.approx(2 / 6)
    d = c.per_id["door_gym/Drawer-v2"]
    assert (d.episodes, d.wins, d.losses) == (4, 2, 0)
    r = c.per_id["door_gym/RoomDoor-v2"]
    assert (r.wins, r.losses) == (1, 1) and r.p_value == 1.0
    text = comparison_markdown(c)
    assert "| **all** | 6 | 66.7 % | 33.3 % | +3 / -1 |" in text
    assert json.loads(json.dumps(c.to_dict()))["overall"]["wins"] == 3
    back = compare_scorecards(b, a)
    assert (back.overall.wins, back.overall.losses) == (1, 3) and back.overall.p_value == c.overall.p_value


def test_paired_comparison_refuses_other_suites_and_other_episodes():
    from door_gym_lab.bench.compare import compare_scorecards

    keys = [("door_gym/Drawer-v2", 1), ("door_gym/Drawer-v2", 2)]
    a = _card_of(dict.fromkeys(keys, True))
    with pytest.raises(ValueError, match="different suites"):
        compare_scorecards(a, _card_of(dict.fromkeys(keys, True), suite="strict"))
    with pytest.raises(ValueError, match="different episodes"):
        compare_scorecards(a, _card_of(dict.fromkeys(keys[:1], True)))


def test_compare_command_writes_json_and_markdown(tmp_path, capsys):
    from door_gym_lab.bench.compare import main as compare_main

    keys = [("door_gym/Drawer-v2", n) for n in range(3)]
    for name, oks in (("a", [True, True, True]), ("b", [False, True, False])):
        card = dict(_card_of(dict(zip(keys, oks)), spec=name), schema="door_gym.scorecard", schema_version=SCHEMA_VERSION,
                    per_id={}, overall={})
        (tmp_path / name).mkdir()
        (tmp_path / name / "scorecard.json").write_text(json.dumps(card))
    assert compare_main([str(tmp_path / "a"), str(tmp_path / "b" / "scorecard.json"), "--out", str(tmp_path / "cmp")]) == 0
    assert "+2 / -0" in capsys.readouterr().out
    assert json.loads((tmp_path / "cmp" / "comparison.json").read_text())["overall"]["wins"] == 2
