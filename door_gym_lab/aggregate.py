"""Aggregation of evaluation records into the thesis's tables (sec. 7.1: eqs. 7.1-7.7, Tables 7.1-7.5)
and their markdown."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from door_gym_lab import metrics as M
from door_gym_lab.episode import RESET_FAILED
from door_gym_lab.names import CONTROLLER_NAMES, FAMILY_ORDER, FAMILY_SYMBOL, METRIC_FORMAT, METRICS


def aggregate_cell(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Metrics of one (policy, family) cell: over the successful runs (as the thesis, sec. 7.1.1)
    and over all runs; runs whose reset failed (infeasible placement) are not runs."""
    runs = [r for r in records if r.get("failure_reason") != RESET_FAILED]
    succ = [r for r in runs if r.get("success")]
    walls = {}
    if any("base_wall_contact_steps" in r for r in runs):  # ids with walls only
        walls = {
            "base_wall_contact_runs": sum(1 for r in runs if r.get("base_wall_contact_steps", 0) > 0),
            "base_wall_contact_success_runs": sum(1 for r in succ if r.get("base_wall_contact_steps", 0) > 0),
            "min_base_wall_clearance": min((r["min_base_wall_clearance"] for r in runs if "min_base_wall_clearance" in r),
                                           default=float("nan")),
        }
    return {**walls,
        "n_runs": len(runs),
        "n_success": len(succ),
        "n_fail": M.n_fail(r.get("success", False) for r in runs),
        "n_reset_failed": len(records) - len(runs),
        "fail_reasons": M.failure_counts(r.get("failure_reason") for r in runs),
        "success_rate": M.success_rate(r.get("success", False) for r in runs),
        "mean_opening": M.mean_opening(r.get("opening", np.nan) for r in runs),
        "mean_steps": M.mean_over_runs(r.get("steps", np.nan) for r in runs),
        "n_qp_fail_runs": sum(1 for r in runs if r.get("n_qp_fail", 0) > 0),
        "successful": {k: M.mean_over_runs(r.get(k, np.nan) for r in succ) for k, _ in METRICS},
        "all": {k: M.mean_over_runs(r.get(k, np.nan) for r in runs) for k, _ in METRICS},
    }


def aggregate(records: Sequence[Mapping[str, Any]], labels: Sequence[str] | None = None,
              families: Sequence[str] | None = None) -> dict[str, Any]:
    """{label: {"families": {family: cell}, "overall": ...}}. "overall" (Table 7.5) averages each
    metric over the families (the thesis's plain mean over mechanisms; families without a value
    are skipped) and gives the expected number of failed runs of eq. 7.7."""
    labels = list(labels) if labels is not None else list(dict.fromkeys(r["label"] for r in records))
    fams_present = {r["family"] for r in records}
    families = [f for f in (families or FAMILY_ORDER) if f in fams_present]
    out: dict[str, Any] = {}
    for lab in labels:
        cells = {}
        for fam in families:
            recs = [r for r in records if r["label"] == lab and r["family"] == fam]
            if recs:
                cells[fam] = aggregate_cell(recs)
        runs = [r for r in records if r["label"] == lab and r.get("failure_reason") != RESET_FAILED]
        overall = {
            "families": list(cells),
            "n_runs": len(runs),
            "n_success": sum(1 for r in runs if r.get("success")),
            "n_fail": M.n_fail(r.get("success", False) for r in runs),
            "fail_reasons": M.failure_counts(r.get("failure_reason") for r in runs),
            "expected_n_fail": M.expected_n_fail({f: c["n_fail"] for f, c in cells.items()},
                                                 {f: c["n_runs"] for f, c in cells.items()}),
            "success_rate": M.success_rate(r.get("success", False) for r in runs),
            "mean_opening": M.mean_opening(r.get("opening", np.nan) for r in runs),
            "successful": {k: M.mean_over_runs(c["successful"][k] for c in cells.values()) for k, _ in METRICS},
            "all": {k: M.mean_over_runs(c["all"][k] for c in cells.values()) for k, _ in METRICS},
        }
        out[lab] = {"families": cells, "overall": overall}
    return out


