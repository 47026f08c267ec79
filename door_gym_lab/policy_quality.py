"""Quality of the classical policy: success, <n_true, n_est> and peak forces per family and controller.

Runs ``--episodes`` seeded, randomized episodes per family for each controller (the env's default
randomization and two-sided +-45 deg grasp misalignment) with each preset, on the standard ids and
on each ``--variants`` (e.g. the Hard ids), and writes ``docs/policy_quality.md`` (every number
computed here, nothing typed by hand). The seeds are ``episode_seed(--seed, family, episode)``
(``door_gym_lab.evaluate``), base 1000 by default: not the seeds the v2 pipeline was tuned on (plain
``reset(seed=0..49)``). The full study of the thesis's chapter 7 is ``door_gym_lab/study.py``.

Usage: ``python -m scripts.policy_quality [--episodes 50] [--presets default,thesis] [--variants ,Hard]``
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from door_gym.registration import VERSION
from door_gym_lab.episode import RESET_FAILED
from door_gym_lab.evaluate import CONTROLLERS, FAMILY_ORDER, EvalConfig, run_evaluation


def _pct(x: float) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{100 * x:.0f} %"


def _num(x: float) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.3f}"


def _force_cell(values: list[float]) -> str:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    return "-" if v.size == 0 else f"{np.median(v):.0f} / {np.percentile(v, 95):.0f}"


def _section(title: str, res, controllers, wall: float, workers: int) -> list[str]:
    agg, records = res.aggregates, [r for r in res.records if r.get("failure_reason") != RESET_FAILED]
    lines = [title, "", f"{len(res.records)} episodes in {wall:.0f} s with {workers} workers.", ""]
    header = "| controller | " + " | ".join(FAMILY_ORDER) + " | all |"
    rule = "|---" * (len(FAMILY_ORDER) + 2) + "|"
    lines += ["Success rate:", "", header, rule]
    for c in controllers:
        fam = agg[c]["families"]
        lines.append(f"| {c} | " + " | ".join(_pct(fam[f]["success_rate"]) if f in fam else "-" for f in FAMILY_ORDER)
                     + f" | {_pct(agg[c]['overall']['success_rate'])} |")
    lines += ["", "Mean <n_true, n_est> (eq. 7.1, all runs):", "", header, rule]
    for c in controllers:
        fam = agg[c]["families"]
        lines.append(f"| {c} | " + " | ".join(_num(fam[f]["all"]["dot_avr"]) if f in fam else "-" for f in FAMILY_ORDER)
                     + f" | {_num(agg[c]['overall']['all']['dot_avr'])} |")
    for key, what in (("peak_lateral_force", "Peak lateral force (across the true opening direction)"),
                      ("peak_force", "Peak interaction force |F|")):
        lines += ["", f"{what} per episode [N], median / p95 over all runs (the env's limit is 100 N on |F|):", "",
                  header, rule]
        for c in controllers:
            rows = [r for r in records if r["label"] == c]
            lines.append(f"| {c} | " + " | ".join(_force_cell([r.get(key) for r in rows if r["family"] == f])
                                               for f in FAMILY_ORDER) + f" | {_force_cell([r.get(key) for r in rows])} |")
    lines += ["", "Sliders by the side the grasp misalignment turned the pull (open: phi > 0, closed: phi < 0), success:", "",
              "| controller | sliding_door open | sliding_door closed | sliding_lid open | sliding_lid closed |", "|---|---|---|---|---|"]
    for c in controllers:
        cells = []
        for fam in ("sliding_door", "sliding_lid"):
            for sign in (1, -1):
                rows = [r for r in records if r["label"] == c and r["family"] == fam
                        and np.sign(r.get("misalignment_deg", 0.0)) == sign]
                cells.append(f"{sum(r['success'] for r in rows)}/{len(rows)}" if rows else "-")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    lines += ["", "Failure reasons:", ""]
    for c in controllers:
        reasons = agg[c]["overall"]["fail_reasons"]
        lines.append(f"- {c}: " + (", ".join(f"{v} {k}" for k, v in sorted(reasons.items())) or "none"))
    return lines + [""]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    parser.add_argument("--presets", default="default,thesis")
    parser.add_argument("--variants", default=",Hard", help="comma-separated id variants: '' (standard), Hard")
    parser.add_argument("--variant-presets", default="default", help="presets run on the non-standard variants")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--out", default="results/policy_quality")
    parser.add_argument("--doc", default="docs/policy_quality.md")
    args = parser.parse_args(argv)
    controllers = tuple(args.controllers.split(","))
    variants = args.variants.split(",")
    cmd = (f"python -m scripts.policy_quality --episodes {args.episodes} --presets {args.presets} "
           f"--variants '{args.variants}' --variant-presets {args.variant_presets} --seed {args.seed}")
    lines = [
        "# Classical policy quality on the default task distribution",
        "",
        f"Generated by `{cmd}` (no number typed by hand).",
        f"{args.episodes} seeded episodes per family and controller (seeds `episode_seed({args.seed}, family, i)`, "
        "not used for tuning), env randomization 1.0, grasp misalignment drawn two-sided from +-45 deg "
        "(+-60 deg on Hard), Algorithm 1 (ch. 3, initial direction estimation) off.",
        "Success = a controlled opening: past the family's target, hand on the handle, |F| <= 100 N and handle "
        f"speed <= 0.5 m/s throughout (door_gym {VERSION}). <n_true, n_est> is eq. 7.1 over all runs (successful or not).",
        "Presets: `default` = the v2 pipeline (physical units, type gate, the probing search before the first pull "
        "and the blocked-pull recovery, force regulation with lateral/rotational compliance, the joint-limit horizon, "
        "the unlatching phase; the search's iterations, phase `probing`, are outside eq. 7.1 like Algorithm 1's); "
        "`thesis` = "
        "the printed sec. 7.1 values, per iteration, here at the env's 0.05 s.",
        "",
    ]
    for variant in variants:
        presets = args.presets.split(",") if variant == "" else args.variant_presets.split(",")
        for preset in presets:
            t0 = time.perf_counter()
            res = run_evaluation(EvalConfig(families=FAMILY_ORDER, controllers=controllers, episodes=args.episodes,
                                            seed=args.seed, workers=args.workers, preset=preset, variant=variant,
                                            out=f"{args.out}/{variant or 'standard'}_{preset}", save_series=False))
            wall = time.perf_counter() - t0
            ids = f"door_gym/Hard<Stem>-{VERSION}" if variant else f"door_gym/<Stem>-{VERSION}"
            section = _section(f"## Preset `{preset}` on `{ids}`", res, controllers, wall, args.workers)
            lines += section
            print("\n".join(section), flush=True)
    Path(args.doc).parent.mkdir(parents=True, exist_ok=True)
    Path(args.doc).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
