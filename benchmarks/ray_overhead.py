"""Ray's overhead per episode against the process pool, on the evaluation's main job.

Usage: ``python -m benchmarks.ray_overhead [--workers 2] [--repeats 1] [--out benchmarks/results]``
(needs the "distributed" extra).

Runs the episodes of ``python -m scripts.evaluate`` with its defaults (all six families x c1-c4 x 2
episodes = 48 episodes, base seed 0) through ``run_tasks`` with ``backend="process"`` and with
``backend="ray"`` on a local Ray of ``--workers`` CPUs, ``--workers`` at a time, in one run
(alternating, ``--repeats`` times), and checks that both give the same records (every field but the
wall-clock timings) and the same series bit for bit. Reported per backend: the wall time of
``run_tasks`` (process: pool start-up included; ray: the worker probe and the workers' imports
included, ``ray.init`` and ``ray.shutdown`` not), per episode, and the time spent inside the
episodes (sum of the records' ``wall_s``); Ray's overhead per episode = (ray wall - process wall) /
episodes, and the same for the time outside the episodes (wall - summed episode time / workers);
``ray.init`` and ``ray.shutdown`` are timed separately. Writes ``ray_overhead.json`` and
``ray_overhead.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def differences(a, b) -> list[str]:
    """What differs between two ``run_tasks`` results, timing fields and series aside ([] = identical)."""
    from door_gym_lab.evaluate import TIMING_FIELDS, TIMING_SERIES

    out = []
    if len(a) != len(b):
        return [f"{len(a)} vs {len(b)} results"]
    for (ra, sa), (rb, sb) in zip(a, b):
        rid = ra.get("run_id")
        if ra.keys() != rb.keys():
            out.append(f"{rid}: record keys differ")
        out += [f"{rid}: {k}" for k in ra if k not in TIMING_FIELDS and not _same(ra[k], rb.get(k))]
        if sa.keys() != sb.keys():
            out.append(f"{rid}: series keys differ")
        out += [f"{rid}: series {n}" for n in sa if n not in TIMING_SERIES
                and not (n in sb and sa[n].dtype == sb[n].dtype and np.array_equal(sa[n], sb[n], equal_nan=True))]
    return out


def measure(workers: int, repeats: int) -> dict:
    from door_gym_lab.evaluate import EvalConfig, run_tasks
    from door_gym_lab.ray_backend import ray_session

    tasks = EvalConfig().tasks()  # the defaults of python -m scripts.evaluate
    n = len(tasks)
    runs: dict[str, list[dict]] = {"process": [], "ray": []}
    reference = None
    diffs: list[str] = []
    def on_process():
        t0 = time.perf_counter()
        res = run_tasks(tasks, workers, progress=False, backend="process")
        runs["process"].append({"wall_s": time.perf_counter() - t0, "episode_s": _inside(res)})
        return res

    def on_ray():
        with ray_session(None, num_cpus=workers) as session:  # the caller's Ray for run_tasks: init timed apart
            t0 = time.perf_counter()
            res = run_tasks(tasks, workers, progress=False, backend="ray")
            wall = time.perf_counter() - t0
            t_down = time.perf_counter()
        runs["ray"].append({"wall_s": wall, "episode_s": _inside(res), "init_s": session.init_s,
                            "shutdown_s": time.perf_counter() - t_down})
        return res

    for i in range(repeats):  # alternating which goes first, against drifts of the machine's load
        for run in ((on_process, on_ray) if i % 2 == 0 else (on_ray, on_process)):
            res = run()
            reference = reference or res
            diffs += differences(reference, res)

    def summary(rows: list[dict]) -> dict:
        for r in rows:  # wall time not spent in episodes on the workers: dispatch, start-up, imports, transfer
            r["outside_s"] = r["wall_s"] - r["episode_s"] / workers
        out = {k: float(np.median([r[k] for r in rows])) for k in rows[0]}
        out["wall_per_episode_s"] = out["wall_s"] / n
        out["episode_per_episode_s"] = out["episode_s"] / n
        out["outside_per_episode_s"] = out["outside_s"] / n
        return out

    proc_s, ray_s = summary(runs["process"]), summary(runs["ray"])
    return {"episodes": n, "workers": workers, "repeats": repeats, "identical_records": not diffs,
            "differences": diffs[:20], "process": proc_s, "ray": ray_s,
            "ray_overhead_per_episode_s": (ray_s["wall_s"] - proc_s["wall_s"]) / n,
            "ray_outside_overhead_per_episode_s": (ray_s["outside_s"] - proc_s["outside_s"]) / n,
            "ray_wall_ratio": ray_s["wall_s"] / proc_s["wall_s"],
            "ray_end_to_end_per_episode_s": (ray_s["init_s"] + ray_s["wall_s"] + ray_s["shutdown_s"]) / n, "runs": runs}


def _inside(results) -> float:
    """Seconds spent inside the episodes (the records' ``wall_s``), summed."""
    return float(sum(r.get("wall_s", 0.0) for r, _ in results))


def markdown(res: dict, meta: dict) -> str:
    p, r = res["process"], res["ray"]
    ms = lambda s: f"{1000 * s:.0f}"  # noqa: E731
    lines = [
        "# Ray overhead per episode vs the process pool",
        "",
        f"Measured {meta['date']} on {meta['machine']} ({meta['cpus']} CPUs, shared), python {meta['python']}, "
        f"ray {meta['ray']}; the {res['episodes']} episodes of `python -m scripts.evaluate` (defaults), "
        f"{res['workers']} workers, {res['repeats']} repeat(s) (medians), load average "
        f"{meta['load_average_1min_before_after'][0]:.1f} -> {meta['load_average_1min_before_after'][1]:.1f}, "
        f"`{meta['command']}`. Records identical: {'yes' if res['identical_records'] else 'NO'}.",
        "",
        "| backend | wall [s] | wall per episode [ms] | inside an episode [ms] | outside episodes per episode [ms] |",
        "|---|---|---|---|---|",
        f"| process | {p['wall_s']:.2f} | {ms(p['wall_per_episode_s'])} | {ms(p['episode_per_episode_s'])} | "
        f"{ms(p['outside_per_episode_s'])} |",
        f"| ray | {r['wall_s']:.2f} | {ms(r['wall_per_episode_s'])} | {ms(r['episode_per_episode_s'])} | "
        f"{ms(r['outside_per_episode_s'])} |",
        "",
        f"Ray's overhead per episode vs the process pool: {ms(res['ray_overhead_per_episode_s'])} ms of wall "
        f"time, {ms(res['ray_outside_overhead_per_episode_s'])} ms outside the episodes (ray / process wall: "
        f"{res['ray_wall_ratio']:.2f}).",
        "",
        f"Ray's start (`ray.init`, local, {res['workers']} CPUs): {r['init_s']:.2f} s; its shutdown: "
        f"{r['shutdown_s']:.2f} s (neither in the wall times above; with both, Ray's wall per episode is "
        f"{ms(res['ray_end_to_end_per_episode_s'])} ms). Wall = `run_tasks` (process: the pool's "
        "start-up included; ray: the worker probe and the workers' imports included); inside an episode = "
        "the records' `wall_s`, averaged; outside episodes = (wall - the episodes' summed `wall_s` / "
        "workers) / episodes: dispatch, start-up, imports and result transfer, less sensitive to the "
        "machine's load on the simulation itself (the records are identical, so both backends compute "
        "the same; on a shared machine their episodes can still get different shares of the CPUs: Ray "
        "runs its workers at niceness 15, in processes of its own).",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "results"))
    args = parser.parse_args(argv)
    import ray

    load_before = os.getloadavg()[0]
    res = measure(args.workers, args.repeats)
    cmd = "python -m benchmarks.ray_overhead" + (f" --workers {args.workers}" if args.workers != 2 else "") + \
        (f" --repeats {args.repeats}" if args.repeats != 1 else "")
    meta = {"date": time.strftime("%Y-%m-%d %H:%M"), "machine": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "python": platform.python_version(), "ray": ray.__version__,
            "load_average_1min_before_after": [load_before, os.getloadavg()[0]], "command": cmd}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "ray_overhead.json").write_text(json.dumps({"meta": meta, **res}, indent=1) + "\n")
    text = markdown(res, meta)
    (out / "ray_overhead.md").write_text(text)
    print(text)
    return 0 if res["identical_records"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
