"""The generated leaderboard (issue 24): reference policies on every suite, one command.

Usage::

    python -m door_gym_lab.bench.leaderboard [--episodes 50] [--suites standard,ood] [--workers 2]

Runs every policy of :data:`LEADERBOARD` on every suite (``--episodes`` per id, the suites' own 50
by default), keeps each score card under ``--out`` (``<suite>/<label>/scorecard.json``; an existing
card of the same suite, policy and episode count is reused, so an interrupted run resumes) and
writes ``--doc`` (docs/leaderboard.md): overall success per policy and suite with Wilson 95 %
intervals, and the generalization gap standard - ood. Every number in it comes from the cards.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Sequence

from door_gym_lab.bench.run import run_bench
from door_gym_lab.bench.scorecard import load_scorecard, save_scorecard
from door_gym_lab.bench.suites import SUITES

#: (label, --policy SPEC, what it is). The SB3 agents are the learnability runs' models
#: (experiments/learnability: PPO from scratch in the ee mode, 200k env steps, SB3 defaults).
LEADERBOARD: tuple[tuple[str, str, str], ...] = (
    ("random", "random", "uniform random actions"),
    ("idle", "idle", "zero actions"),
    ("oracle", "oracle", "privileged: pulls along the true opening direction (reads info)"),
    ("classical-c1", "classical:c1", "the classical default, fixed base (c1)"),
    ("classical-c2", "classical:c2", "the classical default, LCQP split (c2)"),
    ("classical-c3", "classical:c3", "the classical default, QCCO split (c3)"),
    ("classical-c4", "classical:c4", "the classical default, SOCP split (c4)"),
    ("thesis-c2", "classical:thesis:c2", "the thesis's printed sec. 7.1 values, c2"),
    ("ppo-scratch-any", "experiments/learnability/results/anymechanism_ppo_v3/model.zip",
     "PPO from scratch on AnyMechanism-v3, ee mode, 200k steps"),
    ("ppo-scratch-drawer", "experiments/learnability/results/drawer_ppo_v3/model.zip",
     "PPO from scratch on Drawer-v3, ee mode, 200k steps"),
    ("sac-scratch-drawer", "experiments/learnability/results/drawer_sac/checkpoint.zip",
     "SAC from scratch on Drawer-v2 (trained at 2 ms), ee mode, its 120k-step checkpoint (run stopped at 127k)"),
    ("residual-ppo", "results/residual/v9_episode_speed_ppo_v24/residual_ppo_seed0/best_model.zip",
     "the residual PPO speed agent of docs/residual_rl.md (run 9, seed 0: one speed factor per episode, "
     "trained on GentleAnyMechanism-v1 at 60 N), base policy bound to each id"),
    ("residual-timed-ppo", "results/residual_timed/timed/residual_ppo_seed0/best_model.zip",
     "the state-dependent speed residual of experiments/residual_timed (seed 0, trained for the timed suite)"),
)
#: How to produce the agents that are not kept in git (their run directories hold TensorBoard logs and
#: checkpoints); both trainings are deterministic given their configuration and seed.
REGENERATE: dict[str, str] = {
    "residual-ppo": "python -m scripts.train_residual --config experiments/residual_rl/configs/agents/run9_residual_seed0.json "
                    "--out results/residual/v9_episode_speed_ppo_v24/residual_ppo_seed0",
    "residual-timed-ppo": "python -m experiments.residual_timed.constant_grid && python -m experiments.residual_timed.run --suite timed",
}


def _missing(spec: str) -> bool:
    """A file or run directory policy whose path does not exist here."""
    return ("/" in spec or spec.endswith(".zip")) and ":" not in spec and not Path(spec).exists()


def _card(label: str, spec: str, suite: str, episodes: int, workers: int, out: Path) -> tuple[dict, bool]:
    """(the score card, whether an earlier card of the same suite, spec and episode count was reused)."""
    from door_gym.registration import VERSION

    path = out / suite / label / "scorecard.json"
    if path.exists():
        card = load_scorecard(path)
        if (card["policy"]["spec"] == spec and card["suite"]["episodes_per_id"] == episodes
                and card.get("door_gym_version") == VERSION):  # a card of an older env version is scored again
            return card, True
    card = run_bench(spec, suite, episodes, workers, progress=False)
    save_scorecard(card, path.parent)
    return card, False


def _cell(card: dict) -> str:
    o = card["overall"]
    lo, hi = o["wilson95"]
    return f"**{100 * o['success_rate']:.0f} %** ({100 * lo:.0f}-{100 * hi:.0f})"


def leaderboard_markdown(cards: dict[str, dict[str, dict]], suites: Sequence[str], episodes: int, command: str,
                         minutes: float, out: str = "results/leaderboard", reused: int = 0) -> str:
    """The leaderboard table from score cards ``cards[label][suite]`` (``reused`` of them kept from
    an earlier run of the command)."""
    has_gap = "standard" in suites and "ood" in suites
    head = "| policy | " + " | ".join(f"`{s}`" for s in suites) + (" | gap standard - ood |" if has_gap else " |")
    n = sum(len(row) for row in cards.values())
    versions = sorted({c.get("code_version", "?") for row in cards.values() for c in row.values()})
    again = (f"; {reused} of the {n} cards were kept from an earlier run of the same command and scored again only "
             "where missing" if reused else "")
    lines = ["# Leaderboard", "", f"Generated by `{command}` ({minutes:.0f} min on this 2-core machine{again}; every number from the "
             f"score cards under {out}, not kept in git: the command regenerates them; the cards' code versions: "
             f"{', '.join(f'`{v}`' for v in versions)}). Success over all ids of a suite, Wilson 95 % interval in "
             f"brackets, {episodes} episodes per id (seeds: `door_gym_lab.bench.suites`, disjoint from every tuning and "
             "training seed). docs/benchmark.md describes the suites and the score card.", "",
             head, "|---|" + "---|" * (len(suites) + (1 if has_gap else 0))]
    for label, spec, what in LEADERBOARD:
        if label not in cards:
            continue
        row = [cards[label][s] for s in suites]
        gap = ""
        if has_gap:
            std, ood = cards[label]["standard"]["overall"]["success_rate"], cards[label]["ood"]["overall"]["success_rate"]
            gap = f" {100 * (std - ood):+.0f} pp |" if math.isfinite(std - ood) else " - |"
        lines.append(f"| `{label}` ({what}) | " + " | ".join(_cell(c) for c in row) + (" |" + gap if has_gap else " |"))
    missing = [(label, spec) for label, spec, _ in LEADERBOARD if label not in cards and _missing(spec)]
    if missing:
        lines += ["", "Not scored (the agent's files are not on this machine):", ""]
        lines += [f"- `{label}`: `{spec}` missing; produced by `{REGENERATE.get(label, '?')}`" for label, spec in missing]
    lines += ["", "Per-id numbers, time to open, peak-force p95 and failures by reason: each card's `scorecard.md`.", ""]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m door_gym_lab.bench.leaderboard", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=50, help="episodes per id (default: 50, the suites' own)")
    p.add_argument("--suites", default=",".join(SUITES), help="comma-separated suites (default: all)")
    p.add_argument("--policies", default=",".join(label for label, _, _ in LEADERBOARD), help="comma-separated labels")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="results/leaderboard")
    p.add_argument("--doc", default="docs/leaderboard.md")
    a = p.parse_args(argv)
    suites = [s for s in a.suites.split(",") if s]
    bad = [s for s in suites if s not in SUITES]
    known = {label: (spec, what) for label, spec, what in LEADERBOARD}
    labels = [x for x in a.policies.split(",") if x]
    bad += [x for x in labels if x not in known]
    if bad:
        raise ValueError(f"unknown suite(s) or policy label(s) {bad}; suites {sorted(SUITES)}, policies {list(known)}")
    t0 = time.time()
    cards: dict[str, dict[str, dict]] = {}
    for label in [x for x in labels if _missing(known[x][0])]:
        print(f"{label}: {known[label][0]} not found, not scored (produce it with: {REGENERATE.get(label, '?')})", flush=True)
    labels = [x for x in labels if not _missing(known[x][0])]
    reused = 0
    for label in labels:
        for suite in suites:
            card, kept = _card(label, known[label][0], suite, a.episodes, a.workers, Path(a.out))
            cards.setdefault(label, {})[suite] = card
            reused += kept
            print(f"{label:20s} {suite:9s} {card['overall']['successes']:4d}/{card['overall']['episodes']} "
                  f"({time.time() - t0:.0f} s)", flush=True)
    command = f"python -m door_gym_lab.bench.leaderboard --episodes {a.episodes}" + (
        "" if a.suites == ",".join(SUITES) else f" --suites {a.suites}") + (
        "" if a.policies == ",".join(label for label, _, _ in LEADERBOARD) else f" --policies {a.policies}") + (
        "" if a.out == "results/leaderboard" else f" --out {a.out}")
    Path(a.doc).parent.mkdir(parents=True, exist_ok=True)
    Path(a.doc).write_text(leaderboard_markdown(cards, suites, a.episodes, command, (time.time() - t0) / 60, a.out, reused))
    print(f"wrote {a.doc}")
    print(json.dumps({label: {s: c["overall"]["success_rate"] for s, c in row.items()} for label, row in cards.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
