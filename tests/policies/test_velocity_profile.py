import math

import numpy as np
import pytest

from policies.config import VelocityProfileConfig
from policies.velocity_profile import VelocityProfile

DT = 0.05  # the default rates 10 1/s are the thesis's 0.5 per iteration here


@pytest.mark.parametrize("t_init", [40, 110, 9])
def test_continuous_at_t0_and_tends_to_v2(t_init):
    cfg = VelocityProfileConfig()
    profile = VelocityProfile(cfg, t_init, DT)
    assert profile.t0 == t_init // 3
    left = cfg.v1 * 2 / math.pi * math.atan(profile.alpha_init * (profile.t0 - 1e-9))  # eq. 5.2 first branch
    assert profile(profile.t0) == pytest.approx(left, abs=1e-9)  # continuity (eq. 5.3)
    assert profile(1e7) == pytest.approx(cfg.v2, rel=1e-6)  # limit (eq. 5.4)
    assert profile(0) == 0.0


def test_monotone_and_bounded():
    profile = VelocityProfile(VelocityProfileConfig(), 40, DT)
    values = np.array([profile(t) for t in range(400)])
    assert np.all(np.diff(values) >= -1e-12)
    assert values.max() <= 0.1 + 1e-12
    assert values[20] < 0.05  # still slow during start-up


def test_rates_are_per_second():
    """The same profile in physical time at two control periods (rates in 1/s, not per iteration)."""
    coarse = VelocityProfile(VelocityProfileConfig(), 20, 0.05)  # 1 s start-up
    fine = VelocityProfile(VelocityProfileConfig(), 100, 0.01)
    assert (coarse.alpha_init, fine.alpha_init) == (0.5, 10.0 * 0.01)
    for t in (0.1, 0.5, 2.0, 5.0):
        assert coarse(round(t / 0.05)) == pytest.approx(fine(round(t / 0.01)), abs=3e-3)