def fmt(value: Any, key: str | None = None) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    return METRIC_FORMAT.get(key or "", "{:.4g}").format(float(value))


def _reasons(d: Mapping[str, int]) -> str:
    return ", ".join(f"{v} {k}" for k, v in d.items()) if d else "-"


def label_title(label: str) -> str:
    return f"{label} ({CONTROLLER_NAMES[label]})" if label in CONTROLLER_NAMES else label


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def family_table(agg_label: Mapping[str, Any], which: str = "successful") -> str:
    """Table 7.1-7.4 layout: metrics as rows, families (m1..m6) as columns, for one policy."""
    cells = agg_label["families"]
    fams = list(cells)
    header = ["Metric"] + [f"{FAMILY_SYMBOL.get(f, '?')} {f}" for f in fams]
    rows = [[name] + [fmt(cells[f][which][k], k) for f in fams] for k, name in METRICS]
    rows.append(["N_fail"] + [str(cells[f]["n_fail"]) for f in fams])
    rows.append(["N_runs"] + [str(cells[f]["n_runs"]) for f in fams])
    rows.append(["failures"] + [_reasons(cells[f]["fail_reasons"]) for f in fams])
    rows.append(["success rate"] + [fmt(cells[f]["success_rate"], "success_rate") for f in fams])
    rows.append(["mean opening"] + [fmt(cells[f]["mean_opening"], "mean_opening") for f in fams])
    if any("base_wall_contact_runs" in cells[f] for f in fams):  # ids with walls
        rows.append(["runs with base-wall contact (of them successful)"]
                    + [f"{cells[f].get('base_wall_contact_runs', '-')} ({cells[f].get('base_wall_contact_success_runs', '-')})"
                       for f in fams])
        rows.append(["min base-wall clearance [m]"] + [fmt(cells[f].get("min_base_wall_clearance")) for f in fams])
    return markdown_table(header, rows)


def overall_table(agg: Mapping[str, Any], labels: Sequence[str] | None = None, which: str = "successful") -> str:
    """Table 7.5 layout: metrics (averaged over the families) as rows, policies as columns."""
    labels = list(labels or agg)
    header = ["Metric"] + labels
    rows = [[name] + [fmt(agg[lab]["overall"][which][k], k) for lab in labels] for k, name in METRICS]
    rows.append(["hat N_fail (7.7)"] + [fmt(agg[lab]["overall"]["expected_n_fail"], "expected_n_fail") for lab in labels])
    rows.append(["N_fail / N_runs"] + [f"{agg[lab]['overall']['n_fail']} / {agg[lab]['overall']['n_runs']}" for lab in labels])
    rows.append(["success rate"] + [fmt(agg[lab]["overall"]["success_rate"], "success_rate") for lab in labels])
    rows.append(["mean opening"] + [fmt(agg[lab]["overall"]["mean_opening"], "mean_opening") for lab in labels])
    return markdown_table(header, rows)


def summary_markdown(agg: Mapping[str, Any], title: str = "Evaluation summary", note: str = "") -> str:
    parts = [f"# {title}", ""]
    if note:
        parts += [note, ""]
    parts += ["Metrics of eqs. 7.1-7.6 averaged over the **successful** runs (as the thesis does); N_fail counts "
              "failed runs; hat N_fail is eq. 7.7 with our run counts as weights. Families: "
              + ", ".join(f"{FAMILY_SYMBOL[f]} = {f}" for f in FAMILY_ORDER) + ".", ""]
    labels = list(agg)
    parts += ["## All policies (Table 7.5 layout, mean over families)", "", overall_table(agg, labels), ""]
    for lab in labels:
        parts += [f"## {label_title(lab)} (Tables 7.1-7.4 layout)", "", family_table(agg[lab]), ""]
    parts += ["## Over all runs (successful and failed)", "", overall_table(agg, labels, which="all"), ""]
    for lab in labels:
        parts += [f"### {label_title(lab)}, all runs", "", family_table(agg[lab], which="all"), ""]
    return "\n".join(parts)

