"""The classical policy on the standard vs the hard distribution (``python -m experiments.residual_rl.hard_baseline [episodes]``)."""

from __future__ import annotations

from typing import Any

from experiments.residual_rl.episodes import outcome, play_episode


def measure_base_policy(env_ids=("door_gym/AnyMechanism-v1", "door_gym/HardAnyMechanism-v1",
                                 "door_gym/GentleAnyMechanism-v1"), episodes: int = 50,
                        seed: int = 10_000, controller: str = "c2") -> dict[str, dict[str, Any]]:
    """Success of ``ClassicalPolicy.for_env(env, controller=controller)`` (bound to each env's force limit) on seeded episodes (seeds ``seed`` ...) per env id:
    {"success_rate", "per_family": {family: [successes, episodes]}, "outcomes": {reason: count}}."""
    import gymnasium as gym

    from policies.classical import ClassicalPolicy

    out = {}
    for env_id in env_ids:
        env = gym.make(env_id)
        pol = ClassicalPolicy.for_env(env, controller=controller)
        fam: dict[str, list[int]] = {}
        outcomes: dict[str, int] = {}
        wins = 0
        for ep in range(episodes):
            info = play_episode(env, pol, seed + ep)
            ok = bool(info.get("is_success"))
            wins += ok
            f = fam.setdefault(info["family"], [0, 0])
            f[0] += ok
            f[1] += 1
            reason = outcome(info)
            outcomes[reason] = outcomes.get(reason, 0) + 1
        out[env_id] = {"success_rate": wins / episodes, "per_family": dict(sorted(fam.items())), "outcomes": outcomes}
    return out


if __name__ == "__main__":  # python -m experiments.residual_rl.hard_baseline [episodes]: base policy, standard vs hard
    import sys

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    res = measure_base_policy(episodes=n)
    ids = list(res)
    fams = sorted({f for r in res.values() for f in r["per_family"]})
    print(f"ClassicalPolicy.for_env(env, controller='c2'), {n} seeded episodes (seeds 10000-{10000 + n - 1}), "
          f"the same seeds for every id\n")
    print("| family | " + " | ".join(f"`{i}`" for i in ids) + " |")
    print("|---|" + "---|" * len(ids))
    for f in fams:
        print(f"| {f} | " + " | ".join("{}/{}".format(*res[i]["per_family"].get(f, [0, 0])) for i in ids) + " |")
    print("| **all** | " + " | ".join(f"**{res[i]['success_rate']:.2f}**" for i in ids) + " |")
    print("| outcomes | " + " | ".join(", ".join(f"{k} {v}" for k, v in sorted(res[i]["outcomes"].items())) for i in ids) + " |")
