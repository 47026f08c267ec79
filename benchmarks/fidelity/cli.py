"""``python -m benchmarks.fidelity``: the battery's command line (runs the parts, writes the report)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmarks.fidelity.battery import (
    SUITES, candidate_kwargs, determinism_part, fuzz_part, grasp_part, policy_part, ppo_part, random_part,
    reward_order_part, run_part,
)
from benchmarks.fidelity.report import write_report

PARTS = ("policy", "grasp", "random", "reward_order", "ppo", "determinism", "fuzz")


def build_parser() -> argparse.ArgumentParser:
    import benchmarks.fidelity as package

    p = argparse.ArgumentParser(prog="python -m benchmarks.fidelity", description=package.__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--candidates", default="ref,clamped-4.17,clamped-5,scaled-2.5,scaled-3.33,scaled-4.17,scaled-5",
                   help="comma-separated: ref, clamped-H, scaled-H (H in 1, 2.5, 3.33, 4.17, 5 ms)")
    p.add_argument("--parts", default="policy,grasp,random,reward_order,ppo,determinism,fuzz")
    p.add_argument("--episodes", type=int, default=50, help="episodes per id of each suite (1-50)")
    p.add_argument("--fuzz-steps", type=int, default=100_000)
    p.add_argument("--fuzz-candidates", default=None, help="candidates that get the fuzz part (default: all)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="benchmarks/results/v3/fidelity")
    p.add_argument("--report", default="docs/fidelity.md", help="the generated report ('' for none)")
    p.add_argument("--force", action="store_true", help="rerun parts whose result file exists")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    cands = [c.strip() for c in args.candidates.split(",") if c.strip()]
    for c in cands:
        candidate_kwargs(c)  # a bad name fails before any work
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    known = set(PARTS)
    if set(parts) - known:
        raise SystemExit(f"--parts: unknown {sorted(set(parts) - known)}; known: {sorted(known)}")
    if not 1 <= args.episodes <= 50:
        raise SystemExit("--episodes must be in [1, 50]")
    if args.fuzz_steps < 1 or args.workers < 1:
        raise SystemExit("--fuzz-steps and --workers must be >= 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fuzz_cands = cands if args.fuzz_candidates is None else [c.strip() for c in args.fuzz_candidates.split(",") if c.strip()]
    if set(fuzz_cands) - set(cands):
        raise SystemExit(f"--fuzz-candidates: {sorted(set(fuzz_cands) - set(cands))} not in --candidates {cands}")
    for c in cands:
        if "policy" in parts:
            for suite in SUITES:
                run_part(out, c, f"policy_{suite}", args.force, policy_part, suite, args.episodes, args.workers)
        for part, fn, extra in (("grasp", grasp_part, ()), ("random", random_part, ()), ("reward_order", reward_order_part, ()),
                                ("ppo", ppo_part, ()), ("determinism", determinism_part, ())):
            if part in parts:
                run_part(out, c, part, args.force, fn, *extra)
        if "fuzz" in parts and c in fuzz_cands:
            run_part(out, c, "fuzz", args.force, fuzz_part, args.fuzz_steps)
    if args.report:
        write_report(out, Path(args.report), cands)
    return 0


if __name__ == "__main__":
    sys.exit(main())
