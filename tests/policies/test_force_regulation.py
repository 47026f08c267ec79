import numpy as np
import pytest

from policies import force_regulation as FR
from policies.config import ForceRegulationConfig


def test_speed_factor_ramps_down_between_the_slow_and_stop_forces():
    cfg = ForceRegulationConfig()  # 100 N limit: slows from 35 N, stops at 70 N
    assert FR.speed_factor(cfg, 0.0) == 1.0 and FR.speed_factor(cfg, 35.0) == 1.0
    assert FR.speed_factor(cfg, 52.5) == pytest.approx(0.5)
    assert FR.speed_factor(cfg, 70.0) == 0.0 and FR.speed_factor(cfg, 500.0) == 0.0
    assert FR.speed_factor(ForceRegulationConfig(min_factor=0.2), 500.0) == 0.2


def test_lateral_and_rotational_compliance_formulas():
    cfg = ForceRegulationConfig(enabled=True, lateral_gain=0.002, lateral_deadband=5.0, max_lateral_speed=0.05,
                                torque_gain=0.05, torque_deadband=0.5, max_turn_rate=0.5)
    e = np.array([0.0, 0.0, -1.0])
    assert FR.lateral_velocity(cfg, [0.0, 0.0, 80.0], e) is None  # along the pull: the slow-down's job
    assert FR.lateral_velocity(cfg, [3.0, 0.0, 50.0], e) is None  # within the deadband
    v = FR.lateral_velocity(cfg, [0.0, 25.0, 40.0], e)
    np.testing.assert_allclose(v, [0.0, 0.002 * 20.0, 0.0])  # along the lateral force, (25 - 5) N x gain
    np.testing.assert_allclose(FR.lateral_velocity(cfg, [500.0, 0.0, 0.0], e), [0.05, 0.0, 0.0])  # capped
    assert FR.turn_rate(cfg, [0.3, 0.0, 0.0]) is None
    np.testing.assert_allclose(FR.turn_rate(cfg, [0.0, -6.5, 0.0]), [0.0, -0.05 * 6.0, 0.0])
    np.testing.assert_allclose(np.linalg.norm(FR.turn_rate(cfg, [40.0, 0.0, 30.0])), 0.5)
    off = ForceRegulationConfig(enabled=True, lateral_gain=0.0, torque_gain=0.0)
    assert FR.lateral_velocity(off, [0.0, 50.0, 0.0], e) is None and FR.turn_rate(off, [0.0, 5.0, 0.0]) is None
    for field_name in ("lateral_gain", "lateral_deadband", "torque_gain", "torque_deadband"):
        with pytest.raises(ValueError, match=field_name):
            ForceRegulationConfig(**{field_name: -1.0})
        with pytest.raises(ValueError, match=field_name):
            ForceRegulationConfig(**{field_name: float("nan")})
