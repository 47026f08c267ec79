"""Policy v2: rate independence, env binding, sensor-fault safe stops, the v2 modules in isolation."""

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import door_gym
from experiments.policy_releases.presets import v2_2, v2_3
from policies import ClassicalPolicy
from policies import force_regulation as FR
from policies.config import ClassicalPolicyConfig, MechanismTypeConfig, RecoveryConfig
from policies.mechanism_type import MechanismTypeClassifier, fit_circle
from policies.recovery import BlockedPullRecovery


def _episode(family, seed, control_dt, config=None, misalignment=None, phases=None):
    # The v1 ids: these scenarios (seeds, misalignments) were chosen on v1's reset; on v2 the arm's
    # start posture differs (analytic IK), so the same seed is another episode.
    env = gym.make(door_gym.registration.FAMILY_TO_ID_V1[family], control_dt=control_dt,
                   max_episode_steps=int(round(15.0 / control_dt)))
    policy = ClassicalPolicy.for_env(env, config)
    policy.reset()
    obs, info = env.reset(seed=seed, options={"misalignment": misalignment} if misalignment is not None else None)
    times, dots = [], []
    for step in range(10**6):
        action, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        times.append((step + 1) * control_dt)
        dots.append(float(policy.diagnostics["direction_ee"] @ info["true_direction_ee"]))
        if phases is not None:
            phases.append(policy.diagnostics["phase"])
        if term or trunc:
            break
    return info, np.array(times), np.array(dots)


NO_START_PROBE = dataclasses.replace(
    ClassicalPolicyConfig(), recovery=dataclasses.replace(ClassicalPolicyConfig().recovery, probe_at_start=False))


@pytest.mark.parametrize("family, misalignment", [("drawer", 0.5), ("room_door", -0.5), ("sliding_lid", 0.6)])
@pytest.mark.parametrize("start_probe", [True, False], ids=["start_probe", "no_start_probe"])
def test_same_physical_behaviour_at_any_control_rate(family, misalignment, start_probe):
    """Success and the estimate's trajectory in physical time agree at 0.05, 0.02 and 0.01 s, with
    the search before the first pull (the default) and without it (the estimator alone)."""
    config = None if start_probe else NO_START_PROBE
    phases = {dt: [] for dt in (0.05, 0.02, 0.01)}
    runs = {dt: _episode(family, 3, dt, config, misalignment=misalignment, phases=phases[dt]) for dt in phases}
    for dt, (info, _, _) in runs.items():
        assert info["is_success"], (dt, info["failure_reason"])
    t_ref, d_ref = runs[0.05][1], runs[0.05][2]
    durations = [t[-1] for _, t, _ in runs.values()]
    assert max(durations) - min(durations) < 0.25 * max(durations)  # same opening time within 25 %
    # the search before the first pull ends at the same physical time at every rate, within 0.35 s
    # (each of its ~6 stage switches, unlatching included, falls on a control step: up to 0.05 s
    # each at 0.05 s; measured spread 0.27 s, room door); the estimate jumps there (to the probe's
    # measured direction), so the trajectories are compared away from that instant
    ends = [t[np.flatnonzero(np.array(phases[dt]) == "probing")[-1]] if "probing" in phases[dt] else 0.0
            for dt, (_, t, _) in runs.items()]
    assert max(ends) - min(ends) < 0.35, ends
    assert (min(ends) > 0.0) == start_probe
    grid = np.linspace(0.5, min(durations), 40)
    grid = grid[np.abs(grid[:, None] - np.array(ends)[None, :]).min(axis=1) > 0.35]
    for dt in (0.02, 0.01):
        _, t, d = runs[dt]
        # largest gap measured: 0.14 (lid without the start probe, 0.01 vs 0.05 s, during the
        # first second of the turn)
        assert np.max(np.abs(np.interp(grid, t, d) - np.interp(grid, t_ref, d_ref))) < 0.15, dt


