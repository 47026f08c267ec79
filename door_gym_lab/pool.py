"""Running many :class:`~door_gym_lab.specs.EpisodeTask` s: identical tasks once, in worker processes
or as Ray tasks (``door_gym_lab.ray_backend``), results in task order."""

from __future__ import annotations

import multiprocessing as mp
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import ExitStack
from typing import Any

import numpy as np

from door_gym_lab import ray_backend
from door_gym_lab.episode import POLICY_ERROR
from door_gym_lab.episode_record import run_episode
from door_gym_lab.specs import EpisodeTask


def _run_task_safe(task: EpisodeTask):
    try:
        return run_episode(task)
    except Exception as err:  # noqa: BLE001 - report, keep the study going
        import traceback

        rec = {"run_id": task.run_id, "label": task.policy.label, "kind": task.policy.kind, "family": task.family,
               "episode": task.episode, "seed": task.seed, "success": False, "failure_reason": POLICY_ERROR,
               "error": f"{type(err).__name__}: {err}\n{traceback.format_exc(limit=5)}", "steps": 0}
        if task.env_id is not None:  # a suite's record names its id (the score card groups by it)
            rec["env_id"] = task.env_id
        return rec, {}


def run_tasks(tasks: Sequence[EpisodeTask], workers: int = 2, progress: bool = True,
              desc: str = "episodes", backend: str = "process", address: str | None = None,
              working_dir: str | None = None) -> list[tuple[dict[str, Any], dict[str, np.ndarray]]]:
    """Run episodes (identical tasks only once); results come back in task order.

    ``backend="process"``: in ``workers`` processes (forkserver, or spawn where forkserver is
    unavailable; 1 = in this process). ``backend="ray"``: as Ray tasks, ``workers`` at a time, on a
    local Ray with ``workers`` CPUs (``address=None``) or on the cluster at ``address``
    (``working_dir``: the checkout to upload to it); see :mod:`door_gym_lab.ray_backend`."""
    from tqdm.auto import tqdm

    ray_backend.check_backend(backend)
    if backend == "ray":
        ray_backend.require_ray()  # before the progress bar

    unique: dict[tuple, int] = {}
    order: list[int] = []
    todo: list[EpisodeTask] = []
    for t in tasks:
        k = t.key()
        if k not in unique:
            unique[k] = len(todo)
            todo.append(t)
        order.append(unique[k])
    results: list[Any] = [None] * len(todo)
    worker_fn = _run_task_safe  # a module-level function: pickled by reference for the workers
    with ExitStack() as stack:
        session = None
        if backend == "ray":  # started (or connected) before the progress bar, which then times episodes only
            session = stack.enter_context(ray_backend.ray_session(address, num_cpus=workers, working_dir=working_dir))
            ray_backend.check_workers(session)
        bar = stack.enter_context(tqdm(total=len(todo), desc=desc, unit="ep", file=sys.stderr, disable=not progress,
                                       dynamic_ncols=True))
        if session is not None:
            def done(i: int, result) -> None:
                results[i] = result
                bar.update()

            # Same function as the process pool's; at most ``workers`` tasks in flight (1 CPU each).
            ray_backend.map_unordered(session, worker_fn, todo, max_in_flight=workers, on_result=done)
        elif workers <= 1 or len(todo) <= 1:
            for i, t in enumerate(todo):
                results[i] = _run_task_safe(t)
                bar.update()
        else:
            method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
            # The workers inherit this process's environment (BLAS thread settings included), so that
            # their floating-point results equal an in-process run's bit for bit.
            with ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=mp.get_context(method)) as ex:
                futures = {ex.submit(worker_fn, t): i for i, t in enumerate(todo)}
                for f in as_completed(futures):
                    results[futures[f]] = f.result()
                    bar.update()
    out = []
    for t, i in zip(tasks, order):
        rec, ser = results[i]
        if todo[i] is not t:  # a duplicate: same run under another label / index
            rec = {**rec, "run_id": t.run_id, "label": t.policy.label, "episode": t.episode}
        out.append((rec, ser))
    return out
