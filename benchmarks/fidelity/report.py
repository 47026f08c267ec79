"""The report of ``benchmarks.fidelity``: docs/fidelity.md and its figure, from the battery's files.

``python -m benchmarks.fidelity.report [--out benchmarks/results/v3/fidelity] [--report docs/fidelity.md]``
(``benchmarks.fidelity`` calls it at the end of a run). Every number comes from the JSON files.
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path

import numpy as np

from benchmarks.fidelity.battery import (
    FAMILY_STEMS, TIMESTEPS, PASS_MEDIAN_REL, PASS_SLIP_FORCE_REL, PASS_STOP_MM, PASS_SUCCESS_POINTS, SUITES, id_stats, timestep_of,
)

MEDIANS = (("median_peak_force", "peak force"), ("median_time_to_open", "time to open"),
           ("median_peak_handle_speed", "peak handle speed"))
STOP_TOL_REL, STOP_TOL_ABS = 0.25, 0.02  # mm
#: The distributions compared whole (two-sample Kolmogorov-Smirnov): (median key, row key, successes only).
KS_METRICS = (("median_peak_force", "peak_force", False), ("median_time_to_open", "time_s", True),
              ("median_peak_handle_speed", "peak_handle_speed", False))
KS_ALPHA = 0.01


def _ks(a_rows: list[dict], b_rows: list[dict], key: str, only_success: bool) -> float | None:
    """The p-value of the two-sample KS test of ``key`` between two groups of episodes (None if one is empty)."""
    from scipy.stats import ks_2samp

    def values(rows):
        return [r[key] for r in rows if r[key] is not None and (r["success"] or not only_success)]

    a, b = values(a_rows), values(b_rows)
    if not (a and b):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # ties: scipy falls back to the asymptotic p-value
        return float(ks_2samp(a, b).pvalue)


def load(out: Path, candidate: str, part: str) -> dict | None:
    path = out / candidate / f"{part}.json"
    return json.loads(path.read_text()) if path.exists() else None


def _rel(a, b) -> float | None:
    if a is None or b is None or b == 0:
        return None
    return a / b - 1.0


CONTROL = "scaled-1"


def policy_compare(out: Path, cand: str, base: str = "ref") -> dict:
    """Per id of every suite: the candidate's statistics against ``ref``'s, the pass flags, the flips."""
    rows = {}
    for suite in SUITES:
        ref, got = load(out, base, f"policy_{suite}"), load(out, cand, f"policy_{suite}")
        if ref is None or got is None:
            continue
        for env_id in dict.fromkeys(r["env_id"] for r in ref["rows"]):
            r_rows = [r for r in ref["rows"] if r["env_id"] == env_id]
            c_rows = [r for r in got["rows"] if r["env_id"] == env_id]
            rs, cs = id_stats(r_rows), id_stats(c_rows)
            by_seed = {r["seed"]: r["success"] for r in r_rows}
            lost = sum(by_seed.get(r["seed"]) and not r["success"] for r in c_rows)
            won = sum(by_seed.get(r["seed"]) is False and r["success"] for r in c_rows)
            d_success = cs["success_rate"] - rs["success_rate"]
            rel = {k: _rel(cs[k], rs[k]) for k, _ in MEDIANS}
            ks = {k: _ks(r_rows, c_rows, key, only) for k, key, only in KS_METRICS}
            ok_success = abs(d_success) <= PASS_SUCCESS_POINTS + 1e-9
            ok_medians = all(v is not None and abs(v) <= PASS_MEDIAN_REL for v in rel.values())
            rows[env_id] = {"suite": suite, "ref": rs, "cand": cs, "d_success": d_success, "rel": rel, "lost": lost,
                            "won": won, "ok_success": ok_success, "ok_medians": ok_medians, "ks_p": ks,
                            "ok_distributions": all(v is None or v >= KS_ALPHA for v in ks.values())}
    return rows


def grasp_compare(out: Path, cand: str) -> dict | None:
    ref, got = load(out, "ref", "grasp"), load(out, cand, "grasp")
    if ref is None or got is None:
        return None
    slip = {a: _rel(got["ramp"][a]["slip_force_n"], ref["ramp"][a]["slip_force_n"]) for a in ref["ramp"]}
    hold_ok = all(h["slip_mm"] < 0.1 * h["max_slip_mm"] for h in got["hold"].values())
    stops_ok = True
    for fam, ends in got["stops_mm"].items():
        for end, mm in ends.items():
            r = ref["stops_mm"][fam][end]
            stops_ok &= mm < PASS_STOP_MM and abs(mm - r) <= max(STOP_TOL_ABS, STOP_TOL_REL * r)
    return {"ref": ref, "cand": got, "slip_rel": slip,
            "ok_slip": all(v is not None and abs(v) <= PASS_SLIP_FORCE_REL for v in slip.values()),
            "ok_hold": hold_ok, "ok_stops": stops_ok}


def _pct(x) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{100 * x:.0f} %"


def _sgn(x, scale=100.0, unit=" %") -> str:
    return "-" if x is None else f"{scale * x:+.0f}{unit}"


def _f(x, fmt=".1f") -> str:
    return "-" if x is None else format(x, fmt)


def summary_rows(out: Path, cands: list[str]) -> list[dict]:
    rows = []
    for c in cands:
        pol = policy_compare(out, c) if c != "ref" else {}
        ctl = policy_compare(out, c, CONTROL) if c not in ("ref", CONTROL) else {}
        g = grasp_compare(out, c) if c != "ref" else None
        ppo, rnd, rew = load(out, c, "ppo"), load(out, c, "random"), load(out, c, "reward_order")
        fuzz, det = load(out, c, "fuzz"), load(out, c, "determinism")
        wall = {s: (load(out, c, f"policy_{s}") or {}).get("wall_s") for s in SUITES}
        rows.append({"candidate": c, "timestep_ms": 1e3 * timestep_of(c), "substeps": int(round(0.05 / timestep_of(c))),
                     "ids": len(pol), "ids_success_ok": sum(r["ok_success"] for r in pol.values()),
                     "ids_medians_ok": sum(r["ok_medians"] for r in pol.values()),
                     "ids_distributions_ok": sum(r["ok_distributions"] for r in pol.values()),
                     "ids_distributions_ok_vs_control": sum(r["ok_distributions"] for r in ctl.values()) if ctl else None,
                     "ids_control": len(ctl),
                     "lost": sum(r["lost"] for r in pol.values()), "won": sum(r["won"] for r in pol.values()),
                     "grasp": g, "ppo": ppo, "random": rnd, "reward": rew, "fuzz": fuzz, "det": det,
                     "policy_wall_s": sum(v for v in wall.values() if v) if all(wall.values()) else None})
    return rows


def _order(v: dict) -> tuple[str, ...]:
    return tuple(sorted(("classical", "idle", "slam"), key=lambda p: -v[p]))


def _reward_ok(rew: dict | None, ref: dict | None) -> str:
    """Cells (mode x family) whose policies rank as in ``ref``'s; with ``ref`` itself: cells where classical > idle > slam."""
    if rew is None:
        return "-"
    if ref is None or rew is ref:
        cells = [v["ordered"] for mode in rew["modes"].values() for v in mode.values()]
        return f"{sum(cells)}/{len(cells)} cells classical > idle > slam"
    cells = [_order(v) == _order(ref["modes"][m][f]) for m, mode in rew["modes"].items() for f, v in mode.items()]
    return f"{sum(cells)}/{len(cells)} as ref"


