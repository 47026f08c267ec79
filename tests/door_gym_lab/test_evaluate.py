"""The evaluation runner (door_gym_lab/evaluate.py): end to end on short episodes, determinism across
worker counts, seeds shared by all controllers, failure classification, the policy extension point."""

import json
import math
import sys
import types

import numpy as np
import pytest

from door_gym_lab import evaluate as E

SHORT = 25  # max_episode_steps for the tests: enough to leave the start-up phase's first iterations


def _strip(record):
    return {k: v for k, v in record.items() if k not in E.TIMING_FIELDS}


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


E2E_STEPS = 60  # long enough for most families to finish the search before the first pull


def test_end_to_end_all_families_one_controller(tmp_path):
    cfg = E.EvalConfig(controllers=("c2",), episodes=1, workers=1, max_steps=E2E_STEPS, out=str(tmp_path / "ev"),
                       progress=False)
    res = E.run_evaluation(cfg)
    assert len(res.records) == len(E.FAMILY_ORDER)
    for r in res.records:
        assert r["label"] == "c2" and r["failure_reason"] != "reset_failed", r
        assert 1 <= r["steps"] <= E2E_STEPS
        assert r["failure_reason"] in (None, *E.FAILURE_REASONS)
        assert r["success"] == (r["failure_reason"] is None)
        if r["steps"] == E2E_STEPS and not r["success"] and r["n_qp_fail"] == 0 and r["env_failure_reason"] is None:
            assert r["failure_reason"] == "not_opened" and r["truncated"]
        if r["online_steps"]:
            assert 0.0 < r["mu_avr"] < 1.0 and -1.0 <= r["dot_avr"] <= 1.0 and r["rmse_init"] >= 0.0
            assert r["dt_avr"] > 0 and r["t_total"] >= r["dt_avr"]
        else:  # truncated before the online loop began (during the search before the first pull)
            assert r["truncated"] and all(math.isnan(r[k]) for k in ("mu_avr", "dot_avr", "rmse_init", "dt_avr"))
        s = res.series[r["run_id"]]
        n = r["steps"]
        for key, shape in (("dot", (n,)), ("manipulability", (n,)), ("dt_plan", (n,)), ("opening", (n,)),
                           ("v_arm", (n, 3)), ("v_base", (n, 3)), ("ee_vel", (n, 3)), ("phase", (n,))):
            assert s[key].shape == shape, key
        assert np.all(np.isfinite(s["dot"])) and np.all(np.isfinite(s["v_arm"]))
        np.testing.assert_allclose(r["mu_avr"], np.mean(s["manipulability"][np.isin(s["phase"], E.ONLINE_PHASES)]))
    assert sum(r["online_steps"] > 0 for r in res.records) >= len(E.FAMILY_ORDER) // 2
    agg = res.aggregates["c2"]
    assert list(agg["families"]) == list(E.FAMILY_ORDER)
    assert agg["overall"]["n_runs"] == len(E.FAMILY_ORDER)
    assert "| Metric | m1 dishwasher |" in res.summary and "hat N_fail (7.7)" in res.summary
    out = tmp_path / "ev"
    for name in ("records.csv", "records.json", "series.npz", "aggregates.json", "summary.md", "config.json"):
        assert (out / name).exists(), name
    records, series = E.load_results(out)
    assert [r["run_id"] for r in records] == [r["run_id"] for r in res.records]
    np.testing.assert_array_equal(series[records[0]["run_id"]]["dot"], res.series[records[0]["run_id"]]["dot"])
    json.loads((out / "aggregates.json").read_text())


