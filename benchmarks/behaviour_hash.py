"""A hash of what the registered envs do, to show that a change is behaviour-neutral.

Usage: ``python -m benchmarks.behaviour_hash [--ids Drawer,RoomDoor] [--out FILE] [--compare FILE]``.

For every registered v1/v2/v3 id (or those whose name contains one of ``--ids``): 40 seeded resets
(the state after placement and the bodies' inertias) and a 60-step rollout of small random actions
with resets, in the joint mode, and for v2 and v3 ids 5 resets and the same rollout in the ee mode; the
states', observations', rewards' and infos' bytes (every key and value) are hashed per id. Same code behaviour, same hashes, bit for bit, on
the same machine type and library versions (MuJoCo's arithmetic may differ on other CPUs, so this
is a tool for a change, not a test). ``--compare`` reads an earlier ``--out`` file and lists the ids
whose hash changed (exit status 1 if any).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import warnings

import gymnasium as gym
import numpy as np

import door_gym  # noqa: F401


def registered_ids(contains: list[str] | None = None) -> list[str]:
    from gymnasium.envs.registration import registry

    ids = sorted(i for i in registry if i.startswith("door_gym/") and i.rsplit("-", 1)[-1] in ("v1", "v2", "v3"))
    return [i for i in ids if not contains or any(c in i for c in contains)]


def _update(h, value) -> None:
    """Feed ``value`` (an observation, an info, nested dicts of arrays, numbers, strings) into ``h``."""
    h.update(type(value).__name__.encode())  # a float turned np.float64 (or a list a tuple) shows
    if isinstance(value, dict):
        h.update(str(len(value)).encode())
        for key in sorted(value):
            h.update(str(key).encode())
            _update(h, value[key])
    elif isinstance(value, (tuple, list)):
        h.update(str(len(value)).encode())  # nesting shows: [[a], b] is not [[a, b]]
        for item in value:
            _update(h, item)
    elif isinstance(value, np.ndarray):
        h.update(str(value.dtype).encode() + str(value.shape).encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, (float, np.floating)):
        h.update(np.float64(value).tobytes())
    else:
        h.update(repr(value).encode())


def id_hash(env_id: str) -> str:
    has_modes = not env_id.endswith("-v1")  # the action modes exist from v2 on
    modes = ("joint_velocity", "ee_velocity") if has_modes else ("joint_velocity",)
    h = hashlib.sha256()
    for mode in modes:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # v1 ids are "out of date"
            env = gym.make(env_id, action_mode=mode) if has_modes else gym.make(env_id)
        rng = np.random.default_rng(0)
        for seed in range(40 if mode == "joint_velocity" else 5):
            _, info = env.reset(seed=seed)
            u = env.unwrapped
            for a in (u.data.qpos, u.data.qvel, u.model.body_inertia, np.asarray(info.get("reset_tries", 0))):
                h.update(np.ascontiguousarray(a).tobytes())
        _update(h, env.reset(seed=123))
        for k in range(60):
            obs, reward, term, trunc, info = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
            h.update(env.unwrapped.data.qpos.tobytes())
            h.update(np.float64(reward).tobytes())
            _update(h, (obs, info))
            if term or trunc:
                _update(h, env.reset(seed=1000 + k))
        env.close()
    return h.hexdigest()[:12]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ids", default="", help="comma-separated parts of id names (default: every v1/v2/v3 id)")
    ap.add_argument("--out", default="", help="write the hashes as JSON to this file")
    ap.add_argument("--compare", default="", help="an earlier --out file: list the ids whose hash changed")
    args = ap.parse_args(argv)
    ids = registered_ids([c for c in args.ids.split(",") if c])
    hashes = {}
    for i in ids:
        hashes[i] = id_hash(i)
        print(f"{i:40s} {hashes[i]}", flush=True)
    total = hashlib.sha256("".join(hashes[k] for k in sorted(hashes)).encode()).hexdigest()[:12]
    print(f"{len(hashes)} ids; all together {total}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"ids": hashes, "total": total}, f, indent=1)
    if args.compare:
        with open(args.compare) as f:
            before = json.load(f)["ids"]
        changed = [i for i in hashes if i in before and before[i] != hashes[i]]
        new = [i for i in hashes if i not in before]
        print("changed:", ", ".join(changed) if changed else "none", f"({len([i for i in hashes if i in before])} compared"
              + (f"; {len(new)} ids not in the earlier file" if new else "") + ")")
        sys.exit(1 if changed else 0)


if __name__ == "__main__":
    main()
