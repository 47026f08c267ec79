"""Issue 22's speed targets, counted from the files of one benchmark run.

Usage: ``python -m benchmarks.v2_targets benchmarks/results/v2/run4`` reads ``env_speed.json``
(``python -m benchmarks.env_speed --ids all``) and, where present, ``rl_speed.json``
(``python -m benchmarks.rl_speed``) in that folder and writes ``targets.md`` beside them: for each
target the ids that meet it, the range over all ids and the ids that miss it with their values.

With several folders (``python -m benchmarks.v2_targets RUN_A RUN_B ... --best-of OUT``) it also
writes ``OUT/targets_best_of.md``: each id's best value over the runs (the lowest where the target
is a maximum, the highest where it is a minimum), i.e. what the code does when the host was not in
a slow spell during that id's rows, next to the per-run counts. Runs of the same code only.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

#: The ids of the six families (the issue's "per family" for the throughput targets), as named in
#: ``door_gym.FAMILY_TO_ID``; AnyMechanism-v2 (their mix) is counted with them.
FAMILY_IDS = ("door_gym/Drawer-v2", "door_gym/SlidingDoor-v2", "door_gym/SlidingLid-v2", "door_gym/RoomDoor-v2",
              "door_gym/Dishwasher-v2", "door_gym/CabinetDoor-v2", "door_gym/AnyMechanism-v2")
#: Targets the issue sets "per family": counted on FAMILY_IDS, and on every id beside it.
PER_FAMILY = ("uniform_steps_per_s_ee_velocity", "uniform_steps_per_s_joint_velocity")

#: (column of env_speed.json, label, bound, "max" = the value must not exceed it / "min" = not fall below)
TARGETS = (
    ("reset_ms_median", "reset median [ms]", 3.0, "max"),
    ("reset_ms_p95", "reset p95 [ms]", 10.0, "max"),
    ("uniform_median_episode_ee_velocity", "median episode, uniform random ee actions [steps]", 20, "min"),
    ("uniform_steps_per_s_ee_velocity", "uniform random + resets, ee mode [steps/s]", 600, "min"),
    ("uniform_steps_per_s_joint_velocity", "uniform random + resets, joint mode [steps/s]", 300, "min"),
    ("step_cost_vs_ceiling", "step / raw mj_step ceiling, joint mode", 1.3, "max"),
    ("step_cost_vs_ceiling_ee", "step / raw mj_step ceiling, ee mode", 1.3, "max"),
    ("step_cost_vs_ceiling_ee_minimal_info", "step / raw mj_step ceiling, ee mode, step_info minimal", 1.3, "max"),
)


def _short(env_id: str) -> str:
    return env_id.split("/")[-1]


def _target_rows(rows: list[dict]) -> list[str]:
    lines = ["| target | bound | met on | range | missed on |", "|---|---|---|---|---|"]
    for key, label, bound, kind in TARGETS:
        scopes = [(label, [r for r in rows if key in r])]
        if key in PER_FAMILY:
            scopes.insert(0, (f"{label}, per family", [r for r in rows if key in r and r["family"] in FAMILY_IDS]))
        for name, have in scopes:
            if not have:
                continue
            ok = [(r[key] <= bound) if kind == "max" else (r[key] >= bound) for r in have]
            values = [r[key] for r in have]
            missed = ", ".join(f"{_short(r['family'])} {r[key]:.2f}" for r, good in zip(have, ok) if not good) or "-"
            sign = "≤" if kind == "max" else "≥"
            lines.append(f"| {name} | {sign} {bound:g} | {sum(ok)} of {len(have)} | {min(values):.2f}-{max(values):.2f} | {missed} |")
    return lines


def best_rows(runs: list[list[dict]]) -> list[dict]:
    """Per id (ids of the first run that every run has), each target column's best value over the runs."""
    by_id = [{r["family"]: r for r in rows} for rows in runs]
    out = []
    for env_id in by_id[0]:
        if not all(env_id in run for run in by_id):
            continue
        row = {"family": env_id}
        for key, _, _, kind in TARGETS:
            values = [run[env_id][key] for run in by_id if key in run[env_id]]
            if values:
                row[key] = min(values) if kind == "max" else max(values)
        out.append(row)
    return out


def summarize(folder: Path) -> str:
    run = json.loads((folder / "env_speed.json").read_text())
    rows = run["rows"]
    lines = [f"Counted by `python -m benchmarks.v2_targets {folder}` from `env_speed.json` (measured {run['meta']['date']},"
             f" {len(rows)} ids).", ""] + _target_rows(rows)
    rl = folder / "rl_speed.json"
    if rl.exists():
        row = json.loads(rl.read_text())["row"]
        lines += ["", f"From `rl_speed.json`: SB3 PPO on Drawer-v2 (ee) {row['ppo_fps_drawer_ee']:.0f} fps (≥ 300); "
                  f"AsyncVectorEnv x2 / single env in real transitions {row['async2_over_single']:.2f}x (≥ 1.5x)"
                  + (f", with `step_info=\"minimal\"` {row['async2_over_single_minimal_info']:.2f}x"
                     if "async2_over_single_minimal_info" in row else "")
                  + (f"; with pinned workers (`door_gym.vector.pinned_worker`) {row['async2_pinned_over_single']:.2f}x, "
                     f"minimal info {row['async2_pinned_over_single_minimal_info']:.2f}x"
                     if {"async2_pinned_over_single", "async2_pinned_over_single_minimal_info"} <= row.keys() else "")
                  + (f"; the host's two processes / one {row['host_two_process_speedup']:.2f}x"
                     if "host_two_process_speedup" in row else "")
                  + (f" (medians of {len(row['rounds'])} rounds)" if "rounds" in row else "") + "."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+", help="folders with env_speed.json (and rl_speed.json)")
    ap.add_argument("--best-of", default="", help="with several folders: write targets_best_of.md here")
    args = ap.parse_args(argv)
    folders = [Path(f) for f in args.folders]
    for folder in folders:
        if not (folder / "env_speed.json").exists():
            raise SystemExit(f"{folder}: no env_speed.json (run python -m benchmarks.env_speed --ids all --out {folder})")
        text = summarize(folder)
        (folder / "targets.md").write_text(text)
        print(text)
    if args.best_of:
        runs = [json.loads((f / "env_speed.json").read_text())["rows"] for f in folders]
        names = " ".join(str(f) for f in folders)
        text = "\n".join([f"Each id's best value over {len(runs)} runs ({names}), counted by `python -m benchmarks.v2_targets "
                          f"{names} --best-of {args.best_of}`.", ""] + _target_rows(best_rows(runs))) + "\n"
        out = Path(args.best_of)
        out.mkdir(parents=True, exist_ok=True)
        (out / "targets_best_of.md").write_text(text)
        print(text)


if __name__ == "__main__":
    main()
