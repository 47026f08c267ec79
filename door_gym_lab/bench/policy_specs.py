"""What ``door-gym-bench --policy SPEC`` accepts, turned into the evaluation's ``PolicySpec``.

| SPEC | policy |
|---|---|
| ``classical``, ``classical:c4``, ``classical:thesis``, ``classical:thesis:c4`` | ``ClassicalPolicy`` with a ``ClassicalPolicyConfig`` preset ("default" if omitted) and controller (c2 if omitted) |
| ``oracle`` | ``door_gym.oracle.OraclePolicy`` (privileged: reads ``info``) |
| ``random`` | uniform random actions in [-1, 1], seeded by each episode's env seed |
| ``idle`` | zero actions |
| ``RUN_DIR`` or ``RUN_DIR/model.zip`` | an agent trained by ``door_gym_lab.train_residual`` (residual or from scratch; it has a ``config.json``), its base policy bound to the scored env |
| ``PATH.zip`` | a Stable-Baselines3 model of any algorithm (PPO, SAC, TD3, A2C, DDPG); its observation format and action mode are read from the model's spaces (41-value ``Box``: ``flat_obs=True``; ``Dict``: the ``Dict`` observation; 9 actions: ``action_mode="ee_velocity"``, 10: the joint mode); a ``vecnormalize.pkl`` beside it is applied |
| ``module:callable`` | a factory returning an object with ``predict(obs, state, episode_start, deterministic)`` or ``act(obs, info)`` |

:func:`resolve_policy` returns the spec and the env overrides the policy needs (the SB3 model's
observation format and action mode); an unknown form, a missing file or spaces that match no
door_gym action/observation layout are a ``ValueError`` naming it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from door_gym.layout import OBS_SIZE
from door_gym_lab.names import CONTROLLERS
from door_gym_lab.specs import PolicySpec

#: SB3 algorithms tried, in this order, to load a zip.
SB3_ALGORITHMS = ("PPO", "SAC", "TD3", "A2C", "DDPG")


class _EpisodeSeeded(gym.Wrapper):
    """Reseeds its policy's generator from every ``reset(seed=...)`` (the runner always passes one)."""

    def __init__(self, env, policy) -> None:
        super().__init__(env)
        self._policy = policy

    def reset(self, *, seed=None, options=None):
        self._policy.reseed(seed)
        return self.env.reset(seed=seed, options=options)


class RandomPolicy:
    """Uniform random actions in the env's action space, reproducible per episode (seeded by the
    episode's env seed through :meth:`wrap_env`)."""

    def __init__(self) -> None:
        self._space = None
        self._rng = np.random.default_rng(0)

    def wrap_env(self, env):
        self._space = env.action_space
        return _EpisodeSeeded(env, self)

    def reseed(self, seed) -> None:
        self._rng = np.random.default_rng(np.random.SeedSequence([0x4A4D, 0 if seed is None else int(seed)]))

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        lo, hi = self._space.low, self._space.high
        return self._rng.uniform(lo, hi).astype(np.float32), state


class IdlePolicy:
    """Zero actions (the robot holds still)."""

    def __init__(self) -> None:
        self._shape = None

    def wrap_env(self, env):
        self._shape = env.action_space.shape
        return env

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros(self._shape, np.float32), state


def random_policy() -> RandomPolicy:
    return RandomPolicy()


def idle_policy() -> IdlePolicy:
    return IdlePolicy()


class SB3Policy:
    """A saved SB3 model on raw door_gym observations (with its ``VecNormalize`` statistics if saved)."""

    def __init__(self, path: str) -> None:
        self.model = load_sb3(path)
        self._norm = None
        stats = Path(path).with_name("vecnormalize.pkl")
        if stats.exists():
            import pickle

            with open(stats, "rb") as fh:
                self._norm = pickle.load(fh)  # a VecNormalize without its venv: only its statistics are used
            self._norm.training = False

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        if self._norm is not None:
            obs = self._norm.normalize_obs(obs[None] if not isinstance(obs, dict) else {k: v[None] for k, v in obs.items()})
            action, _ = self.model.predict(obs, deterministic=deterministic)
            return action[0], state
        return self.model.predict(obs, deterministic=deterministic)[0], state


def load_sb3(path: str):
    """The SB3 model in ``path`` (the first of :data:`SB3_ALGORITHMS` that loads it)."""
    import stable_baselines3 as sb3

    errors = []
    for name in SB3_ALGORITHMS:
        try:
            return getattr(sb3, name).load(path, device="cpu")
        except Exception as err:  # noqa: BLE001 - try the next algorithm
            errors.append(f"{name}: {type(err).__name__}")
    raise ValueError(f"--policy {path!r}: not a Stable-Baselines3 model of {SB3_ALGORITHMS} ({'; '.join(errors)})")


def sb3_policy(path: str) -> SB3Policy:
    return SB3Policy(path)