def _fuzz_cell(f: dict | None) -> str:
    if f is None:
        return "-"
    bad = sum(f["mujoco_warnings"].values()) + f["non_finite_steps"] + f["observation_outside_space_steps"]
    return f"{f['steps']:,} steps: {'clean' if bad == 0 else f'{bad} bad'}" + (
        f", {f['physics_unstable_episodes']} unstable" if f["physics_unstable_episodes"] else "")


def _v3_candidate() -> str:
    from door_gym.registration import V3_TIMESTEP

    name = next((f"scaled-{k}" for k, v in TIMESTEPS.items() if abs(v - V3_TIMESTEP) < 1e-12), None)
    return f"`{name}`" if name else f"a {1e3 * V3_TIMESTEP:g} ms timestep"


def _short(env_id: str) -> str:
    return env_id.split("/")[-1].rsplit("-", 1)[0]


def verdicts(out: Path, cands: list[str]) -> list[str]:
    """One line per candidate: the criteria it misses, each with the ids and numbers (from the files)."""
    lines = []
    names = {"median_peak_force": "peak force", "median_time_to_open": "time to open",
             "median_peak_handle_speed": "handle speed"}
    for c in cands:
        if c == "ref":
            continue
        pol, g = policy_compare(out, c), grasp_compare(out, c)
        miss = []
        bad = [f"{_short(i)} {_sgn(r['d_success'], unit=' pts')}" for i, r in pol.items() if not r["ok_success"]]
        if bad:
            miss.append("success within 2 points: " + ", ".join(bad))
        bad = [f"{_short(i)} " + "/".join(f"{names[k]} {_sgn(v)}" for k, v in r["rel"].items()
                                          if v is None or abs(v) > PASS_MEDIAN_REL) for i, r in pol.items() if not r["ok_medians"]]
        if bad:
            miss.append("medians within 10 %: " + ", ".join(bad))
        for base, label in (("ref", "ref"), (CONTROL, "the 1 ms control")):
            if c == base:
                continue
            comp = pol if base == "ref" else policy_compare(out, c, base)
            bad = [f"{_short(i)} " + "/".join(f"{names[k]} p={v:.3f}" for k, v in r["ks_p"].items() if v is not None and v < KS_ALPHA)
                   for i, r in comp.items() if not r["ok_distributions"]]
            if bad:
                miss.append(f"distributions as {label}: " + ", ".join(bad))
        if g is not None:
            miss += [name for name, ok in (("slip force", g["ok_slip"]), ("hold", g["ok_hold"]), ("end stops", g["ok_stops"])) if not ok]
        rew, ref_rew = load(out, c, "reward_order"), load(out, "ref", "reward_order")
        if rew and ref_rew:
            cells = [(m, f) for m, mode in rew["modes"].items() for f, v in mode.items()
                     if _order(v) != _order(ref_rew["modes"][m][f])]
            if cells:
                miss.append("reward order as ref: " + ", ".join(f"{f} ({m})" for m, f in cells))
        fz, det = load(out, c, "fuzz"), load(out, c, "determinism")
        if fz and _fuzz_cell(fz).endswith("bad"):
            miss.append("fuzz")
        if det and not det["identical"]:
            miss.append("determinism")
        lines.append(f"- `{c}`: " + ("nothing" if not miss else "; ".join(miss)) + ".")
    return lines


