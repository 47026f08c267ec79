"""Metrics of the thesis's simulation study (eqs. 7.1-7.7) on small hand-computed cases."""

import math

import numpy as np
import pytest

from door_gym_lab import metrics as M


def test_direction_dot_normalizes_and_marks_missing_estimates():
    true = np.array([[0, 0, -1], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    est = np.array([[0, 0, -2], [0, 1, 0], [0, -3, 0], [np.nan, np.nan, np.nan]], float)
    d = M.direction_dot(true, est)
    np.testing.assert_allclose(d[:3], [1.0, 0.0, -1.0])
    assert math.isnan(d[3])
    assert math.isnan(M.direction_dot([[1, 0, 0]], [[0, 0, 0]])[0])
    np.testing.assert_allclose(M.angle_deg([1.0, 0.0, math.cos(math.radians(30))]), [0.0, 90.0, 30.0])


def test_rmse_init_eq_7_2():
    # Run 1, N_start-up = 2: sqrt(((1-1)^2 + (1-0.5)^2) / 2) = sqrt(0.125); later iterations ignored.
    assert M.run_rmse_init([1.0, 0.5, 0.0, 0.0], 2) == pytest.approx(math.sqrt(0.125))
    # Run 2: sqrt(((1-0)^2 + (1-0)^2) / 2) = 1. Mean over runs: (sqrt(0.125) + 1) / 2.
    assert M.rmse_init([[1.0, 0.5, 0.0], [0.0, 0.0, 1.0]], 2) == pytest.approx((math.sqrt(0.125) + 1.0) / 2)
    # A run shorter than N_start-up uses what it has.
    assert M.run_rmse_init([0.0], 5) == pytest.approx(1.0)
    assert math.isnan(M.run_rmse_init([np.nan, np.nan], 2))
    with pytest.raises(ValueError):
        M.run_rmse_init([1.0], 0)


def test_mean_dot_eq_7_1_weighs_runs_equally():
    # Per-run means 0.5 and 0.5 -> 0.5 (a pooled mean would give 1/3).
    assert M.mean_dot([[1.0, 0.0], [0.5]]) == pytest.approx(0.5)
    # With equal lengths it equals the thesis's double sum (1/N_runs)(1/N_total) sum sum.
    runs = np.array([[0.9, 1.0, 0.8], [0.7, 0.6, 1.0]])
    assert M.mean_dot(runs) == pytest.approx(runs.sum() / runs.size)


def test_manipulability_eqs_7_3_and_7_4():
    runs = [[1.0, 2.0, 3.0, 4.0], [2.0]]
    assert M.mu_avr(runs) == pytest.approx((2.5 + 2.0) / 2)
    # Last N_last = 2 iterations: 3.5 for run 1; the 1-iteration run uses what it has (2.0).
    assert M.mu_end(runs, n_last=2) == pytest.approx((3.5 + 2.0) / 2)
    assert M.N_LAST == 20
    long_run = np.arange(100.0)
    assert M.mu_end([long_run]) == pytest.approx(np.mean(long_run[-20:]))


def test_planning_time_eqs_7_5_and_7_6():
    dt = [[0.001, 0.003], [0.002]]
    assert M.t_total(dt) == pytest.approx((0.004 + 0.002) / 2)  # eq. 7.5: mean of per-run sums
    assert M.dt_avr(dt) == pytest.approx((0.002 + 0.002) / 2)  # eq. 7.6: mean of per-run means


def test_mean_over_runs_skips_nan_runs():
    assert M.mean_over_runs([1.0, np.nan, 3.0]) == pytest.approx(2.0)
    assert math.isnan(M.mean_over_runs([np.nan]))
    assert math.isnan(M.mean_over_runs([]))


def test_expected_n_fail_eq_7_7_reproduces_table_7_5():
    runs = {"dishwasher": 10, "drawer": 20, "room_door": 25, "sliding_door": 25, "sliding_lid": 25}
    # Table 7.1-7.4 N_fail rows -> Table 7.5 hat N_fail: 7, 4.0952, 3.8571, 3.8571.
    table = {"c1": (4, 6, 10, 8, 5), "c2": (4, 7, 6, 4, 0), "c3": (3, 5, 6, 5, 0), "c4": (3, 5, 6, 5, 0)}
    expected = {"c1": 7.0, "c2": 4.0952, "c3": 3.8571, "c4": 3.8571}
    for c, fails in table.items():
        got = M.expected_n_fail(dict(zip(runs, fails)), runs)
        assert got == pytest.approx(expected[c], abs=1e-4)
    # Hand case: 2 runs with 1 failure, 6 runs with 3 failures -> 2/8 * 1 + 6/8 * 3 = 2.5.
    assert M.expected_n_fail({"a": 1, "b": 3}, {"a": 2, "b": 6}) == pytest.approx(2.5)
    with pytest.raises(ValueError):
        M.expected_n_fail({"a": 1}, {"b": 2})


def test_failure_counting_and_rates():
    succ = [True, False, False, True]
    assert M.n_fail(succ) == 2
    assert M.success_rate(succ) == pytest.approx(0.5)
    assert math.isnan(M.success_rate([]))
    assert M.failure_counts([None, "grasp_lost", "infeasible_qp", "grasp_lost", ""]) == {
        "grasp_lost": 2, "infeasible_qp": 1}
    assert M.mean_opening([0.2, 0.6]) == pytest.approx(0.4)


def test_mean_std_band_over_ragged_runs():
    mean, std, count = M.mean_std_band([[1.0, 2.0, 3.0], [3.0, 4.0]])
    np.testing.assert_allclose(mean, [2.0, 3.0, 3.0])
    np.testing.assert_allclose(std, [1.0, 1.0, 0.0])
    np.testing.assert_array_equal(count, [2, 2, 1])
    mean, std, _ = M.mean_std_band([[1.0, 2.0, 3.0], [3.0, 4.0]], min_count=2)
    assert math.isnan(mean[2]) and math.isnan(std[2])
    assert M.stack_ragged([[1.0], [1.0, 2.0]]).shape == (2, 2)


def test_first_time_below():
    assert M.first_time_below([20, 15, 8, 12, 9, 7], 10) == 4
    assert M.first_time_below([5, 6, 7], 10) == 0
    assert M.first_time_below([5, 6, 11], 10) is None
    assert M.first_time_below([20, 9, np.nan, np.nan], 10) == 1
    assert M.first_time_below([np.nan, np.nan], 10) is None
