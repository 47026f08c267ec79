"""door_gym.ood: every drawn parameter lies outside the family's training range."""

import numpy as np
import pytest

from door_gym.model.mechanisms import FAMILIES, randomization_ranges, sample_params
from door_gym.ood import OODDoorEnv, OODMechanismSampler, ood_ranges


@pytest.mark.parametrize("family", FAMILIES)
def test_ood_draws_lie_outside_the_training_ranges(family):
    train = randomization_ranges(family)
    ood = ood_ranges(family)
    for name in ("size_scale", "panel_mass", "damping", "handle_radius", "handle_standoff"):
        assert getattr(ood, name)[0] >= getattr(train, name)[1], name  # above the training band
    lo, hi = ood.handle_height_frac
    tlo, thi = train.handle_height_frac
    assert hi <= tlo or lo >= thi  # beside the training band
    sampler = OODMechanismSampler()
    rng = np.random.default_rng(0)
    nominal_rng = np.random.default_rng(0)
    for _ in range(20):
        p = sampler(family, rng, 1.0)
        standard = sample_params(family, nominal_rng, 1.0)
        assert p.panel_mass >= train.panel_mass[1] - 1e-9 and p.damping >= train.damping[1] - 1e-9
        assert p.handle_radius >= train.handle_radius[1] - 1e-12
        assert standard.panel_mass <= train.panel_mass[1] + 1e-9  # the standard draw stays inside


def test_ood_env_resets_and_steps_deterministically():
    a, b = OODDoorEnv(family="room_door"), OODDoorEnv(family="room_door")
    oa, ia = a.reset(seed=4)
    ob, ib = b.reset(seed=4)
    assert ia["mechanism"] == ib["mechanism"]
    for k in oa:
        np.testing.assert_array_equal(oa[k], ob[k])
    oa, *_ = a.step(np.zeros(10))
    ob, *_ = b.step(np.zeros(10))
    np.testing.assert_array_equal(oa["wrench_ee"], ob["wrench_ee"])