def markdown(out: Path, cands: list[str], figure: str | None) -> str:
    rows = summary_rows(out, cands)
    ref_ppo = load(out, "ref", "ppo")
    L = ["# Physics fidelity: the timestep battery", "",
         "Generated by `python -m benchmarks.fidelity` (results: `" + str(out) + "`; the battery and its pass "
         "criteria are described in `benchmarks/fidelity/__init__.py`). `ref` is v2 (2 ms, 25 substeps of the 0.05 s control "
         "period); `clamped-H` sets only the timestep (MuJoCo clamps every contact time constant to at least 2 H); "
         "`scaled-H` also rescales the pads, the friction and the end stops "
         "(`door_gym.model.timestep_scaling.contact_settings`); `scaled-1` is v2's contacts at 1 ms, the control "
         "(a finer step of the same physics: how far chaos alone moves a statistic). Every candidate runs the same seeds: the "
         "`standard`, `variants` and `hard` suites' test seeds of the v2 ids (50 per id, 900 episodes), the classical "
         "default (c2). The registered v3 ids use " + _v3_candidate() + " (`door_gym.registration.V3_PHYSICS`; why: "
         "CHANGELOG.md and docs/environment.md, \"Physics timestep and contacts\").", "",
         "## Summary", "",
         "| candidate | timestep | ids: success within 2 pts | ids: medians within 10 % | ids: distributions as ref (KS p ≥ 0.01) "
         "| ids: distributions as the 1 ms control "
         "| episodes lost / won vs ref "
         "| slip force vs ref (bar, across) | hold at 100 N, 5 s | end stops | random actions: median episode length, "
         "joint / ee (mean of the families) | random ee actions: episodes ending in excessive_force | reward order "
         "| Drawer PPO agent | fuzz | deterministic |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        g = r["grasp"]
        if r["candidate"] == "ref":
            gref = load(out, "ref", "grasp")
            slip = ", ".join(f"{gref['ramp'][a]['slip_force_n']:.0f} N" for a in ("bar", "across")) if gref else "-"
            hold = ", ".join(f"{gref['hold'][a]['slip_mm']:.2f} mm" for a in ("bar", "across")) if gref else "-"
            stops = f"max {max(v for e in gref['stops_mm'].values() for v in e.values()):.3f} mm" if gref else "-"
        else:
            slip = "-" if g is None else ", ".join(_sgn(g["slip_rel"][a], unit=" %") for a in ("bar", "across")) + (
                " ✓" if g["ok_slip"] else " ✗")
            hold = "-" if g is None else ", ".join(f"{g['cand']['hold'][a]['slip_mm']:.2f} mm" for a in ("bar", "across")) + (
                " ✓" if g["ok_hold"] else " ✗")
            stops = "-" if g is None else f"max {max(v for e in g['cand']['stops_mm'].values() for v in e.values()):.3f} mm" + (
                " ✓" if g["ok_stops"] else " ✗")
        rnd = r["random"]
        rlen = "-" if rnd is None else " / ".join(
            f"{np.mean([v['median_length'] for v in rnd['modes'][m].values()]):.1f}" for m in ("joint_velocity", "ee_velocity"))
        ef = "-" if rnd is None else (f"{sum(v['outcomes'].get('excessive_force', 0) for v in rnd['modes']['ee_velocity'].values())}"
                                      f" of {sum(sum(v['outcomes'].values()) for v in rnd['modes']['ee_velocity'].values())}")
        ppo = r["ppo"]
        ppo_cell = "-" if ppo is None else (ppo.get("skipped") or f"{_pct(ppo['success'])} of {ppo['episodes']}")
        det = r["det"]
        ids = r["ids"] or "-"
        L.append(f"| `{r['candidate']}` | {r['timestep_ms']:.2f} ms ({r['substeps']}) | "
                 + (f"{r['ids_success_ok']}/{ids}" if r["candidate"] != "ref" else "reference") + " | "
                 + (f"{r['ids_medians_ok']}/{ids}" if r["candidate"] != "ref" else "reference") + " | "
                 + (f"{r['ids_distributions_ok']}/{ids}" if r["candidate"] != "ref" else "reference") + " | "
                 + (f"{r['ids_distributions_ok_vs_control']}/{r['ids_control']}" if r["ids_control"] else "-") + " | "
                 + (f"{r['lost']} / {r['won']}" if r["candidate"] != "ref" else "-") + f" | {slip} | {hold} | {stops} | "
                 + f"{rlen} | {ef} | {_reward_ok(r['reward'], None if r['candidate'] == 'ref' else load(out, 'ref', 'reward_order'))} | "
                 + f"{ppo_cell} | {_fuzz_cell(r['fuzz'])} | " + ("-" if det is None else ("yes" if det["identical"] else "NO")) + " |")
    L += ["", "Pass criteria: per id, success within 2 points of `ref` and the medians of the peak wrist force, the time "
          "to open (successes) and the peak handle speed within 10 %; the grasp's slip force within 5 %; under 100 N held "
          "for 5 s the handle moves less than 10 % of `max_slip` (3 mm); every end stop under 1 mm at 100 N and within "
          "25 % (or 0.02 mm) of `ref`. With 50 episodes an id's success moves in steps of 2 points: one episode more or "
          "less is within the criterion, two are not; the paired count (episodes that `ref` opened and the candidate "
          "did not, and the reverse) says whether the changes go one way. A median can also jump where a distribution "
          "has two modes (HardSlidingDoor's times to open: with and without a recovery), so the whole distributions "
          "are compared too: the two-sample Kolmogorov-Smirnov test of each of the three quantities per id, an id "
          "passing when all three have p ≥ 0.01 (54 tests per candidate: at 0.01 about one fails by chance). "
          "`scaled-1` (1 ms) is the control: a finer step of the same physics, as far from `ref` as chaos alone "
          "takes a statistic; the candidates are also compared with it (the column \"as the 1 ms control\"): how close "
          "a coarser step stays to the finer physics."]
    L += ["", "## What each candidate misses", ""] + verdicts(out, cands)
    if ref_ppo and "success" in ref_ppo:
        L += ["", f"The Drawer PPO agent (`{ref_ppo['agent']}`, trained at 2 ms) opens {_pct(ref_ppo['success'])} of its "
              f"{ref_ppo['episodes']} test seeds at `ref`."]
    if figure:
        L += ["", f"![success and median peak force per id and candidate]({figure})"]
    for c in cands:
        if c == "ref":
            continue
        pol = policy_compare(out, c)
        if not pol:
            continue
        L += ["", f"## `{c}` per id", "",
              "| id | success ref → cand (Wilson 95 %) | Δ | lost / won | peak force ref → cand [N] | time to open [s] | "
              "peak handle speed [m/s] | KS p (force, time, speed) | ok |", "|---|---|---|---|---|---|---|---|---|"]
        for env_id, r in pol.items():
            rs, cs = r["ref"], r["cand"]
            ok = ("✓" if r["ok_success"] else "✗ success") + ("" if r["ok_medians"] else " ✗ medians") + (
                "" if r["ok_distributions"] else " ✗ KS")
            ksp = ", ".join("-" if r["ks_p"][k] is None else f"{r['ks_p'][k]:.2f}" for k, _, _ in KS_METRICS)
            L.append(f"| `{env_id.split('/')[-1]}` | {rs['successes']}/{rs['episodes']} → {cs['successes']}/{cs['episodes']} "
                     f"({_pct(cs['wilson95'][0])}-{_pct(cs['wilson95'][1])}) | {_sgn(r['d_success'], unit=' pts')} | "
                     f"{r['lost']} / {r['won']} | {_f(rs['median_peak_force'])} → {_f(cs['median_peak_force'])} "
                     f"({_sgn(r['rel']['median_peak_force'])}) | {_f(rs['median_time_to_open'], '.2f')} → "
                     f"{_f(cs['median_time_to_open'], '.2f')} ({_sgn(r['rel']['median_time_to_open'])}) | "
                     f"{_f(rs['median_peak_handle_speed'], '.3f')} → {_f(cs['median_peak_handle_speed'], '.3f')} "
                     f"({_sgn(r['rel']['median_peak_handle_speed'])}) | {ksp} | {ok} |")
        fails = {}
        for r in pol.values():
            for o, n in r["cand"]["failures"].items():
                fails[o] = fails.get(o, 0) + n
        ref_fails = {}
        for r in pol.values():
            for o, n in r["ref"]["failures"].items():
                ref_fails[o] = ref_fails.get(o, 0) + n
        L += ["", f"Failures by reason: ref {dict(sorted(ref_fails.items())) or 'none'}; `{c}` {dict(sorted(fails.items())) or 'none'}."]
    L += ["", "## The grasp and the end stops", "",
          "Slip: the pull at which the handle has moved 2 mm in the grasp (ramped at 20 N/s, the mechanism held; equal and "
          "opposite forces on the handle and the hand at the TCP); hold: the handle's displacement after 100 N (reached "
          "in 1 s) held for 5 s; stops: the penetration at the handle under 100 N (ramped over 0.5 s, held 1 s), nominal "
          "mechanisms.", "",
          "| candidate | slip along the bar [N] | slip across [N] | moved at 60 N, bar / across [mm] | hold: bar / across [mm] "
          "| stops closed (open) [mm]: " + ", ".join(("drawer", "sliding door", "lid", "room door", "dishwasher", "cabinet")) + " |",
          "|---|---|---|---|---|---|"]
    for c in cands:
        g = load(out, c, "grasp")
        if g is None:
            continue
        stops = ", ".join(f"{v['closed']:.3f} ({v['open']:.3f})" for v in g["stops_mm"].values())
        L.append(f"| `{c}` | {_f(g['ramp']['bar']['slip_force_n'], '.0f')} | {_f(g['ramp']['across']['slip_force_n'], '.0f')} | "
                 f"{_f(g['ramp']['bar']['moved_at_60n_mm'], '.2f')} / {_f(g['ramp']['across']['moved_at_60n_mm'], '.2f')} | "
                 f"{g['hold']['bar']['slip_mm']:.2f} / {g['hold']['across']['slip_mm']:.2f} | {stops} |")
    L += ["", "## The learning side", "",
          "Uniform random actions, 20 episodes per family and mode (seeds 50000-50019): median episode length [steps] and "
          "outcomes.", "", "| candidate | mode | " + " | ".join(
              FAMILY_STEMS) + " |",
          "|---|---|---|---|---|---|---|---|"]
    for c in cands:
        rnd = load(out, c, "random")
        if rnd is None:
            continue
        for m, fams in rnd["modes"].items():
            L.append(f"| `{c}` | {m} | " + " | ".join(
                f"{v['median_length']:.0f}: " + ", ".join(f"{k} {n}" for k, n in v["outcomes"].items()) for v in fams.values()) + " |")
    L += ["", "The reward order, mean return over 2 seeds per family (✗: classical > idle > slam does not hold; in the "
          "ee mode with its default limits a saturated command is the thesis's pull speed and cannot slam, "
          "docs/reward_order.md, so the slam may open; the summary counts the cells ranked as in `ref`):", "",
          "| candidate | mode | " + " | ".join(FAMILY_STEMS) + " |",
          "|---|---|---|---|---|---|---|---|"]
    for c in cands:
        rew = load(out, c, "reward_order")
        if rew is None:
            continue
        for m, fams in rew["modes"].items():
            L.append(f"| `{c}` | {m} | " + " | ".join(
                f"{v['classical']:.1f} > {v['idle']:.1f} > {v['slam']:.1f}" + ("" if v["ordered"] else " ✗") for v in fams.values()) + " |")
    L += ["", "Fuzz: uniform random actions on the six families' v2 ids with the candidate's overrides, both action modes, "
          "resets with random seeds; MuJoCo warnings, non-finite observations or rewards, observations outside the "
          "space. Determinism: 100 steps per family and mode with resets, run twice in one process, hashed.", "",
          "| candidate | steps | episodes | MuJoCo warnings | non-finite | outside the space | physics_unstable episodes |",
          "|---|---|---|---|---|---|---|"]
    for c in cands:
        f = load(out, c, "fuzz")
        if f is not None:
            L.append(f"| `{c}` | {f['steps']:,} | {f['episodes']:,} | {sum(f['mujoco_warnings'].values())} | "
                     f"{f['non_finite_steps']} | {f['observation_outside_space_steps']} | {f['physics_unstable_episodes']} |")
    return "\n".join(L) + "\n"


def figure(out: Path, cands: list[str], path: Path) -> bool:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref_rows = {}
    for suite in SUITES:
        ref = load(out, "ref", f"policy_{suite}")
        if ref:
            for r in ref["rows"]:
                ref_rows.setdefault(r["env_id"], []).append(r)
    if not ref_rows:
        return False
    ids = list(ref_rows)
    fig, axes = plt.subplots(2, 1, figsize=(13, 7), sharex=True)
    width = 0.8 / len(cands)
    for k, c in enumerate(cands):
        rows = {}
        for suite in SUITES:
            got = load(out, c, f"policy_{suite}")
            if got:
                for r in got["rows"]:
                    rows.setdefault(r["env_id"], []).append(r)
        st = [id_stats(rows[i]) if i in rows else None for i in ids]
        x = np.arange(len(ids)) + (k - (len(cands) - 1) / 2) * width
        axes[0].bar(x, [100 * s["success_rate"] if s else np.nan for s in st], width, label=c)
        axes[1].bar(x, [s["median_peak_force"] if s and s["median_peak_force"] else np.nan for s in st], width, label=c)
    axes[0].set_ylabel("success [%]")
    axes[0].set_ylim(60, 101)
    axes[1].set_ylabel("median peak force [N]")
    axes[1].set_xticks(np.arange(len(ids)))
    axes[1].set_xticklabels([i.split("/")[-1].replace("-v2", "") for i in ids], rotation=60, ha="right", fontsize=8)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, ncol=len(cands), fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 0.955))
    fig.suptitle("The classical default on the same 900 seeds at each candidate timestep")
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True


def write_report(out: Path, report: Path, cands: list[str]) -> None:
    fig_path = report.parent / "img" / "fidelity.png"
    has_fig = figure(out, cands, fig_path)
    report.write_text(markdown(out, cands, "img/fidelity.png" if has_fig else None))
    print(f"wrote {report}" + (f" and {fig_path}" if has_fig else ""))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.fidelity.report", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="benchmarks/results/v3/fidelity")
    p.add_argument("--report", default="docs/fidelity.md")
    p.add_argument("--candidates", default=None, help="default: every candidate folder under --out, ref first")
    args = p.parse_args(argv)
    out = Path(args.out)
    cands = ([c.strip() for c in args.candidates.split(",")] if args.candidates else
             sorted((d.name for d in out.iterdir() if d.is_dir()), key=lambda n: (n != "ref", timestep_of(n), n)))
    write_report(out, Path(args.report), cands)


if __name__ == "__main__":
    main()
