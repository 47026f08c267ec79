"""The fidelity battery's parts (see the package docstring): candidates, probes, runs; each part
returns a JSON-able dict that ``run_part`` writes under ``DIR/<candidate>/<part>.json``."""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
FAMILY_STEMS = ("Drawer", "SlidingDoor", "SlidingLid", "RoomDoor", "Dishwasher", "CabinetDoor")
SUITES = ("standard", "variants", "hard")
#: Candidate timesteps [s]: integer substeps of the 0.05 s control period.
TIMESTEPS = {"1": 0.05 / 50, "2.5": 0.05 / 20, "3.33": 0.05 / 15, "4.17": 0.05 / 12, "5": 0.05 / 10}
PASS_SUCCESS_POINTS = 0.02
PASS_MEDIAN_REL = 0.10
PASS_SLIP_FORCE_REL = 0.05
PASS_STOP_MM = 1.0
RAMP_RATE = 20.0  # N/s
SLIP_AT = 0.002  # m
HOLD_TIME = 5.0  # s


def candidate_kwargs(name: str) -> dict[str, Any]:
    """The ``gym.make`` overrides of candidate ``name`` (``ref``, ``clamped-H``, ``scaled-H``, H in :data:`TIMESTEPS`)."""
    from door_gym.model.timestep_scaling import contact_settings

    if name == "ref":
        return {}
    kind, _, h = name.partition("-")
    if h not in TIMESTEPS or kind not in ("clamped", "scaled"):
        raise ValueError(f"candidate must be 'ref', 'clamped-H' or 'scaled-H' with H in {sorted(TIMESTEPS)}, got {name!r}")
    if kind == "clamped":
        return {"timestep": TIMESTEPS[h]}
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in contact_settings(TIMESTEPS[h]).items()}


def timestep_of(name: str) -> float:
    return 0.002 if name == "ref" else TIMESTEPS[name.partition("-")[2]]


def _make(env_id: str, kwargs: dict, **more):
    import gymnasium as gym

    import door_gym  # noqa: F401

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gym.make(env_id, **{**kwargs, **more})


# ------------------------------------------------------------------ policy
def policy_part(candidate: str, suite: str, episodes: int, workers: int) -> dict:
    """Per-episode rows of the classical default on ``suite`` under the candidate's overrides."""
    from door_gym_lab.bench.policy_specs import resolve_policy
    from door_gym_lab.bench.suites import get_suite, suite_seed
    from door_gym_lab.pool import run_tasks
    from door_gym_lab.specs import EpisodeTask

    s = get_suite(suite)
    spec, pkw = resolve_policy("classical")
    tasks = []
    for env_id in (i.rsplit("-", 1)[0] + "-v2" for i in s.ids):  # the v2 ids and their suite seeds, whatever VERSION is
        kwargs = json.dumps({**json.loads(s.kwargs_of(env_id)), **pkw, **candidate_kwargs(candidate)}, sort_keys=True)
        tasks += [EpisodeTask(spec, env_id.split("/")[-1].rsplit("-", 1)[0], i, suite_seed(s.name, env_id, i), kwargs,
                              save_series=False, env_id=env_id) for i in range(episodes)]
    t0 = time.perf_counter()
    results = run_tasks(tasks, workers=workers, progress=True, desc=f"{candidate} {suite}")
    rows = [{"env_id": t.env_id, "seed": t.seed, "success": bool(r.get("success")), "outcome": r.get("failure_reason") or "success",
             "steps": int(r.get("steps") or 0), "time_s": int(r.get("steps") or 0) * float(r.get("control_dt") or 0.05),
             "peak_force": _num(r.get("peak_force")), "peak_handle_speed": _num(r.get("peak_handle_speed")),
             "error": r.get("error")} for t, (r, _) in zip(tasks, results)]
    return {"suite": suite, "episodes_per_id": episodes, "wall_s": time.perf_counter() - t0, "rows": rows}


