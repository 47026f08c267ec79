"""The target count of a benchmark run: which ids meet each bound, which miss it and by what."""

import json

from benchmarks.v2_targets import summarize


def test_targets_are_counted_from_the_run(tmp_path):
    rows = [
        {"family": "door_gym/Drawer-v2", "reset_ms_median": 1.8, "reset_ms_p95": 2.5, "uniform_steps_per_s_joint_velocity": 410.0,
         "step_cost_vs_ceiling_ee": 1.29},
        {"family": "door_gym/RoomDoor-v2", "reset_ms_median": 3.2, "reset_ms_p95": 4.0, "uniform_steps_per_s_joint_velocity": 280.0,
         "step_cost_vs_ceiling_ee": 1.31},
    ]
    (tmp_path / "env_speed.json").write_text(json.dumps({"meta": {"date": "2026-12-22 01:00"}, "rows": rows}))
    (tmp_path / "rl_speed.json").write_text(json.dumps({"row": {"ppo_fps_drawer_ee": 363.0, "async2_over_single": 1.08}}))
    text = summarize(tmp_path)
    assert "| reset median [ms] | ≤ 3 | 1 of 2 | 1.80-3.20 | RoomDoor-v2 3.20 |" in text
    assert "| reset p95 [ms] | ≤ 10 | 2 of 2 | 2.50-4.00 | - |" in text
    assert "| uniform random + resets, joint mode [steps/s] | ≥ 300 | 1 of 2 | 280.00-410.00 | RoomDoor-v2 280.00 |" in text
    # the throughput targets are the "per family": counted on the family ids too
    assert "| uniform random + resets, joint mode [steps/s], per family | ≥ 300 | 1 of 2 |" in text
    assert "| step / raw mj_step ceiling, ee mode | ≤ 1.3 | 1 of 2 | 1.29-1.31 | RoomDoor-v2 1.31 |" in text
    assert "ee mode, step_info minimal" not in text  # a column the run does not have is left out
    assert "363 fps" in text and "1.08x" in text
    assert "pinned" not in text  # a run without the pinned rows does not mention them
    (tmp_path / "rl_speed.json").write_text(json.dumps({"row": {
        "ppo_fps_drawer_ee": 363.0, "async2_over_single": 1.08, "async2_over_single_minimal_info": 1.2,
        "async2_pinned_over_single": 1.31, "async2_pinned_over_single_minimal_info": 1.44}}))
    assert "with pinned workers (`door_gym.vector.pinned_worker`) 1.31x, minimal info 1.44x" in summarize(tmp_path)


def test_per_family_targets_count_the_family_ids_only(tmp_path):
    rows = [{"family": "door_gym/Drawer-v2", "uniform_steps_per_s_joint_velocity": 410.0},
            {"family": "door_gym/GentleAnyMechanism-v2", "uniform_steps_per_s_joint_velocity": 281.0}]
    (tmp_path / "env_speed.json").write_text(json.dumps({"meta": {"date": "2026-12-22 01:00"}, "rows": rows}))
    text = summarize(tmp_path)
    assert "| uniform random + resets, joint mode [steps/s], per family | ≥ 300 | 1 of 1 | 410.00-410.00 | - |" in text
    assert "| uniform random + resets, joint mode [steps/s] | ≥ 300 | 1 of 2 | 281.00-410.00 | GentleAnyMechanism-v2 281.00 |" in text


def test_best_of_runs_takes_each_ids_best_value():
    from benchmarks.v2_targets import best_rows

    run_a = [{"family": "a", "reset_ms_median": 3.5, "uniform_steps_per_s_joint_velocity": 280.0},
             {"family": "b", "reset_ms_median": 1.9, "uniform_steps_per_s_joint_velocity": 390.0}]
    run_b = [{"family": "a", "reset_ms_median": 2.1, "uniform_steps_per_s_joint_velocity": 330.0},
             {"family": "b", "reset_ms_median": 2.4, "uniform_steps_per_s_joint_velocity": 310.0}]
    best = {r["family"]: r for r in best_rows([run_a, run_b])}
    assert best["a"]["reset_ms_median"] == 2.1 and best["a"]["uniform_steps_per_s_joint_velocity"] == 330.0
    assert best["b"]["reset_ms_median"] == 1.9 and best["b"]["uniform_steps_per_s_joint_velocity"] == 390.0
