"""Evaluation metrics of the thesis's simulation study (Maljkovic, ETH 2021, ch. 7, eqs. 7.1-7.7).

Pure functions on numpy arrays, no simulator. Two levels:

* per run (``run_*``): one run's per-iteration series -> one number (the inner sums of 7.1-7.6);
* over runs (``rmse_init``, ``mean_dot``, ``mu_avr``, ``mu_end``, ``t_total``, ``dt_avr``): a list
  of per-run series -> the thesis's average over N_runs runs. They equal ``mean_over_runs`` of the
  per-run values.

The thesis runs every configuration for exactly N_total iterations, so its double sums
(1/N_runs)(1/N_total) sum_i sum_j x_i[j] are both "the mean of per-run means" and "the pooled mean".
Our runs end at success (or failure), so lengths differ; we use the mean over runs of the per-run
means (every run weighs the same, as in the thesis). Runs whose per-run value is NaN (for example a
policy that has no direction estimate) are skipped; if every run is NaN the result is NaN.

N_fail and the expected N_fail (7.7) count failed runs; the thesis averages every other metric over
the successful runs only (sec. 7.1.1).
"""

from __future__ import annotations

import warnings
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

N_LAST = 20
"""N_last of eq. 7.4: the last 20 loop iterations."""


def _as_1d(x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"expected a 1-D series, got shape {a.shape}")
    return a


# --------------------------------------------------------------------------- per iteration
def direction_dot(true_dirs, est_dirs) -> np.ndarray:
    """<n_true[j], n_est[j]> per iteration (the summand of eqs. 7.1 and 7.2), shape (T,).

    true_dirs, est_dirs: (T, 3); both are normalized first. Rows with a NaN or zero-length estimate
    give NaN (policies without a direction estimate)."""
    t = np.asarray(true_dirs, dtype=float).reshape(-1, 3)
    e = np.asarray(est_dirs, dtype=float).reshape(-1, 3)
    if t.shape != e.shape:
        raise ValueError(f"true_dirs {t.shape} and est_dirs {e.shape} differ in shape")
    nt = np.linalg.norm(t, axis=1)
    ne = np.linalg.norm(e, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.einsum("ij,ij->i", t, e) / (nt * ne)
    d[~np.isfinite(d) | (nt < 1e-12) | (ne < 1e-12)] = np.nan
    return np.clip(d, -1.0, 1.0)


def angle_deg(dots) -> np.ndarray:
    """Angle [deg] between true and estimated direction from their dot product (Figs. 7.3, 7.4, 7.6)."""
    return np.degrees(np.arccos(np.clip(np.asarray(dots, dtype=float), -1.0, 1.0)))


# --------------------------------------------------------------------------- per run
def run_rmse_init(dots, n_startup: int) -> float:
    """sqrt((1/N_start-up) sum_{j=1}^{N_start-up} (1 - <n_true[j], n_est[j]>)^2), the inner term of
    eq. 7.2, over the first ``n_startup`` iterations (fewer if the run is shorter). NaN entries are
    ignored; an empty or all-NaN window gives NaN."""
    if n_startup < 1:
        raise ValueError(f"n_startup must be >= 1, got {n_startup}")
    d = _as_1d(dots)[:n_startup]
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean((1.0 - d) ** 2))) if d.size else float("nan")


def run_mean(x) -> float:
    """(1/N_total) sum_j x[j] over one run: the inner mean of eqs. 7.1 (x = dot), 7.3
    (x = manipulability) and 7.6 (x = planning time). NaN entries are ignored."""
    a = _as_1d(x)
    a = a[np.isfinite(a)]
    return float(np.mean(a)) if a.size else float("nan")


def run_end_mean(x, n_last: int = N_LAST) -> float:
    """(1/N_last) sum over the last ``n_last`` iterations of one run: the inner term of eq. 7.4
    (x = manipulability, N_last = 20). A run shorter than n_last uses all its iterations."""
    if n_last < 1:
        raise ValueError(f"n_last must be >= 1, got {n_last}")
    a = _as_1d(x)
    return run_mean(a[-n_last:]) if a.size else float("nan")


def run_sum(x) -> float:
    """sum_j x[j] over one run: the inner sum of eq. 7.5 (x = planning time Delta t [s])."""
    a = _as_1d(x)
    a = a[np.isfinite(a)]
    return float(np.sum(a)) if a.size else float("nan")


# --------------------------------------------------------------------------- over runs
def mean_over_runs(values: Iterable[float]) -> float:
    """(1/N_runs) sum_i v_i, skipping NaN runs; NaN if no run has a value."""
    v = np.asarray(list(values), dtype=float)
    v = v[np.isfinite(v)]
    return float(np.mean(v)) if v.size else float("nan")


def rmse_init(dots_per_run: Sequence, n_startup: int) -> float:
    """RMSE_init, eq. 7.2: (1/N_runs) sum_i sqrt((1/N_start-up) sum_{j<=N_start-up} (1 - <n_true, n_est>)^2)."""
    return mean_over_runs(run_rmse_init(d, n_startup) for d in dots_per_run)


def mean_dot(dots_per_run: Sequence) -> float:
    """<n_true, n_est>^avr, eq. 7.1: (1/N_runs)(1/N_total) sum_i sum_j <n_true^i[j], n_est^i[j]>."""
    return mean_over_runs(run_mean(d) for d in dots_per_run)


