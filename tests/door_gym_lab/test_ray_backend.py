"""The evaluation's Ray backend (door_gym_lab/ray_backend.py, ``run_tasks(..., backend="ray")``): the
same records as the process pool bit for bit, the same dedup and order, the driver's thread settings
in the workers, its own local Ray shut down; the command line end to end. Skipped without ray."""

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from door_gym_lab import evaluate as E  # noqa: E402
from door_gym_lab import ray_backend as R  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]  # the repository (tests/door_gym_lab/ -> .)
SHORT = 25  # max_episode_steps, as in test_evaluate.py


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@pytest.mark.slow
def test_ray_backend_gives_the_process_pools_records(monkeypatch):
    cfg = E.EvalConfig(families=("drawer", "room_door"), controllers=("c2",), episodes=2, max_steps=SHORT, seed=5)
    tasks = cfg.tasks()
    first = tasks[0]
    dup = dataclasses.replace(first, policy=dataclasses.replace(first.policy, label="c2_again"))  # same run, new label
    tasks = [*tasks, dup]
    probes = []
    check = R.check_workers
    monkeypatch.setattr(R, "check_workers", lambda session: probes.append(check(session)) or probes[-1])

    # A local Ray of its own, even where RAY_ADDRESS points elsewhere (here: at nothing).
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:9")
    assert not ray.is_initialized()
    proc = E.run_tasks(tasks, workers=2, progress=False, backend="process")
    on_ray = E.run_tasks(tasks, workers=2, progress=False, backend="ray")
    assert not ray.is_initialized()  # the local Ray it started is shut down

    # The workers ran with this process's thread settings and this checkout.
    assert len(probes) == 1
    assert probes[0]["thread_env"] == R.thread_env()
    assert probes[0]["door_gym_lab"] == str(ROOT / "door_gym_lab")

    assert [r["run_id"] for r, _ in on_ray] == [t.run_id for t in tasks] == [r["run_id"] for r, _ in proc]
    assert on_ray[-1][0]["label"] == "c2_again" and on_ray[-1][0]["seed"] == first.seed
    for (ra, sa), (rb, sb) in zip(proc, on_ray):
        assert ra.get("error") is None and rb["steps"] > 1, rb
        assert ra.keys() == rb.keys()
        for k in ra:
            if k not in E.TIMING_FIELDS:
                assert _same(ra[k], rb[k]), (ra["run_id"], k, ra[k], rb[k])
        assert sa.keys() == sb.keys() and sa
        for name, arr in sa.items():
            assert sb[name].flags.writeable, name  # copied out of Ray's object store
            if name not in E.TIMING_SERIES:
                assert arr.dtype == sb[name].dtype
                np.testing.assert_array_equal(arr, sb[name], err_msg=f"{ra['run_id']} {name}")
    # The duplicate is the first task's run under its own label.
    dup_rec, first_rec = on_ray[-1][0], on_ray[0][0]
    assert {k: v for k, v in dup_rec.items() if k not in ("run_id", "label")} == \
        {k: v for k, v in first_rec.items() if k not in ("run_id", "label")}


def test_worker_env_vars_carry_the_drivers_thread_settings():
    env = R.worker_env_vars(None, environ={"OMP_NUM_THREADS": "3", "OPENBLAS_CORETYPE": "Haswell", "PYTHONPATH": "/x"})
    assert env["OMP_NUM_THREADS"] == "3" and env["OPENBLAS_CORETYPE"] == "Haswell"
    assert "RAY_NUM_THREADS_ENV_VARS" not in env
    assert env["PYTHONPATH"].split(os.pathsep) == [str(ROOT), "/x"]
    # Unset in the driver: unset in the workers (Ray's own OMP_NUM_THREADS default switched off).
    env = R.worker_env_vars(None, environ={})
    assert env == {"RAY_NUM_THREADS_ENV_VARS": "", "PYTHONPATH": str(ROOT)}
    # A cluster: no local PYTHONPATH; Ray's defaults when the threads need not match (the sweep).
    assert R.worker_env_vars("auto", environ={}) == {"RAY_NUM_THREADS_ENV_VARS": ""}
    assert R.worker_env_vars("auto", match_threads=False, environ={"OMP_NUM_THREADS": "3"}) == {}
    rt = R.runtime_env("ray://head:10001", working_dir=ROOT)
    assert rt["working_dir"] == str(ROOT) and ".venv" in rt["excludes"]
    with pytest.raises(ValueError, match="working_dir"):
        R.runtime_env(None, working_dir=ROOT)
    with pytest.raises(ValueError, match="door_gym_lab"):
        R.runtime_env("auto", working_dir=ROOT / "docs")


@pytest.mark.slow
def test_cli_backend_ray(tmp_path):
    out = tmp_path / "ev"
    cmd = [sys.executable, "-m", "scripts.evaluate", "--backend", "ray", "--workers", "2", "--families", "drawer",
           "--controllers", "c1", "--episodes", "2", "--max-steps", "5", "--no-progress", "--out", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "2 episodes in" in proc.stdout and "(Ray, local)" in proc.stdout
    records = json.loads((out / "records.json").read_text())
    assert [r["run_id"] for r in records] == ["c1/drawer/000", "c1/drawer/001"]
    assert all(r["steps"] == 5 and r.get("error") is None for r in records)
    assert json.loads((out / "config.json").read_text())["backend"] == "ray"