def _num(x) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def id_stats(rows: list[dict]) -> dict:
    from door_gym_lab.bench.scorecard import wilson_interval

    n, k = len(rows), sum(r["success"] for r in rows)

    def med(key, only_success=False):
        v = [r[key] for r in rows if r[key] is not None and (r["success"] or not only_success)]
        return float(np.median(v)) if v else None

    return {"episodes": n, "successes": k, "success_rate": k / n if n else math.nan, "wilson95": list(wilson_interval(k, n)),
            "median_peak_force": med("peak_force"), "median_time_to_open": med("time_s", True),
            "median_peak_handle_speed": med("peak_handle_speed"),
            "failures": {o: sum(r["outcome"] == o for r in rows) for o in sorted({r["outcome"] for r in rows if not r["success"]})}}


# ------------------------------------------------------------------- grasp
def _grasp_env(kwargs: dict, family: str = "Drawer"):
    env = _make(f"door_gym/{family}-v2", kwargs, randomization=0.0)
    env.reset(seed=0, options={"misalignment": 0.0})
    u = env.unwrapped
    u.model.dof_damping[u._idx.mech_dof] = 1e7  # the mechanism held (implicit damping: stable)
    return env, u


def _pull(u, force: float, direction: np.ndarray) -> None:
    """Equal and opposite forces on the handle and the hand, at the TCP (the grasp alone carries them)."""
    d, idx = u.data, u._idx
    p = d.site_xpos[idx.robot.grasp_site]
    d.xfrc_applied[:] = 0.0
    for body, f in ((idx.handle_body, force * direction), (idx.robot.hand_body, -force * direction)):
        d.xfrc_applied[body, :3] = f
        d.xfrc_applied[body, 3:] = np.cross(p - d.xipos[body], f)


def _pull_direction(u, along: str) -> np.ndarray:
    d, idx = u.data, u._idx
    bar = d.site_xmat[idx.handle_site].reshape(3, 3)[:, 1].copy()
    if along == "bar":
        return bar
    z = d.site_xmat[idx.robot.grasp_site].reshape(3, 3)[:, 2]
    z = z - (z @ bar) * bar
    return z / np.linalg.norm(z)  # across the bar, out of the fingers (the opening pull's direction)


def _hold_step(u) -> None:
    u.step(np.zeros(u.action_space.shape))
    u._needs_reset = False  # the wrist reads no force and the episode's limits do not matter here


def grasp_ramp(kwargs: dict, along: str, rate: float = RAMP_RATE, slip_at: float = SLIP_AT) -> dict:
    """The pull [N] at which the handle has moved ``slip_at`` in the grasp (ramp at ``rate`` N/s)."""
    env, u = _grasp_env(kwargs)
    x0, direction = u._handle_in_grasp().copy(), _pull_direction(u, along)
    slip_force, creep_60 = None, None
    for k in range(int(250.0 / rate / u.dt)):
        force = rate * k * u.dt
        _pull(u, force, direction)
        _hold_step(u)
        s = float(np.linalg.norm(u._handle_in_grasp() - x0))
        if creep_60 is None and force >= 60.0:
            creep_60 = s
        if s > slip_at:
            slip_force = force
            break
    env.close()
    return {"slip_force_n": slip_force, "moved_at_60n_mm": None if creep_60 is None else 1e3 * creep_60}


def grasp_hold(kwargs: dict, along: str, force: float = 100.0, hold: float = HOLD_TIME) -> dict:
    """Slip [mm] after ``force`` (reached over 1 s) is held for ``hold`` s."""
    env, u = _grasp_env(kwargs)
    x0, direction = u._handle_in_grasp().copy(), _pull_direction(u, along)
    n_ramp, n_hold = int(round(1.0 / u.dt)), int(round(hold / u.dt))
    at_start = None
    for k in range(n_ramp + n_hold):
        _pull(u, force * min(1.0, (k + 1) / n_ramp), direction)
        _hold_step(u)
        if k == n_ramp - 1:
            at_start = float(np.linalg.norm(u._handle_in_grasp() - x0))
    s = float(np.linalg.norm(u._handle_in_grasp() - x0))
    max_slip = u.config.termination.max_slip
    env.close()
    return {"force_n": force, "slip_mm": 1e3 * s, "slip_during_hold_mm": 1e3 * (s - at_start), "max_slip_mm": 1e3 * max_slip}