def mu_avr(manip_per_run: Sequence) -> float:
    """mu^avr, eq. 7.3: (1/N_runs)(1/N_total) sum_i sum_j sqrt(det(J J^T))."""
    return mean_over_runs(run_mean(m) for m in manip_per_run)


def mu_end(manip_per_run: Sequence, n_last: int = N_LAST) -> float:
    """mu^end, eq. 7.4: the average manipulability over the last N_last = 20 iterations of every run."""
    return mean_over_runs(run_end_mean(m, n_last) for m in manip_per_run)


def t_total(dt_per_run: Sequence) -> float:
    """T_total^avr, eq. 7.5: (1/N_runs) sum_i sum_j Delta t_i[j] [s]."""
    return mean_over_runs(run_sum(t) for t in dt_per_run)


def dt_avr(dt_per_run: Sequence) -> float:
    """Delta t^avr, eq. 7.6: (1/N_runs)(1/N_total) sum_i sum_j Delta t_i[j] [s per iteration]."""
    return mean_over_runs(run_mean(t) for t in dt_per_run)


# --------------------------------------------------------------------------- failures, success
def n_fail(successes: Iterable[bool]) -> int:
    """N_fail (Tables 7.1-7.4): the number of runs that did not succeed."""
    return int(sum(1 for s in successes if not s))


def failure_counts(reasons: Iterable[str | None]) -> dict[str, int]:
    """Failed runs per reason (None / "" entries are successes and are not counted), sorted by name."""
    c = Counter(r for r in reasons if r)
    return dict(sorted(c.items()))


def expected_n_fail(n_fail_per_family: Mapping[str, float], n_runs_per_family: Mapping[str, int]) -> float:
    """hat N_fail, eq. 7.7: sum_k (N_runs,k / sum_l N_runs,l) N_fail,k.

    The thesis's weights 10/105, 20/105, 25/105, 25/105, 25/105 are its run counts per mechanism
    (dishwasher 10, drawer 20, room door 25, sliding door 25, sliding lid 25) over their sum; this
    is the same formula with our run counts. Families with zero runs are skipped."""
    missing = set(n_fail_per_family) - set(n_runs_per_family)
    if missing:
        raise ValueError(f"no run count for {sorted(missing)}")
    total = sum(int(n_runs_per_family[k]) for k in n_fail_per_family)
    if total <= 0:
        return float("nan")
    return float(sum(int(n_runs_per_family[k]) / total * float(v) for k, v in n_fail_per_family.items()))


def success_rate(successes: Iterable[bool]) -> float:
    """Fraction of successful runs (NaN for no runs)."""
    s = [bool(x) for x in successes]
    return float(np.mean(s)) if s else float("nan")


def mean_opening(openings: Iterable[float]) -> float:
    """Mean final opening fraction over runs (NaN for no runs)."""
    return mean_over_runs(openings)


# --------------------------------------------------------------------------- bands for plots
def stack_ragged(series: Sequence, length: int | None = None) -> np.ndarray:
    """Stack 1-D series of different lengths into (N_runs, L), padding with NaN (runs that ended)."""
    arrs = [_as_1d(s) for s in series]
    if length is None:
        length = max((a.size for a in arrs), default=0)
    out = np.full((len(arrs), length), np.nan)
    for i, a in enumerate(arrs):
        n = min(a.size, length)
        out[i, :n] = a[:n]
    return out


def mean_std_band(series: Sequence, min_count: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-iteration mean, standard deviation (population, ddof=0) and count over the runs still
    running at that iteration (the curves and +-2 sigma bands of Figs. 7.3-7.10). Iterations where
    fewer than ``min_count`` runs remain give NaN."""
    m = stack_ragged(series)
    if m.size == 0:
        empty = np.zeros(0)
        return empty, empty, empty.astype(int)
    count = np.sum(np.isfinite(m), axis=0)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(m, axis=0)
        std = np.nanstd(m, axis=0)
    bad = count < max(1, min_count)
    mean[bad] = np.nan
    std[bad] = np.nan
    return mean, std, count


def first_time_below(upper, bound: float) -> int | None:
    """First iteration index k such that upper[j] <= bound for every j >= k where upper is defined
    (for example mean + 2 sigma of the angle error below 10 deg, Figs. 7.3 and 7.6); None if never
    (or if the last defined value is above the bound)."""
    u = _as_1d(upper)
    defined = np.isfinite(u)
    if not np.any(defined):
        return None
    above = defined & (u > bound)
    if not np.any(above):
        return int(np.argmax(defined))
    last_above = int(np.max(np.nonzero(above)[0]))
    rest = np.nonzero(defined[last_above + 1:])[0]
    return int(last_above + 1 + rest[0]) if rest.size else None


__all__ = [
    "N_LAST", "direction_dot", "angle_deg", "run_rmse_init", "run_mean", "run_end_mean", "run_sum",
    "mean_over_runs", "rmse_init", "mean_dot", "mu_avr", "mu_end", "t_total", "dt_avr", "n_fail",
    "failure_counts", "expected_n_fail", "success_rate", "mean_opening", "stack_ragged", "mean_std_band",
    "first_time_below",
]
