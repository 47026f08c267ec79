"""Plots of the evaluation series, in the style of the thesis's Figs. 7.3-7.10 (Maljkovic, ETH 2021).

* :func:`performance_figure`: per family (columns) the mean and +-2 sigma over runs, against the
  online iteration, of the angle between the true and the estimated direction, the manipulability
  index and the planning time per iteration (Figs. 7.3, 7.4, 7.6, 7.7-7.10).
* :func:`velocity_figure`: the EE velocity components, measured (solid) and the planned arm share
  (dotted) and base share (dashed) of the velocity splitting (Fig. 7.5), in the odometry frame (the
  base frame at reset; the thesis plots the world frame).

Only successful runs enter a curve (as in the thesis); a curve with no successful run falls back to
all runs and says so in its legend. Runs that have ended no longer count (the band narrows to the
runs still going; iterations with fewer than 2 runs show the mean only).

CLI: ``python -m scripts.plots RESULTS_DIR [--out IMG_DIR]`` re-plots a ``door_gym_lab.evaluate`` output.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

os.environ.setdefault("MPLBACKEND", "Agg")
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from door_gym_lab import metrics as M  # noqa: E402
from door_gym_lab.names import FAMILY_ORDER, ONLINE_PHASES  # noqa: E402,F401  (ONLINE_PHASES re-exported)


def online(ser: Mapping[str, np.ndarray], name: str) -> np.ndarray:
    """The ``name`` series restricted to the online iterations (probing and "done" removed)."""
    x = np.asarray(ser[name])
    if "phase" not in ser:
        return x
    mask = np.isin(np.asarray(ser["phase"]), ONLINE_PHASES)
    return x[mask[: len(x)]]


def select(records: Sequence[Mapping], series: Mapping[str, Mapping[str, np.ndarray]], label: str, family: str,
           successful_only: bool = True) -> tuple[list[Mapping[str, np.ndarray]], bool]:
    """Series of (label, family): successful runs, or all runs if none succeeded -> (list, used_all)."""
    recs = [r for r in records if r.get("label") == label and r.get("family") == family and r["run_id"] in series]
    good = [series[r["run_id"]] for r in recs if r.get("success")] if successful_only else []
    if good:
        return good, False
    return [series[r["run_id"]] for r in recs], True


def band(ax, arrays: Sequence[np.ndarray], label: str, color, x_scale: float = 1.0, style: str = "-",
         fill: bool = True) -> None:
    """Mean line and +-2 sigma band over runs against the iteration index."""
    if not arrays:
        return
    mean, std, count = M.mean_std_band(arrays)
    if mean.size == 0:
        return
    k = np.arange(mean.size) * x_scale
    ax.plot(k, mean, style, color=color, lw=1.3, label=label)
    if fill:
        s = np.where(count >= 2, std, np.nan)
        ax.fill_between(k, mean - 2 * s, mean + 2 * s, color=color, alpha=0.18, lw=0)


def _colors(n: int):
    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


def performance_figure(records: Sequence[Mapping], series: Mapping[str, Mapping[str, np.ndarray]],
                       labels: Sequence[str], families: Sequence[str], path: str | Path, title: str = "",
                       label_names: Mapping[str, str] | None = None) -> Path:
    """Angle error [deg], manipulability and planning time [ms] per family (columns), one curve
    (mean +-2 sigma over the successful runs) per label."""
    families = list(families)
    fig, axes = plt.subplots(3, len(families), figsize=(3.4 * len(families), 7.2), squeeze=False, sharex="col")
    colors = _colors(len(labels))
    for j, fam in enumerate(families):
        for lab, col in zip(labels, colors):
            runs, used_all = select(records, series, lab, fam)
            if not runs:
                continue
            name = (label_names or {}).get(lab, lab) + (" (all runs)" if used_all else "") + f" n={len(runs)}"
            band(axes[0, j], [M.angle_deg(online(s, "dot")) for s in runs], name, col)
            band(axes[1, j], [online(s, "manipulability") for s in runs], name, col)
            band(axes[2, j], [1e3 * online(s, "dt_plan") for s in runs], name, col)
        axes[0, j].set_title(fam)
        axes[0, j].axhline(10.0, color="k", lw=0.6, ls=":")
        axes[2, j].set_xlabel("online iteration k")
    axes[0, 0].set_ylabel("angle(n_true, n_est) [deg]")
    axes[1, 0].set_ylabel("manipulability sqrt(det JJ^T)")
    axes[2, 0].set_ylabel("planning time [ms]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    from matplotlib.lines import Line2D

    handles = [Line2D([0], [0], color=col, lw=1.5, label=(label_names or {}).get(lab, lab))
               for lab, col in zip(labels, colors)]
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.965), ncol=min(len(handles), 6),
               fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, y=0.995, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def velocity_figure(records: Sequence[Mapping], series: Mapping[str, Mapping[str, np.ndarray]], label: str,
                    families: Sequence[str], path: str | Path, control_dt: float = 0.05, title: str = "") -> Path:
    """EE velocity (odometry frame) per component and its norm: measured (solid, +-2 sigma), the
    arm share (dotted) and base share (dashed) planned by the velocity splitting (Fig. 7.5)."""
    families = list(families)
    fig, axes = plt.subplots(4, len(families), figsize=(3.6 * len(families), 8.0), squeeze=False, sharex="col")
    comp = ["v_x", "v_y", "v_z", "|v|"]
    for j, fam in enumerate(families):
        runs, used_all = select(records, series, label, fam)
        for i in range(4):
            ax = axes[i, j]
            for name, style, color, fill in (("ee_vel", "-", "C0", True), ("v_arm", ":", "C1", False),
                                             ("v_base", "--", "C2", False)):
                arrs = []
                for s in runs:
                    if name not in s:
                        continue
                    v = online(s, name)
                    arrs.append(np.linalg.norm(v, axis=1) if i == 3 else v[:, i])
                nice = {"ee_vel": "measured EE", "v_arm": "arm share (planned)", "v_base": "base share (planned)"}[name]
                band(ax, arrs, nice, color, x_scale=control_dt, style=style, fill=fill)
            ax.grid(alpha=0.3)
            ax.set_ylabel(f"{comp[i]} [m/s]")
        axes[0, j].set_title(f"{fam}, {label}" + (" (all runs)" if used_all else "") + f", n={len(runs)}")
        axes[-1, j].set_xlabel("time since start of the online loop [s]")
    h, n = axes[0, 0].get_legend_handles_labels()
    if h:
        fig.legend(h, n, loc="upper center", bbox_to_anchor=(0.5, 0.965), ncol=3, fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, y=0.995, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_results(records: Sequence[Mapping], series: Mapping[str, Mapping[str, np.ndarray]],
                 out_dir: str | Path) -> list[Path]:
    """Default plots of a ``scripts.evaluate`` run: one performance figure (all labels, all
    families) and one velocity figure per label that reports a velocity split."""
    out_dir = Path(out_dir)
    labels = list(dict.fromkeys(r["label"] for r in records))
    families = [f for f in FAMILY_ORDER if any(r["family"] == f for r in records)]
    paths = [performance_figure(records, series, labels, families, out_dir / "performance.png",
                                "mean +-2 sigma over successful runs")]
    dt = float(next((r.get("control_dt") for r in records if r.get("control_dt")), 0.05))
    for lab in labels:
        has_split = any(r["label"] == lab and np.any(np.isfinite(series.get(r["run_id"], {}).get("v_arm", np.nan)))
                        for r in records)
        if has_split:
            paths.append(velocity_figure(records, series, lab, families, out_dir / f"velocity_{lab}.png", dt))
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Plot a scripts.evaluate output directory.")
    p.add_argument("results", help="directory with records.json and series.npz")
    p.add_argument("--out", default=None, help="image directory (default RESULTS/img)")
    args = p.parse_args(argv)
    from door_gym_lab.results_io import load_results

    records, series = load_results(args.results)
    for path in plot_results(records, series, args.out or Path(args.results) / "img"):
        print(path)
    return 0


if __name__ == "__main__":
    from door_gym_lab import plots as _self

    raise SystemExit(_self.main())
