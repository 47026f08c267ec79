"""One seeded episode of a raw-observation policy, and its outcome (the residual-RL experiments' runner)."""

from __future__ import annotations

from typing import Any


def play_episode(env, policy, seed: int, rewards: list | None = None) -> dict[str, Any]:
    """One seeded episode of ``policy`` (``reset()`` and an SB3-style ``predict``) on ``env``;
    returns the last step's ``info`` (and appends every step's reward to ``rewards`` if given)."""
    obs, info = env.reset(seed=seed)
    policy.reset()
    done = False
    while not done:
        action, _ = policy.predict(obs)
        obs, r, terminated, truncated, info = env.step(action)
        if rewards is not None:
            rewards.append(float(r))
        done = terminated or truncated
    return info


def outcome(info: dict[str, Any]) -> str:
    """"success", the env's failure reason, or "timeout"."""
    return "success" if info.get("is_success") else (info.get("failure_reason") or "timeout")
