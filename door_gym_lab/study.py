"""The thesis's simulation study (Maljkovic, ETH 2021, ch. 7, and Table 8.1) regenerated on door_gym.

    python -m scripts.study            # full study -> docs/results.md, docs/img/*.png, results/study/
    python -m scripts.study --quick    # 2 runs per cell (smoke/CI) -> results/study_quick/

Parts (``--only`` selects some):

* ``controllers``: Tables 7.1-7.5. c1-c4 on the thesis's five mechanisms with its run counts
  (dishwasher 10, drawer 20, room door 25, sliding door 25, sliding lid 25), initial direction
  estimation off (fixed e0 = [0, 0, -1]), grasp misalignment fixed at 45 deg (sec. 7.1).
* ``init``: Table 7.6. Initial direction estimation (Algorithm 1) on, drawer and room door, c1
  (fixed base) vs the chosen mobile controller.
* ``hyper``: Tables 7.7-7.14. m in {0.25, 0.5, 0.75}, f_c in {0.5, 1, 1.5} f0, beta in
  {0.25, 0.5, 0.75}, c1/c2 in {0.5, 1, 2}, drawer and room door, the chosen controller.
* ``init_error``: Table 8.1. Angle between the initial estimate after probing and the true
  direction for grasp misalignments 0, -45, +45 deg and uniform draws in (-45, 0) and (0, 45) deg.

Every number in the generated results.md comes from the runs, except the thesis's own values,
copied from its text into ``THESIS`` below (table numbers cited). The same base seed gives every
controller and every variant the same initial configurations (``door_gym_lab.specs.episode_seed``).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import json
import math
import os
import platform
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from door_gym_lab import metrics as M
from door_gym_lab.aggregate import aggregate, fmt, markdown_table
from door_gym_lab.episode import NOT_OPENED, RESET_FAILED
from door_gym_lab.names import CONTROLLER_NAMES, FAMILY_SYMBOL, METRICS, THESIS_FAMILIES
from door_gym_lab.pool import run_tasks
from door_gym_lab.provenance import code_version
from door_gym_lab.results_io import save_results, write_json
from door_gym_lab.specs import EpisodeTask, PolicySpec, episode_seed

# --------------------------------------------------------------------------------------------------
# The thesis's numbers (Maljkovic, "Interaction of a Mobile Manipulator With Articulated Objects", ETH master thesis 2021), verbatim.
# Per-family rows list m1..m5 = dishwasher, drawer, room door, sliding door, sliding lid.
# --------------------------------------------------------------------------------------------------
_ROWS = ("rmse_init", "dot_avr", "mu_avr", "mu_end", "t_total", "dt_avr", "n_fail")


def _table(*rows: Sequence[float]) -> dict[str, list[float]]:
    return {k: list(v) for k, v in zip(_ROWS, rows)}


THESIS: dict[str, Any] = {
    # Tables 7.1-7.4: per controller, columns m1..m5.
    "7.1": {"controller": "c1", "rows": _table(
        (0.0407, 0.0485, 0.2144, 0.0691, 0.0645), (0.9841, 0.9957, 0.9720, 0.9973, 0.9821),
        (0.0653, 0.0782, 0.0541, 0.0671, 0.0823), (0.0815, 0.0437, 0.0348, 0.0543, 0.0781),
        (0.7079, 1.6320, 1.8446, 1.8082, 0.7753), (0.00142, 0.00148, 0.00168, 0.00164, 0.00155), (4, 6, 10, 8, 5))},
    "7.2": {"controller": "c2", "rows": _table(
        (0.0633, 0.0373, 0.1212, 0.0964, 0.0655), (0.9226, 0.9961, 0.9844, 0.9797, 0.9836),
        (0.0256, 0.0671, 0.0567, 0.0569, 0.0833), (0.0273, 0.0738, 0.0581, 0.0601, 0.0819),
        (1.1236, 2.2524, 2.8452, 2.7960, 1.2379), (0.00224, 0.00229, 0.00258, 0.00254, 0.00247), (4, 7, 6, 4, 0))},
    "7.3": {"controller": "c3", "rows": _table(
        (0.0397, 0.0472, 0.0738, 0.0565, 0.0711), (0.9858, 0.9952, 0.9888, 0.9981, 0.9821),
        (0.0473, 0.0786, 0.0615, 0.0615, 0.0829), (0.0644, 0.0863, 0.0665, 0.0691, 0.0811),
        (3.4104, 7.2158, 8.3277, 11.3387, 4.1224), (0.00682, 0.00656, 0.00757, 0.01031, 0.00824), (3, 5, 6, 5, 0))},
    "7.4": {"controller": "c4", "rows": _table(
        (0.0707, 0.0524, 0.1399, 0.0611, 0.0662), (0.9645, 0.9956, 0.9806, 0.9978, 0.9836),
        (0.0472, 0.0794, 0.0634, 0.0615, 0.0833), (0.0642, 0.0869, 0.0683, 0.0693, 0.0820),
        (2.2058, 4.8077, 5.5201, 5.4041, 2.3238), (0.00441, 0.00437, 0.00502, 0.00491, 0.00465), (3, 5, 6, 5, 0))},
    # Table 7.5: columns c1..c4; the last row is hat N_fail (eq. 7.7).
    "7.5": {"rows": {
        "rmse_init": [0.0875, 0.0768, 0.0576, 0.0781], "dot_avr": [0.9862, 0.9733, 0.9900, 0.9844],
        "mu_avr": [0.06941, 0.05793, 0.0664, 0.0669], "mu_end": [0.05851, 0.0603, 0.0735, 0.0741],
        "t_total": [1.3536, 2.1054, 6.8830, 4.0523], "dt_avr": [0.00155, 0.00243, 0.00790, 0.00467],
        "expected_n_fail": [7, 4.0952, 3.8571, 3.8571]}},
    # Table 7.6: columns drawer fixed, drawer mobile, room door fixed, room door mobile (QCCO there).
    "7.6": {"rows": {
        "rmse_init": [0.0373, 0.0503, 0.0442, 0.0505], "dot_avr": [0.9925, 0.9916, 0.9917, 0.9919],
        "mu_avr": [0.0583, 0.0664, 0.0550, 0.0637], "mu_end": [0.0337, 0.0736, 0.0332, 0.0678],
        "t_total": [1.5600, 7.2376, 1.5751, 7.1069], "dt_avr": [0.00142, 0.00658, 0.00143, 0.00646]}},
    # Tables 7.7-7.14: the three values of the parameter as columns (QCCO, the thesis's choice).
    "7.7": {"param": "m", "family": "drawer", "rows": _table(
        (0.0546, 0.0472, 0.0515), (0.9941, 0.9953, 0.9945), (0.0827, 0.0786, 0.0831), (0.0864, 0.0863, 0.0911),
        (8.1283, 7.2162, 8.0308), (0.00739, 0.00656, 0.00730), (9, 5, 7))},
    "7.8": {"param": "m", "family": "room_door", "rows": _table(
        (0.0457, 0.0738, 0.1679), (0.9931, 0.9888, 0.9782), (0.0611, 0.0615, 0.0638), (0.0679, 0.0665, 0.0694),
        (8.0781, 8.3277, 8.3139), (0.00734, 0.00757, 0.00756), (4, 6, 3))},
    "7.9": {"param": "fc", "family": "drawer", "rows": _table(
        (0.0518, 0.0472, 0.0615), (0.9891, 0.9953, 0.9735), (0.0762, 0.0786, 0.0864), (0.0810, 0.0863, 0.0960),
        (7.9402, 7.2160, 8.3744), (0.00722, 0.00656, 0.00761), (6, 5, 4))},
    "7.10": {"param": "fc", "family": "room_door", "rows": _table(
        (0.0610, 0.0738, 0.0767), (0.9919, 0.9888, 0.9900), (0.0641, 0.0615, 0.0589), (0.0682, 0.0665, 0.0646),
        (8.0235, 8.3277, 8.1928), (0.00729, 0.00757, 0.00745), (7, 6, 4))},
    "7.11": {"param": "beta", "family": "drawer", "rows": _table(
        (0.0498, 0.0472, 0.0428), (0.9944, 0.9953, 0.9953), (0.0725, 0.0786, 0.0790), (0.0773, 0.0863, 0.0837),
        (8.8667, 7.2160, 7.6107), (0.00806, 0.00656, 0.00692), (5, 5, 10))},
    "7.12": {"param": "beta", "family": "room_door", "rows": _table(
        (0.1107, 0.07377, 0.1074), (0.9837, 0.9888, 0.9836), (0.0526, 0.0615, 0.0636), (0.0549, 0.0665, 0.0684),
        (8.9572, 8.3277, 7.9731), (0.00814, 0.00757, 0.00725), (6, 6, 7))},
    "7.13": {"param": "c1c2", "family": "drawer", "rows": _table(
        (0.0445, 0.0472, 0.0541), (0.9957, 0.9953, 0.9953), (0.0834, 0.0786, 0.0896), (0.0941, 0.0863, 0.0971),
        (8.7281, 7.2160, 6.5662), (0.00793, 0.00656, 0.00597), (11, 5, 5))},
    "7.14": {"param": "c1c2", "family": "room_door", "rows": _table(
        (0.08232, 0.07377, 0.1313), (0.9868, 0.9888, 0.9782), (0.0620, 0.0615, 0.0694), (0.0674, 0.0665, 0.0713),
        (8.9227, 8.3277, 6.6165), (0.00811, 0.00757, 0.00601), (7, 6, 6))},
    # Table 8.1 (real robot, drawer): dot product of the initial estimate with the true direction,
    # five runs per misalignment, mean mu and standard deviation sigma. Probing took 1.91 s on average.
    "8.1": {"rows": {
        "0": ([0.9834, 0.9916, 0.9939, 0.9891, 0.9899], 0.9896, 0.0035),
        "-45": ([0.8816, 0.7611, 0.8343, 0.7452, 0.8322], 0.8109, 0.0506),
        "+45": ([0.8614, 0.9012, 0.8269, 0.8892, 0.9129], 0.8783, 0.0308),
        "-45..0": ([0.8951, 0.9010, 0.8758, 0.8951, 0.8812], 0.8896, 0.0095),
        "0..45": ([0.9149, 0.9322, 0.9314, 0.9211, 0.9264], 0.9252, 0.0065)},
        "probing_duration_s": 1.91},
}

#: Known inconsistencies of the thesis's own tables: (per-controller table, row) whose mean over the
#: five mechanisms does not give Table 7.5's value. Table 7.2's T_total averages to 2.0510, Table 7.5
#: prints 2.1054 for c2 (every other row agrees to rounding).
THESIS_INCONSISTENT = {("7.2", "t_total")}

#: Thesis run counts per mechanism (sec. 7.1): the weights of eq. 7.7.
THESIS_RUNS = {"dishwasher": 10, "drawer": 20, "room_door": 25, "sliding_door": 25, "sliding_lid": 25}
THESIS_DT = 1.0 / 240.0
"""Control period of the thesis's PyBullet study [s]."""
THESIS_TIMESTEP = 1.0 / 960.0
"""Our physics timestep in the thesis's setting [s]: it divides 1/240 s (4 substeps) and is <= 2 ms."""
#: N_total per mechanism (sec. 7.1): 1100 iterations, 600 for the sliding lid and the dishwasher.
THESIS_N_TOTAL = {"dishwasher": 600, "drawer": 1100, "room_door": 1100, "sliding_door": 1100, "sliding_lid": 600}
THESIS_MISALIGNMENT_DEG = 45.0
#: Hyper-parameter sweeps (sec. 7.1.4): name -> (PolicySpec field, values, nominal, tables, symbol).
HYPER: dict[str, tuple[str, tuple[float, ...], float, tuple[str, str], str]] = {
    "m": ("mixing", (0.25, 0.5, 0.75), 0.5, ("7.7", "7.8"), "m"),
    "fc": ("cutoff_scale", (0.5, 1.0, 1.5), 1.0, ("7.9", "7.10"), "f_c / f0"),
    "beta": ("beta", (0.25, 0.5, 0.75), 0.5, ("7.11", "7.12"), "beta"),
    "c1c2": ("c1c2_ratio", (0.5, 1.0, 2.0), 1.0, ("7.13", "7.14"), "c1 / c2"),
}
#: Table 8.1 conditions: name -> misalignment [deg] (value or range).
INIT_ERROR_CONDITIONS: dict[str, float | tuple[float, float]] = {
    "0": (-3.0, 3.0), "-45": -45.0, "+45": 45.0, "-45..0": (-45.0, 0.0), "0..45": (0.0, 45.0)}