def test_results_identical_for_one_and_two_workers():
    base = dict(families=("drawer", "room_door"), controllers=("c1", "c3"), episodes=1, max_steps=SHORT, out=None,
                progress=False, seed=3)
    one = E.run_evaluation(E.EvalConfig(workers=1, **base))
    two = E.run_evaluation(E.EvalConfig(workers=2, **base))
    assert [r["run_id"] for r in one.records] == [r["run_id"] for r in two.records]
    for a, b in zip(one.records, two.records):
        sa, sb = _strip(a), _strip(b)
        assert sa.keys() == sb.keys()
        for k in sa:
            assert _same(sa[k], sb[k]), (a["run_id"], k, sa[k], sb[k])
        for name, arr in one.series[a["run_id"]].items():
            if name not in E.TIMING_SERIES:
                np.testing.assert_array_equal(arr, two.series[b["run_id"]][name], err_msg=f"{a['run_id']} {name}")


def test_episode_seeds_do_not_depend_on_the_controller():
    cfg = E.EvalConfig(families=("drawer", "cabinet_door"), controllers=("c1", "c2", "oracle"), episodes=3, out=None)
    tasks = cfg.tasks()
    by_cell = {}
    for t in tasks:
        by_cell.setdefault((t.family, t.episode), set()).add(t.seed)
    assert all(len(seeds) == 1 for seeds in by_cell.values())
    assert len({next(iter(s)) for s in by_cell.values()}) == len(by_cell)  # distinct across cells
    assert E.episode_seed(0, "drawer", 1) == E.episode_seed(0, "drawer", 1) != E.episode_seed(1, "drawer", 1)
    # Same initial configuration for two controllers: same first manipulability and true direction.
    res = E.run_evaluation(E.EvalConfig(families=("drawer",), controllers=("c1", "c4"), episodes=1, max_steps=3,
                                        workers=1, out=None, progress=False, misalignment_deg=45.0))
    s1, s4 = (res.series[r["run_id"]] for r in res.records)
    assert s1["manipulability"][0] == s4["manipulability"][0]
    np.testing.assert_array_equal(s1["true_dir"][0], s4["true_dir"][0])
    assert res.records[0]["misalignment_deg"] == pytest.approx(45.0)


def test_oracle_has_no_direction_estimate():
    res = E.run_evaluation(E.EvalConfig(families=("drawer",), controllers=("oracle",), episodes=1, max_steps=10,
                                        workers=1, out=None, progress=False))
    r = res.records[0]
    assert math.isnan(r["dot_avr"]) and math.isnan(r["rmse_init"])
    assert r["mu_avr"] > 0 and r["dt_avr"] > 0  # planning time = wall time of act()
    assert np.all(np.isnan(res.series[r["run_id"]]["dot"]))


class _QPFailPolicy:
    """A fake SB3-style policy whose (reported) joint QP always fails."""

    def __init__(self, speed=0.0):
        self.speed = speed
        self.diagnostics = None

    def reset(self):
        self.diagnostics = None

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.diagnostics = {"phase": "regular", "direction_ee": np.array([0.0, 0.0, -1.0]), "qp_status": "failed_x",
                            "splitter_status": "fallback_y", "timings": {"total": 1e-4},
                            "v_arm_base": np.zeros(3), "v_base_base": np.zeros(3)}
        return np.zeros(10, np.float32), state


def test_policy_factory_extension_and_infeasible_qp(monkeypatch):
    mod = types.ModuleType("_door_gym_eval_fakes")
    mod.make = lambda speed=0.0: _QPFailPolicy(speed)
    monkeypatch.setitem(sys.modules, "_door_gym_eval_fakes", mod)
    E._FACTORY_CACHE.clear()
    res = E.run_evaluation(E.EvalConfig(families=("drawer",), controllers=(), policy="_door_gym_eval_fakes:make",
                                        policy_kwargs={"speed": 0.0}, policy_label="fake", episodes=1, max_steps=5,
                                        workers=1, out=None, progress=False))
    r = res.records[0]
    assert r["label"] == "fake" and r["kind"] == "factory"
    assert r["failure_reason"] == "infeasible_qp" and not r["success"]
    assert r["n_qp_fail"] == 5 and r["qp_fail_at_end"] and r["n_splitter_fallback"] == 5
    assert r["dt_avr"] == pytest.approx(1e-4)  # diagnostics' timings["total"] is the planning time
    assert res.aggregates["fake"]["families"]["drawer"]["fail_reasons"] == {"infeasible_qp": 1}
    E._FACTORY_CACHE.clear()


