import dataclasses

import pytest

from policies.config import (
    ClassicalPolicyConfig,
    InitialEstimationConfig,
    JointQPConfig,
    OnlineEstimationConfig,
    RecoveryConfig,
    RobotLimits,
    SplitterConfig,
    VelocityProfileConfig,
)


def test_thesis_preset_matches_the_printed_nominal_values():
    cfg = ClassicalPolicyConfig.thesis()
    assert cfg.control_dt == pytest.approx(1 / 240) and cfg.n_total == 1100 and cfg.total_iterations == 1100
    assert cfg.n_startup == 110 and cfg.buffer_length == 110  # eq. 2.1: floor(N_total / 10); L_buff = N_start-up
    assert not (cfg.mechanism_type.enabled or cfg.recovery.enabled or cfg.force.enabled)
    assert cfg.angular.k == 0.2  # eq. 5.6's gain as printed (the v2 default uses 0.1)
    assert cfg.per_iteration() == cfg  # nothing physical to convert
    cfg = ClassicalPolicyConfig.thesis(control_dt=0.05, n_total=400)
    assert cfg.control_dt == 0.05 and cfg.n_total == 400
    assert cfg.n_startup == 40
    assert (cfg.online.alpha, cfg.online.mixing) == (0.1, 0.5)
    assert cfg.online.cutoff(cfg.control_dt) == pytest.approx(1 / (50 * 0.05))  # f0, sec. 7.1
    assert (cfg.profile.v1, cfg.profile.v2) == (0.025, 0.1)
    s = cfg.splitter
    assert (s.controller, s.c1, s.c2, s.beta, s.r_lim, s.lambda_rate, s.n_polygon) == ("c2", 1, 1, 0.5, 0.1, 0.1, 32)
    assert cfg.joint_qp.kp[0] == 600 and cfg.joint_qp.kd[-1] == 10  # eq. 5.52
    assert not cfg.initial.enabled


def test_n_startup_floors():
    assert ClassicalPolicyConfig.thesis(n_total=1100).n_startup == 110
    assert ClassicalPolicyConfig.thesis(n_total=99).n_startup == 9


@pytest.mark.parametrize("dt", [0.05, 0.02, 0.01, 1 / 240])
def test_default_preset_is_in_physical_units(dt):
    cfg = dataclasses.replace(ClassicalPolicyConfig(), control_dt=dt)
    assert cfg.total_iterations * dt == pytest.approx(cfg.duration, abs=dt)
    assert cfg.n_startup * dt == pytest.approx(cfg.startup_time, abs=dt)
    assert cfg.online.cutoff(dt) == cfg.online.cutoff_hz  # Hz, not a fraction of the sampling rate
    it = cfg.per_iteration()
    assert it.online.alpha == pytest.approx(cfg.online.haptic_rate * dt) and it.online.haptic_rate is None
    assert it.profile.alpha_init == pytest.approx(cfg.profile.rate_init * dt)
    assert it.splitter.gamma == pytest.approx(cfg.splitter.mid_range_rate * dt)
    assert it.initial.probe_steps == max(1, round(cfg.initial.probe_time / dt))
    assert cfg.mechanism_type.enabled and cfg.recovery.enabled and cfg.force.enabled and cfg.sensors.enabled


def test_real_robot_preset():
    cfg = ClassicalPolicyConfig.real_robot()
    assert cfg.control_dt == 0.05 and cfg.n_total == 500
    assert (cfg.profile.v1, cfg.profile.v2) == (0.005, 0.01)
    assert cfg.initial.enabled and cfg.initial.probe_steps == 3 and cfg.initial.probe_speed == 0.005
    assert cfg.splitter.gamma == 0.5


def test_q_mid():
    mid = RobotLimits().q_mid
    assert mid[3] == pytest.approx((-3.0718 - 0.0698) / 2)


@pytest.mark.parametrize(
    "factory, field",
    [
        (lambda: InitialEstimationConfig(n_x=4), "n_x"),
        (lambda: InitialEstimationConfig(probe_steps=0), "probe_steps"),
        (lambda: OnlineEstimationConfig(mixing=1.5), "mixing"),
        (lambda: OnlineEstimationConfig(alpha=-1), "alpha"),
        (lambda: VelocityProfileConfig(v2=0), "v2"),
        (lambda: SplitterConfig(controller="c9"), "controller"),
        (lambda: SplitterConfig(n_polygon=2), "n_polygon"),
        (lambda: SplitterConfig(gamma=0), "gamma"),
        (lambda: JointQPConfig(kp=(1.0,) * 6), "kp"),
        (lambda: JointQPConfig(regularization=0), "regularization"),
        (lambda: RobotLimits(qdot_max=(-1.0,) * 7), "qdot_max"),
        (lambda: ClassicalPolicyConfig(control_dt=0), "control_dt"),
        (lambda: ClassicalPolicyConfig(online=OnlineEstimationConfig(cutoff_hz=100.0)), "cutoff_hz"),
        (lambda: ClassicalPolicyConfig(duration=-1.0), "duration"),
        (lambda: OnlineEstimationConfig(haptic_force_ref=-1.0), "haptic_force_ref"),
        (lambda: OnlineEstimationConfig(haptic_rate=0.0), "haptic_rate"),
        (lambda: VelocityProfileConfig(rate_init=0.0), "rate_init"),
        (lambda: SplitterConfig(mid_range_rate=-1.0), "mid_range_rate"),
        (lambda: InitialEstimationConfig(settle_time=-1.0), "settle_time"),
        (lambda: JointQPConfig(limit_margin=0.5), "limit_margin"),
        (lambda: JointQPConfig(limit_horizon=0.0), "limit_horizon"),
        (lambda: RecoveryConfig(start_free_ratio=0.0), "start_free_ratio"),
        (lambda: RecoveryConfig(probe_at_start=1), "probe_at_start"),
        (lambda: RecoveryConfig(probe_force_fraction=0.0), "probe_force_fraction"),
        (lambda: RecoveryConfig(probe_force_fraction=1.5), "probe_force_fraction"),
        (lambda: RecoveryConfig(probe_force_fraction=True), "probe_force_fraction"),
    ],
)
def test_bad_values_name_the_field(factory, field):
    with pytest.raises(ValueError, match=field):
        factory()


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        ClassicalPolicyConfig().n_total = 3
