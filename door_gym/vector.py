"""Vectorized door_gym envs for RL: Gymnasium's ``AsyncVectorEnv`` with each worker on its own CPU.

Gymnasium's ``AsyncVectorEnv`` steps its workers in lock-step: the main process sends every
worker its action, each steps, and the vector step ends when the slowest has sent its result. On
a machine with few cores the kernel's scheduler often wakes two workers on the same CPU (it
places a woken process near the one that woke it), and then they step one after the other; on
this project's 2-core VM the second worker started its step 0.36-0.55 ms after the first, against
0.13 ms with each worker pinned to a CPU (``python -m benchmarks.rl_speed`` times it). Pinning
changes no numbers of the episodes, only where the workers run::

    import gymnasium as gym
    import door_gym
    from door_gym.vector import pinned_worker

    envs = gym.make_vec("door_gym/Drawer-v2", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"worker": pinned_worker},
                        action_mode="ee_velocity", flat_obs=True, step_info="minimal")

Worker ``i`` runs on the ``i``-th (modulo their number) of the CPUs the main process may use
(``os.sched_getaffinity``), so with as many workers as CPUs each has one to itself. Use it where
the workers are the machine's main load: a pinned worker shares its CPU with whatever else runs
there, and the kernel will not move it to an idle one. Where the platform cannot pin (no
``os.sched_setaffinity``: macOS, Windows) the worker runs unpinned. ``step_info="minimal"`` is the
other half of a fast vector step: every step's info is pickled, sent and merged by the main
process, and the default (ground-truth) info has 18 keys, the minimal one 3.
"""

from __future__ import annotations

import os
from typing import Any, Callable


def pin_to_cpu(index: int) -> int | None:
    """Pin the calling process to the ``index``-th (modulo their number) of the CPUs it may run on.

    Returns that CPU's number, or None where the platform has no ``os.sched_setaffinity``."""
    if not isinstance(index, int) or isinstance(index, bool) or index < 0:
        raise ValueError(f"index must be a non-negative int (a worker's index), got {index!r}")
    if not (hasattr(os, "sched_getaffinity") and hasattr(os, "sched_setaffinity")):
        return None
    cpus = sorted(os.sched_getaffinity(0))
    cpu = cpus[index % len(cpus)]
    os.sched_setaffinity(0, {cpu})
    return cpu


def pinned_worker(index: int, env_fn: Callable[[], Any], pipe: Any, parent_pipe: Any, shared_memory: Any,
                  error_queue: Any, autoreset_mode: Any, semaphore: Any = None) -> None:
    """An ``AsyncVectorEnv`` worker (its ``worker=`` argument, the signature of Gymnasium's own)
    that first pins its process to one CPU (:func:`pin_to_cpu` of its index), then runs Gymnasium's
    worker unchanged: the same commands, autoreset, shared memory and errors."""
    from gymnasium.vector.async_vector_env import _async_worker

    pin_to_cpu(index)
    _async_worker(index, env_fn, pipe, parent_pipe, shared_memory, error_queue, autoreset_mode, semaphore)