"""The thesis's "approx. 0 deg" is a hand-aligned grasp; we draw it in [-3, 3] deg (an exact 0 deg
grasp often has no feasible placement on the nominal drawer: IK hits a joint limit)."""
INIT_ERROR_DISPLAY = {"0": "approx. 0 (drawn in [-3, 3])", "-45": "-45", "+45": "+45", "-45..0": "-45 < theta < 0",
                      "0..45": "0 < theta < 45"}
INIT_ERROR_RUNS = 10
HYPER_FAMILIES = ("drawer", "room_door")
PARTS = ("controllers", "init", "hyper", "init_error")
METRIC_NAMES = dict(METRICS)


def _vlabel(value: float) -> str:
    return f"{value:g}"


# --------------------------------------------------------------------------------------------------
# Plan
# --------------------------------------------------------------------------------------------------
def plan(parts: Sequence[str], runs: Mapping[str, int], init_error_runs: int, chosen: str, seed: int,
         randomization: float, max_steps: int | None = None, preset: str = "thesis",
         control_dt: float | None = THESIS_DT, timestep: float = THESIS_TIMESTEP) -> list[EpisodeTask]:
    """All episodes of the study (identical ones are run once by ``run_tasks``).

    ``control_dt`` = 1/240 s (default) is the thesis's own setting: physics at ``timestep``, each
    family's episode N_total iterations long (``THESIS_N_TOTAL``, also the policy's N_total) unless
    ``max_steps`` is given. ``control_dt=None`` runs the env's own period and step limits."""
    env = {"randomization": float(randomization)}
    if control_dt is not None:
        env.update(control_dt=float(control_dt), timestep=float(timestep))
    env_kwargs = json.dumps(env, sort_keys=True)
    mis45 = math.radians(THESIS_MISALIGNMENT_DEG)
    tasks: list[EpisodeTask] = []
    thesis_setting = control_dt is not None and abs(control_dt - THESIS_DT) < 1e-12

    def add(spec: PolicySpec, fam: str, n: int, mis) -> None:
        steps = max_steps
        if thesis_setting:
            n_total = THESIS_N_TOTAL.get(fam, 1100)
            steps = max_steps if max_steps is not None else n_total
            spec = dataclasses.replace(spec, n_total=n_total) if preset == "thesis" else spec
        for ep in range(n):
            tasks.append(EpisodeTask(spec, fam, ep, episode_seed(seed, fam, ep), env_kwargs, steps, mis))

    if "controllers" in parts:
        for c in ("c1", "c2", "c3", "c4"):
            spec = PolicySpec(kind="classical", label=f"ctrl:{c}", controller=c, initial_estimation=False, preset=preset)
            for fam in THESIS_FAMILIES:
                add(spec, fam, runs[fam], mis45)
    if "init" in parts:
        for c in dict.fromkeys(("c1", chosen)):
            spec = PolicySpec(kind="classical", label=f"init:{c}", controller=c, initial_estimation=True, preset=preset)
            for fam in HYPER_FAMILIES:
                add(spec, fam, runs[fam], mis45)
    if "hyper" in parts:
        for name, (fld, values, _, _, _) in HYPER.items():
            for v in values:
                spec = PolicySpec(kind="classical", label=f"{name}:{_vlabel(v)}", controller=chosen,
                                  initial_estimation=False, preset=preset, **{fld: v})
                for fam in HYPER_FAMILIES:
                    add(spec, fam, runs[fam], mis45)
    if "init_error" in parts:
        for cond, deg in INIT_ERROR_CONDITIONS.items():
            mis = (math.radians(deg[0]), math.radians(deg[1])) if isinstance(deg, tuple) else math.radians(deg)
            spec = PolicySpec(kind="classical", label=f"t81:{cond}", controller="c1", initial_estimation=True,
                              preset=preset)
            add(spec, "drawer", init_error_runs, mis)
    return tasks


# --------------------------------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------------------------------
def _cell(agg: Mapping, label: str, fam: str) -> Mapping | None:
    return agg.get(label, {}).get("families", {}).get(fam)


def _metric(agg: Mapping, label: str, fam: str, key: str) -> float:
    c = _cell(agg, label, fam)
    if c is None:
        return float("nan")
    if key == "n_fail":
        return float(c["n_fail"])
    return float(c["successful"][key]) if c["successful"][key] is not None else float("nan")


