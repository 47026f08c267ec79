"""Ray as an optional distributed engine (the "distributed" extra, ``pip install -e ".[distributed]"``).

Two users: the evaluation runner (``run_tasks(..., backend="ray")``: one Ray task per episode, on the
same ``_run_task_safe`` the process pool runs) and the residual-RL sweep (``door_gym_lab.tune_residual``).

Where Ray runs (``address``):

* ``None``: a new local Ray started for the run (``ray.init(address="local")``: never a cluster
  that ``RAY_ADDRESS`` or a ``ray start`` on this machine points at), with ``num_cpus`` CPUs and no
  dashboard, shut down at the end;
* ``"auto"``, ``"host:6379"`` (a node of the cluster) or ``"ray://host:10001"`` (Ray Client): an
  existing cluster, connected to for the run and disconnected from at the end (the cluster keeps
  running);
* a Ray the caller already initialized (``ray.is_initialized()``) is used as it is and left running.

Same results as the process pool: the workers get the driver's BLAS/OpenMP thread settings
(``THREAD_ENV_VARS``, set or unset alike) through ``runtime_env["env_vars"]``, and Ray's own default
of ``OMP_NUM_THREADS = num_cpus`` per task is switched off (``RAY_NUM_THREADS_ENV_VARS=""``) when
the driver leaves it unset, so a worker computes exactly what an in-process run computes.
:func:`check_workers` runs one probe task and warns when a worker's thread settings still differ.
With a local Ray the workers import the driver's checkout (``PYTHONPATH`` = the project root);
on a cluster every node needs the project installed, or ``working_dir`` ships the checkout.
"""

from __future__ import annotations

import logging
import os
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

RAY_INSTALL_HINT = 'pip install -e ".[distributed]"'
BACKENDS: tuple[str, ...] = ("process", "ray")
#: Environment variables that set the thread count or kernel choice of the numerical libraries.
THREAD_ENV_VARS: tuple[str, ...] = (
    "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS",
    "BLIS_NUM_THREADS", "GOTO_NUM_THREADS", "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "MKL_CBWR",
)
#: What a ``working_dir`` upload leaves out (Ray's runtime_env "excludes", gitignore syntax).
WORKING_DIR_EXCLUDES: tuple[str, ...] = (".git", ".venv", "results", "*.egg-info", "__pycache__", ".pytest_cache",
                                         "benchmarks/results", "docs/img")
PROJECT_ROOT = Path(__file__).resolve().parent.parent
"""The checkout that holds ``door_gym_lab`` (workers of a local Ray import from it)."""


def require_ray():
    """``import ray``, or ImportError with the install hint."""
    try:
        import ray
    except ImportError as err:
        raise ImportError(f"the ray backend needs ray (the 'distributed' extra): {RAY_INSTALL_HINT}") from err
    return ray


def check_backend(backend: str) -> str:
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    return backend


def thread_env(environ: dict[str, str] | None = None) -> dict[str, str | None]:
    """The driver's ``THREAD_ENV_VARS``: value, or None where unset."""
    env = os.environ if environ is None else environ
    return {k: env.get(k) for k in THREAD_ENV_VARS}


def worker_env_vars(address: str | None, match_threads: bool = True,
                    environ: dict[str, str] | None = None) -> dict[str, str]:
    """``runtime_env["env_vars"]`` that give Ray's workers the driver's thread settings
    (``match_threads``; otherwise Ray's default, ``OMP_NUM_THREADS`` = the task's CPUs) and, for a
    local Ray, the driver's checkout on ``PYTHONPATH``."""
    env = os.environ if environ is None else environ
    out = {k: v for k, v in thread_env(env).items() if v is not None} if match_threads else {}
    if match_threads and "OMP_NUM_THREADS" not in out:  # unset in the workers too (Ray would set it to num_cpus)
        out["RAY_NUM_THREADS_ENV_VARS"] = ""
    if address is None:
        out["PYTHONPATH"] = os.pathsep.join(p for p in (str(PROJECT_ROOT), env.get("PYTHONPATH", "")) if p)
    return out


def runtime_env(address: str | None, working_dir: str | Path | None = None, match_threads: bool = True) -> dict[str, Any]:
    """The ``runtime_env`` of the job: :func:`worker_env_vars`, plus ``working_dir`` (a checkout to
    upload to a cluster whose nodes do not have the project installed; only with ``address``)."""
    if working_dir is not None and address is None:
        raise ValueError("working_dir is for a remote cluster (give an address); a local Ray uses this checkout")
    env: dict[str, Any] = {"env_vars": worker_env_vars(address, match_threads)}
    if working_dir is not None:
        path = Path(working_dir).resolve()
        if not (path / "door_gym_lab").is_dir():
            raise ValueError(f"working_dir must be the project checkout (with door_gym_lab/), got {path}")
        env.update(working_dir=str(path), excludes=list(WORKING_DIR_EXCLUDES))
    return env


