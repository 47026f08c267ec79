import math

import numpy as np
import pytest

from policies.config import VelocityProfileConfig
from policies.velocity_profile import VelocityProfile


@pytest.mark.parametrize("t_init", [40, 110, 9])
def test_continuous_at_t0_and_tends_to_v2(t_init):
    cfg = VelocityProfileConfig(rate_init=None, rate_regular=None)
    profile = VelocityProfile(cfg, t_init)
    assert profile.t0 == t_init // 3
    left = cfg.v1 * 2 / math.pi * math.atan(cfg.alpha_init * (profile.t0 - 1e-9))  # eq. 5.2 first branch
    assert profile(profile.t0) == pytest.approx(left, abs=1e-9)  # continuity (eq. 5.3)
    assert profile(1e7) == pytest.approx(cfg.v2, rel=1e-6)  # limit (eq. 5.4)
    assert profile(0) == 0.0


def test_monotone_and_bounded():
    profile = VelocityProfile(VelocityProfileConfig(rate_init=None, rate_regular=None), 40)
    values = np.array([profile(t) for t in range(400)])
    assert np.all(np.diff(values) >= -1e-12)
    assert values.max() <= 0.1 + 1e-12
    assert values[20] < 0.05  # still slow during start-up