def _thesis_fmt(v: float, key: str) -> str:
    if key in ("n_fail",):
        return str(int(v))
    if key == "expected_n_fail":
        return f"{v:g}"
    return f"{v:g}"


def _row_name(key: str) -> str:
    return {"n_fail": "N_fail", "expected_n_fail": "hat N_fail (7.7)"}.get(key, METRIC_NAMES.get(key, key))


def compare_table(columns: Sequence[tuple[str, Mapping[str, float], Mapping[str, float] | None]],
                  rows: Sequence[str]) -> str:
    """Rows = metric keys; per column a pair "ours | thesis"."""
    header = ["Metric"]
    for name, _, th in columns:
        header += [f"{name} ours"] + ([f"{name} thesis"] if th is not None else [])
    body = []
    for key in rows:
        line = [_row_name(key)]
        for _, ours, th in columns:
            v = ours.get(key, float("nan"))
            line.append(fmt(int(v), key) if key == "n_fail" and math.isfinite(v) else fmt(v, key))
            if th is not None:
                line.append(_thesis_fmt(th[key], key) if key in th and th[key] is not None else "-")
        body.append(line)
    return markdown_table(header, body)


def _ours_column(agg: Mapping, label: str, fam: str) -> dict[str, float]:
    c = _cell(agg, label, fam)
    out = {k: _metric(agg, label, fam, k) for k in _ROWS}
    if c is not None:
        out["n_runs"] = c["n_runs"]
        out["success_rate"] = c["success_rate"]
    return out


def _thesis_column(table: str, i: int) -> dict[str, float]:
    return {k: v[i] for k, v in THESIS[table]["rows"].items()}


def _counts_line(agg: Mapping, labels: Sequence[str], families: Sequence[str]) -> str:
    parts = []
    for lab in labels:
        cells = [_cell(agg, lab, f) for f in families]
        txt = ", ".join(f"{f} {c['n_success']}/{c['n_runs']}" + (f" ({_reasons(c['fail_reasons'])})" if c["fail_reasons"] else "")
                        for f, c in zip(families, cells) if c is not None)
        parts.append(f"{lab}: {txt}")
    return "Successful / total runs (failure reasons): " + "; ".join(parts) + "."


def _reasons(d: Mapping[str, int]) -> str:
    return ", ".join(f"{v} {k}" for k, v in d.items())


# --------------------------------------------------------------------------------------------------
# Convergence of the estimate (Figs. 7.3, 7.4, 7.6)
# --------------------------------------------------------------------------------------------------
def convergence(records: Sequence[Mapping], series: Mapping[str, Mapping[str, np.ndarray]], label: str, fam: str,
                bound_deg: float) -> dict[str, Any]:
    """First online iteration after which mean + 2 sigma (over the successful runs still running, at
    least half of them) of the angle between true and estimated direction stays below bound_deg."""
    from door_gym_lab.plots import online

    runs = [series[r["run_id"]] for r in records
            if r["label"] == label and r["family"] == fam and r.get("success") and r["run_id"] in series]
    if len(runs) < 2:
        return {"n": len(runs), "k": None, "t": None, "dt": None}
    ang = [M.angle_deg(online(s, "dot")) for s in runs]
    mean, std, count = M.mean_std_band(ang, min_count=max(2, math.ceil(len(runs) / 2)))
    k = M.first_time_below(mean + 2 * std, bound_deg)
    dt = float(next(r.get("control_dt") for r in records if r["label"] == label))
    return {"n": len(runs), "k": k, "t": None if k is None else k * dt, "dt": dt,
            "defined_until": int(np.max(np.nonzero(np.isfinite(mean))[0])) if np.any(np.isfinite(mean)) else None}


def end_spread(records, series, label, fam, n_last: int = M.N_LAST) -> float:
    """Mean over the last n_last defined iterations of the standard deviation of the dot product
    over successful runs (the width of the +-2 sigma band at the end, Fig. 7.8a)."""
    from door_gym_lab.plots import online

    runs = [series[r["run_id"]] for r in records
            if r["label"] == label and r["family"] == fam and r.get("success") and r["run_id"] in series]
    if len(runs) < 2:
        return float("nan")
    _, std, _ = M.mean_std_band([online(s, "dot") for s in runs], min_count=max(2, math.ceil(len(runs) / 2)))
    std = std[np.isfinite(std)]
    return float(np.mean(std[-n_last:])) if std.size else float("nan")


# --------------------------------------------------------------------------------------------------
# Findings
# --------------------------------------------------------------------------------------------------
def _verdict(ok: bool | None) -> str:
    return {True: "**Confirmed**", False: "**Not confirmed**", None: "**Undetermined**"}[ok]


def _all_finite(*vals: float) -> bool:
    return all(v is not None and math.isfinite(v) for v in vals)


def _cmp_all(pairs: Sequence[tuple[float, float]], op) -> bool | None:
    """True if op(a, b) for every pair with both values; None if no pair has both."""
    usable = [(a, b) for a, b in pairs if _all_finite(a, b)]
    if not usable:
        return None
    return all(op(a, b) for a, b in usable)


def _why(ok: bool | None, reason: str) -> str:
    """The one-line reason appended to a finding that is not confirmed."""
    return f" *Why not:* {reason}" if ok is False else ""


def _same(values: Sequence[float], rel: float = 0.01) -> bool:
    v = [x for x in values if _all_finite(x)]
    return len(v) == len(values) and (max(v) - min(v)) <= rel * max(abs(x) for x in v) + 1e-12


_SAME_SPLIT = ("c2, c3 and c4 give the same runs here (metrics within 1 %): they solve the same split "
               "(eqs. 5.14-5.39) to solver tolerance, so no ranking among them can show.")


def _control_dt(records: Sequence[Mapping]) -> float:
    """Our control period [s]: the records' (0.05 s when none says)."""
    return float(next((r.get("control_dt") for r in records if r.get("control_dt")), 0.05))


def _finding_mu_end(agg: Mapping) -> list[str]:
    """F1: the mobile base raises mu_end over the fixed base (Tables 7.1-7.5, sec. 7.1.2)."""
    lines: list[str] = []
    fams = list(THESIS_FAMILIES)
    per = {}
    for c in ("c2", "c3", "c4"):
        pairs = [(_metric(agg, f"ctrl:{c}", f, "mu_end"), _metric(agg, "ctrl:c1", f, "mu_end")) for f in fams]
        wins = sum(1 for a, b in pairs if _all_finite(a, b) and a > b)
        n = sum(1 for a, b in pairs if _all_finite(a, b))
        per[c] = (wins, n)
    ov = {c: agg[f"ctrl:{c}"]["overall"]["successful"]["mu_end"] for c in ("c1", "c2", "c3", "c4")}
    usable = [(w, n) for w, n in per.values() if n]
    ok = None if not usable else all(2 * w > n for w, n in usable)
    lines.append(
        f"- {_verdict(ok)}: *the mobile base raises mu_end over the fixed base* (Tables 7.1-7.5: thesis mu_end "
        f"0.0585 (c1) vs 0.0603 / 0.0735 / 0.0741 (c2 / c3 / c4)). Ours, mean over families: "
        + ", ".join(f"{c} {fmt(ov[c], 'mu_end')}" for c in ov) + " (over different sets of successful families); "
        "families (with successful runs of both) where the mobile controller has the higher mu_end (the verdict needs a "
        "majority for each of c2-c4): " + ", ".join(f"{c} {w}/{n}" for c, (w, n) in per.items()) + "."
        + _why(ok, "higher on average, but not in most families with successful runs of both"
               if all(_all_finite(ov[c], ov["c1"]) and ov[c] > ov["c1"] for c in ("c2", "c3", "c4")) else
               "lambda of eq. 5.9 stays below 0.06 in this geometry, so the split gives nearly all of v_des to the base "
               "and the arm's mid-range term hardly acts (docs/policy.md)."))
    return lines


