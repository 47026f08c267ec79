"""Vectorized door_gym envs for RL: Gymnasium's ``AsyncVectorEnv`` with each worker on its own CPU.

Gymnasium's ``AsyncVectorEnv`` steps its workers in lock-step: the main process sends every
worker its action, each steps, and the vector step ends when the slowest has sent its result. On
a machine with few cores the kernel's scheduler may wake a worker on a CPU that is still busy
(it places a woken process near the one that woke it). On this project's 2-core VM worker 1 (sent
its action second) started its step 0.32-0.57 ms after the main process began sending, against
0.14-0.22 ms with each worker pinned to a CPU, and both workers started on the same CPU on 12-18 %
of the vector steps (0 % pinned; ``python -m benchmarks.rl_speed``, benchmarks/results/v2/run12
to run14). Pinning changes no numbers of the episodes, only where the workers run::

    import gymnasium as gym
    import door_gym
    from door_gym.vector import pinned_worker

    envs = gym.make_vec("door_gym/Drawer-v2", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"worker": pinned_worker},
                        action_mode="ee_velocity", flat_obs=True, step_info="minimal")

Worker ``i`` runs on the ``(first_cpu + i)``-th (modulo their number) of the CPUs the process
that starts it may use (``os.sched_getaffinity``; with the ``forkserver`` context, the forkserver's),
so with as many workers as CPUs each has one to itself. A second vector env in the same machine
(an evaluation env, another run) starts at CPU 0 too unless given another start:
``vector_kwargs={"worker": PinnedWorker(first_cpu=2)}`` (``pinned_worker`` is ``PinnedWorker()``).
Use it where the workers are the machine's main load: a pinned worker shares its CPU with
whatever else runs there, and the kernel will not move it to an idle one. Where the platform cannot pin (no
``os.sched_setaffinity``: macOS, Windows) or refuses to (a sandbox), the worker runs unpinned (the
latter with a warning). ``step_info="minimal"`` is the other half of a fast vector step: every
step's info is pickled, sent and merged by the main process, and the default (ground-truth) info
has 18 keys, the minimal one 3.
"""

from __future__ import annotations

import inspect
import operator
import os
import warnings
from dataclasses import dataclass
from typing import Any, Callable


def _non_negative_int(name: str, value) -> int:
    try:
        number = operator.index(value)
    except TypeError:
        number = None
    if isinstance(value, bool) or number is None or number < 0:
        raise ValueError(f"{name} must be a non-negative int, got {value!r}")
    return number


def set_process_affinity(cpus) -> None:
    """Let every thread of the calling process run on ``cpus`` (CPU numbers) only (Linux).

    On Linux an affinity is a thread's: the calling thread is set with ``os.sched_setaffinity(0,
    ...)``, the others (numpy's BLAS pool under the spawn and forkserver contexts) through
    ``/proc/self/task``; threads started later inherit it. A thread that ends meanwhile is skipped."""
    cpus = set(cpus)
    os.sched_setaffinity(0, cpus)
    try:
        threads = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        threads = []
    for tid in threads:
        try:
            os.sched_setaffinity(tid, cpus)
        except OSError:
            pass


def pin_to_cpu(index: int, first_cpu: int = 0) -> int | None:
    """Pin the calling process (each of its threads) to the ``(first_cpu + index)``-th, modulo
    their number, of the CPUs it may run on.

    Returns that CPU's number, or None where the platform has no ``os.sched_setaffinity``; an
    ``OSError`` where the system refuses."""
    index, first_cpu = _non_negative_int("index", index), _non_negative_int("first_cpu", first_cpu)
    if not (hasattr(os, "sched_getaffinity") and hasattr(os, "sched_setaffinity")):
        return None
    cpus = sorted(os.sched_getaffinity(0))
    cpu = cpus[(first_cpu + index) % len(cpus)]
    set_process_affinity({cpu})
    return cpu


@dataclass(frozen=True)
class PinnedWorker:
    """An ``AsyncVectorEnv`` worker (its ``worker=`` argument, called with the arguments of
    Gymnasium's own) that first pins its process to one CPU (:func:`pin_to_cpu` of the worker's
    index and ``first_cpu``), then runs Gymnasium's worker unchanged: the same commands,
    autoreset, shared memory, errors and ``max_concurrency`` (Gymnasium >= 1.4 passes its
    semaphore; older releases call the worker with seven arguments)."""

    first_cpu: int = 0
    """Worker ``i`` runs on the ``(first_cpu + i)``-th of the allowed CPUs (modulo their number)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "first_cpu", _non_negative_int("PinnedWorker.first_cpu", self.first_cpu))

    def __call__(self, index: int, env_fn: Callable[[], Any], pipe: Any, parent_pipe: Any, shared_memory: Any,
                 error_queue: Any, autoreset_mode: Any, semaphore: Any = None) -> None:
        from gymnasium.vector import async_vector_env

        try:
            pin_to_cpu(index, self.first_cpu)
        except OSError as err:
            warnings.warn(f"door_gym.vector.PinnedWorker: worker {index} runs unpinned ({err})", RuntimeWarning,
                          stacklevel=1)
        worker = async_vector_env._async_worker
        args = (index, env_fn, pipe, parent_pipe, shared_memory, error_queue, autoreset_mode)
        if len(inspect.signature(worker).parameters) > len(args):  # Gymnasium >= 1.4: the semaphore
            args += (semaphore,)
        worker(*args)


#: The worker of the module docstring's example: workers from the first allowed CPU on.
pinned_worker = PinnedWorker()