def sb3_env_kwargs(path: str) -> dict[str, Any]:
    """The env overrides that give a saved SB3 model its observation format and action mode."""
    from gymnasium import spaces

    model = load_sb3(path)
    obs, act = model.observation_space, model.action_space
    kwargs: dict[str, Any] = {}
    if isinstance(obs, spaces.Box) and obs.shape == (OBS_SIZE,):
        kwargs["flat_obs"] = True
    elif not isinstance(obs, spaces.Dict):
        raise ValueError(f"--policy {path!r}: its observation space {obs} is neither door_gym's flat Box ({OBS_SIZE},) "
                         f"nor a Dict")
    if not isinstance(act, spaces.Box) or act.shape not in ((9,), (10,)):
        raise ValueError(f"--policy {path!r}: its action space {act} is neither door_gym's joint mode Box(10,) "
                         "nor its ee mode Box(9,)")
    if act.shape == (9,):
        kwargs["action_mode"] = "ee_velocity"
    return kwargs


class ResidualRunPolicy:
    """An agent trained by ``door_gym_lab.train_residual`` (a run directory, or its ``model.zip``) on
    raw observations, its base policy bound to the **scored** env (its control period and force
    limit, ``make_base_policy(config, env)``), not to the training env's."""

    def __init__(self, path: str) -> None:
        from door_gym_lab.train_residual import load_agent

        self.agent = load_agent(path)

    def wrap_env(self, env):
        from door_gym_lab.train_residual.envs import make_base_policy

        if self.agent.residual:
            self.agent.base_policy = make_base_policy(self.agent.config, env)
        return env

    def reset(self) -> None:
        self.agent.reset()

    def set_wall_map(self, wall_map, env_index: int = 0) -> None:
        self.agent.set_wall_map(wall_map, env_index)

    @property
    def diagnostics(self):
        return self.agent.diagnostics

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.agent.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)


def residual_policy(path: str) -> ResidualRunPolicy:
    return ResidualRunPolicy(path)


def _training_run(path: Path) -> bool:
    """A ``door_gym_lab.train_residual`` run: a directory with ``config.json``, or a zip with one beside it or one level up."""
    if path.is_dir():
        return (path / "config.json").is_file()
    return (path.parent / "config.json").is_file() or (path.parent.parent / "config.json").is_file()


def resolve_policy(spec: str) -> tuple[PolicySpec, dict[str, Any]]:
    """``--policy SPEC`` (see the module docstring) -> (the evaluation's ``PolicySpec``, env overrides)."""
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"--policy must be a non-empty string, got {spec!r}")
    head, _, rest = spec.partition(":")
    if head == "classical":
        preset, controller = "default", "c2"
        for part in (p for p in rest.split(":") if p):
            if part in CONTROLLERS:
                controller = part
            else:
                preset = part
        from policies.config import ClassicalPolicyConfig

        if preset != "default" and not callable(getattr(ClassicalPolicyConfig, preset, None)):
            raise ValueError(f"--policy {spec!r}: unknown ClassicalPolicyConfig preset {preset!r}")
        label = "classical" + ("" if preset == "default" else f"-{preset}") + f"-{controller}"
        return PolicySpec(kind="classical", label=label, controller=controller, preset=preset), {}
    if spec == "oracle":
        return PolicySpec(kind="oracle", label="oracle", controller=None), {}
    if spec in ("random", "idle"):
        return PolicySpec(kind="factory", label=spec, controller=None,
                          factory=f"door_gym_lab.bench.policy_specs:{spec}_policy"), {}
    path = Path(spec)
    if (path.is_dir() or spec.endswith(".zip")) and path.exists() and _training_run(path):
        label = (path if path.is_dir() else path.parent).name
        return (PolicySpec(kind="factory", label=label, controller=None,
                           factory="door_gym_lab.bench.policy_specs:residual_policy", factory_args=(str(path.resolve()),)), {})
    if spec.endswith(".zip"):
        if not path.is_file():
            raise ValueError(f"--policy {spec!r}: no such file")
        return (PolicySpec(kind="factory", label=path.parent.name or path.stem, controller=None,
                           factory="door_gym_lab.bench.policy_specs:sb3_policy", factory_args=(str(path.resolve()),)),
                sb3_env_kwargs(str(path)))
    if ":" in spec and head and rest:
        return PolicySpec(kind="factory", label=rest.split(".")[-1], controller=None, factory=spec), {}
    raise ValueError(f"--policy {spec!r} is none of: classical[:PRESET][:CONTROLLER], oracle, random, idle, "
                     "a train_residual run directory, PATH.zip (an SB3 model), module:callable")


def env_kwargs_json(suite_kwargs: str, policy_kwargs: dict[str, Any]) -> str:
    """The suite's overrides plus the policy's (the policy's observation/action format), as JSON."""
    merged = {**json.loads(suite_kwargs), **policy_kwargs}
    return json.dumps(merged, sort_keys=True)