def _finding_reliability(agg: Mapping) -> list[str]:
    """F2: QCCO (c3) and SOCP (c4) are the most reliable (Table 7.5)."""
    lines: list[str] = []
    nf = {c: agg[f"ctrl:{c}"]["overall"]["expected_n_fail"] for c in ("c1", "c2", "c3", "c4")}
    ok = None if not all(_all_finite(v) for v in nf.values()) else (
        max(nf["c3"], nf["c4"]) < min(nf["c1"], nf["c2"]))
    lines.append(
        f"- {_verdict(ok)}: *QCCO (c3) and SOCP (c4) are the most reliable* (Table 7.5: hat N_fail 7 / 4.10 / 3.86 / "
        f"3.86 for c1-c4, weights = thesis run counts). Ours (eq. 7.7, weights = our run counts): "
        + ", ".join(f"{c} {fmt(v, 'expected_n_fail')}" for c, v in nf.items()) + "; success rates "
        + ", ".join(f"{c} {fmt(agg[f'ctrl:{c}']['overall']['success_rate'], 'success_rate')}" for c in nf) + "."
        + _why(ok, _SAME_SPLIT if _same([nf["c2"], nf["c3"], nf["c4"]]) else
               "the controllers fail on different runs, but not in the thesis's order."))
    return lines


def _finding_planning_time(agg: Mapping) -> list[str]:
    """F3: the planning-time ordering (Fig. 7.1, Table 7.5)."""
    lines: list[str] = []
    dts = {c: agg[f"ctrl:{c}"]["overall"]["successful"]["dt_avr"] for c in ("c1", "c2", "c3", "c4")}
    if all(_all_finite(v) for v in dts.values()):
        fastest = min(dts, key=dts.get)
        slowest = max(dts, key=dts.get)
        ok = fastest == "c1" and slowest == "c3"
        lines.append(
            f"- {_verdict(ok)}: *the fixed base is fastest, QCCO the slowest; LCQP about 0.8 ms above the fixed "
            f"base, SOCP and QCCO about 2.5x and 3.5x slower* (Fig. 7.1, Table 7.5: Delta t^avr 1.55 / 2.43 / "
            f"7.90 / 4.67 ms). Ours: " + " / ".join(f"{1e3 * dts[c]:.3f}" for c in dts)
            + f" ms for c1-c4 (fastest {fastest}, slowest {slowest}); c2 - c1 = {1e3 * (dts['c2'] - dts['c1']):.3f} ms; "
            f"c4 / c2 = {dts['c4'] / dts['c2']:.2f}, c3 / c2 = {dts['c3'] / dts['c2']:.2f} (thesis 1.92, 3.25). "
            "Wall-clock numbers: they depend on the machine and its load.")
    else:
        lines.append("- **Undetermined**: planning-time ordering (Fig. 7.1): a controller has no successful run.")
    return lines


def _finding_convergence(records: Sequence[Mapping], series: Mapping, chosen: str) -> list[str]:
    """F4: estimator convergence without initial estimation (Figs. 7.3 and 7.4)."""
    lines: list[str] = []
    dt_ours = _control_dt(records)
    items = []
    oks = []
    for fam, bound in (("drawer", 10.0), ("room_door", 10.0), ("sliding_door", 10.0), ("dishwasher", 20.0),
                       ("sliding_lid", 20.0)):
        for c in dict.fromkeys(("c1", chosen)):
            cv = convergence(records, series, f"ctrl:{c}", fam, bound)
            if cv["k"] is None:
                items.append(f"{fam} {c} (< {bound:g} deg): never (n={cv['n']})" if cv["n"] >= 2
                             else f"{fam} {c}: n={cv['n']} successful runs")
                if cv["n"] >= 2:
                    oks.append(False)
            else:
                items.append(f"{fam} {c} (< {bound:g} deg): {cv['t']:.2f} s = {cv['k']} it. (n={cv['n']})")
                oks.append(cv["t"] <= 400 * THESIS_DT * 1.5)
    ok = None if not oks else all(oks)
    lines.append(
        f"- {_verdict(ok)}: *the +-2 sigma band of the estimation error is below 10 deg after about 400 iterations "
        f"(= {400 * THESIS_DT:.2f} s at 240 Hz) for drawer, room door and sliding door, below 20 deg for dishwasher "
        f"and sliding lid* (sec. 7.1.2, Figs. 7.3-7.4; thesis iterations converted to seconds; confirmed here "
        f"when our time is at most 1.5 x {400 * THESIS_DT:.2f} s). Ours (iterations of {dt_ours:g} s; band over the "
        f"successful runs while at least half of them still run): " + "; ".join(items) + "."
        + _why(ok, "our band takes longer than the bound in the cells listed (times above)."))
    return lines


def _finding_estimation(agg: Mapping) -> list[str]:
    """F5: QCCO has the best estimation (Table 7.5)."""
    lines: list[str] = []
    rm = {c: agg[f"ctrl:{c}"]["overall"]["successful"]["rmse_init"] for c in ("c1", "c2", "c3", "c4")}
    dots = {c: agg[f"ctrl:{c}"]["overall"]["successful"]["dot_avr"] for c in ("c1", "c2", "c3", "c4")}
    ok = None if not all(_all_finite(v) for v in [*rm.values(), *dots.values()]) else (
        all(rm["c3"] < rm[c] and dots["c3"] > dots[c] for c in ("c1", "c2", "c4")))
    lines.append(
        f"- {_verdict(ok)}: *QCCO has the smallest RMSE_init and the largest mean dot product* (Table 7.5: RMSE_init "
        f"0.0875 / 0.0768 / 0.0576 / 0.0781, dot 0.9862 / 0.9733 / 0.9900 / 0.9844). Ours: RMSE_init "
        + " / ".join(fmt(v, "rmse_init") for v in rm.values()) + ", dot " + " / ".join(fmt(v, "dot_avr") for v in dots.values()) + "."
        + _why(ok, _SAME_SPLIT if _same([rm["c2"], rm["c3"], rm["c4"]]) and _same([dots["c2"], dots["c3"], dots["c4"]])
               else "another controller has the smaller RMSE_init or the larger dot product (values above)."))

    return lines


def _findings_init(agg: Mapping, records: Sequence[Mapping], series: Mapping, chosen: str) -> list[str]:
    """Table 7.6 and Fig. 7.6: with initial direction estimation."""
    lines: list[str] = []
    mob = f"init:{chosen}"
    me = [(_metric(agg, mob, f, "mu_end"), _metric(agg, "init:c1", f, "mu_end")) for f in HYPER_FAMILIES]
    ma = [(_metric(agg, mob, f, "mu_avr"), _metric(agg, "init:c1", f, "mu_avr")) for f in HYPER_FAMILIES]
    ok = _cmp_all(me, lambda a, b: a > b)
    lines.append(
        f"- {_verdict(ok)}: *with initial estimation, the mobile base raises mu_end significantly and mu_avr less "
        f"so, for drawer and room door* (Table 7.6: mu_end 0.0337 -> 0.0736 and 0.0332 -> 0.0678). Ours (c1 -> "
        f"{chosen}): mu_end " + ", ".join(f"{f} {fmt(b, 'mu_end')} -> {fmt(a, 'mu_end')}" for f, (a, b) in zip(HYPER_FAMILIES, me))
        + "; mu_avr " + ", ".join(f"{f} {fmt(b, 'mu_avr')} -> {fmt(a, 'mu_avr')}" for f, (a, b) in zip(HYPER_FAMILIES, ma)) + "."
        + _why(ok, "the mobile controller's mu_end is not higher in every family (values above)."))
    rm = [(_metric(agg, "init:c1", f, "rmse_init"), _metric(agg, mob, f, "rmse_init")) for f in HYPER_FAMILIES]
    ok = _cmp_all(rm, lambda a, b: a < b)
    lines.append(
        f"- {_verdict(ok)}: *the fixed base has the smaller RMSE_init with initial estimation* (Table 7.6: 0.0373 vs "
        f"0.0503, 0.0442 vs 0.0505). Ours (c1 vs {chosen}): " + ", ".join(
            f"{f} {fmt(a, 'rmse_init')} vs {fmt(b, 'rmse_init')}" for f, (a, b) in zip(HYPER_FAMILIES, rm)) + "."
        + _why(ok, "the mobile controller's RMSE_init is the smaller one in a family (values above)."))
    items, oks = [], []
    for fam in HYPER_FAMILIES:
        for c in dict.fromkeys(("c1", chosen)):
            cv = convergence(records, series, f"init:{c}", fam, 10.0)
            if cv["k"] is None:
                items.append(f"{fam} {c}: " + ("never" if cv["n"] >= 2 else "too few successful runs") + f" (n={cv['n']})")
                if cv["n"] >= 2:
                    oks.append(False)
            else:
                items.append(f"{fam} {c}: {cv['t']:.2f} s = {cv['k']} it. (n={cv['n']})")
                oks.append(cv["t"] <= 150 * THESIS_DT * 1.5)
    ok = None if not oks else all(oks)
    lines.append(
        f"- {_verdict(ok)}: *with initial estimation the +-2 sigma band of the error is below 10 deg after about 150 "
        f"iterations (= {150 * THESIS_DT:.3f} s at 240 Hz)* (sec. 7.1.3, Fig. 7.6; confirmed when at most 1.5 x "
        f"that time). Ours, from the start of the online loop: " + "; ".join(items) + "."
        + _why(ok, "our band takes longer than the bound, or never gets below it, in the cells listed (above)."))

    return lines