@dataclass
class RaySession:
    """What :func:`ray_session` set up: whether it started or connected Ray (and so shuts it down),
    whether that Ray is a local one it started (None: the caller's Ray, unknown), the seconds
    ``ray.init`` took, and the cluster's CPUs."""

    ray: Any
    started: bool
    local: bool | None
    init_s: float
    cpus: float


@contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None, working_dir: str | Path | None = None,
                match_threads: bool = True, log_to_driver: bool = True) -> Iterator[RaySession]:
    """Ray for the duration of the block (see the module docstring for ``address``). A local Ray
    gets ``num_cpus`` CPUs (default: this machine's); an existing cluster keeps its own.
    ``match_threads``: the workers get the driver's thread settings (:func:`worker_env_vars`)."""
    ray = require_ray()
    if ray.is_initialized():  # the caller's Ray: use it, leave it running
        yield RaySession(ray, started=False, local=None, init_s=0.0, cpus=float(ray.cluster_resources().get("CPU", 0)))
        return
    kwargs: dict[str, Any] = dict(runtime_env=runtime_env(address, working_dir, match_threads),
                                  log_to_driver=log_to_driver, logging_level=logging.WARNING, configure_logging=True)
    if address is None:  # "local": a new Ray even where RAY_ADDRESS or a `ray start` cluster would be found
        kwargs.update(address="local", num_cpus=int(num_cpus) if num_cpus else None, include_dashboard=False)
    else:
        kwargs.update(address=address)
    t0 = time.perf_counter()
    ray.init(**kwargs)
    init_s = time.perf_counter() - t0
    try:
        yield RaySession(ray, started=True, local=address is None, init_s=init_s,
                         cpus=float(ray.cluster_resources().get("CPU", 0)))
    finally:
        ray.shutdown()  # stops a local Ray; for a cluster: disconnects this driver only


def _probe() -> dict[str, Any]:
    """Run in a worker: its thread settings and where it imports door_gym_lab from."""
    import door_gym_lab

    return {"thread_env": thread_env(), "door_gym_lab": str(Path(door_gym_lab.__file__).resolve().parent)}


def check_workers(session: RaySession) -> dict[str, Any]:
    """One probe task: warn when its thread settings differ from the driver's (results could then
    differ from the process pool's in the last bits), raise when a local worker imports another
    copy of door_gym_lab than the driver. Returns the probe's answer."""
    ray = session.ray
    got = ray.get(ray.remote(num_cpus=1)(_probe).remote())
    want = thread_env()
    diff = {k: (want[k], got["thread_env"].get(k)) for k in want if want[k] != got["thread_env"].get(k)}
    if diff:
        warnings.warn("Ray workers' thread settings differ from this process's (driver, worker): "
                      + ", ".join(f"{k}={a!r}/{b!r}" for k, (a, b) in diff.items())
                      + "; records may differ from the process backend's in the last bits", RuntimeWarning, stacklevel=2)
    here = str(Path(__file__).resolve().parent)
    if session.local is not False and got["door_gym_lab"] != here:
        msg = f"Ray workers import door_gym_lab from {got['door_gym_lab']}, this process from {here}"
        if session.local:
            raise RuntimeError(msg)
        warnings.warn(msg, RuntimeWarning, stacklevel=2)  # the caller's Ray: may be a cluster with a working_dir
    return got


def map_unordered(session: RaySession, fn: Callable, items: Sequence[Any], max_in_flight: int,
                  on_result: Callable[[int, Any], None], num_cpus: float = 1.0) -> None:
    """``fn(item)`` as Ray tasks (``num_cpus`` each), at most ``max_in_flight`` at a time;
    ``on_result(index, result)`` as each finishes (any order). The results are copied out of Ray's
    object store (:func:`owned`), so they are ordinary writable objects."""
    ray = session.ray
    remote = ray.remote(num_cpus=num_cpus, max_retries=0)(fn)
    pending: dict[Any, int] = {}
    nxt = 0
    while nxt < len(items) or pending:
        while nxt < len(items) and len(pending) < max(1, int(max_in_flight)):
            pending[remote.remote(items[nxt])] = nxt
            nxt += 1
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            on_result(pending.pop(ref), owned(ray.get(ref)))


def owned(obj: Any) -> Any:
    """``obj`` with its numpy arrays copied: ``ray.get`` returns read-only views of the object store."""
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.copy()
    if isinstance(obj, dict):
        return {k: owned(v) for k, v in obj.items()}
    if isinstance(obj, tuple):
        return tuple(owned(v) for v in obj)
    if isinstance(obj, list):
        return [owned(v) for v in obj]
    return obj