def test_factory_with_positional_args_builds_a_classical_policy():
    res = E.run_evaluation(E.EvalConfig(families=("drawer",), controllers=("c1",), policy="policies.classical:ClassicalPolicy",
                                        policy_kwargs={"controller": "c1"}, policy_label="c1_factory", episodes=1,
                                        max_steps=40, workers=1, out=None, progress=False))
    a, b = res.records
    assert a["online_steps"] > 0 and math.isfinite(a["mu_avr"])  # past the search before the first pull
    assert _same(a["dot_avr"], b["dot_avr"]) and a["mu_avr"] == b["mu_avr"]  # same policy, same seed


def test_aggregate_over_successful_and_all_runs():
    recs = [
        {"label": "x", "family": "drawer", "success": True, "failure_reason": None, "opening": 0.6, "steps": 10,
         **{k: 1.0 for k, _ in E.METRICS}},
        {"label": "x", "family": "drawer", "success": False, "failure_reason": "grasp_lost", "opening": 0.2, "steps": 5,
         **{k: 3.0 for k, _ in E.METRICS}},
        {"label": "x", "family": "drawer", "success": False, "failure_reason": "reset_failed", "steps": 0},
        {"label": "x", "family": "room_door", "success": False, "failure_reason": "infeasible_qp", "opening": 0.0,
         "steps": 5, **{k: 5.0 for k, _ in E.METRICS}},
    ]
    agg = E.aggregate(recs)["x"]
    d = agg["families"]["drawer"]
    assert d["n_runs"] == 2 and d["n_fail"] == 1 and d["n_reset_failed"] == 1
    assert d["successful"]["mu_avr"] == 1.0 and d["all"]["mu_avr"] == 2.0
    assert d["success_rate"] == 0.5 and d["mean_opening"] == pytest.approx(0.4)
    ov = agg["overall"]
    assert ov["n_runs"] == 3 and ov["n_fail"] == 2
    assert ov["expected_n_fail"] == pytest.approx(2 / 3 * 1 + 1 / 3 * 1)
    assert ov["successful"]["mu_avr"] == 1.0  # room_door has no successful run: skipped in the family mean
    assert ov["fail_reasons"] == {"grasp_lost": 1, "infeasible_qp": 1}
    table = E.family_table(agg)
    assert "m2 drawer" in table and "m3 room_door" in table and "1 grasp_lost" in table


