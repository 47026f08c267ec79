import dataclasses
import math

import pytest

from policies.config import (
    AngularPlannerConfig,
    ClassicalPolicyConfig,
    ForceRegulationConfig,
    InitialEstimationConfig,
    JointQPConfig,
    MechanismTypeConfig,
    OnlineEstimationConfig,
    RecoveryConfig,
    RobotLimits,
    SensorFaultConfig,
    SplitterConfig,
    UnlatchConfig,
    VelocityProfileConfig,
    WallAvoidanceConfig,
    per_second,
)
from policies.velocity_profile import VelocityProfile

THESIS_DT = 1.0 / 240.0


def test_sub_configuration_defaults_are_the_default_policy():
    """Each dataclass's own defaults say what ``ClassicalPolicyConfig()`` does (no overlays)."""
    cfg = ClassicalPolicyConfig()
    for f in dataclasses.fields(ClassicalPolicyConfig):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            assert value == type(value)(), f.name
    assert RecoveryConfig().enabled is True and RecoveryConfig().probe_at_start is True
    assert RecoveryConfig().probe_force_fraction == 0.5  # v2.4
    assert UnlatchConfig().enabled is True
    force = ForceRegulationConfig()
    assert force.enabled and force.nyquist_notch and (force.lateral_gain, force.torque_gain) == (0.002, 0.05)
    assert MechanismTypeConfig().enabled and MechanismTypeConfig().rotation_ratio == 0.25
    assert JointQPConfig().limit_horizon == 0.25
    assert AngularPlannerConfig().k == 0.1
    assert OnlineEstimationConfig().haptic_force_ref == 10.0
    assert SensorFaultConfig().enabled and WallAvoidanceConfig().enabled
    assert not InitialEstimationConfig().enabled  # e0 = [0, 0, -1], as sec. 7.1


def test_default_preset_is_in_physical_units():
    """The default's rates at 0.05 s are the thesis's per-iteration numbers (why they were chosen),
    and at another period the same physical rates."""
    cfg = ClassicalPolicyConfig()
    assert cfg.online.haptic_step(0.05) == 0.1 and cfg.splitter.gamma(0.05) == pytest.approx(0.01)
    assert cfg.initial.probe_steps(0.05) == 3
    assert VelocityProfile(cfg.profile, 20, 0.05).alpha_init == 0.5
    assert cfg.online.cutoff == 1.0  # Hz, not a fraction of the sampling rate
    for dt in (0.05, 0.02, 0.01, THESIS_DT):
        at = dataclasses.replace(cfg, control_dt=dt)
        assert at.total_iterations * dt == pytest.approx(at.duration, abs=dt)
        assert at.n_startup * dt == pytest.approx(at.startup_time, abs=dt)
        assert at.online.haptic_step(dt) / dt == pytest.approx(2.0)
        assert at.initial.probe_steps(dt) == max(1, round(0.15 / dt))


