"""The force brake and constant speed factors (fixed rules in the speed residual's action space,
``door_gym_lab.train_residual.speed_rules``) against the base policy alone, on the same seeds.

``python -m experiments.residual_rl.force_brake [--env ID] [--seed 20000] [--episodes 100] [--rules 60,20,2 ...]``

The rules are ``f_stop,width,lead[,k_min]`` tuples (:class:`ForceBrake`), or a single number: a
constant speed factor k (:class:`ConstantSpeed`, the simplest rule: the whole pipeline uniformly
slower); each is run on the same seeded episodes as the base policy alone (``k = 1``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from typing import Any

import numpy as np

from door_gym_lab.train_residual.speed_rules import ConstantSpeed, ForceBrake
from experiments.residual_rl.episodes import outcome, play_episode


#: Discounts per control step at which :func:`run` reports the mean discounted return.
GAMMAS = (0.99, 0.998, 1.0)


def _discounted(rewards: list[float], gamma: float) -> float:
    return float(np.sum(np.asarray(rewards) * gamma ** np.arange(len(rewards))))


#: Base-policy presets by name (``--presets``): the default pipeline and the previous release's.
PRESETS = ("default", "v2.3")


def _preset_config(preset: str):
    from experiments.policy_releases.presets import v2_3
    from policies.config import ClassicalPolicyConfig

    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}")
    return ClassicalPolicyConfig() if preset == "default" else v2_3()


def run(env_id: str, seeds: range, rule: tuple[float, ...] | None, env_kwargs: dict | None = None,
        preset: str = "default") -> dict[str, Any]:
    """Success, outcomes, peak forces and the mean return discounted per control step by each of
    :data:`GAMMAS` (the env's reward, nothing added) of the base policy (``rule`` None), the braked
    one (``(f_stop, width, lead[, k_min])``) or a constant speed factor (``(k,)``) on ``seeds``;
    ``preset`` names the base policy's configuration (:data:`PRESETS`). ``"successes"`` lists the
    episodes' outcomes (bool) in seed order, for paired comparisons; ``"failures"`` describes each
    failed episode (seed, family, outcome, steps, the policy's phase at the end, peak |F| and peak
    force across the true opening direction ``peak_lateral_force`` [N], opening fraction)."""
    import gymnasium as gym

    import door_gym  # noqa: F401
    from policies.classical import ClassicalPolicy

    config = _preset_config(preset)
    env = gym.make(env_id, **(env_kwargs or {}))
    base = ClassicalPolicy.for_env(env, config, controller="c2")
    if rule is None:
        policy = base
    elif len(rule) == 1:
        policy = ConstantSpeed(base, rule[0])
    else:
        policy = ForceBrake(base, *rule)
    outcomes, peaks, returns, successes, failures = Counter(), [], {g: [] for g in GAMMAS}, [], []
    for seed in seeds:
        rewards: list[float] = []
        info = play_episode(env, policy, seed, rewards)
        for g in GAMMAS:
            returns[g].append(_discounted(rewards, g))
        successes.append(bool(info["is_success"]))
        outcomes[outcome(info)] += 1
        peaks.append(float(info.get("peak_force", np.nan)))  # absent after physics_unstable
        if not info["is_success"]:
            failures.append({"seed": seed, "family": info["family"], "outcome": outcome(info), "steps": len(rewards),
                             "phase": (policy.diagnostics or {}).get("phase"), "peak_force": float(info.get("peak_force", np.nan)),
                             "peak_lateral_force": float(info.get("peak_lateral_force", np.nan)),
                             "opening_fraction": float(info.get("opening_fraction", np.nan))})
    env.close()
    wins = sum(successes)
    return {"success": wins / len(seeds), "wins": wins, "episodes": len(seeds), "outcomes": dict(outcomes),
            "peak_force_median": float(np.nanmedian(peaks)), "peak_force_p95": float(np.nanpercentile(peaks, 95)),
            "discounted_return": {g: float(np.mean(v)) for g, v in returns.items()}, "successes": successes,
            "failures": failures}


def main(argv=None) -> int:
    from door_gym.registration import GENTLE_ID_V1 as GENTLE_ID  # the residual runs' results are on v1

    p = argparse.ArgumentParser(prog="python -m experiments.residual_rl.force_brake", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default=GENTLE_ID)
    p.add_argument("--env-kwargs", default="{}", help="JSON dict of gym.make overrides, e.g. '{\"max_force\": 60}'")
    p.add_argument("--seed", type=int, default=20_000, help="first seed (the default range is used by no other report)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--rules", nargs="*", default=["60,20,2", "50,20,0", "60,10,2", "60,20,0", "60,20,2,-0.5"],
                   help="f_stop,width,lead[,k_min] per rule, or one number: a constant speed factor")
    p.add_argument("--presets", nargs="+", default=["default"], choices=PRESETS,
                   help="base-policy presets, each a row (the rules use the first); the first is the paired reference")
    p.add_argument("--failures", action="store_true",
                   help="after the table, one line per failed episode of each row (phase at the end, peak and lateral peak force)")
    a = p.parse_args(argv)
    seeds = range(a.seed, a.seed + a.episodes)
    env_kwargs = json.loads(a.env_kwargs)
    over = f" with overrides `{a.env_kwargs}`" if env_kwargs else ""
    print(f"`python -m experiments.residual_rl.force_brake` on `{a.env}`{over}, seeds {seeds.start}-{seeds.stop - 1}\n")
    print("| policy | success | outcomes | peak force median / p95 [N] | "
          + " | ".join(f"mean return, gamma {g:g}/step" for g in GAMMAS) + " | paired with the first row: won / lost | wall [s] |")
    print("|---|---|---|---|" + "---|" * len(GAMMAS) + "---|---|")
    reference, failed = None, []
    rows = [(preset, None) for preset in a.presets] + [(a.presets[0], tuple(float(x) for x in r.split(","))) for r in a.rules]
    for preset, rule in rows:
        t0 = time.perf_counter()
        r = run(a.env, seeds, rule, env_kwargs, preset)
        if reference is None:
            reference, paired = r["successes"], "-"
        else:
            won = sum(s and not b for s, b in zip(r["successes"], reference))
            lost = sum(b and not s for s, b in zip(r["successes"], reference))
            paired = f"+{won} / -{lost}"
        tag = "" if preset == "default" else f", preset {preset}"
        if rule is None:
            name = f"base policy (c2{tag})"
        elif len(rule) == 1:
            name = f"constant speed factor {rule[0]:g}"
        else:
            name = "brake f_stop {:g} N, width {:g} N, lead {:g}".format(*rule[:3]) + (
                f", k_min {rule[3]:g}" if len(rule) > 3 else "")
        out = ", ".join(f"{k} {v}" for k, v in sorted(r["outcomes"].items()))
        rets = " | ".join(f"{r['discounted_return'][g]:.2f}" for g in GAMMAS)
        if rule is not None and tag:
            name += f" (on the c2{tag} base)"
        print(f"| {name} | {r['wins']}/{r['episodes']} | {out} | {r['peak_force_median']:.0f} / {r['peak_force_p95']:.0f} | "
              f"{rets} | {paired} | {time.perf_counter() - t0:.0f} |", flush=True)
        failed.append((name, r["failures"]))
    if a.failures:
        print("\nFailed episodes (peak lateral: the largest force across the true opening direction):\n")
        print("| policy | seed | family | outcome | step | phase | peak / peak lateral force [N] | opened |")
        print("|---|---|---|---|---|---|---|---|")
        for name, rows_ in failed:
            for f in rows_:
                print(f"| {name} | {f['seed']} | {f['family']} | {f['outcome']} | {f['steps']} | {f['phase']} | "
                      f"{f['peak_force']:.0f} / {f['peak_lateral_force']:.0f} | {f['opening_fraction']:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