def test_cli_main_and_family_parsing(tmp_path, capsys):
    assert E.parse_families(["m2,room_door", "drawer"]) == ("drawer", "room_door")
    assert E.parse_families(["thesis"]) == E.THESIS_FAMILIES
    assert E.parse_families(None) == E.FAMILY_ORDER
    rc = E.main(["--families", "sliding_lid", "--controllers", "c1", "--episodes", "1", "--workers", "1",
                 "--max-steps", "5", "--out", str(tmp_path / "cli"), "--no-progress", "--cutoff-scale", "1.5"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "Table 7.5 layout" in out and "m5 sliding_lid" in out
    assert (tmp_path / "cli" / "summary.md").exists()
    cfg = E.config_from_args(E.build_parser().parse_args([]))
    assert cfg.controllers == E.CONTROLLERS and cfg.episodes == 2 and cfg.workers == 2
    assert cfg.families == E.FAMILY_ORDER and cfg.out == "results/eval"


def test_policy_spec_overrides_and_dedupe_key():
    nominal = E.PolicySpec(controller="c2", label="a", preset="thesis")
    explicit = E.PolicySpec(controller="c2", label="b", preset="thesis", mixing=0.5, cutoff_scale=1.0, beta=0.5,
                            c1c2_ratio=1.0)
    assert nominal.key() == explicit.key()  # the thesis's nominal values are the preset's
    assert nominal.key() != E.PolicySpec(controller="c2", label="a").key()  # the v2 default differs
    cfg = E.PolicySpec(controller="c3", preset="thesis", mixing=0.25, cutoff_scale=1.5, beta=0.75,
                       c1c2_ratio=2.0).classical_config()
    assert cfg.splitter.controller == "c3" and cfg.online.mixing == 0.25 and cfg.splitter.beta == 0.75
    assert cfg.splitter.c1 == pytest.approx(2.0 * cfg.splitter.c2)
    assert cfg.online.cutoff == pytest.approx(1.5 / (50 * cfg.control_dt))
    with pytest.raises(ValueError):
        E.PolicySpec(controller="c9")


# ------------------------------------------------------------------------------------------ study
def test_study_thesis_numbers_are_self_consistent():
    """Table 7.5 = mean over the five mechanisms of Tables 7.1-7.4, and its hat N_fail = eq. 7.7 of
    their N_fail rows: a check on the numbers copied from the thesis."""
    from door_gym_lab import metrics as M
    from door_gym_lab.study import THESIS, THESIS_INCONSISTENT, THESIS_RUNS

    for i, table in enumerate(("7.1", "7.2", "7.3", "7.4")):
        rows = THESIS[table]["rows"]
        for key in ("rmse_init", "dot_avr", "mu_avr", "mu_end", "t_total", "dt_avr"):
            if (table, key) in THESIS_INCONSISTENT:
                continue
            assert np.mean(rows[key]) == pytest.approx(THESIS["7.5"]["rows"][key][i], rel=2e-3, abs=1e-4), (table, key)
        fails = dict(zip(THESIS_RUNS, rows["n_fail"]))
        assert M.expected_n_fail(fails, THESIS_RUNS) == pytest.approx(THESIS["7.5"]["rows"]["expected_n_fail"][i], abs=1e-4)
    for cond, (runs, mu, sigma) in THESIS["8.1"]["rows"].items():
        assert np.mean(runs) == pytest.approx(mu, abs=1e-4), cond
        assert np.std(runs, ddof=0) == pytest.approx(sigma, abs=2e-3), cond
    # The nominal columns of the sweeps (Tables 7.7-7.14) are Table 7.3's QCCO values.
    for table, fam_col in (("7.7", 1), ("7.9", 1), ("7.11", 1), ("7.13", 1), ("7.8", 2), ("7.10", 2), ("7.12", 2), ("7.14", 2)):
        assert THESIS[table]["rows"]["mu_end"][1] == pytest.approx(THESIS["7.3"]["rows"]["mu_end"][fam_col], abs=1e-4)


def test_study_plan_shares_seeds_and_dedupes_nominal_cells():
    from door_gym_lab.study import HYPER, INIT_ERROR_RUNS, PARTS, THESIS_RUNS, plan

    tasks = plan(PARTS, THESIS_RUNS, INIT_ERROR_RUNS, "c2", 0, 0.0)
    labels = {t.policy.label for t in tasks}
    assert {"ctrl:c1", "ctrl:c4", "init:c1", "init:c2", "m:0.25", "fc:1.5", "beta:0.75", "c1c2:2", "t81:0"} <= labels
    assert sum(1 for t in tasks if t.policy.label == "ctrl:c1") == sum(THESIS_RUNS.values()) == 105
    keys = {t.key() for t in tasks}
    nominal = [t for t in tasks if t.policy.label in ("m:0.5", "fc:1", "beta:0.5", "c1c2:1", "ctrl:c2")
               and t.family == "drawer" and t.episode == 0]
    assert len({t.key() for t in nominal}) == 1  # one run serves Table 7.2 and the four nominal columns
    seeds = {(t.family, t.episode): t.seed for t in tasks}
    assert all(t.seed == seeds[(t.family, t.episode)] for t in tasks)
    assert len(keys) < len(tasks)
    assert len(HYPER) == 4


@pytest.mark.slow
def test_study_quick_end_to_end(tmp_path, request):
    """``python -m scripts.study --quick`` (about 30 s on 2 cores): run with ``pytest -m slow``."""
    if "slow" not in (request.config.getoption("markexpr") or ""):
        pytest.skip("slow: run with -m slow")
    from door_gym_lab import study

    out = tmp_path / "q"
    assert study.main(["--quick", "--no-progress", "--out", str(out), "--workers", "2"]) == 0
    text = (out / "results.md").read_text()
    for table in ("7.1", "7.5", "7.6", "7.7", "7.14", "8.1"):
        assert f"Table {table}" in text
    assert "## Findings of the thesis" in text
    assert sum(1 for line in text.splitlines() if line.startswith("- **")) >= 10  # one verdict per finding
    assert (out / "img" / "fig_7_3_7_4_performance.png").exists() and (out / "img" / "fig_7_5_velocity.png").exists()
    assert json.loads((out / "study.json").read_text())["estimate"]["full_study_episodes"] > 800


# ------------------------------------------------------------------------------------------ video
def test_video_records_first_episode_without_changing_the_records(tmp_path):
    pytest.importorskip("moviepy")
    base = dict(families=("drawer",), controllers=("c1",), episodes=1, workers=1, max_steps=5, out=None,
                progress=False)
    plain = E.run_evaluation(E.EvalConfig(**base))
    filmed = E.run_evaluation(E.EvalConfig(video=str(tmp_path / "vid"), video_size=(160, 120), **base))
    video = tmp_path / "vid" / "c1_drawer.mp4"
    assert filmed.videos == [video.resolve()]
    assert video.exists() and video.stat().st_size > 1000
    assert sorted(p.name for p in (tmp_path / "vid").iterdir()) == ["c1_drawer.mp4"]  # no temporary folder left
    (a,), (b,) = plain.records, filmed.records
    sa, sb = _strip(a), _strip(b)
    assert sa.keys() == sb.keys() and all(_same(sa[k], sb[k]) for k in sa), (sa, sb)
    for name, arr in plain.series[a["run_id"]].items():
        if name not in E.TIMING_SERIES:
            np.testing.assert_array_equal(arr, filmed.series[b["run_id"]][name], err_msg=name)


def test_video_failure_warns_and_keeps_the_episode(tmp_path, monkeypatch):
    pytest.importorskip("moviepy")
    from door_gym.env import DoorEnv

    def broken_render(self):
        raise RuntimeError("no OpenGL")

    monkeypatch.setattr(DoorEnv, "render", broken_render)
    base = dict(families=("drawer",), controllers=("c1",), episodes=1, workers=1, max_steps=3, out=None,
                progress=False)
    with pytest.warns(RuntimeWarning) as caught:
        res = E.run_evaluation(E.EvalConfig(video=str(tmp_path / "vid"), **base))
    messages = [str(w.message) for w in caught]
    assert any("no OpenGL" in m for m in messages) and any("1 video(s) not written" in m for m in messages), messages
    r = res.records[0]
    assert res.videos == [] and r["steps"] == 3 and r["failure_reason"] != "policy_error" and not r.get("error")
    assert list((tmp_path / "vid").iterdir()) == []  # no clip, no temporary folder


def test_video_cli_options_and_missing_moviepy(tmp_path, monkeypatch):
    cfg = E.config_from_args(E.build_parser().parse_args(["--video", str(tmp_path), "--video-size", "320x240"]))
    assert cfg.video == str(tmp_path) and cfg.video_size == (320, 240)
    assert E.config_from_args(E.build_parser().parse_args([])).video is None
    with pytest.raises(SystemExit):
        E.build_parser().parse_args(["--video-size", "321x240"])  # odd sizes: not playable yuv420p H.264
    tasks = E.EvalConfig(families=("drawer", "room_door"), controllers=("c1", "c2"), episodes=2, out=None,
                         video=str(tmp_path)).tasks()
    assert sorted(t.video.rpartition("/")[2] for t in tasks if t.video) == [
        "c1_drawer.mp4", "c1_room_door.mp4", "c2_drawer.mp4", "c2_room_door.mp4"]
    assert all((t.video is not None) == (t.episode == 0) for t in tasks)
    monkeypatch.setitem(sys.modules, "moviepy", None)  # import moviepy -> ImportError
    with pytest.raises(ImportError, match=r'pip install -e "\.\[video\]"'):
        E.run_evaluation(E.EvalConfig(families=("drawer",), controllers=("c1",), episodes=1, out=None,
                                      video=str(tmp_path / "v")))
    with pytest.raises(SystemExit, match="moviepy"):
        E.main(["--families", "drawer", "--controllers", "c1", "--episodes", "1", "--out", "", "--video",
                str(tmp_path / "v")])
    assert not (tmp_path / "v").exists()


def test_backend_options_are_validated_and_missing_ray_is_a_clear_error(monkeypatch):
    args = ["--backend", "ray", "--address", "ray://head:10001", "--ray-working-dir", ".", "--workers", "8"]
    cfg = E.config_from_args(E.build_parser().parse_args(args))
    assert (cfg.backend, cfg.address, cfg.ray_working_dir, cfg.workers) == ("ray", "ray://head:10001", ".", 8)
    default = E.config_from_args(E.build_parser().parse_args([]))
    assert (default.backend, default.address, default.ray_working_dir) == ("process", None, None)
    with pytest.raises(SystemExit):
        E.build_parser().parse_args(["--backend", "dask"])
    small = dict(families=("drawer",), controllers=("c1",), episodes=1, out=None, progress=False)
    with pytest.raises(ValueError, match="EvalConfig.backend"):
        E.run_evaluation(E.EvalConfig(backend="dask", **small))
    with pytest.raises(ValueError, match="backend"):
        E.run_tasks(E.EvalConfig(**small).tasks(), backend="dask")
    with pytest.raises(ValueError, match="address"):
        E.run_evaluation(E.EvalConfig(address="auto", **small))  # process backend
    with pytest.raises(ValueError, match="ray_working_dir needs an address"):
        E.run_evaluation(E.EvalConfig(backend="ray", ray_working_dir=".", **small))
    with pytest.raises(SystemExit, match="need --backend ray"):
        E.main(["--families", "drawer", "--controllers", "c1", "--out", "", "--address", "auto"])
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ImportError, match=r'pip install -e "\.\[distributed\]"'):
        E.run_evaluation(E.EvalConfig(backend="ray", **small))
    with pytest.raises(ImportError, match="distributed"):
        E.run_tasks(E.EvalConfig(**small).tasks(), backend="ray")
    with pytest.raises(SystemExit, match="distributed"):
        E.main(["--families", "drawer", "--controllers", "c1", "--episodes", "1", "--out", "", "--backend", "ray"])


def test_a_presets_initial_estimation_is_kept_unless_the_spec_sets_it():
    """--preset real_robot keeps its ch. 8 probing (Algorithm 1 on); the default preset keeps it
    off; an explicit on/off still wins (the evaluation used to force it off for every preset)."""
    from door_gym_lab.evaluate import PolicySpec

    assert PolicySpec(preset="real_robot").classical_config().initial.enabled is True
    assert PolicySpec(preset="default").classical_config().initial.enabled is False
    assert PolicySpec(preset="real_robot", initial_estimation=False).classical_config().initial.enabled is False
    assert PolicySpec(preset="default", initial_estimation=True).classical_config().initial.enabled is True


def test_env_id_reaches_any_registered_id_and_records_the_drawn_family():
    from door_gym.model.mechanisms import FAMILIES
    from door_gym_lab.evaluate import EvalConfig, run_evaluation

    res = run_evaluation(EvalConfig(env_id="door_gym/GentleAnyMechanism-v1", controllers=("c2",), episodes=2, workers=1,
                                    out=None, progress=False, save_series=False))
    assert len(res.records) == 2 and all(r["env_id"] == "door_gym/GentleAnyMechanism-v1" for r in res.records)
    assert all(r["family"] in FAMILIES for r in res.records)  # the drawn family, not "any"
    with pytest.raises(ValueError, match="not a registered id"):
        EvalConfig(env_id="door_gym/Nope-v2", controllers=("c2",), episodes=1).tasks()