def stop_penetration(kwargs: dict, family: str, end: str, force: float = 100.0) -> float:
    """Penetration [mm, at the handle] of the mechanism's joint past its ``end`` stop under ``force``
    at the handle (ramped over 0.5 s, held 1 s), in the mechanism alone (no robot)."""
    import mujoco

    from door_gym.config import SimConfig
    from door_gym.model.mechanisms import add_mechanism, nominal_params
    from door_gym.model.robot import configure_options

    sim = SimConfig(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in kwargs.items()
                       if k in ("timestep", "impratio", "end_stop_solref", "end_stop_solimp")})
    spec = mujoco.MjSpec()
    configure_options(spec, sim.timestep, sim.impratio)
    desc = add_mechanism(spec, nominal_params(family), np.zeros(3), 0.0)
    m = spec.compile()
    jid = m.joint(desc.joint_name).id
    m.jnt_solref[jid], m.jnt_solimp[jid] = sim.end_stop_solref, sim.end_stop_solimp
    d = mujoco.MjData(m)
    qadr, dof = m.jnt_qposadr[jid], m.jnt_dofadr[jid]
    lo, hi = m.jnt_range[jid]
    d.qpos[qadr] = lo if end == "closed" else hi
    sid, bid = m.site(desc.handle_site_name).id, m.body(desc.handle_body_name).id
    jp = np.zeros((3, m.nv))
    sign = -1.0 if end == "closed" else 1.0
    n_ramp, n = int(round(0.5 / sim.timestep)), int(round(1.5 / sim.timestep))
    lever = 1.0
    for k in range(n):
        mujoco.mj_forward(m, d)
        mujoco.mj_jacSite(m, d, jp, None, sid)
        lever = float(np.linalg.norm(jp[:, dof]))
        f = sign * force * min(1.0, (k + 1) / n_ramp) * jp[:, dof] / lever
        d.xfrc_applied[bid, :3] = f
        d.xfrc_applied[bid, 3:] = np.cross(d.site_xpos[sid] - d.xipos[bid], f)
        mujoco.mj_step(m, d)
    past = (lo - d.qpos[qadr]) if end == "closed" else (d.qpos[qadr] - hi)
    return float(1e3 * past * lever)


def grasp_part(candidate: str) -> dict:
    from door_gym.model.mechanisms import FAMILIES

    kw = candidate_kwargs(candidate)
    return {"ramp": {a: grasp_ramp(kw, a) for a in ("bar", "across")},
            "hold": {a: grasp_hold(kw, a) for a in ("bar", "across")},
            "stops_mm": {f: {e: stop_penetration(kw, f, e) for e in ("closed", "open")} for f in FAMILIES}}


# ---------------------------------------------------------------- learning
def random_part(candidate: str, episodes: int = 20) -> dict:
    """Uniform random actions (both modes): episode lengths and outcomes per family."""
    kw = candidate_kwargs(candidate)
    out: dict = {}
    for mode in ("joint_velocity", "ee_velocity"):
        out[mode] = {}
        for stem in FAMILY_STEMS:
            env = _make(f"door_gym/{stem}-v2", kw, action_mode=mode)
            env.action_space.seed(7)
            lengths, outcomes = [], {}
            for ep in range(episodes):
                env.reset(seed=50_000 + ep)
                steps = 0
                while True:
                    _, _, term, trunc, info = env.step(env.action_space.sample())
                    steps += 1
                    if term or trunc:
                        break
                lengths.append(steps)
                o = "success" if info["is_success"] else (info["failure_reason"] or "not_opened")
                outcomes[o] = outcomes.get(o, 0) + 1
            env.close()
            out[mode][stem] = {"median_length": float(np.median(lengths)), "mean_length": float(np.mean(lengths)),
                               "outcomes": dict(sorted(outcomes.items()))}
    return {"episodes_per_family": episodes, "modes": out}


def reward_order_part(candidate: str, seeds: int = 2) -> dict:
    from door_gym_lab.reward_order import MODES, POLICIES, episode_return

    kw = candidate_kwargs(candidate)
    out: dict = {}
    for label, (mode, mode_kwargs) in MODES.items():
        out[label] = {}
        for stem in FAMILY_STEMS:
            means = {p: float(np.mean([episode_return(f"door_gym/{stem}-v2", mode, p, s, **{**mode_kwargs, **kw})[0]
                                       for s in range(seeds)])) for p in POLICIES}
            means["ordered"] = bool(means["classical"] > means["idle"] > means["slam"])
            out[label][stem] = means
    return {"seeds": seeds, "modes": out}


