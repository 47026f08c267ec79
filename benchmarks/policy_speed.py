"""Classical policy speed benchmark: time of one ``ClassicalPolicy.predict`` per controller.

Usage: ``python -m benchmarks.policy_speed [--families room_door,drawer] [--seeds 0,1,2] [--repeats 3]
[--out benchmarks/results]``.

1. Records the observations of a few real door_gym episodes (default: RoomDoor and Drawer, seeds
   0-2) driven by the c2 policy.
2. Replays them through fresh policies, c1-c4, the previous release's pipeline for c2/c4
   (``experiments.policy_releases.presets.v2_2()``) and the reference (``reference=True``: scipy SLSQP for both
   optimizations) for c2/c3/c4, interleaved, ``--repeats`` times: every ``predict`` is
   timed (it includes the robot-model update, obs -> planner input, the planner and the action
   scaling), and the per-module times come from ``diagnostics["timings"]``.

All configurations are timed in the same run and interleaved episode by episode, so the ratios are
meaningful on a noisy, shared machine; medians and p99 are over all replayed steps of all repeats.
Writes ``policy_speed.json`` and ``policy_speed.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from door_gym.model.mechanisms import FAMILY_SPECS

#: The thesis's per-iteration solve times (Maljkovic 2021, i7-10750H), for comparison.
THESIS_MS = {"c2": 2.43, "c3": 7.90}
MODULES = ("estimation", "profile", "angular", "splitter", "joint_qp", "total")
#: (controller, variant): "" the default, "ref" the SLSQP reference, "v2.2" the previous release's
#: pipeline (``experiments.policy_releases.presets.v2_2()``: timed in the same run, so its ratio to the default
#: holds on a noisy host where absolute times do not)
CONFIGS = (("c1", ""), ("c2", ""), ("c3", ""), ("c4", ""), ("c2", "v2.2"), ("c4", "v2.2"), ("c2", "ref"), ("c3", "ref"),
           ("c4", "ref"))
#: family -> its id stem (``FamilySpec.id_stem``), in the order this benchmark has always used
FAMILY_IDS = {f: FAMILY_SPECS[f].id_stem for f in ("room_door", "drawer", "sliding_door", "sliding_lid", "dishwasher", "cabinet_door")}


def record(families: list[str], seeds: list[int], max_steps: int | None = None) -> list[list[dict]]:
    """Observations (Dict form, copies with the env's dtypes) of one c2-driven episode per (family, seed)."""
    import gymnasium as gym

    import door_gym  # noqa: F401  (registers the envs)
    from policies.classical import ClassicalPolicy

    episodes = []
    for family in families:
        env = gym.make(f"door_gym/{FAMILY_IDS[family]}-v1")
        for seed in seeds:
            policy = ClassicalPolicy(controller="c2")
            obs, _ = env.reset(seed=seed)
            steps = []
            while True:
                steps.append({k: np.array(v) for k, v in obs.items()})
                action, _ = policy.predict(obs)
                obs, _, term, trunc, _ = env.step(action)
                if term or trunc or (max_steps is not None and len(steps) >= max_steps):
                    break
            episodes.append(steps)
        env.close()
    return episodes


def _label(controller: str, variant: str) -> str:
    return f"{controller}-{variant}" if variant else controller


#: module name of an earlier release's ``policies`` package (``--previous``), importable once
#: :func:`load_previous` has put it on ``sys.path``
PREVIOUS_PACKAGE = "policies_previous"


def load_previous(rev: str) -> str:
    """Extract ``policies/`` of git revision ``rev`` into a temporary directory as the package
    ``policies_previous`` (its imports are relative, so it runs beside the current one with the
    current ``door_gym``) and put it on ``sys.path``; returns the commit it resolved to."""
    import subprocess
    import sys
    import tempfile

    commit = subprocess.run(["git", "rev-parse", "--short", rev], check=True, capture_output=True, text=True).stdout.strip()
    root = Path(tempfile.mkdtemp(prefix="policy_speed_"))
    archive = subprocess.run(["git", "archive", commit, "policies"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(root)], input=archive, check=True)
    (root / "policies").rename(root / PREVIOUS_PACKAGE)
    sys.path.insert(0, str(root))
    return commit


def _policy(controller: str, variant: str):
    from experiments.policy_releases.presets import v2_2
    from policies.classical import ClassicalPolicy

    if variant.startswith("rev:"):
        import importlib

        return importlib.import_module(f"{PREVIOUS_PACKAGE}.classical").ClassicalPolicy(controller=controller)
    if variant == "v2.2":
        return ClassicalPolicy(config=v2_2(), controller=controller)
    return ClassicalPolicy(controller=controller, reference=variant == "ref")


def replay(episodes: list[list[dict]], repeats: int, previous: str | None = None) -> dict[str, dict]:
    """Per configuration: predict times [s] and per-module times [s] over all steps and repeats;
    ``previous``: the commit loaded by :func:`load_previous`, timed as c2/c4 "<commit>" too."""
    configs = CONFIGS + ((("c2", f"rev:{previous}"), ("c4", f"rev:{previous}")) if previous else ())
    times = {_label(c, r): [] for c, r in configs}
    modules = {_label(c, r): {m: [] for m in MODULES} for c, r in configs}
    policies = {_label(c, r): _policy(c, r) for c, r in configs}
    clock = time.perf_counter
    for _ in range(repeats):
        for steps in episodes:
            for label, policy in policies.items():
                policy.reset()
                t_list, mod = times[label], modules[label]
                for obs in steps:
                    t = clock()
                    policy.predict(obs)
                    t_list.append(clock() - t)
                    timings = policy.diagnostics["timings"]
                    for m in MODULES:
                        if m in timings:
                            mod[m].append(timings[m])
    return {label: {"predict": times[label], **modules[label]} for label in times}


def summarize(raw: dict[str, dict]) -> dict[str, dict]:
    out = {}
    for label, series in raw.items():
        row = {}
        for name, values in series.items():
            if values:
                v = 1e6 * np.asarray(values)
                row[name] = {"median_us": float(np.median(v)), "p99_us": float(np.percentile(v, 99)), "n": int(v.size)}
        out[label] = row
    for c in ("c2", "c3", "c4"):
        ref = out.get(f"{c}-ref")
        if ref is not None:
            out[c]["speedup_vs_reference"] = ref["predict"]["median_us"] / out[c]["predict"]["median_us"]
        prev = out.get(f"{c}-v2.2")
        if prev is not None:
            out[c]["ratio_to_v2_2"] = out[c]["predict"]["median_us"] / prev["predict"]["median_us"]
        for label in out:
            if label.startswith(f"{c}-rev:"):
                out[c]["ratio_to_previous"] = out[c]["predict"]["median_us"] / out[label]["predict"]["median_us"]
    return out


def markdown(summary: dict[str, dict], meta: dict) -> str:
    lines = [
        f"Measured {meta['date']} on {meta['machine']} ({meta['cpus']} CPUs, shared), python {meta['python']}, "
        f"numpy {meta['numpy']}, mujoco {meta['mujoco']}, piqp {meta['piqp']}, clarabel {meta['clarabel']}; "
        f"{meta['steps']} recorded steps ({meta['episodes']}) x {meta['repeats']} repeats, load average "
        f"{meta['load_average_1min_before_after'][0]:.1f} -> {meta['load_average_1min_before_after'][1]:.1f}, "
        "`python -m benchmarks.policy_speed`. Times in µs: median (p99).",
        "",
        "| controller | predict | estimation | splitter | joint QP | planner total | speed-up vs reference | predict / v2.2's | "
        f"predict / {meta.get('previous') or 'previous'}'s | thesis (i7-10750H) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]

    def cell(row, name):
        s = row.get(name)
        return f"{s['median_us']:.0f} ({s['p99_us']:.0f})" if s else "-"

    for label, row in summary.items():
        c = label.split("-")[0]
        speedup = f"{row['speedup_vs_reference']:.1f}x" if "speedup_vs_reference" in row else "-"
        ratio = f"{row['ratio_to_v2_2']:.2f}" if "ratio_to_v2_2" in row else "-"
        ratio_prev = f"{row['ratio_to_previous']:.2f}" if "ratio_to_previous" in row else "-"
        thesis = f"{THESIS_MS[c]:.2f} ms" if c in THESIS_MS and label == c else "-"
        name = {"c1": "c1 fixed base", "c2": "c2 LCQP (closed-form projection)", "c3": "c3 QCCO (SLSQP)",
                "c4": "c4 SOCP (exact 2-D solve)", "c2-v2.2": "c2 of v2.2 (LCQP and joint QP by piqp)",
                "c4-v2.2": "c4 of v2.2 (SOCP by clarabel, joint QP by piqp)", "c2-ref": "c2 reference (SLSQP x2)",
                "c3-ref": "c3 reference (SLSQP x2)", "c4-ref": "c4 reference (SLSQP x2)"}.get(label)
        if name is None:  # an earlier release (--previous)
            name = f"{c} of commit {label.split(':', 1)[1]}"
        lines.append(f"| {name} | {cell(row, 'predict')} | {cell(row, 'estimation')} | {cell(row, 'splitter')} | "
                     f"{cell(row, 'joint_qp')} | {cell(row, 'total')} | {speedup} | {ratio} | {ratio_prev} | {thesis} |")
    lines += [
        "",
        "predict = one `ClassicalPolicy.predict` (robot-model update, planner input, planner, action scaling); "
        "planner total = `WholeBodyPlanner.step`; predict / v2.2's = this median over the previous release's "
        "(`experiments.policy_releases.presets.v2_2()`, replaying the same observations in the same run). The thesis column is the per-iteration time the thesis "
        "reports for the LCQP (c2) and the QCCO (c3).",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--families", default="room_door,drawer")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--max-steps", type=int, default=None, help="cap on the recorded steps per episode")
    parser.add_argument("--out", default="benchmarks/results")
    parser.add_argument("--previous", default=None, metavar="REV",
                        help="also time c2/c4 of an earlier release's policies/ (a git revision, e.g. cab003f = v2.0) "
                             "in the same run, replaying the same observations")
    args = parser.parse_args(argv)
    import os

    import clarabel
    import mujoco
    import piqp

    load_before = os.getloadavg()[0]
    families = args.families.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    t = time.perf_counter()
    episodes = record(families, seeds, args.max_steps)
    n_steps = sum(len(e) for e in episodes)
    print(f"recorded {len(episodes)} episodes, {n_steps} steps in {time.perf_counter() - t:.1f} s", flush=True)
    previous = load_previous(args.previous) if args.previous else None
    raw = replay(episodes, args.repeats, previous)
    summary = summarize(raw)
    for label, row in summary.items():
        p = row["predict"]
        extra = f"  speed-up {row['speedup_vs_reference']:.1f}x" if "speedup_vs_reference" in row else ""
        extra += f"  / v2.2's {row['ratio_to_v2_2']:.2f}" if "ratio_to_v2_2" in row else ""
        extra += f"  / {previous}'s {row['ratio_to_previous']:.2f}" if "ratio_to_previous" in row else ""
        mods = "  ".join(f"{m} {row[m]['median_us']:.0f}" for m in MODULES if m in row)
        print(f"{label:12s} predict median {p['median_us']:7.1f} us  p99 {p['p99_us']:7.1f} us  [{mods}]{extra}", flush=True)
    meta = {
        "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version(),
        "numpy": np.__version__, "mujoco": mujoco.__version__, "piqp": getattr(piqp, "__version__", "?"),
        "clarabel": getattr(clarabel, "__version__", "?"), "date": time.strftime("%Y-%m-%d %H:%M"),
        "episodes": ", ".join(f"{f} seeds {args.seeds}" for f in families), "steps": n_steps, "repeats": args.repeats,
        "thesis_ms_per_iteration": THESIS_MS, "previous": previous, "load_average_1min_before_after": [load_before, os.getloadavg()[0]],
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "policy_speed.json").write_text(json.dumps({"meta": meta, "results": summary}, indent=2))
    (out / "policy_speed.md").write_text(markdown(summary, meta))
    print(f"wrote {out / 'policy_speed.json'} and {out / 'policy_speed.md'}")


if __name__ == "__main__":
    main()
