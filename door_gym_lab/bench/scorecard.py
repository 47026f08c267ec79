"""Score cards: a policy on a suite, as versioned JSON and a markdown table (issue 24).

Schema ``door_gym.scorecard`` version 1 (``SCHEMA``, ``SCHEMA_VERSION``)::

    {
      "schema": "door_gym.scorecard", "schema_version": 1,
      "suite": {"name", "version", "description", "episodes_per_id", "env_kwargs", "id_kwargs"},
      "policy": {"spec", "label", "env_kwargs"},        # env_kwargs: what the policy's format needs
      "code_version": "<git commit>[+dirty]", "door_gym_version": "v2", "created": "YYYY-MM-DD HH:MM",
      "backend": "process" | "ray", "workers": int,
      "per_id": {"<id>": CELL, ...},
      "overall": CELL,
      "episodes": [{"env_id", "seed", "index", "outcome", "success", "steps", "time_s", "peak_force"}, ...]
    }
    CELL = {"episodes": n, "successes": k, "success_rate": k / n, "wilson95": [lo, hi],
            "median_time_to_open_s": float | null (successful episodes), "peak_force_p95_n": float | null,
            "failures": {"<outcome>": count, ...}}   # outcomes of door_gym_lab.episode.OUTCOMES

``time_s`` is the episode's simulated time (steps x control period); the peak force is the env's
``info["peak_force"]`` (the wrist force's maximum over the episode). :func:`load_scorecard`
checks the schema and version.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

SCHEMA = "door_gym.scorecard"
SCHEMA_VERSION = 1


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of k successes in n trials (95 % for z = 1.96); (nan, nan) for n = 0."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def episode_row(record: Mapping[str, Any]) -> dict[str, Any]:
    """A score card's per-episode row from an evaluation record."""
    success = bool(record.get("success"))
    steps = int(record.get("steps") or 0)
    peak = record.get("peak_force")
    row = {"env_id": record["env_id"], "seed": int(record["seed"]), "index": int(record["episode"]),
           "outcome": "success" if success else str(record.get("failure_reason")), "success": success,
           "steps": steps, "time_s": steps * float(record.get("control_dt") or 0.0),
           "peak_force": None if peak is None or not math.isfinite(float(peak)) else float(peak)}
    if not success and record.get("error"):  # a policy that raised: its message, first line
        row["error"] = str(record["error"]).strip().splitlines()[0]
    return row


def cell(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The statistics of a group of episode rows (see the module docstring)."""
    n = len(rows)
    k = sum(bool(r["success"]) for r in rows)
    times = [r["time_s"] for r in rows if r["success"]]
    forces = [r["peak_force"] for r in rows if r["peak_force"] is not None]
    lo, hi = wilson_interval(k, n)
    return {"episodes": n, "successes": k, "success_rate": k / n if n else math.nan, "wilson95": [lo, hi],
            "median_time_to_open_s": float(np.median(times)) if times else None,
            "peak_force_p95_n": float(np.percentile(forces, 95)) if forces else None,
            "failures": dict(sorted(Counter(r["outcome"] for r in rows if not r["success"]).items()))}


def build_scorecard(records: Iterable[Mapping[str, Any]], suite, policy_spec: str, label: str,
                    policy_kwargs: Mapping[str, Any], code_version: str, created: str, backend: str,
                    workers: int) -> dict[str, Any]:
    """The score card of ``records`` (the evaluation runner's, one per suite task)."""
    from door_gym.registration import VERSION

    rows = sorted((episode_row(r) for r in records), key=lambda r: (suite.ids.index(r["env_id"]), r["index"]))
    per_id = {env_id: cell([r for r in rows if r["env_id"] == env_id]) for env_id in suite.ids
              if any(r["env_id"] == env_id for r in rows)}
    return {
        "schema": SCHEMA, "schema_version": SCHEMA_VERSION,
        "suite": {"name": suite.name, "version": suite.version, "description": suite.description,
                  "episodes_per_id": max((c["episodes"] for c in per_id.values()), default=0),
                  "env_kwargs": json.loads(suite.env_kwargs),
                  "id_kwargs": {env_id: json.loads(kw) for env_id, kw in suite.id_kwargs}},
        "policy": {"spec": policy_spec, "label": label, "env_kwargs": dict(policy_kwargs)},
        "code_version": code_version, "door_gym_version": VERSION, "created": created,
        "backend": backend, "workers": int(workers),
        "per_id": per_id, "overall": cell(rows), "episodes": rows,
    }


def _pct(x: float) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{100 * x:.0f} %"


def _num(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def scorecard_markdown(card: Mapping[str, Any]) -> str:
    """The score card as a markdown table (one row per id, then the overall row)."""
    s, p = card["suite"], card["policy"]
    lines = [f"# Score card: `{p['spec']}` on suite `{s['name']}` (v{s['version']})", "",
             f"{s['description']}; {s['episodes_per_id']} episodes per id (seeds `door_gym_lab.bench.suites.suite_seed`); "
             f"door_gym {card['door_gym_version']}, code {card['code_version']}, {card['created']}, backend {card['backend']}.",
             "", "| id | success | Wilson 95 % | median time to open [s] | peak \\|F\\| p95 [N] | failures |",
             "|---|---|---|---|---|---|"]
    for name, c in [*card["per_id"].items(), ("**all**", card["overall"])]:
        lo, hi = c["wilson95"]
        fails = ", ".join(f"{k} {v}" for k, v in c["failures"].items()) or "-"
        lines.append(f"| {name} | **{_pct(c['success_rate'])}** ({c['successes']}/{c['episodes']}) | "
                     f"{_pct(lo)}-{_pct(hi)} | {_num(c['median_time_to_open_s'], '.1f')} | "
                     f"{_num(c['peak_force_p95_n'], '.0f')} | {fails} |")
    return "\n".join(lines) + "\n"


def save_scorecard(card: Mapping[str, Any], out: str | Path) -> tuple[Path, Path]:
    """``scorecard.json`` and ``scorecard.md`` in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "scorecard.json").write_text(json.dumps(card, indent=2))
    (out / "scorecard.md").write_text(scorecard_markdown(card))
    return out / "scorecard.json", out / "scorecard.md"


def load_scorecard(path: str | Path) -> dict[str, Any]:
    """A score card from its JSON, checked: ``ValueError`` for another schema or a newer version."""
    card = json.loads(Path(path).read_text())
    if card.get("schema") != SCHEMA:
        raise ValueError(f"{path}: not a door_gym score card (schema {card.get('schema')!r}, expected {SCHEMA!r})")
    if not isinstance(card.get("schema_version"), int) or card["schema_version"] > SCHEMA_VERSION:
        raise ValueError(f"{path}: score card schema_version {card.get('schema_version')!r}; this code reads <= {SCHEMA_VERSION}")
    for key in ("suite", "policy", "per_id", "overall", "episodes"):
        if key not in card:
            raise ValueError(f"{path}: score card without {key!r}")
    return card
