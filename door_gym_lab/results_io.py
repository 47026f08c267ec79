"""Saving and loading evaluation results (records, per-iteration series, aggregates)."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x


def write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(_jsonable(obj), indent=1, allow_nan=False) + "\n")


def save_results(out: str | Path, records: Sequence[Mapping], series: Mapping[str, Mapping[str, np.ndarray]],
                 aggregates: Mapping | None = None, summary: str | None = None, config: Any = None) -> Path:
    """records.csv / records.json (per run), series.npz (key "<run_id>/<name>"), aggregates.json,
    summary.md, config.json."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "records.json", list(records))
    keys: list[str] = []
    for r in records:
        keys += [k for k in r if k not in keys]
    with open(out / "records.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in records:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})
    flat = {f"{rid}/{name}": arr for rid, ser in series.items() for name, arr in ser.items()}
    if flat:
        np.savez_compressed(out / "series.npz", **flat)
    if aggregates is not None:
        write_json(out / "aggregates.json", aggregates)
    if summary is not None:
        (out / "summary.md").write_text(summary)
    if config is not None:
        write_json(out / "config.json", dataclasses.asdict(config) if dataclasses.is_dataclass(config) else config)
    return out


def load_results(out: str | Path) -> tuple[list[dict[str, Any]], dict[str, dict[str, np.ndarray]]]:
    """(records, series) written by :func:`save_results`."""
    out = Path(out)
    records = json.loads((out / "records.json").read_text())
    series: dict[str, dict[str, np.ndarray]] = {}
    p = out / "series.npz"
    if p.exists():
        with np.load(p) as z:
            for key in z.files:
                rid, _, name = key.rpartition("/")
                series.setdefault(rid, {})[name] = z[key]
    return records, series


