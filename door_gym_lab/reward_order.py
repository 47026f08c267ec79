"""The reward's order, measured: the classical policy > idle (0) > a slam, per family and action mode.

``python -m door_gym_lab.reward_order [--seeds 3] [--out docs/reward_order.md]`` plays, on every
family's id of the current version (v3) and in both action modes, three policies from the same seeded resets:

* ``classical``: the classical pipeline (``ClassicalPolicy``, c2); in the ee mode its joint-velocity
  action is turned into the ee action that makes the same hand and base motion
  (``EEVelocityAction.from_joint_command``);
* ``idle``: the zero action;
* ``slam``: the classical action x30, clipped to the action box (in the ee mode: the ee action of the
  classical motion x30, clipped): the same direction at full speed.

The reward's design (``door_gym.config.RewardConfig``): progress pays 10 for a full opening and the
success bonus 10, while any failure costs 5; a slam buys the progress up to the moment it trips a
limit, which is less than the failure it ends in, so its return is negative; idling earns and
costs nothing.

The ee mode is measured twice: with its default limits (0.1 m/s, 0.5 rad/s, base 0.1 m/s), where
+-1 is the thesis's pull speed and a saturated command cannot slam (it opens like the classical
policy: the action box is the safe envelope that keeps uniform random actions alive), and with
:data:`FAST_EE` limits, where a saturated command exceeds the handle's speed limit as in the joint
mode: there the reward ranks the slam below idling again.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import door_gym
from door_gym.registration import ANY_STEM, ENV_IDS, VERSION

POLICIES = ("classical", "idle", "slam")
#: The ee mode's limits raised to where a saturated command can slam (0.6 m/s > the handle's 0.5 m/s
#: limit; the base's and the angular limits raised alike, within RobotConfig's).
FAST_EE = {"max_linear_speed": 0.6, "max_angular_speed": 1.5, "max_base_speed": 0.6, "max_base_yaw_rate": 1.0}
#: Row label -> (action mode, env kwargs).
MODES: dict[str, tuple[str, dict]] = {
    "joint_velocity": ("joint_velocity", {}),
    "ee_velocity": ("ee_velocity", {}),
    "ee_velocity, fast limits": ("ee_velocity", FAST_EE),
}
SLAM_GAIN = 30.0


class _ModePolicy:
    """The row's policy in ``mode``: "idle" (zero actions), "classical" (``ClassicalPolicy`` bound to
    the joint-velocity id, its command mapped to ``mode``) or "slam" (that command x ``SLAM_GAIN``, clipped)."""

    def __init__(self, env, env_id: str, mode: str, policy: str, **kwargs) -> None:
        from policies import ClassicalPolicy

        self.base, self.mode, self.policy, self.shape = env.unwrapped, mode, policy, env.action_space.shape
        self.classical = ClassicalPolicy.for_env(gym.make(env_id, **kwargs)) if policy != "idle" else None

    def reset(self) -> None:
        if self.classical is not None:
            self.classical.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        if self.classical is None:
            return np.zeros(self.shape), state
        joint_action, _ = self.classical.predict(_joint_obs(obs))
        action = self.base._action.from_joint_command(self.base, joint_action) if self.mode == "ee_velocity" else joint_action
        if self.policy == "slam":
            action = np.clip(SLAM_GAIN * np.asarray(action, float), -1.0, 1.0)
        return action, state


def episode_return(env_id: str, mode: str, policy: str, seed: int, **kwargs) -> tuple[float, dict]:
    """Undiscounted return of one episode and its last info."""
    from door_gym_lab.episode import play_episode

    env = gym.make(env_id, action_mode=mode, **kwargs)
    outcome = play_episode(env, _ModePolicy(env, env_id, mode, policy, **kwargs), seed, reset_attempts=1,
                           action_dtype=None, close=True)
    return outcome.episode_return, outcome.final_info


def _joint_obs(obs):
    return obs  # the observation is the same in both modes (the classical policy reads it as is)


def measure(seeds: int = 3, seed0: int = 0, modes=tuple(MODES), families=None) -> dict:
    """{mode label: {family: {policy: mean return}}} over ``seeds`` seeded episodes."""
    fams = [f for f in ENV_IDS if f != ANY_STEM] if families is None else families
    out: dict = {}
    for label in modes:
        mode, kwargs = MODES[label]
        out[label] = {}
        for stem in fams:
            env_id = f"door_gym/{stem}-{VERSION}"
            out[label][stem] = {p: float(np.mean([episode_return(env_id, mode, p, seed0 + s, **kwargs)[0]
                                                  for s in range(seeds)])) for p in POLICIES}
            print(label, stem, {k: round(v, 2) for k, v in out[label][stem].items()}, flush=True)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--out", default="docs/reward_order.md")
    args = ap.parse_args(argv)
    res = measure(args.seeds, args.seed0)
    lines = [f"Measured {time.strftime('%Y-%m-%d %H:%M')} by `python -m door_gym_lab.reward_order --seeds {args.seeds}` "
             f"(seeds {args.seed0}-{args.seed0 + args.seeds - 1}, {VERSION} ids): mean undiscounted return.", "",
             "| action mode | family | classical | idle | slam (x30) | order holds |", "|---|---|---|---|---|---|"]
    for mode, per in res.items():
        for stem, r in per.items():
            ok = r["classical"] > r["idle"] > r["slam"]
            lines.append(f"| {mode} | {stem} | {r['classical']:.2f} | {r['idle']:.2f} | {r['slam']:.2f} | {'yes' if ok else 'NO'} |")
    lines += ["", "Fast limits: " + ", ".join(f"`{k}={v}`" for k, v in FAST_EE.items()) + ". With the default ee limits a "
              "saturated command is the thesis's pull speed, so the x30 'slam' there is a fast, controlled opening "
              "(docs/environment.md, action modes)."]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