class _Sweeps:
    """The hyper-parameter sweeps' numbers (Tables 7.7-7.14) from the aggregates."""

    def __init__(self, agg: Mapping) -> None:
        self.agg = agg

    def combined_fail(self, name: str, v: float) -> float:
        return sum(_metric(self.agg, f"{name}:{_vlabel(v)}", f, "n_fail") for f in HYPER_FAMILIES)

    def per_fam(self, name: str, v: float, key: str) -> list[float]:
        return [_metric(self.agg, f"{name}:{_vlabel(v)}", f, key) for f in HYPER_FAMILIES]

    def fails_text(self, name):
        return ", ".join(f"{HYPER[name][4]} = {_vlabel(v)}: {fmt(self.combined_fail(name, v))}" for v in HYPER[name][1])

    def metric_text(self, name, key):
        return "; ".join(f"{HYPER[name][4]} = {_vlabel(v)}: " + " / ".join(fmt(x, key) for x in self.per_fam(name, v, key))
                         for v in HYPER[name][1])

    def extreme_fail(self, name, value, most: bool) -> bool | None:
        vals = {v: self.combined_fail(name, v) for v in HYPER[name][1]}
        if not all(_all_finite(x) for x in vals.values()):
            return None
        target = vals[value]
        others = [x for v, x in vals.items() if v != value]
        return target > max(others) if most else target < min(others)

    def best_in(self, name, value, key, larger=True) -> bool | None:
        res = []
        for i in range(len(HYPER_FAMILIES)):
            vals = {v: self.per_fam(name, v, key)[i] for v in HYPER[name][1]}
            if not all(_all_finite(x) for x in vals.values()):
                continue
            others = [x for v, x in vals.items() if v != value]
            res.append(vals[value] > max(others) if larger else vals[value] < min(others))
        return None if not res else all(res)

    def sweep_why(self, name: str, ok: bool | None) -> str:
        vals = [self.combined_fail(name, v) for v in HYPER[name][1]]
        if not all(_all_finite(x) for x in vals):
            return _why(ok, "a setting has no runs.")
        spread = max(vals) - min(vals)
        if spread <= 2:
            return _why(ok, f"the settings' N_fail differ by at most {spread:g} runs, within the noise of "
                            f"{sum(THESIS_RUNS[f] for f in HYPER_FAMILIES)} runs per setting; the swept parameter "
                            "hardly changes the runs here.")
        return _why(ok, "N_fail or the manipulability is ordered differently from the thesis's (values above).")


def _both(*flags):
    if any(f is None for f in flags):
        return None
    return all(flags)


def _findings_hyper(agg: Mapping, records: Sequence[Mapping], series: Mapping, chosen: str) -> list[str]:
    """Tables 7.7-7.14 and Fig. 7.8a: the hyper-parameter sweeps."""
    lines: list[str] = []
    sw = _Sweeps(agg)
    note = f"(ours with {chosen}; the thesis's sweeps used QCCO; drawer / room door; N_fail summed over both)"

    ok = _both(sw.extreme_fail("m", 0.75, most=False), sw.best_in("m", 0.75, "mu_avr"), sw.best_in("m", 0.75, "mu_end"))
    lines.append(f"- {_verdict(ok)}: *m = 0.75 has the fewest failed runs and the best mu_avr and mu_end* (Tables 7.7-7.8: "
                 f"N_fail 13 / 11 / 10) {note}. Ours: N_fail {sw.fails_text('m')}; mu_avr {sw.metric_text('m', 'mu_avr')}; "
                 f"mu_end {sw.metric_text('m', 'mu_end')}." + sw.sweep_why("m", ok))
    ok = sw.extreme_fail("fc", 1.5, most=False)
    spreads = {v: end_spread(records, series, f"fc:{_vlabel(v)}", "drawer") for v in HYPER["fc"][1]}
    wide = None if not all(_all_finite(x) for x in spreads.values()) else spreads[1.5] > max(
        x for v, x in spreads.items() if v != 1.5)
    lines.append(f"- {_verdict(ok)}: *f_c = 1.5 f0 has the fewest failed runs* (Tables 7.9-7.10: N_fail 13 / 11 / 8) {note}. "
                 f"Ours: N_fail {sw.fails_text('fc')}." + sw.sweep_why("fc", ok))
    lines.append(f"- {_verdict(wide)}: *f_c = 1.5 f0 widens the +-2 sigma band of the dot product at the end of the drawer "
                 f"runs* (Fig. 7.8a). Ours, std of the dot product over the last {M.N_LAST} iterations: "
                 + ", ".join(f"{_vlabel(v)} f0: {fmt(x)}" for v, x in spreads.items()) + "."
                 + _why(wide, "the 1.5 f0 spread is not the largest of the three (values above)."))
    ok = _both(sw.extreme_fail("beta", 0.75, most=True),
              _cmp_all([(a, b) for a, b in zip(sw.per_fam("beta", 0.5, "mu_end"), sw.per_fam("beta", 0.25, "mu_end"))], lambda a, b: a > b),
              _cmp_all([(a, b) for a, b in zip(sw.per_fam("beta", 0.5, "mu_avr"), sw.per_fam("beta", 0.25, "mu_avr"))], lambda a, b: a > b))
    lines.append(f"- {_verdict(ok)}: *beta = 0.75 has the most failed runs; beta = 0.5 beats 0.25 in mu_avr and mu_end* "
                 f"(Tables 7.11-7.12: N_fail 11 / 11 / 17) {note}. Ours: N_fail {sw.fails_text('beta')}; mu_avr "
                 f"{sw.metric_text('beta', 'mu_avr')}; mu_end {sw.metric_text('beta', 'mu_end')}." + sw.sweep_why("beta", ok))
    ok = _both(sw.extreme_fail("c1c2", 0.5, most=True), sw.best_in("c1c2", 2.0, "mu_avr"), sw.best_in("c1c2", 2.0, "mu_end"),
              _cmp_all([(a, b) for a, b in zip(sw.per_fam("c1c2", 1.0, "rmse_init"), sw.per_fam("c1c2", 2.0, "rmse_init"))], lambda a, b: a < b))
    lines.append(f"- {_verdict(ok)}: *c1/c2 = 0.5 has the most failed runs; c1/c2 = 2 the best mu_avr and mu_end; c1/c2 = 1 a "
                 f"smaller RMSE_init than 2* (Tables 7.13-7.14: N_fail 18 / 11 / 11) {note}. Ours: N_fail {sw.fails_text('c1c2')}; "
                 f"mu_avr {sw.metric_text('c1c2', 'mu_avr')}; mu_end {sw.metric_text('c1c2', 'mu_end')}; RMSE_init "
                 f"{sw.metric_text('c1c2', 'rmse_init')}." + sw.sweep_why("c1c2", ok))

    return lines


def _findings_init_error(init_error: Mapping, dt_ours: float) -> list[str]:
    """Table 8.1: the initial estimate against the grasp misalignment."""
    lines: list[str] = []
    mu = {k: v["mean_dot"] for k, v in init_error.items()}
    sd = {k: v["std_dot"] for k, v in init_error.items()}
    if all(_all_finite(mu[k]) for k in ("0", "-45", "+45")):
        ok = mu["0"] > max(mu["-45"], mu["+45"])
        lines.append(
            f"- {_verdict(ok)}: *the initial estimate is best for a grasp aligned with the direction and degrades with "
            f"|theta|* (Table 8.1: mean dot 0.9896 at 0 deg, 0.8109 / 0.8783 at -45 / +45 deg). Ours: "
            + ", ".join(f"{k} deg {fmt(mu[k], 'dot_avr')} ({fmt(init_error[k]['mean_angle_deg'])} deg)" for k in mu) + "."
            + _why(ok, "an oblique grasp gives a better initial estimate than the aligned one here (values above)."))
        ok2 = sd["0"] < min(sd["-45"], sd["+45"]) if all(_all_finite(sd[k]) for k in ("0", "-45", "+45")) else None
        lines.append(
            f"- {_verdict(ok2)}: *the spread grows with |theta|* (Table 8.1: sigma 0.0035 at 0 deg, 0.0506 / 0.0308 at "
            f"-45 / +45 deg). Ours: " + ", ".join(f"{k} deg {fmt(sd[k], 'dot_avr')}" for k in sd) + "."
            + _why(ok2, "the aligned grasp's spread is not the smallest (values above)."))
    durations = [v["probing_s"] for v in init_error.values() if _all_finite(v["probing_s"])]
    if durations:
        lines.append(f"- (Context) probing takes {np.mean(durations):.2f} s here ({dt_ours:g} s steps) vs 1.91 s on the "
                     f"thesis's real robot (Table 8.1 text).")
    return lines


