"""The hot-path helpers give numpy's numbers exactly."""

import numpy as np

from door_gym.model.fastpath import cross3, det, solve


def test_the_helpers_equal_numpy_bit_for_bit():
    rng = np.random.default_rng(0)
    for _ in range(500):
        a, b = rng.normal(size=3), rng.normal(size=3)
        assert np.array_equal(cross3(a, b), np.cross(a, b))
        j = rng.normal(size=(6, 7))
        m = j @ j.T + 0.0025 * np.eye(6)
        v = rng.normal(size=6)
        assert np.array_equal(solve(m, v), np.linalg.solve(m, v))
        assert det(m) == np.linalg.det(m)
        jc = np.ascontiguousarray(j[:, :5])
        mc = jc @ jc.T + 0.0025 * np.eye(6)
        assert np.array_equal(solve(mc, v), np.linalg.solve(mc, v))