def test_thesis_preset_is_rate_dependent_by_design():
    """The thesis's per-iteration values mean different physical behaviour at another rate: at 0.01 s
    its haptic step per second is 5x that at 0.05 s (why v2 uses physical units)."""
    a = ClassicalPolicyConfig.thesis(control_dt=0.05).online
    b = ClassicalPolicyConfig.thesis(control_dt=0.01).online
    assert a.haptic_step(0.05) == b.haptic_step(0.01) == 0.1  # the printed alpha per iteration
    assert b.haptic_rate == pytest.approx(5 * a.haptic_rate)


def test_control_period_mismatch_is_a_clear_error():
    env = gym.make(door_gym.registration.FAMILY_TO_ID_V1["drawer"], control_dt=0.02)
    with pytest.raises(ValueError, match="control_dt"):
        ClassicalPolicy(env=env)
    policy = ClassicalPolicy.for_env(env)
    assert policy.config.control_dt == pytest.approx(0.02)
    env = gym.make(door_gym.registration.FAMILY_TO_ID_V1["drawer"], max_force=60.0)
    assert ClassicalPolicy(env=env).config.force.force_limit == 60.0


def _observation():
    env = gym.make(door_gym.registration.FAMILY_TO_ID_V1["drawer"])
    obs, _ = env.reset(seed=0)
    return env, obs


@pytest.mark.parametrize("key, index, value, status", [
    ("wrench_ee", 0, np.nan, "sensor_fault:non_finite_wrench_ee"),
    ("wrench_ee", 4, np.inf, "sensor_fault:non_finite_wrench_ee"),
    ("arm_qpos", 2, np.nan, "sensor_fault:non_finite_arm_qpos"),
    ("arm_qvel", 6, -np.inf, "sensor_fault:non_finite_arm_qvel"),
    ("wrench_ee", 1, 5000.0, "sensor_fault:saturated_wrench_ee"),
    ("arm_qpos", 3, 3.0, "sensor_fault:arm_qpos_out_of_range"),
])
def test_bad_readings_give_a_safe_stop(key, index, value, status):
    _, obs = _observation()
    policy = ClassicalPolicy()
    policy.reset()
    obs[key] = obs[key].copy()
    obs[key][index] = value
    action, _ = policy.predict(obs)
    assert np.all(action == 0) and action.dtype == np.float32
    assert policy.diagnostics["status"] == status and policy.diagnostics["phase"] == "safe_stop"
    # latched until reset, even if the reading recovers
    _, clean = _observation()
    assert np.all(policy.predict(clean)[0] == 0)
    policy.reset()
    assert policy.predict(clean)[0].any() or policy.diagnostics["status"] == "ok"


@pytest.mark.parametrize("key", ["wrench_ee", "arm_qpos"])
def test_frozen_reading_gives_a_safe_stop(key):
    env, obs = _observation()
    policy = ClassicalPolicy()
    policy.reset()
    frozen = obs[key].copy()
    for _ in range(40):
        action, _ = policy.predict(obs)
        assert np.isfinite(action).all()
        obs, *_ = env.step(action)
        obs[key] = frozen
        if policy.diagnostics["status"] != "ok":
            break
    assert policy.diagnostics["status"] == f"sensor_fault:frozen_{key}"


def test_an_exception_inside_the_pipeline_is_a_safe_stop(monkeypatch):
    _, obs = _observation()
    policy = ClassicalPolicy()
    policy.reset()

    def boom(*args, **kwargs):
        raise RuntimeError("solver crashed")

    monkeypatch.setattr(policy._planners[0], "step", boom)
    action, _ = policy.predict(obs)
    assert np.all(action == 0) and policy.diagnostics["status"] == "policy_error:RuntimeError"


def test_wrong_shape_is_a_value_error():
    _, obs = _observation()
    obs["wrench_ee"] = obs["wrench_ee"][:3]
    with pytest.raises(ValueError, match="wrench_ee"):
        ClassicalPolicy().predict(obs)


