"""door_gym.vector: AsyncVectorEnv workers pinned to CPUs, the same episodes as Gymnasium's worker."""

import os
from functools import partial

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import async_vector_env

import door_gym  # noqa: F401
from door_gym.vector import PinnedWorker, pin_to_cpu, pinned_worker, set_process_affinity

CAN_PIN = hasattr(os, "sched_setaffinity")
needs_pinning = pytest.mark.skipif(not CAN_PIN, reason="no os.sched_setaffinity on this platform")


@pytest.fixture
def restore_affinity():
    """For tests that pin the test process itself: its CPUs (and its threads') afterwards as before.
    Request it before ``monkeypatch``: its teardown must run after the patched ``os`` is restored."""
    allowed = sorted(os.sched_getaffinity(0))
    yield allowed
    set_process_affinity(allowed)


def _workers_cpus(envs) -> list[list[int]]:
    return [sorted(os.sched_getaffinity(p.pid)) for p in envs.processes]


def _make():
    return gym.make("door_gym/AnyMechanism-v2", action_mode="ee_velocity", flat_obs=True)


def _rollout(worker, steps: int = 40):
    envs = gym.vector.AsyncVectorEnv([_make, _make], worker=worker)
    try:
        rng = np.random.default_rng(0)
        out = [envs.reset(seed=[3, 4])]
        for _ in range(steps):
            out.append(envs.step(rng.uniform(-1, 1, envs.action_space.shape)))
        return out, (_workers_cpus(envs) if CAN_PIN else None)
    finally:
        envs.close()


def _assert_same_info(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], dict):
            _assert_same_info(a[key], b[key])
        else:
            np.testing.assert_array_equal(a[key], b[key])


def test_pinned_workers_give_the_episodes_of_gymnasiums_worker():
    pinned, _ = _rollout(pinned_worker)
    plain, _ = _rollout(None)
    ended = 0
    for a, b in zip(pinned, plain):
        for x, y in zip(a[:-1], b[:-1]):  # observations, rewards, terminated, truncated
            np.testing.assert_array_equal(x, y)
        _assert_same_info(a[-1], b[-1])
        if len(a) == 5:
            ended += int(np.sum(a[2] | a[3]))
    assert ended > 0  # the comparison went through an autoreset


@needs_pinning
def test_each_pinned_worker_runs_on_one_cpu_of_the_parents():
    allowed = sorted(os.sched_getaffinity(0))
    _, cpus = _rollout(pinned_worker, steps=1)
    assert cpus == [[allowed[i % len(allowed)]] for i in range(2)]
    _, unpinned = _rollout(None, steps=1)
    assert unpinned == [allowed, allowed]


@needs_pinning
def test_first_cpu_shifts_the_workers_cpus():
    allowed = sorted(os.sched_getaffinity(0))
    envs = gym.vector.AsyncVectorEnv([_make] * 2, worker=PinnedWorker(first_cpu=1))
    try:
        assert _workers_cpus(envs) == [[allowed[(1 + i) % len(allowed)]] for i in range(2)]
    finally:
        envs.close()


@needs_pinning
def test_pin_to_cpu_wraps_around_and_pins_every_thread(restore_affinity):
    import threading

    allowed = restore_affinity
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)  # a thread started before the pinning
    thread.start()
    try:
        assert pin_to_cpu(len(allowed) + 1) == allowed[1 % len(allowed)]
        assert sorted(os.sched_getaffinity(0)) == [allowed[1 % len(allowed)]]
        assert sorted(os.sched_getaffinity(thread.native_id)) == [allowed[1 % len(allowed)]]
        assert pin_to_cpu(np.int64(0), first_cpu=1) == allowed[1 % len(allowed)]
    finally:
        stop.set()
        thread.join()


@pytest.mark.parametrize("kwargs, field", [({"index": -1}, "index"), ({"index": 1.0}, "index"), ({"index": True}, "index"),
                                           ({"index": "0"}, "index"), ({"index": 0, "first_cpu": -2}, "first_cpu"),
                                           ({"index": 0, "first_cpu": 0.5}, "first_cpu")])