def findings(agg: Mapping, records: Sequence[Mapping], series: Mapping, chosen: str, parts: Sequence[str],
             init_error: Mapping | None) -> list[str]:
    """The thesis's findings checked on our runs: one markdown bullet each (verdict, claim, our numbers)."""
    lines: list[str] = []
    if "controllers" in parts:
        lines += _finding_mu_end(agg)
        lines += _finding_reliability(agg)
        lines += _finding_planning_time(agg)
        lines += _finding_convergence(records, series, chosen)
        lines += _finding_estimation(agg)
    if "init" in parts:
        lines += _findings_init(agg, records, series, chosen)
    if "hyper" in parts:
        lines += _findings_hyper(agg, records, series, chosen)
    if "init_error" in parts and init_error:
        lines += _findings_init_error(init_error, _control_dt(records))
    return lines


# --------------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------------
def init_error_stats(records: Sequence[Mapping]) -> dict[str, dict[str, Any]]:
    out = {}
    for cond in INIT_ERROR_CONDITIONS:
        recs = [r for r in records if r["label"] == f"t81:{cond}" and r.get("failure_reason") != RESET_FAILED]
        dots = [r["init_est_dot"] for r in recs if r.get("init_est_dot") is not None]
        ang = [r["init_est_angle_deg"] for r in recs if r.get("init_est_angle_deg") is not None]
        mis = [r.get("misalignment_deg") for r in recs if r.get("misalignment_deg") is not None]
        probing = [r["probing_steps"] * r["control_dt"] for r in recs if r.get("probing_steps")]
        out[cond] = {
            "n": len(dots), "dots": dots, "mean_dot": float(np.mean(dots)) if dots else float("nan"),
            "std_dot": float(np.std(dots)) if dots else float("nan"),
            "mean_angle_deg": float(np.mean(ang)) if ang else float("nan"),
            "max_angle_deg": float(np.max(ang)) if ang else float("nan"),
            "misalignment_deg": [float(m) for m in mis],
            "probing_s": float(np.mean(probing)) if probing else float("nan"),
            "sources": sorted({r.get("init_est_source") for r in recs if r.get("init_est_source")}),
        }
    return out


def _probe_cfg():
    """The default policy's probing (initial estimation) configuration and its control period."""
    from policies.config import ClassicalPolicyConfig

    cfg = ClassicalPolicyConfig()
    return cfg.initial, cfg.control_dt


def _report_intro(settings: Mapping[str, Any]) -> list[str]:
    """Title, provenance and the setup section."""
    L: list[str] = []
    chosen = settings["chosen"]
    L += ["# Results: the thesis's simulation study on door_gym", "",
          f"Generated by `{settings['command']}` on {settings['date']} (commit {settings['commit']}, {settings['machine']}); "
          f"{settings['n_episodes']} distinct episodes in {settings['wall_s']:.0f} s wall with {settings['workers']} worker(s). "
          "Every number below labelled *ours* is computed by `door_gym_lab/study.py` (`python -m scripts.study`); the *thesis* numbers are copied from "
          "Maljkovic (ETH 2021), Tables 7.1-7.14 and 8.1 (`THESIS` in `door_gym_lab/study.py`). Do not edit by hand: rerun the study.",
          ""]
    if settings.get("quick"):
        L += ["> **Quick run** (`--quick`): only a few runs per cell; a smoke test of the pipeline, not a result.", ""]
    L += ["## Setup", "",
          f"* Runs per cell: " + ", ".join(f"{f} {n}" for f, n in settings["runs"].items())
          + f"; Table 8.1: {settings['init_error_runs']} per condition. Base seed {settings['seed']}; episode seeds depend on "
          "(seed, family, index) only, so all controllers and variants start from the same configurations (as in the thesis).",
          f"* Mechanisms: randomization {settings['randomization']} (0 = each family's nominal model, as the thesis's fixed "
          "models; the robot's placement is random: distance, lateral offset, yaw). Grasp misalignment fixed at "
          f"{THESIS_MISALIGNMENT_DEG:g} deg (sec. 7.1) except in Table 8.1.",
          f"* Policy: `ClassicalPolicy`, configuration preset `{settings.get('preset', 'thesis')}` of `policies/config.py` "
          "(`thesis` = the printed sec. 7.1 values, per iteration, N_total 1100 / 600 as the thesis); Tables 7.1-7.5 and 7.7-7.14 with "
          "initial estimation off (e0 = [0, 0, -1]); Table 7.6 and 8.1 with Algorithm 1 on. "
          f"Chosen mobile controller for Tables 7.6-7.14: {chosen} ({CONTROLLER_NAMES.get(chosen, chosen)}); the thesis chose QCCO (c3), "
          "so its columns in those tables are QCCO numbers.",
          f"* Time base: ours {settings['control_dt']:g} s per iteration"
          + (" (the thesis's 240 Hz loop; physics at 1/960 s, 4 substeps), episodes of N_total = 1100 (600 for dishwasher "
             "and sliding lid) iterations as the thesis's, ending early at failure; a run that completes its N_total "
             "iterations without failure is successful, as in the thesis (whether or not it reached door_gym's success "
             "opening, which 1100 iterations at 0.1 m/s cannot for the room door and sliding door)."
             if abs(settings['control_dt'] - THESIS_DT) < 1e-9 else
             ", episodes end at success (the family's success opening) or failure, or are truncated by the env's step limit; "
             "the thesis ran 1100 (600 for dishwasher and sliding lid) iterations at 240 Hz (4.6 s / 2.5 s).")
          + " T_total and convergence are compared in seconds. Delta t is wall-clock planning time on this machine "
          "(thesis: i7-10750H). The +45 deg misalignment is toward the opening side in door_gym v1's convention (the "
          "thesis's RMSE_init of 0.06-0.10 on the sliders with e0 = [0, 0, -1] implies it).",
          "* Metrics (eqs. 7.1-7.6) are averaged over the **successful** runs, as in the thesis; N_fail counts failed runs "
          "(ours: grasp_lost = slip, infeasible_qp, base_collision, excessive_force (|F| > 100 N), excessive_speed, "
          "physics_unstable, not_opened = step limit without "
          "success; the thesis counted slip and an empty feasible set). hat N_fail is eq. 7.7 with our run counts as weights. "
          "`-` = no successful run.", ""]

    return L


def _report_controllers(agg: Mapping, img: Mapping[str, str], chosen: str) -> list[str]:
    """Tables 7.1-7.5 (and Figs. 7.3-7.5 analogues)."""
    L: list[str] = []
    fams = list(THESIS_FAMILIES)
    L += ["## Tables 7.1-7.4: each controller on the five mechanisms", ""]
    for table in ("7.1", "7.2", "7.3", "7.4"):
        c = THESIS[table]["controller"]
        cols = [(f"{FAMILY_SYMBOL[f]} {f}", _ours_column(agg, f"ctrl:{c}", f), _thesis_column(table, i))
                for i, f in enumerate(fams)]
        L += [f"### Table {table}: {c} ({CONTROLLER_NAMES[c]})", "", compare_table(cols, _ROWS), "",
              _counts_line(agg, [f"ctrl:{c}"], fams), ""]
    L += ["## Table 7.5: average performance of all controllers (mean over the five mechanisms)", ""]
    cols = []
    for i, c in enumerate(("c1", "c2", "c3", "c4")):
        ov = agg[f"ctrl:{c}"]["overall"]
        ours = dict(ov["successful"])
        ours["expected_n_fail"] = ov["expected_n_fail"]
        cols.append((c, ours, _thesis_column("7.5", i)))
    L += [compare_table(cols, [k for k, _ in METRICS] + ["expected_n_fail"]), ""]
    for table, key in sorted(THESIS_INCONSISTENT):
        c = THESIS[table]["controller"]
        L += [f"(Thesis inconsistency: the mean of Table {table}'s {_row_name(key)} over the five mechanisms is "
              f"{np.mean(THESIS[table]['rows'][key]):.4f}, Table 7.5 prints "
              f"{THESIS['7.5']['rows'][key][int(c[1]) - 1]:g} for {c}.)", ""]
    if "perf" in img:
        L += [f"![Figs. 7.3/7.4 analogue]({img['perf']})", "",
              f"*Figs. 7.3/7.4 analogue: c1 vs {chosen}, mean +-2 sigma over successful runs.*", ""]
    if "velocity" in img:
        L += [f"![Fig. 7.5 analogue]({img['velocity']})", "",
              f"*Fig. 7.5 analogue: EE velocity of {chosen}, measured (solid) and planned arm / base shares.*", ""]

    return L