# ------------------------------------------------------------------ modules
def test_circle_fit_recovers_radius_and_line():
    theta = np.linspace(0.0, 0.2, 30)
    arc = np.column_stack([0.8 * np.cos(theta), 0.8 * np.sin(theta), np.full(30, 0.9)])
    radius, line_rms, circle_rms = fit_circle(arc)
    assert radius == pytest.approx(0.8, rel=1e-6) and circle_rms < 1e-9 and line_rms > 1e-3
    line = np.column_stack([np.linspace(0, 0.15, 30), 0.3 * np.linspace(0, 0.15, 30), np.zeros(30)])
    radius, line_rms, _ = fit_circle(line + 1e-7 * np.random.default_rng(0).normal(size=line.shape))
    assert radius > 100.0 and line_rms < 1e-6


@pytest.mark.parametrize("radius, kind", [(0.4, "revolute"), (0.9, "revolute"), (None, "prismatic")])
def test_classifier_decides_from_the_path(radius, kind):
    clf = MechanismTypeClassifier(MechanismTypeConfig(enabled=True))
    for s in np.linspace(0.0, 0.15, 200):
        if radius is None:
            p = np.array([0.5 + 0.8 * s, 0.2 - 0.6 * s, 0.7])
        else:
            p = np.array([radius * math.cos(s / radius), radius * math.sin(s / radius), 0.85])
        clf.update(p)
    assert clf.kind == kind
    if radius is not None:
        assert clf.radius == pytest.approx(radius, rel=0.01)


def test_prismatic_lock_keeps_a_long_straight_path_prismatic_when_it_bends_later():
    """MechanismTypeConfig.prismatic_lock_path: 0.12 m of straight slider path, then a bend of
    R = 0.5 m (what a few millimetres of slip across the bar do to the measured path): without the
    lock the classifier turns revolute, with it the decision stays prismatic; a hinge's arc is
    still typed revolute with the lock."""
    def path(bend_radius):
        pts = [np.array([s, 0.0, 0.8]) for s in np.linspace(0.0, 0.12, 120)]
        for s in np.linspace(0.0, 0.10, 100)[1:]:
            a = s / bend_radius  # tangent continuation, curving toward +y
            pts.append(np.array([0.12 + bend_radius * math.sin(a), bend_radius * (1.0 - math.cos(a)), 0.8]))
        return pts

    kinds = {}
    for lock in (None, 0.10):
        clf = MechanismTypeClassifier(MechanismTypeConfig(enabled=True, prismatic_lock_path=lock))
        seen = [clf.update(p) for p in path(0.5)]
        kinds[lock] = (seen[119], clf.kind, clf.locked)
    assert kinds[None][0] == "prismatic" and kinds[None][1] == "revolute" and not kinds[None][2]
    assert kinds[0.10] == ("prismatic", "prismatic", True)
    hinge = MechanismTypeClassifier(MechanismTypeConfig(enabled=True, prismatic_lock_path=0.10))
    for s in np.linspace(0.0, 0.2, 250):
        hinge.update(np.array([0.6 * math.cos(s / 0.6), 0.6 * math.sin(s / 0.6), 0.85]))
    assert hinge.kind == "revolute" and not hinge.locked
    with pytest.raises(ValueError, match="prismatic_lock_path"):
        MechanismTypeConfig(prismatic_lock_path=-0.1)