def test_pin_to_cpu_rejects_a_bad_index(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field} must be a non-negative int"):
        pin_to_cpu(**kwargs)


@pytest.mark.parametrize("first_cpu", [-1, 0.5, True, "1"])
def test_a_bad_first_cpu_is_refused_in_the_main_process(first_cpu):
    with pytest.raises(ValueError, match="^PinnedWorker.first_cpu must be a non-negative int"):
        PinnedWorker(first_cpu=first_cpu)


def test_a_pinned_worker_pickles_with_its_first_cpu():
    import pickle

    assert pickle.loads(pickle.dumps(PinnedWorker(first_cpu=3))) == PinnedWorker(first_cpu=3)
    assert PinnedWorker(first_cpu=np.int64(2)).first_cpu == 2 and type(PinnedWorker(first_cpu=np.int64(2)).first_cpu) is int


def _recording(n_params: int, calls: list):
    names = ["index", "env_fn", "pipe", "parent_pipe", "shared_memory", "error_queue", "autoreset_mode", "semaphore"]
    namespace = {"calls": calls}
    exec(f"def worker({', '.join(names[:n_params])}):\n    calls.append(({', '.join(names[:n_params])},))", namespace)
    return namespace["worker"]


@pytest.mark.parametrize("n_params", [8, 7])  # Gymnasium >= 1.4 (with max_concurrency's semaphore), 1.1-1.3
def test_pinned_worker_hands_its_arguments_to_gymnasiums_worker(restore_affinity, monkeypatch, n_params):
    calls = []
    monkeypatch.setattr(async_vector_env, "_async_worker", _recording(n_params, calls))
    args = tuple(f"arg{i}" for i in range(1, 7))
    pinned_worker(1, *args, semaphore=None if n_params == 7 else "the semaphore")
    assert calls == [(1, *args, "the semaphore")[:n_params]]


def test_a_worker_that_cannot_pin_runs_unpinned_with_a_warning(restore_affinity, monkeypatch):
    import door_gym.vector as vector

    def refuse(pid, cpus):
        raise PermissionError(1, "Operation not permitted")

    calls = []
    monkeypatch.setattr(vector.os, "sched_setaffinity", refuse, raising=False)
    monkeypatch.setattr(vector.os, "sched_getaffinity", lambda pid: {0}, raising=False)
    monkeypatch.setattr(async_vector_env, "_async_worker", _recording(8, calls))
    with pytest.warns(RuntimeWarning, match="PinnedWorker: worker 0 runs unpinned"):
        pinned_worker(0, *range(6), None)
    assert len(calls) == 1


@needs_pinning
def test_make_vec_takes_the_pinned_worker():
    allowed = sorted(os.sched_getaffinity(0))
    envs = gym.make_vec("door_gym/Drawer-v2", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"worker": pinned_worker}, action_mode="ee_velocity", flat_obs=True,
                        step_info="minimal")
    try:
        assert _workers_cpus(envs) == [[allowed[i % len(allowed)]] for i in range(2)]
        obs, _ = envs.reset(seed=0)
        obs, reward, *_ = envs.step(np.zeros(envs.action_space.shape))
        assert obs.shape == (2, envs.single_observation_space.shape[0]) and reward.shape == (2,)
    finally:
        envs.close()


@needs_pinning
def test_pinned_workers_under_spawn_pin_their_threads_too():
    allowed = sorted(os.sched_getaffinity(0))
    envs = gym.vector.AsyncVectorEnv([partial(gym.make, "door_gym/Drawer-v2", step_info="minimal")] * 2,
                                     worker=pinned_worker, context="spawn")
    try:
        envs.reset(seed=1)
        _, reward, *_ = envs.step(np.zeros(envs.action_space.shape))
        assert np.all(np.isfinite(reward))
        for i, p in enumerate(envs.processes):
            threads = [int(t) for t in os.listdir(f"/proc/{p.pid}/task")]
            assert {tuple(sorted(os.sched_getaffinity(t))) for t in threads} == {(allowed[i % len(allowed)],)}
    finally:
        envs.close()