def test_thesis_preset_is_the_printed_sec_7_1_values_at_1_240_s():
    cfg = ClassicalPolicyConfig.thesis()
    dt = cfg.control_dt
    assert dt == THESIS_DT and cfg.total_iterations == 1100 and cfg.duration == 1100 * dt
    assert cfg.n_startup == 110 and cfg.buffer_length == 110  # eq. 2.1: floor(N_total / 10); L_buff = N_start-up
    # the per-iteration numbers as printed, exactly (the pipeline uses these floats)
    assert cfg.online.haptic_step(dt) == 0.1  # alpha, eq. 4.3
    profile = VelocityProfile(cfg.profile, cfg.n_startup, dt)
    assert (profile.alpha_init, profile.alpha_regular, profile.t0) == (0.5, 0.5, 110 // 3)  # eq. 5.2
    assert cfg.splitter.gamma(dt) == 0.01  # eq. 5.13 (not printed for the simulation)
    assert cfg.initial.probe_steps(dt) == 3 and cfg.initial.settle_time == 0.0  # N_m (if turned on)
    assert cfg.online.cutoff == 1.0 / (50.0 * dt)  # f_c = f0
    assert (cfg.online.mixing, cfg.online.haptic_force_ref) == (0.5, 0.0)
    assert (cfg.profile.v1, cfg.profile.v2) == (0.025, 0.1)
    assert cfg.angular.k == 0.2
    s = cfg.splitter
    assert (s.controller, s.c1, s.c2, s.beta, s.r_lim, s.lambda_rate, s.n_polygon) == ("c2", 1, 1, 0.5, 0.1, 0.1, 32)
    assert cfg.joint_qp.kp[0] == 600 and cfg.joint_qp.kd[-1] == 10 and cfg.joint_qp.limit_horizon is None  # eq. 5.46, 5.52
    assert not cfg.initial.enabled
    # the v2 modules that change the pull are off; the safety nets stay on (see thesis()'s docstring)
    assert not (cfg.mechanism_type.enabled or cfg.recovery.enabled or cfg.force.enabled or cfg.unlatch.enabled)
    assert cfg.sensors.enabled and cfg.walls.enabled


@pytest.mark.parametrize("dt", [0.05, 0.02, 0.01, THESIS_DT, 1.0 / 60.0])
def test_thesis_at_another_period_keeps_the_per_iteration_numbers(dt):
    cfg = ClassicalPolicyConfig.thesis(control_dt=dt, n_total=400)
    assert cfg.n_startup == 40
    assert cfg.online.haptic_step(dt) == 0.1 and cfg.splitter.gamma(dt) == 0.01
    assert VelocityProfile(cfg.profile, 40, dt).alpha_init == 0.5 and cfg.initial.probe_steps(dt) == 3
    assert cfg.online.cutoff == pytest.approx(1 / (50 * dt))


@pytest.mark.parametrize("dt", [0.05, 0.02, 0.01, 1.0 / 60.0])
def test_a_change_of_period_keeps_the_presets_time_base(dt):
    """``for_env`` adopts the env's period with ``at_control_dt``: the thesis's per-iteration values
    stay (it is the thesis at that period), the default's physical ones stay."""
    assert ClassicalPolicyConfig.thesis().at_control_dt(dt) == ClassicalPolicyConfig.thesis(control_dt=dt)
    default = ClassicalPolicyConfig()
    assert default.at_control_dt(dt) == dataclasses.replace(default, control_dt=dt)
    tuned = ClassicalPolicyConfig.tuned().at_control_dt(dt)
    assert tuned.online.haptic_step(dt) == 0.1 and tuned.online.cutoff == pytest.approx(1 / (20 * dt))


def test_per_second_is_exact():
    for dt in (0.05, 0.025, 0.02, 0.01, THESIS_DT, 1.0 / 60.0, 0.003):
        for a in (0.1, 0.5, 0.01, 0.3):
            assert per_second(a, dt) * dt == a


def test_n_startup_floors():
    assert ClassicalPolicyConfig.thesis(n_total=1100).n_startup == 110
    assert ClassicalPolicyConfig.thesis(n_total=99).n_startup == 9


@pytest.mark.parametrize("dt", [THESIS_DT, 0.05, 0.01, 0.02])
def test_thesis_loop_recovers_its_iteration_counts_exactly(dt):
    for n in (10, 99, 400, 600, 1100, 5000):
        cfg = ClassicalPolicyConfig.thesis(control_dt=dt, n_total=n)
        assert (cfg.total_iterations, cfg.n_startup, cfg.buffer_length) == (n, n // 10, n // 10)
        moved = cfg.at_control_dt(0.05)  # the thesis keeps its iterations across a change of period
        assert (moved.total_iterations, moved.n_startup, moved.buffer_length) == (n, n // 10, n // 10)


def test_with_total_iterations_follows_each_presets_rule():
    thesis = ClassicalPolicyConfig.thesis(control_dt=0.05).with_total_iterations(600)
    assert (thesis.total_iterations, thesis.n_startup, thesis.buffer_length) == (600, 60, 60)
    default = ClassicalPolicyConfig().with_total_iterations(600)  # the default keeps its 1 s start-up and buffer
    assert (default.total_iterations, default.n_startup, default.buffer_length) == (600, 20, 20)
    with pytest.raises(ValueError, match="n_total"):
        ClassicalPolicyConfig().with_total_iterations(5)


def test_tuned_preset():
    cfg = ClassicalPolicyConfig.tuned()
    assert cfg.control_dt == 0.05 and cfg.online.cutoff == 1.0  # 1 / (20 dt)
    assert cfg.online.haptic_step(0.05) == 0.1 and cfg.angular.k == 0.2


def test_real_robot_preset():
    cfg = ClassicalPolicyConfig.real_robot()
    assert cfg.control_dt == 0.05 and cfg.total_iterations == 500 and cfg.n_startup == 50
    assert (cfg.profile.v1, cfg.profile.v2) == (0.005, 0.01)
    assert cfg.initial.enabled and cfg.initial.probe_steps(0.05) == 3 and cfg.initial.probe_speed == 0.005
    assert cfg.initial.settle_time == 0.0
    assert cfg.splitter.gamma(0.05) == 0.5


def test_q_mid():
    mid = RobotLimits().q_mid
    assert mid[3] == pytest.approx((-3.0718 - 0.0698) / 2)


@pytest.mark.parametrize(
    "factory, field",
    [
        (lambda: InitialEstimationConfig(n_x=4), "n_x"),
        (lambda: InitialEstimationConfig(probe_time=0.0), "probe_time"),
        (lambda: InitialEstimationConfig(settle_time=-1.0), "settle_time"),
        (lambda: InitialEstimationConfig(force_reference="end"), "force_reference"),
        (lambda: OnlineEstimationConfig(mixing=1.5), "mixing"),
        (lambda: OnlineEstimationConfig(haptic_rate=0.0), "haptic_rate"),
        (lambda: OnlineEstimationConfig(haptic_rate=math.inf), "haptic_rate"),
        (lambda: OnlineEstimationConfig(haptic_force_ref=-1.0), "haptic_force_ref"),
        (lambda: OnlineEstimationConfig(cutoff_hz=0.0), "cutoff_hz"),
        (lambda: VelocityProfileConfig(v2=0), "v2"),
        (lambda: VelocityProfileConfig(rate_init=0.0), "rate_init"),
        (lambda: VelocityProfileConfig(rate_regular=-1.0), "rate_regular"),
        (lambda: AngularPlannerConfig(k=-0.1), "k"),
        (lambda: SplitterConfig(controller="c9"), "controller"),
        (lambda: SplitterConfig(n_polygon=2), "n_polygon"),
        (lambda: SplitterConfig(mid_range_rate=-1.0), "mid_range_rate"),
        (lambda: SplitterConfig(lcqp_backend="osqp"), "lcqp_backend"),
        (lambda: JointQPConfig(kp=(1.0,) * 6), "kp"),
        (lambda: JointQPConfig(regularization=0), "regularization"),
        (lambda: JointQPConfig(limit_margin=0.5), "limit_margin"),
        (lambda: JointQPConfig(limit_horizon=0.0), "limit_horizon"),
        (lambda: JointQPConfig(solver="osqp"), "solver"),
        (lambda: RobotLimits(qdot_max=(-1.0,) * 7), "qdot_max"),
        (lambda: MechanismTypeConfig(window_points=3), "window_points"),
        (lambda: MechanismTypeConfig(rotation_ratio=0.0), "rotation_ratio"),
        (lambda: RecoveryConfig(start_free_ratio=0.0), "start_free_ratio"),
        (lambda: RecoveryConfig(probe_at_start=1), "probe_at_start"),
        (lambda: RecoveryConfig(probe_force_fraction=0.0), "probe_force_fraction"),
        (lambda: RecoveryConfig(probe_force_fraction=1.5), "probe_force_fraction"),
        (lambda: RecoveryConfig(probe_force_fraction=True), "probe_force_fraction"),
        (lambda: ForceRegulationConfig(lateral_gain=-1.0), "lateral_gain"),
        (lambda: ForceRegulationConfig(nyquist_notch=1), "nyquist_notch"),
        (lambda: UnlatchConfig(filter_gain=0.0), "filter_gain"),
        (lambda: SensorFaultConfig(frozen_steps=1), "frozen_steps"),
        (lambda: WallAvoidanceConfig(source="radar"), "source"),
        (lambda: ClassicalPolicyConfig(control_dt=0), "control_dt"),
        (lambda: ClassicalPolicyConfig(online=OnlineEstimationConfig(cutoff_hz=100.0)), "cutoff_hz"),
        (lambda: ClassicalPolicyConfig(duration=-1.0), "duration"),
        (lambda: ClassicalPolicyConfig(duration=0.2), "duration"),
        (lambda: ClassicalPolicyConfig(startup_time=None), "startup_time"),
        (lambda: ClassicalPolicyConfig.thesis(n_total=5), "n_total"),
        (lambda: ClassicalPolicyConfig(time_base="seconds"), "time_base"),
    ],
)
def test_bad_values_name_the_field(factory, field):
    with pytest.raises(ValueError, match=field):
        factory()


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        ClassicalPolicyConfig().duration = 3.0
