"""One seeded episode of a raw-observation policy and its outcome, on the project's episode runner
(:func:`door_gym_lab.episode.play_episode`): the residual-RL experiments' loops."""

from __future__ import annotations

from typing import Any


class _Rewards:
    """Observer of :func:`door_gym_lab.episode.play_episode`: appends every step's reward to ``out``."""

    def __init__(self, out: list) -> None:
        self.out = out

    def on_reset(self, env, obs, info) -> None:
        pass

    def on_step(self, env, step) -> None:
        self.out.append(step.reward)

    def on_end(self, outcome) -> None:
        pass


def play_episode(env, policy, seed: int, rewards: list | None = None) -> dict[str, Any]:
    """One seeded episode of ``policy`` on ``env`` through the runner (one placement attempt, the
    policy's action passed as it is); returns the last step's ``info`` (and appends every step's
    reward to ``rewards`` if given)."""
    from door_gym_lab.episode import play_episode as run

    observers = (_Rewards(rewards),) if rewards is not None else ()
    return dict(run(env, policy, seed, observers, reset_attempts=1, action_dtype=None).final_info)


def outcome(info: dict[str, Any]) -> str:
    """The runner's outcome of an episode that ran, from its last ``info``: "success", the env's
    failure reason, or "not_opened" (:func:`door_gym_lab.episode.classify`)."""
    from door_gym_lab.episode import classify

    return classify(bool(info.get("is_success")), env_reason=info.get("failure_reason"))
