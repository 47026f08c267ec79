"""The one episode runner of door_gym_lab and its outcome vocabulary.

:func:`play_episode` runs one seeded episode of a policy on an env and returns an
:class:`EpisodeOutcome`; what a caller wants to record along the way (per-iteration series, wall
clearances, rewards) it gets from *observers* (:class:`EpisodeObserver`). The evaluation
(``door_gym_lab.evaluate.run_episode``), training-time evaluation, baselines and tests all run their
episodes through it, so that every one of them resets, steps and names its outcomes the same way::

    from door_gym_lab.episode import play_episode
    outcome = play_episode(env, ClassicalPolicy.for_env(env), seed=3)
    outcome.outcome, outcome.success, outcome.steps, outcome.final_info

The policy is either SB3-style, ``predict(obs, state=None, episode_start=None, deterministic=True)
-> (action, state)`` (used when present), or ``act(obs, info) -> action``. ``reset()`` is called
after every successful env reset, then ``set_wall_map(info["wall_map"])`` (the robot's map of the
walls; None without walls), when the policy has them.

Outcomes (:data:`OUTCOMES`, one vocabulary for every episode of the project):

* ``"success"``: the env reported ``is_success`` (and the policy did not fail).
* the env's failure reasons (:data:`door_gym.env.FAILURE_REASONS`): ``"grasp_lost"``,
  ``"base_collision"``, ``"excessive_force"``, ``"excessive_speed"``, ``"physics_unstable"``.
* ``"not_opened"``: the episode ended without success and without an env failure, that is the
  env's step limit (``truncated``) or ``max_steps`` of :func:`play_episode`. (Other loops used to
  call it ``"timeout"``; ``"ok"`` was their name for ``"success"``.)
* ``"policy_error"``: the policy raised (or returned an action of the wrong size); the episode
  stops there and the error text is in :attr:`EpisodeOutcome.error`.
* ``"reset_failed"``: no feasible placement in :data:`RESET_ATTEMPTS` attempts (not a run).
* ``"infeasible_qp"``: a failed run whose policy reported a failed QP in its diagnostics. The
  runner never returns it; the evaluation assigns it (:func:`classify` with ``policy_failure``)
  because it reads the classical policy's diagnostics.

A record's ``failure_reason`` is ``None`` for a success and the outcome otherwise
(:attr:`EpisodeOutcome.failure_reason`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from door_gym.env import FAILURE_REASONS as ENV_FAILURE_REASONS

SUCCESS = "success"
NOT_OPENED = "not_opened"
POLICY_ERROR = "policy_error"
RESET_FAILED = "reset_failed"
INFEASIBLE_QP = "infeasible_qp"
#: Every way a run can fail: the env's reasons, then the evaluation's and the runner's own.
FAILURE_REASONS: tuple[str, ...] = ENV_FAILURE_REASONS + (INFEASIBLE_QP, NOT_OPENED, POLICY_ERROR, RESET_FAILED)
#: The outcome vocabulary (see the module docstring).
OUTCOMES: frozenset[str] = frozenset((SUCCESS, *FAILURE_REASONS))

RESET_ATTEMPTS = 5
"""Placement attempts per episode: when ``reset`` finds no feasible placement for the episode seed,
the runner retries with seeds derived from it (the same for every policy, so all policies still
start from the same configuration); after that the run counts as "reset_failed" (not a run)."""


def reset_seed(seed: int, attempt: int) -> int:
    """The env seed of placement attempt ``attempt`` (0: the episode seed itself)."""
    if attempt == 0:
        return int(seed)
    return int(np.random.SeedSequence([int(seed), 0x726573, int(attempt)]).generate_state(1, dtype=np.uint32)[0])


def classify(success: bool, error: str | None = None, env_reason: str | None = None,
             policy_failure: str | None = None) -> str:
    """The outcome of an ended episode: ``"success"``; else ``"policy_error"`` when the policy raised
    (``error``); else ``policy_failure`` when given (the evaluation's ``"infeasible_qp"``); else the
    env's failure reason; else ``"not_opened"``."""
    if success and error is None:
        return SUCCESS
    if error is not None:
        return POLICY_ERROR
    if policy_failure:
        return policy_failure
    if env_reason:
        return str(env_reason)
    return NOT_OPENED


@dataclass(frozen=True)
class Step:
    """One control step, as the observers see it."""

    index: int
    """0 for the first step after the reset."""
    obs_before: Any
    """The observation the policy acted on (and ``info_before`` the info that came with it)."""
    info_before: Mapping[str, Any]
    action: np.ndarray
    obs: Any
    """The observation after the step."""
    reward: float
    terminated: bool
    truncated: bool
    info: Mapping[str, Any]
    """The info after the step."""
    diagnostics: Mapping[str, Any] | None
    """The policy's ``diagnostics`` after its call, or ``info["policy_diagnostics"]`` when the policy
    has none (the convention for wrappers that run a policy inside)."""
    policy_s: float
    """Wall-clock time of the policy call [s]."""


@dataclass(frozen=True)
class EpisodeOutcome:
    """What :func:`play_episode` returns."""

    outcome: str
    """One of :data:`OUTCOMES`."""
    steps: int = 0
    terminated: bool = False
    truncated: bool = False
    """The env's flags at the last step (``truncated`` is also True when ``max_steps`` ended it)."""
    error: str | None = None
    """``"Type: message"`` of a policy error, or the last placement error of a failed reset."""
    env_seed: int | None = None
    """The seed of the reset that worked (:func:`reset_seed`)."""
    reset_attempts: int = 0
    episode_return: float = 0.0
    """Sum of the rewards."""
    reset_info: Mapping[str, Any] = field(default_factory=dict)
    final_obs: Any = None
    final_info: Mapping[str, Any] = field(default_factory=dict)
    """The info of the last step (of the reset when no step was made)."""
    reset_wall_s: float = float("nan")
    """Wall-clock time from the first reset attempt to the successful reset [s]."""
    wall_s: float = float("nan")
    """Wall-clock time of the stepping loop, observers included [s]."""

    @property
    def success(self) -> bool:
        return self.outcome == SUCCESS

    @property
    def failure_reason(self) -> str | None:
        """None for a success, the outcome otherwise (the records' ``failure_reason``)."""
        return None if self.success else self.outcome

    @property
    def env_failure_reason(self) -> str | None:
        return self.final_info.get("failure_reason")


class EpisodeObserver:
    """Base of the observers of :func:`play_episode` (every hook optional; these do nothing).

    Calls, in order: ``on_reset`` once after the successful reset (after the policy's ``reset`` and
    ``set_wall_map``), ``on_step`` after every env step, ``on_end`` once with the outcome (also after
    a failed reset, without ``on_reset``). Observers only read: they must not step the env."""

    def on_reset(self, env, obs, info: Mapping[str, Any]) -> None:
        pass

    def on_step(self, env, step: Step) -> None:
        pass

    def on_end(self, outcome: EpisodeOutcome) -> None:
        pass


def _policy_call(policy) -> Callable[[Any, Mapping, Any, bool, bool], tuple[Any, Any]]:
    """``(obs, info, state, first, deterministic) -> (action, state)`` for either policy style."""
    if hasattr(policy, "predict"):
        def call(obs, info, state, first, deterministic):
            return policy.predict(obs, state=state, episode_start=np.array([first]), deterministic=deterministic)
    elif hasattr(policy, "act"):
        def call(obs, info, state, first, deterministic):
            return policy.act(obs, info), state
    else:
        raise TypeError(f"{type(policy).__name__} has neither predict() nor act()")
    return call


def _reset(env, seed: int, options, attempts: int, make_env):
    """-> (env, obs, info, env_seed, attempts used, None) or (env, None, None, None, attempts, error)."""
    error = None
    for attempt in range(attempts):
        env_seed = reset_seed(seed, attempt)
        opts = options(env_seed) if callable(options) else options
        try:
            obs, info = env.reset(seed=env_seed, options=opts)
            return env, obs, info, env_seed, attempt + 1, None
        except RuntimeError as err:  # the env found no feasible placement for this seed
            error = str(err)
            if make_env is not None and attempt + 1 < attempts:
                env.close()
                env = make_env()  # a fresh env: gymnasium's checkers keep state across a failed reset
    return env, None, None, None, attempts, error


def play_episode(env, policy, seed: int, observers: Sequence[EpisodeObserver] = (),
                 options: Mapping[str, Any] | Callable[[int], Mapping[str, Any] | None] | None = None,
                 max_steps: int | None = None, *, deterministic: bool = True, action_dtype: Any = np.float32,
                 reset_attempts: int = RESET_ATTEMPTS, make_env: Callable[[], Any] | None = None,
                 close: bool = False) -> EpisodeOutcome:
    """Run one episode of ``policy`` on ``env`` from ``reset(seed=seed)`` until the env ends it
    (terminated or truncated), ``max_steps`` steps, or a policy error; return its outcome.

    ``options``: the reset options, or a function of the attempt's env seed returning them (e.g. a
    misalignment drawn from it). A reset that raises ``RuntimeError`` (no feasible placement) is
    retried with :func:`reset_seed` ``(seed, attempt)`` up to ``reset_attempts`` times, on a fresh env
    from ``make_env()`` when given (the old one is closed) or on ``env`` itself; after that the
    outcome is ``"reset_failed"``. ``action_dtype``: what the policy's action is cast to before
    ``env.step`` (None: as the policy returns it); ``deterministic`` goes to ``predict``. ``close``:
    close the env at the end (the one in use: with
    ``make_env`` it may not be ``env``). Never raises for a policy's exception (``"policy_error"``)
    nor a failed placement; an exception of the env's ``step`` propagates."""
    if reset_attempts < 1:
        raise ValueError(f"reset_attempts must be >= 1, got {reset_attempts}")
    if max_steps is not None and max_steps < 0:
        raise ValueError(f"max_steps must be None or >= 0, got {max_steps}")
    call = _policy_call(policy)
    t0 = time.perf_counter()
    env, obs, info, env_seed, attempts, error = _reset(env, seed, options, reset_attempts, make_env)
    if env_seed is None:
        outcome = EpisodeOutcome(RESET_FAILED, error=error, reset_attempts=attempts)
        if close:
            env.close()
        for o in observers:
            o.on_end(outcome)
        return outcome
    reset_wall = time.perf_counter() - t0
    if hasattr(policy, "reset"):
        policy.reset()
    if hasattr(policy, "set_wall_map"):  # the robot's map of the walls (None without walls)
        policy.set_wall_map(info.get("wall_map"))
    for o in observers:
        o.on_reset(env, obs, info)
    reset_info, last_info = info, info
    state, n, ret, error = None, 0, 0.0, None
    terminated = truncated = False
    t_loop = time.perf_counter()
    while max_steps is None or n < max_steps:
        try:
            t = time.perf_counter()
            action, state = call(obs, info, state, n == 0, deterministic)
            policy_s = time.perf_counter() - t
            action = np.asarray(action, dtype=action_dtype).reshape(env.action_space.shape)
        except Exception as err:  # noqa: BLE001 - a crashing policy is a failed run, not a crashed study
            error = f"{type(err).__name__}: {err}"
            break
        diag = getattr(policy, "diagnostics", None)
        obs_before, info_before = obs, info
        obs, reward, terminated, truncated, info = env.step(action)
        if diag is None:
            diag = info.get("policy_diagnostics")  # convention for wrappers that run a policy inside
        last_info = info
        ret += float(reward)
        step = Step(n, obs_before, info_before, action, obs, float(reward), bool(terminated), bool(truncated), info,
                    diag, policy_s)
        n += 1
        for o in observers:
            o.on_step(env, step)
        if terminated or truncated:
            break
    else:
        truncated = True  # max_steps
    wall = time.perf_counter() - t_loop
    success = bool(last_info.get("is_success", False))
    outcome = EpisodeOutcome(classify(success, error, last_info.get("failure_reason")), steps=n,
                             terminated=bool(terminated), truncated=bool(truncated), error=error, env_seed=env_seed,
                             reset_attempts=attempts, episode_return=ret, reset_info=reset_info, final_obs=obs,
                             final_info=last_info, reset_wall_s=reset_wall, wall_s=wall)
    if close:
        env.close()
    for o in observers:
        o.on_end(outcome)
    return outcome
