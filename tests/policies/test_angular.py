import numpy as np
import pytest

from policies.angular import misalignment_angle, plan_angular_velocity
from policies.config import AngularPlannerConfig

CFG = AngularPlannerConfig()


def test_aligned_gives_zero():
    np.testing.assert_allclose(plan_angular_velocity(np.array([0, 0, -1.0]), CFG), 0, atol=1e-15)


def test_eq_5_6_value_and_axis():
    angle = 0.3
    n = np.array([np.sin(angle), 0.0, -np.cos(angle)])  # estimate tilted toward +x
    omega = plan_angular_velocity(n, CFG)
    expected = CFG.k * angle * np.cross([0, 0, 1.0], -n)  # eq. 5.6
    np.testing.assert_allclose(omega, expected, atol=1e-12)
    # rotating z_EE about omega moves it toward -n
    z = np.array([0, 0, 1.0])
    assert np.dot(z + 1e-3 * np.cross(omega, z), -n) > np.dot(z, -n)


def test_robust_at_arccos_bounds():
    for n in (np.array([0, 0, -1 - 1e-15]), np.array([0, 0, 1.0 + 1e-15]), np.zeros(3), np.array([0, 0, 5.0])):
        omega = plan_angular_velocity(n, CFG)
        assert np.all(np.isfinite(omega))
        np.testing.assert_allclose(omega, 0, atol=1e-12)
    assert misalignment_angle(np.array([0, 0, 1.0])) == pytest.approx(np.pi)