def test_rotation_ratio_types_an_arc_revolute_only_when_the_hand_turns_with_it():
    """MechanismTypeConfig.rotation_ratio: a hinge's arc with the hand turning with the handle is
    revolute; the same arc with the hand's orientation fixed (a slider's path bent by slip across
    the bar) is not; hand_rotation_about is the rotation vector's component along the axis."""
    from policies.mechanism_type import hand_rotation_about

    def Rz(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    assert hand_rotation_about(Rz(0.1), Rz(0.4), np.array([0.0, 0.0, 1.0])) == pytest.approx(0.3)
    assert hand_rotation_about(Rz(0.0), Rz(0.3), np.array([0.0, 0.0, -1.0])) == pytest.approx(-0.3)
    R = 0.6
    arc = [(np.array([R * math.cos(s / R), R * math.sin(s / R), 0.85]), s / R) for s in np.linspace(0.0, 0.2, 250)]
    kinds = {}
    for ratio in (None, 0.25):
        for turning in (True, False):
            clf = MechanismTypeClassifier(MechanismTypeConfig(enabled=True, rotation_ratio=ratio))
            for p, angle in arc:
                clf.update(p, Rz(angle if turning else 0.0))
            kinds[ratio, turning] = clf.kind
    assert kinds[None, True] == kinds[None, False] == "revolute"
    assert kinds[0.25, True] == "revolute" and kinds[0.25, False] != "revolute"
    # without orientations the test is skipped (the decision by the path alone)
    clf = MechanismTypeClassifier(MechanismTypeConfig(enabled=True, rotation_ratio=0.25))
    for p, _ in arc:
        clf.update(p)
    assert clf.kind == "revolute"
    with pytest.raises(ValueError, match="rotation_ratio"):
        MechanismTypeConfig(rotation_ratio=0.0)


class _SliderWorld:
    """A point hand on a frictionless slider along ``axis`` with a stop at 0 (opening > 0), held by
    a stiff spring across the axis: the force of the environment on the hand."""

    def __init__(self, axis):
        self.axis = np.asarray(axis, float) / np.linalg.norm(axis)
        self.p = np.zeros(3)
        self.target = np.zeros(3)

    def step(self, v, dt):
        self.target = self.target + np.asarray(v) * dt
        along = max(0.0, float(self.target @ self.axis))
        self.p = along * self.axis
        return -1000.0 * (self.target - self.p)  # the constraint (and the arm's compliance) push back


def _recover(world, rec, e, y_fingers, dt=0.05):
    force = np.zeros(3)
    for _ in range(60):
        if rec.observe(world.p, e, 0.05, force, y_fingers):
            break
        force = world.step(0.05 * e, dt)
    assert rec.active, "the pull into the stop was not detected"
    for _ in range(400):
        cmd = rec.step(world.p, force)
        if cmd.done:
            return cmd
        force = world.step(cmd.velocity_world, dt)
    raise AssertionError("the recovery did not finish")



def test_recovery_finds_the_free_axis_of_a_slider_pulled_into_its_stop():
    world = _SliderWorld([0.0, 1.0, 0.0])
    rec = BlockedPullRecovery(RecoveryConfig(enabled=True), 0.05)
    e = np.array([np.cos(np.radians(40)), -np.sin(np.radians(40)), 0.0])  # 40 deg into the stop
    cmd = _recover(world, rec, e, np.array([0.0, 0.0, 1.0]))
    assert cmd.done and cmd.direction_world @ world.axis > 0.95, cmd.direction_world
    assert not rec.active and rec.count == 1


def test_recovery_is_not_triggered_by_a_pull_that_moves():
    dt = 0.05
    world = _SliderWorld([1.0, 0.0, 0.0])
    rec = BlockedPullRecovery(RecoveryConfig(enabled=True), dt)
    e = np.array([1.0, 0.0, 0.0])
    force = np.zeros(3)
    for _ in range(100):
        assert not rec.observe(world.p, e, 0.05, force, np.array([0.0, 0.0, 1.0]))
        force = world.step(0.05 * e, dt)


def test_circle_fit_axis_follows_the_sense_of_rotation():
    s = np.linspace(0.0, 0.2, 30)
    ccw = np.column_stack([0.5 * np.cos(s / 0.5), 0.5 * np.sin(s / 0.5), np.zeros(30)])
    *_, axis = fit_circle(ccw, with_axis=True)
    np.testing.assert_allclose(axis, [0.0, 0.0, 1.0], atol=1e-9)
    *_, axis = fit_circle(ccw[::-1], with_axis=True)
    np.testing.assert_allclose(axis, [0.0, 0.0, -1.0], atol=1e-9)


def test_recovery_measures_the_opening_from_the_episode_start():
    """A slider nudged 3 mm open before the pull (by the unlatching phase) and pushed back shut by
    a pull into its stop: measured from the pull's start that closing motion reads as "opened" and
    removes the free candidates; measured from the episode's first step (the mechanism starts at
    its closed stop) it is no motion at all, and the free axis is found."""
    axis = np.array([0.0, 1.0, 0.0])
    e = np.array([np.cos(np.radians(40)), -np.sin(np.radians(40)), 0.0])  # 40 deg into the stop
    y_fingers = np.array([0.0, 0.0, 1.0])
    results = {}
    for with_origin in (True, False):
        world = _SliderWorld(axis)
        rec = BlockedPullRecovery(RecoveryConfig(enabled=True), 0.05)
        if with_origin:
            rec.set_origin(world.p)  # closed, before the nudge
        world.p = world.target = 0.003 * axis  # the nudge
        results[with_origin] = _recover(world, rec, e, y_fingers).direction_world @ axis
    assert results[True] > 0.95
    assert results[False] < 0.5  # the pull-start reference keeps the old (blocked) estimate


def test_lateral_compliance_bounds_the_force_across_a_misaimed_pull():
    """Pulling 30 deg off a free slider's axis: the arm's spring across the constraint loads up
    without bound; with the lateral compliance the hand follows the constraint and the force
    settles where the compliance matches the drift, (|F_lat| - 5 N) x 0.002 m/s/N = 0.05 sin 30."""
    from policies.config import ForceRegulationConfig

    cfg = ForceRegulationConfig(enabled=True, lateral_gain=0.002)
    e = np.array([np.cos(np.radians(30)), np.sin(np.radians(30)), 0.0])
    peaks = {}
    for compliant in (False, True):
        world = _SliderWorld([1.0, 0.0, 0.0])
        force = np.zeros(3)
        for _ in range(60):  # 3 s at 0.05 s
            v = 0.05 * e
            lat = FR.lateral_velocity(cfg, force, e) if compliant else None
            force = world.step(v if lat is None else v + lat, 0.05)
        peaks[compliant] = float(np.linalg.norm(force - (force @ e) * e))
    assert peaks[False] > 60.0
    assert peaks[True] < 20.0


def test_start_probe_sets_the_estimate_before_the_first_pull():
    """RecoveryConfig.probe_at_start (v2.2 default): a sliding lid grasped with the pull turned
    0.6 rad toward its closed stop. The search runs as phase "probing" before the online loop, and
    the online loop starts along the lid's axis instead of along e0 (dot = -sin 0.6 = -0.56)."""
    env = gym.make(door_gym.registration.FAMILY_TO_ID_V1["sliding_lid"])
    policy = ClassicalPolicy.for_env(env)
    policy.reset()
    obs, info = env.reset(seed=5, options={"misalignment": -0.6})
    phases, dots = [], []
    for _ in range(400):
        action, _ = policy.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        phases.append(policy.diagnostics["phase"])
        dots.append(float(policy.diagnostics["direction_ee"] @ info["true_direction_ee"]))
        if term or trunc:
            break
    assert info["is_success"], info["failure_reason"]
    first_online = phases.index("startup")
    assert "probing" in phases[:first_online] and "recovery" not in phases
    assert dots[first_online - 1] < 0.0  # e0 pointed into the stop until the search ended
    online = [d for d, p in zip(dots, phases) if p in ("startup", "regular")]
    assert min(online) > 0.9 and np.mean(online) > 0.97
    result = policy._planners[0].recovery.last_result
    assert result["initial"] and policy.diagnostics["recoveries"] == 0  # not counted as a recovery


def _v22(config: ClassicalPolicyConfig) -> ClassicalPolicyConfig:
    """``config`` with v2.3's changes undone (Nyquist notch off, no rotation_ratio, piqp for both
    QPs): v2.2 (``experiments.policy_releases.presets.v2_2()`` is this of ``v2_3()``)."""
    return dataclasses.replace(config, force=dataclasses.replace(config.force, nyquist_notch=False),
                               mechanism_type=dataclasses.replace(config.mechanism_type, rotation_ratio=None),
                               joint_qp=dataclasses.replace(config.joint_qp, solver="piqp"),
                               splitter=dataclasses.replace(config.splitter, lcqp_backend="piqp", socp_backend="clarabel"))


def test_v23_and_later_defaults_are_v22_plus_the_notch_and_the_rotation_ratio():
    cfg = ClassicalPolicyConfig()
    assert cfg.force.nyquist_notch and cfg.mechanism_type.rotation_ratio == 0.25
    assert cfg.joint_qp.solver == "active_set" and cfg.splitter.lcqp_backend == "projection"
    assert cfg.splitter.socp_backend == "exact"
    thesis = ClassicalPolicyConfig.thesis()
    assert not thesis.force.enabled and not thesis.mechanism_type.enabled
    assert v2_2() == _v22(v2_3())


def test_v24_binds_the_probe_force_to_the_env_force_limit():
    """v2.4: RecoveryConfig.probe_force_fraction 0.5 of the env's limit; 50 N at the standard 100 N
    (as v2.3: the standard and Hard results do not change), 30 N at 60 N; v2.3's preset keeps 50 N."""
    import gymnasium as gym

    import door_gym  # noqa: F401

    cfg = ClassicalPolicyConfig()
    assert cfg.recovery.probe_force_fraction == 0.5
    assert v2_3() == dataclasses.replace(
        cfg, recovery=dataclasses.replace(cfg.recovery, probe_force_fraction=None))
    for env_id, kwargs, v24, v23 in (("door_gym/AnyMechanism-v1", {}, 50.0, 50.0),
                                     ("door_gym/HardAnyMechanism-v1", {}, 50.0, 50.0),
                                     ("door_gym/GentleAnyMechanism-v1", {"max_force": 60.0}, 30.0, 50.0)):
        env = gym.make(env_id, **kwargs)
        assert ClassicalPolicy.for_env(env).config.recovery.probe_force == pytest.approx(v24)
        assert ClassicalPolicy(ClassicalPolicyConfig(), env=env).config.recovery.probe_force == pytest.approx(v24)
        assert ClassicalPolicy.for_env(env, v2_3()).config.recovery.probe_force == v23
        # the planner's recovery uses the bound value
        assert ClassicalPolicy.for_env(env)._planners[0].recovery.config.probe_force == pytest.approx(v24)
        env.close()
    assert ClassicalPolicy().config.recovery.probe_force == 50.0  # unbound: the dataclass value
    # a cap, never a raise: an explicit smaller probe_force is kept, a limit above 100 N keeps 50 N,
    # an infinite limit leaves it alone, and binding twice changes nothing
    from policies.classical import _bind_to_env

    explicit = dataclasses.replace(cfg, recovery=dataclasses.replace(cfg.recovery, probe_force=20.0))
    for limit, expected in ((100.0, 20.0), (30.0, 15.0)):
        env = gym.make("door_gym/AnyMechanism-v1", max_force=limit)
        assert _bind_to_env(explicit, env, adopt_dt=True).recovery.probe_force == pytest.approx(expected)
        env.close()
    env = gym.make("door_gym/AnyMechanism-v1", max_force=200.0)
    once = _bind_to_env(cfg, env, adopt_dt=True)
    assert once.recovery.probe_force == 50.0 and _bind_to_env(once, env, adopt_dt=True) == once
    env.close()
    env = gym.make("door_gym/AnyMechanism-v1", max_force=float("inf"))
    assert _bind_to_env(cfg, env, adopt_dt=True).recovery.probe_force == 50.0
    env.close()


def test_joint_limit_horizon_keeps_the_arm_off_its_hard_stops():
    """v2.2 JointQPConfig.limit_horizon = 0.25 s. A room door (tuning episode base 8, #8) on which the
    printed eq. 5.46 (reach the limit within one step) drove joint 2 into its hard stop at ~1.8 rad/s
    while joint 5 sat on its limit: a one-step 283 N spike, excessive_force. With the horizon joint 2
    stays off its stop (joint 5 still touches its limit, slowly: measured peak |F| 36 N) and the
    door opens. (v2.3: without the horizon joint 2 still hits its stop, but that episode stays below
    the force limit; the failure is checked on v2.2, the release the horizon was measured on.)"""
    import mujoco
    from door_gym_lab.evaluate import episode_seed

    def run(config):
        env = gym.make(door_gym.registration.FAMILY_TO_ID_V1["room_door"])
        policy = ClassicalPolicy.for_env(env, config)
        policy.reset()
        obs, info = env.reset(seed=episode_seed(8, "room_door", 8))
        m, d = env.unwrapped.model, env.unwrapped.data
        hits = set()
        for _ in range(400):
            action, _ = policy.predict(obs)
            obs, _, term, trunc, info = env.step(action)
            for k in range(d.nefc):
                if d.efc_type[k] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT:
                    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, d.efc_id[k])
                    if name.startswith("joint"):
                        hits.add(name)
            if term or trunc:
                break
        return info, hits

    default = ClassicalPolicyConfig()
    info, hits = run(default)
    assert info["is_success"] and "joint2" not in hits, (info["failure_reason"], hits)
    assert info["peak_force"] < 60.0
    printed = dataclasses.replace(default, joint_qp=dataclasses.replace(default.joint_qp, limit_horizon=None))
    info, hits = run(printed)
    assert "joint2" in hits, (info["failure_reason"], hits)
    info, hits = run(_v22(printed))
    assert "joint2" in hits and info["failure_reason"] == "excessive_force", (info["failure_reason"], hits)