def _report_init(agg: Mapping, img: Mapping[str, str], chosen: str) -> list[str]:
    """Table 7.6 (and the Fig. 7.6 analogue)."""
    L: list[str] = []
    L += ["## Table 7.6: with initial direction estimation", ""]
    cols = []
    th_idx = {("drawer", "c1"): 0, ("drawer", "mobile"): 1, ("room_door", "c1"): 2, ("room_door", "mobile"): 3}
    for f in HYPER_FAMILIES:
        for c in dict.fromkeys(("c1", chosen)):
            kind = "c1" if c == "c1" else "mobile"
            cols.append((f"{f} {c}", _ours_column(agg, f"init:{c}", f), _thesis_column("7.6", th_idx[(f, kind)])))
    L += [compare_table(cols, list(_ROWS)), "", _counts_line(agg, [f"init:{c}" for c in dict.fromkeys(("c1", chosen))],
                                                              list(HYPER_FAMILIES)), ""]
    L += ["(The thesis's Table 7.6 has no N_fail row; its mobile columns are QCCO.)", ""]
    if "init" in img:
        L += [f"![Fig. 7.6 analogue]({img['init']})", "", "*Fig. 7.6 analogue: with initial estimation.*", ""]

    return L


def _report_hyper(agg: Mapping, img: Mapping[str, str], chosen: str) -> list[str]:
    """Tables 7.7-7.14 (and the Figs. 7.7-7.10 analogues)."""
    L: list[str] = []
    L += ["## Tables 7.7-7.14: hyper-parameter variation", ""]
    for name, (_, values, nominal, tables, sym) in HYPER.items():
        for fam, table in zip(HYPER_FAMILIES, tables):
            cols = [(f"{sym} = {_vlabel(v)}", _ours_column(agg, f"{name}:{_vlabel(v)}", fam), _thesis_column(table, i))
                    for i, v in enumerate(values)]
            L += [f"### Table {table}: {sym}, {fam} ({chosen}; nominal {sym} = {_vlabel(nominal)})", "",
                  compare_table(cols, _ROWS), "",
                  _counts_line(agg, [f"{name}:{_vlabel(v)}" for v in values], [fam]), ""]
        if name in img:
            L += [f"![{sym}]({img[name]})", "", f"*Figs. 7.7-7.10 analogue: {sym}.*", ""]

    return L


def _report_init_error(records: Sequence[Mapping]) -> tuple[list[str], dict[str, dict[str, Any]]]:
    """Table 8.1 -> (lines, ``init_error_stats(records)``)."""
    L: list[str] = []
    init_error = init_error_stats(records)
    L += ["## Table 8.1: initial direction estimation vs grasp misalignment (drawer)", "",
          "Dot product between the estimate of Algorithm 1 right after probing and the true direction (EE frame), "
          "per run, with mean mu and standard deviation sigma (population). The thesis's values are from the real robot "
          f"(5 runs each). Probing with N_m = {_probe_cfg()[0].probe_steps(_probe_cfg()[1])}, V = {_probe_cfg()[0].probe_speed:g} m/s (thesis ch. 8: "
          "3 and 0.005 m/s), base fixed while probing (c1 "
          "afterwards; the estimate does not depend on the controller). Misalignment sign: the env's convention "
          "(rotation about the fingers' closing axis).", ""]
    header = ["theta [deg]", "ours: runs", "ours mu", "ours sigma", "ours mean angle [deg]", "thesis runs", "thesis mu", "thesis sigma"]
    body = []
    for cond, st in init_error.items():
        th_runs, th_mu, th_sd = THESIS["8.1"]["rows"][cond]
        body.append([INIT_ERROR_DISPLAY[cond], " ".join(f"{d:.4f}" for d in st["dots"]) or "-", fmt(st["mean_dot"], "dot_avr"),
                     fmt(st["std_dot"], "dot_avr"), fmt(st["mean_angle_deg"]), " ".join(f"{d:.4f}" for d in th_runs),
                     f"{th_mu:.4f}", f"{th_sd:.4f}"])
    L += [markdown_table(header, body), ""]
    src = sorted({s for st in init_error.values() for s in st["sources"]})
    if src and src != ["prober"]:
        L += [f"(Estimate source: {', '.join(src)}; 'first_online_estimate' is one online update after probing.)", ""]
    return L, init_error


def report(agg: Mapping, records: Sequence[Mapping], series: Mapping, settings: Mapping[str, Any],
           img: Mapping[str, str], parts: Sequence[str]) -> str:
    """The study's markdown (docs/results.md): setup, the tables of the parts run, the findings."""
    chosen = settings["chosen"]
    L = _report_intro(settings)
    if "controllers" in parts:
        L += _report_controllers(agg, img, chosen)
    if "init" in parts:
        L += _report_init(agg, img, chosen)
    if "hyper" in parts:
        L += _report_hyper(agg, img, chosen)
    init_error = None
    if "init_error" in parts:
        lines, init_error = _report_init_error(records)
        L += lines
    L += ["## Findings of the thesis, checked on our runs", "",
          "Each line: the verdict, the thesis's claim (with its numbers), our numbers. *Undetermined* = not enough "
          "successful runs to decide.", ""]
    L += findings(agg, records, series, chosen, parts, init_error)
    L += ["", "## Reproduce", "", "```", settings["command"], "```", ""]
    return "\n".join(L)


def make_plots(records, series, chosen: str, img_dir: Path, rel_to: Path, parts: Sequence[str]) -> dict[str, str]:
    from door_gym_lab import plots

    img_dir.mkdir(parents=True, exist_ok=True)
    out: dict[str, str] = {}

    def rel(p: Path) -> str:
        return os.path.relpath(p, rel_to)

    if "controllers" in parts:
        labels = list(dict.fromkeys(("ctrl:c1", f"ctrl:{chosen}")))
        p = plots.performance_figure(records, series, labels, THESIS_FAMILIES, img_dir / "fig_7_3_7_4_performance.png",
                                     "Figs. 7.3/7.4 analogue: fixed (c1) vs mobile base, mean +-2 sigma, successful runs")
        out["perf"] = rel(p)
        p = plots.velocity_figure(records, series, f"ctrl:{chosen}", HYPER_FAMILIES, img_dir / "fig_7_5_velocity.png",
                                  title="Fig. 7.5 analogue: EE velocity (odometry frame)")
        out["velocity"] = rel(p)
    if "init" in parts:
        labels = list(dict.fromkeys(("init:c1", f"init:{chosen}")))
        p = plots.performance_figure(records, series, labels, HYPER_FAMILIES, img_dir / "fig_7_6_initial_estimation.png",
                                     "Fig. 7.6 analogue: with initial direction estimation")
        out["init"] = rel(p)
    if "hyper" in parts:
        for i, (name, (_, values, _, _, sym)) in enumerate(HYPER.items()):
            labels = [f"{name}:{_vlabel(v)}" for v in values]
            p = plots.performance_figure(records, series, labels, HYPER_FAMILIES, img_dir / f"fig_7_{7 + i}_{name}.png",
                                         f"Fig. 7.{7 + i} analogue: {sym} in {values} ({chosen})",
                                         label_names={lab: f"{sym} = {_vlabel(v)}" for lab, v in zip(labels, values)})
            out[name] = rel(p)
    return out


# --------------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------------
def thesis_success(record: dict) -> dict:
    """The thesis's criterion in its own setting: a run that completes its N_total iterations without
    a failure (slip, an infeasible QP, ...) is successful (sec. 7.1), whether or not the mechanism
    reached door_gym's success opening (1100 iterations at 0.1 m/s are ~0.4 m: short of a room door's
    45 deg or a sliding door's 0.5 m). Such runs keep ``completed_n_total=True``."""
    r = dict(record)
    if r.get("failure_reason") == NOT_OPENED and r.get("truncated"):
        r.update(success=True, failure_reason=None, completed_n_total=True)
    return r