def ppo_part(candidate: str) -> dict:
    """The learnability experiment's Drawer-v2 PPO agent (trained at 2 ms) on its 50 test seeds."""
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecNormalize
    except ImportError:
        return {"skipped": "stable-baselines3 is not installed (pip install -e '.[rl]')"}
    from experiments.learnability.train import TEST_SEEDS, score

    run = ROOT / "experiments/learnability/results/drawer_ppo"
    model = PPO.load(run / "model.zip", device="cpu")
    import pickle

    with open(run / "vecnormalize.pkl", "rb") as fh:
        vecnorm: VecNormalize = pickle.load(fh)
    vecnorm.training = False
    res = score(model, vecnorm, "door_gym/Drawer-v2", TEST_SEEDS, **candidate_kwargs(candidate))
    return {"agent": str(run.relative_to(ROOT)), **res}


# -------------------------------------------------------------- robustness
def fuzz_part(candidate: str, steps: int, seed: int = 0) -> dict:
    """``steps`` uniform random steps over the six families and both modes, with resets."""
    kw = candidate_kwargs(candidate)
    rng = np.random.default_rng(seed)
    envs = {(stem, mode): _make(f"door_gym/{stem}-v2", kw, action_mode=mode, flat_obs=True)
            for stem in FAMILY_STEMS for mode in ("joint_velocity", "ee_velocity")}
    keys = list(envs)
    warnings_seen, nonfinite, outside, unstable, episodes, done = {}, 0, 0, 0, 0, 0
    t0 = time.perf_counter()
    while done < steps:
        key = keys[int(rng.integers(len(keys)))]
        env = envs[key]
        obs, _ = env.reset(seed=int(rng.integers(2 ** 31)))
        episodes += 1
        while done < steps:
            obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
            done += 1
            u = env.unwrapped
            for i, w in enumerate(u.data.warning):
                if w.number > 0:
                    warnings_seen[str(i)] = warnings_seen.get(str(i), 0) + int(w.number)
                    w.number = 0
            if not (np.all(np.isfinite(obs)) and math.isfinite(reward)):
                nonfinite += 1
            elif not env.observation_space.contains(obs.astype(env.observation_space.dtype)):
                outside += 1
            unstable += info.get("failure_reason") == "physics_unstable"
            if term or trunc:
                break
    for env in envs.values():
        env.close()
    return {"steps": done, "episodes": episodes, "mujoco_warnings": warnings_seen, "non_finite_steps": nonfinite,
            "observation_outside_space_steps": outside, "physics_unstable_episodes": int(unstable),
            "wall_s": time.perf_counter() - t0}


def determinism_part(candidate: str) -> dict:
    def run() -> str:
        h = hashlib.sha256()
        for stem in FAMILY_STEMS:
            for mode in ("joint_velocity", "ee_velocity"):
                env = _make(f"door_gym/{stem}-v2", candidate_kwargs(candidate), action_mode=mode, flat_obs=True)
                rng = np.random.default_rng(1)
                obs, _ = env.reset(seed=11)
                h.update(obs.tobytes())
                for _ in range(100):
                    obs, r, term, trunc, _ = env.step(rng.uniform(-0.5, 0.5, env.action_space.shape))
                    h.update(obs.tobytes() + np.float64(r).tobytes())
                    if term or trunc:
                        obs, _ = env.reset(seed=12)
                env.close()
        return h.hexdigest()[:16]

    a, b = run(), run()
    return {"hash_first": a, "hash_second": b, "identical": a == b}


# ---------------------------------------------------------------- the runs
def run_part(out: Path, candidate: str, part: str, force: bool, fn, *args) -> dict:
    path = out / candidate / f"{part}.json"
    if path.exists() and not force:
        return json.loads(path.read_text())
    print(f"[fidelity] {candidate}: {part} ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    result = fn(candidate, *args)
    result = {"candidate": candidate, "overrides": candidate_kwargs(candidate), "part": part,
              "wall_s_part": time.perf_counter() - t0, **result}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(path)
    print(f"[fidelity] {candidate}: {part} done in {result['wall_s_part']:.0f} s", file=sys.stderr, flush=True)
    return result