def test_nyquist_notch_removes_the_period_two_force_oscillation_on_a_stiff_slider():
    """ForceRegulationConfig.nyquist_notch: on this sliding door (a tuning episode) the lateral
    compliance and the speed factor, both integral actions on a stiff grasp, drive the force into
    a growing period-2 oscillation (peak 98 N against the 100 N limit); on the mean of the last
    two force samples the same episode peaks near 66 N."""
    from door_gym_lab.evaluate import episode_seed

    env = gym.make(door_gym.registration.FAMILY_TO_ID_V1["sliding_door"])
    peaks = {}
    for notch in (False, True):  # on v2.2, the release the notch was measured on (v2.3 has it on)
        cfg = _v22(ClassicalPolicyConfig())
        cfg = dataclasses.replace(cfg, force=dataclasses.replace(cfg.force, nyquist_notch=notch))
        policy = ClassicalPolicy.for_env(env, config=cfg)
        obs, info = env.reset(seed=episode_seed(10, "sliding_door", 16))
        policy.reset()
        forces = []
        for _ in range(400):
            action, _ = policy.predict(obs)
            obs, _, term, trunc, info = env.step(action)
            forces.append(float(np.linalg.norm(obs["wrench_ee"][:3])))
            if term or trunc:
                break
        assert info["is_success"], (notch, info["failure_reason"])
        d = np.diff(forces)
        alternations = int(np.sum((d[1:] * d[:-1] < 0) & (np.abs(d[1:]) > 10.0)))  # big zig-zags
        peaks[notch] = (info["peak_force"], alternations)
    assert peaks[False][0] > 85.0 and peaks[True][0] < 75.0, peaks
    assert peaks[True][1] < peaks[False][1], peaks


def test_v24_probe_stops_before_a_60n_limit_on_a_stiff_rail():
    """The v2.4 measurement in one episode: a sliding lid of the Gentle distribution at a 60 N limit
    (tuning seed 20007). v2.3's search before the first pull probes across the rail until |F| has
    risen by 50 N and ends the episode on the force limit (61 N at step 28, still probing); with the
    early stop at 30 N the search finds the axis and the lid is opening by step 60 (peak ~37 N)."""
    env = gym.make("door_gym/GentleAnyMechanism-v1", max_force=60.0)
    out = {}
    for name, cfg in (("v2.3", v2_3()), ("v2.4", ClassicalPolicyConfig())):
        policy = ClassicalPolicy.for_env(env, cfg)
        obs, info = env.reset(seed=20007)
        policy.reset()
        for _ in range(60):
            action, _ = policy.predict(obs)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        out[name] = (info["failure_reason"], info["peak_force"], info["opening_fraction"], policy.diagnostics["phase"])
    env.close()
    assert out["v2.3"][0] == "excessive_force" and out["v2.3"][3] == "probing"
    assert out["v2.4"][0] is None and out["v2.4"][1] < 45.0 and out["v2.4"][2] > 0.05