def compare_presets(agg: Mapping, cagg: Mapping, preset: str, compare: str, control_dt: float, wall: float) -> str:
    """Markdown: the study's controllers (``preset`` in the study's setting) beside ``compare`` at
    the env's own 20 Hz, same seeds, same +45 deg misalignment (the thesis's, toward the open side)."""
    fams = list(THESIS_RUNS)
    L = ["", f"## The v2 pipeline beside it: preset `{compare}` at the env's 0.05 s", "",
         f"The controllers part again (same seeds and +{THESIS_MISALIGNMENT_DEG:g} deg misalignment; the env's own step "
         f"limits; {wall:.0f} s). Preset `{preset}` at {control_dt:g} s (above) vs `{compare}` at 0.05 s: successful / "
         "total runs, then <n_true, n_est>^avr over the successful runs. In the thesis's setting a run is successful when "
         "it completes its N_total iterations without failure (the thesis's criterion, above); at 0.05 s it must reach "
         "door_gym's success opening (a controlled opening: grasp held, |F| <= 100 N, handle <= 0.5 m/s).", "",
         "| controller | " + " | ".join(f"{f} {preset}" + f" / {compare}" for f in fams) + " |",
         "|---" * (len(fams) + 1) + "|"]
    for c in ("c1", "c2", "c3", "c4"):
        cells = []
        for f in fams:
            a, b = _cell(agg, f"ctrl:{c}", f), _cell(cagg, f"v2:ctrl:{c}", f)
            fmt = lambda x: "-" if x is None else f"{x['n_success']}/{x['n_runs']}"  # noqa: E731
            cells.append(f"{fmt(a)} / {fmt(b)}")
        L.append(f"| {c} | " + " | ".join(cells) + " |")
    L.append("")
    for c in ("c2", "c4"):
        vals = []
        for f in fams:
            a, b = _metric(agg, f"ctrl:{c}", f, "dot_avr"), _metric(cagg, f"v2:ctrl:{c}", f, "dot_avr")
            vals.append(" / ".join(f"{x:.3f}" if math.isfinite(x) else "-" for x in (a, b)))
        L.append(f"- <n_true, n_est>^avr, {c}: " + ", ".join(f"{f} {v}" for f, v in zip(fams, vals)))
    return "\n".join(L) + "\n"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m scripts.study", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--quick", action="store_true", help="2 runs per cell (smoke / CI); writes into --out only")
    p.add_argument("--runs", type=int, default=None, help="runs per cell for every family (default: the thesis's counts)")
    p.add_argument("--only", nargs="+", choices=PARTS, default=list(PARTS), help="parts of the study to run")
    p.add_argument("--chosen", default="c2", choices=("c2", "c3", "c4"), help="mobile controller of Tables 7.6-7.14")
    p.add_argument("--preset", default="thesis", help="ClassicalPolicyConfig preset (thesis = the printed sec. 7.1 values)")
    p.add_argument("--control-dt", type=float, default=THESIS_DT,
                   help="control period [s] (default the thesis's 1/240; 0 = the env's own 0.05 s and step limits)")
    p.add_argument("--timestep", type=float, default=THESIS_TIMESTEP, help="physics timestep [s] with --control-dt")
    p.add_argument("--compare", default="default",
                   help="preset run beside it on the controllers part at the env's 20 Hz (v2 column); '' = none")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--randomization", type=float, default=0.0,
                   help="mechanism randomization (0: nominal models as in the thesis; the placement stays random)")
    p.add_argument("--max-steps", type=int, default=None, help="max_episode_steps override (default the env's)")
    p.add_argument("--out", default=None, help="raw results directory (default results/study or results/study_quick)")
    p.add_argument("--docs", default=None, help="results markdown path (default docs/results.md; quick: OUT/results.md)")
    p.add_argument("--img", default=None, help="image directory (default docs/img; quick: OUT/img)")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    root = Path.cwd()
    if args.quick:
        runs = {f: args.runs or 2 for f in THESIS_FAMILIES}
        init_error_runs = args.runs or 2
        out = Path(args.out or "results/study_quick")
        docs = Path(args.docs or out / "results.md")
        img_dir = Path(args.img or out / "img")
    else:
        runs = {f: args.runs or n for f, n in THESIS_RUNS.items()}
        init_error_runs = args.runs or INIT_ERROR_RUNS
        out = Path(args.out or "results/study")
        docs = Path(args.docs or root / "docs" / "results.md")
        img_dir = Path(args.img or root / "docs" / "img")
    parts = [p for p in PARTS if p in args.only]
    control_dt = args.control_dt if args.control_dt > 0 else None
    tasks = plan(parts, runs, init_error_runs, args.chosen, args.seed, args.randomization, args.max_steps, args.preset,
                 control_dt, args.timestep)
    n_unique = len({t.key() for t in tasks})
    print(f"study: {len(tasks)} cells-episodes, {n_unique} distinct episodes, {args.workers} worker(s)", file=sys.stderr)
    t0 = time.perf_counter()
    results = run_tasks(tasks, args.workers, not args.no_progress, desc="study")
    wall = time.perf_counter() - t0
    records = [r for r, _ in results]
    if control_dt is not None and abs(control_dt - THESIS_DT) < 1e-12:
        records = [thesis_success(r) for r in records]
    series = {r["run_id"]: s for r, s in results if s}
    labels = list(dict.fromkeys(t.policy.label for t in tasks))
    agg = aggregate(records, labels)
    cmd = "python -m scripts.study" + (" " + " ".join(argv if argv is not None else sys.argv[1:])).rstrip()
    control_dt = float(next((r.get("control_dt") for r in records if r.get("control_dt")), 0.05))
    settings = {
        "command": cmd.strip(), "date": _dt.datetime.now().strftime("%Y-%m-%d %H:%M"), "commit": code_version(),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs", "workers": args.workers,
        "n_episodes": n_unique, "wall_s": wall, "quick": args.quick, "runs": runs, "init_error_runs": init_error_runs,
        "seed": args.seed, "randomization": args.randomization, "chosen": args.chosen, "control_dt": control_dt,
        "preset": args.preset,
    }
    docs.parent.mkdir(parents=True, exist_ok=True)
    img = make_plots(records, series, args.chosen, img_dir, docs.parent, parts)
    text = report(agg, records, series, settings, img, parts)
    if args.compare and "controllers" in parts:
        t1 = time.perf_counter()
        ctasks = [dataclasses.replace(t, policy=dataclasses.replace(t.policy, label="v2:" + t.policy.label, n_total=None))
                  for t in plan(["controllers"], runs, init_error_runs, args.chosen, args.seed, args.randomization,
                                None, args.compare, None)]
        cres = run_tasks(ctasks, args.workers, not args.no_progress, desc="v2 column")
        crecords = [r for r, _ in cres]
        clabels = list(dict.fromkeys(t.policy.label for t in ctasks))
        text += compare_presets(agg, aggregate(crecords, clabels), args.preset, args.compare, settings["control_dt"],
                                time.perf_counter() - t1)
        records = records + crecords
    docs.write_text(text)
    save_results(out, records, series, agg, None, settings)
    ep_wall = [r["wall_s"] + r.get("reset_wall_s", 0.0) for r in records if r.get("wall_s")]
    full_eps = len({t.key() for t in plan(PARTS, THESIS_RUNS, INIT_ERROR_RUNS, args.chosen, args.seed, args.randomization,
                                          args.max_steps, args.preset, control_dt, args.timestep)})
    est = {"mean_episode_s": float(np.mean(ep_wall)) if ep_wall else float("nan"), "full_study_episodes": full_eps,
           "estimated_full_wall_s": (float(np.mean(ep_wall)) * full_eps / max(1, args.workers)) if ep_wall else float("nan")}
    write_json(out / "study.json", {"settings": settings, "estimate": est,
                                    "init_error": init_error_stats(records) if "init_error" in parts else None})
    print(text)
    print(f"\nwrote {docs} , images in {img_dir} , raw results in {out}", file=sys.stderr)
    print(f"{n_unique} distinct episodes in {wall:.1f} s; mean episode {est['mean_episode_s']:.2f} s (one process); "
          f"full study: {full_eps} distinct episodes, estimated {est['estimated_full_wall_s'] / 60:.1f} min with "
          f"{args.workers} worker(s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    from door_gym_lab import study as _self

    raise SystemExit(_self.main())
