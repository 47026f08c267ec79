"""The reset's task distribution, v1's placement ("ik_search") against v2's ("analytic"), same seeds.

Usage: ``python -m benchmarks.reset_distribution [--resets 200] [--out benchmarks/results]``.
For every family, ``--resets`` seeded resets with each placement; quantiles (5, 25, 50, 75, 95 %)
of the drawn base distance, lateral offset, base yaw offset and misalignment, of the arm's
manipulability at the grasp and of the number of placement tries; a histogram figure per quantity
(``reset_distribution.png``) and ``reset_distribution.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import door_gym
from door_gym.env import DoorEnv

QUANTITIES = ("distance", "lateral", "yaw_offset", "misalignment", "manipulability", "tries")
UNITS = {"distance": "m", "lateral": "m", "yaw_offset": "deg", "misalignment": "deg", "manipulability": "-", "tries": "-"}
PLACEMENTS = ("ik_search", "analytic")


def sample(family: str, placement: str, resets: int, seed0: int = 0) -> dict[str, np.ndarray]:
    env = DoorEnv(family=family, placement=placement)
    out = {q: [] for q in QUANTITIES}
    for i in range(resets):
        _, info = env.reset(seed=seed0 + i)
        p = env.placement
        out["distance"].append(p.distance)
        out["lateral"].append(p.lateral)
        out["yaw_offset"].append(np.degrees(p.yaw_offset))
        out["misalignment"].append(np.degrees(p.misalignment))
        out["manipulability"].append(info["manipulability"])
        out["tries"].append(p.tries)
    return {q: np.asarray(v, float) for q, v in out.items()}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resets", type=int, default=200)
    ap.add_argument("--families", default=",".join(door_gym.FAMILIES))
    ap.add_argument("--out", default="benchmarks/results")
    args = ap.parse_args(argv)
    fams = args.families.split(",")
    data = {f: {pl: sample(f, pl, args.resets) for pl in PLACEMENTS} for f in fams}
    qs = (5, 25, 50, 75, 95)
    rows = {f: {pl: {q: np.percentile(v, qs).round(4).tolist() for q, v in d.items()} for pl, d in per.items()}
            for f, per in data.items()}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"date": time.strftime("%Y-%m-%d %H:%M"), "resets": args.resets, "seeds": [0, args.resets - 1],
            "command": "python -m benchmarks.reset_distribution" + (f" --resets {args.resets}" if args.resets != 200 else "")}
    (out / "reset_distribution.json").write_text(json.dumps({"meta": meta, "quantiles": list(qs), "rows": rows}, indent=2))
    lines = [f"Measured {meta['date']}, `{meta['command']}`: {args.resets} seeded resets per family and placement "
             f"(seeds 0-{args.resets - 1}); quantiles 5/25/50/75/95 %.", "",
             "| family | quantity | v1 ik_search | v2 analytic |", "|---|---|---|---|"]
    for f in fams:
        for q in QUANTITIES:
            a, b = rows[f]["ik_search"][q], rows[f]["analytic"][q]
            fmt = (lambda v: " / ".join(f"{x:.3g}" for x in v))
            lines.append(f"| {f} | {q} [{UNITS[q]}] | {fmt(a)} | {fmt(b)} |")
    (out / "reset_distribution.md").write_text("\n".join(lines) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(QUANTITIES) - 1, figsize=(16, 3.2))
    for ax, q in zip(axes, QUANTITIES[:-1]):
        a = np.concatenate([data[f]["ik_search"][q] for f in fams])
        b = np.concatenate([data[f]["analytic"][q] for f in fams])
        bins = np.histogram_bin_edges(np.concatenate([a, b]), bins=30)
        ax.hist(a, bins=bins, alpha=0.55, label="v1 ik_search")
        ax.hist(b, bins=bins, alpha=0.55, label="v2 analytic")
        ax.set_xlabel(f"{q} [{UNITS[q]}]")
    axes[0].set_ylabel(f"resets (all families, {args.resets} each)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "reset_distribution.png", dpi=100)
    print("\n".join(lines))
    print(f"wrote {out / 'reset_distribution.json'}, .md, .png")


if __name__ == "__main__":
    main()
