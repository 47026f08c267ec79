import numpy as np
import pytest
import scipy.signal

from policies.config import InitialEstimationConfig, OnlineEstimationConfig
from policies.estimation import (
    ButterworthFilter,
    InitialDirectionProber,
    OnlineDirectionEstimator,
    butterworth_coefficients,
    candidate_directions,
    initial_direction_from_probes,
    pca_direction,
    projection,
)

GRAVITY_EE = np.array([0.0, 1.0, 0.0])  # hand held with y_EE vertical: horizontal plane = x-z


def angle(a, b):
    return np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))


def horizontal(theta):
    """Unit vector in the EE x-z plane, theta from -z_EE toward +x_EE."""
    return np.array([np.sin(theta), 0.0, -np.cos(theta)])


# ---------------------------------------------------------------- eq. 3.1-3.8


def test_candidates_5x5():
    d = candidate_directions(5, 5)  # eq. 3.1-3.2
    assert d.shape == (13, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.all(d[:, 2] <= 0)
    assert np.sum(d[:, 2] < 0) == 9  # the four (+-1, 0), (0, +-1) lie in the x-y plane
    assert candidate_directions(3, 3).shape == (5, 3)
    with pytest.raises(ValueError, match="n_x"):
        candidate_directions(4, 5)


def test_projection_eq_3_7():
    n = np.array([1.0, 2.0, -0.5])
    P = projection(n)
    np.testing.assert_allclose(P @ n, 0, atol=1e-14)
    np.testing.assert_allclose(P @ P, P, atol=1e-14)


def test_single_decreasing_probe_gives_that_candidate():
    cand = candidate_directions(5, 5)
    start = np.full(len(cand), 10.0)
    end = start.copy()
    i = int(np.flatnonzero(np.isclose(cand[:, 0], 0.5) & np.isclose(cand[:, 1], 0.0))[0])
    end[i] = 5.0  # w_i = 0.5, all others 0 (eq. 3.3)
    d = initial_direction_from_probes(cand, start, end, GRAVITY_EE)
    np.testing.assert_allclose(d, [0.5, 0.0, -np.sqrt(0.75)], atol=1e-12)


def test_synthetic_horizontal_direction():
    cand = candidate_directions(5, 5)
    start = np.full(len(cand), 10.0)
    # sliding door along +x_EE: only the probe along +x_EE lowers |F| by more than half
    true = np.array([1.0, 0.0, 0.0])
    d = initial_direction_from_probes(cand, start, start * (1.5 - cand @ true), GRAVITY_EE)
    np.testing.assert_allclose(d, true, atol=1e-12)
    # 30 deg off -z_EE: eq. 3.5 averages (x, y), which biases toward the grid centre
    true = horizontal(np.deg2rad(30))
    end = start * (1.2 - cand @ true)
    w = np.maximum(0, 1 - end / start)
    x_star = (w / w.sum()) @ cand[:, 0]
    d = initial_direction_from_probes(cand, start, end, GRAVITY_EE)
    np.testing.assert_allclose(d, [x_star, 0.0, -np.sqrt(1 - x_star**2)], atol=1e-12)
    assert 0 < angle(d, true) < np.deg2rad(20)


def test_all_zero_weights_fall_back_to_e0():
    cand = candidate_directions(5, 5)
    start = np.full(len(cand), 1.0)
    d = initial_direction_from_probes(cand, start, start * 2, GRAVITY_EE)
    np.testing.assert_allclose(d, [0, 0, -1])
    d = initial_direction_from_probes(cand, np.zeros(len(cand)), np.zeros(len(cand)), GRAVITY_EE)
    np.testing.assert_allclose(d, [0, 0, -1])


def test_prober_sequence():
    cfg = InitialEstimationConfig(enabled=True, probe_time=0.15, settle_time=0.0, probe_speed=0.005)  # N_m = 3 at 0.05 s
    prober = InitialDirectionProber(cfg)
    cand = prober.candidates
    velocities, forces = [], []
    step = 0
    while True:
        force = 10.0 + step  # distinct per call, so the recorded samples are identifiable
        out = prober.step(force, GRAVITY_EE)
        if out.done:
            break
        velocities.append(out.velocity_ee)
        forces.append(force)
        step += 1
    assert len(velocities) == prober.total_motion_steps == 2 * 3 * 13
    v = np.array(velocities).reshape(13, 2, 3, 3)  # candidate, forth/back, step, xyz
    np.testing.assert_allclose(v[:, 0], 0.005 * np.repeat(cand[:, None], 3, axis=1))
    np.testing.assert_allclose(v[:, 1], -0.005 * np.repeat(cand[:, None], 3, axis=1))
    f = np.array(forces).reshape(13, 6)
    np.testing.assert_allclose(prober.force_start, f[:, 0])
    np.testing.assert_allclose(prober.force_end, f[:, 3])
    assert out.direction_ee.shape == (3,) and np.allclose(out.velocity_ee, 0)
    assert prober.step(1.0, GRAVITY_EE).done


# ---------------------------------------------------------------- eq. 4.10-4.18


@pytest.mark.parametrize("dt", [0.05, 1 / 240, 0.01])
@pytest.mark.parametrize("ratio", [1 / 50, 1 / 10, 0.3])
def test_butterworth_matches_scipy(dt, ratio):
    fc = ratio / dt
    b, a = butterworth_coefficients(fc, dt)
    b_ref, a_ref = scipy.signal.butter(2, fc, fs=1 / dt)
    np.testing.assert_allclose(b, b_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a, a_ref, rtol=1e-12, atol=1e-15)


def test_butterworth_rejects_bad_cutoff():
    with pytest.raises(ValueError, match="cutoff_hz"):
        butterworth_coefficients(20.0, 0.05)


def test_filter_step_response_settles_to_one():
    dt = 0.05
    filt = ButterworthFilter(1 / (50 * dt), dt)
    out = np.array([filt(np.ones(3)) for _ in range(400)])
    np.testing.assert_allclose(out[-1], 1.0, atol=1e-6)
    b, a = butterworth_coefficients(1 / (50 * dt), dt)
    np.testing.assert_allclose(out[:, 0], scipy.signal.lfilter(b, a, np.ones(400)), atol=1e-12)


# ---------------------------------------------------------------- eq. 4.7-4.9


def test_pca_sign_rule():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 0.1, 30)
    points = np.array([1.0, 2.0, 0.5]) + np.outer(t, [-1.0, 0, 0]) + 1e-4 * rng.normal(size=(30, 3))
    d = pca_direction(points)
    assert d @ np.array([-1.0, 0, 0]) > 0.999
    assert pca_direction(points[::-1]) @ np.array([1.0, 0, 0]) > 0.999
    assert pca_direction(points[:1]) is None
    assert pca_direction(np.zeros((5, 3))) is None


# ---------------------------------------------------------------- eq. 4.1-4.19


def prismatic_reaction(e, u, stiffness=50.0):
    """Force of a prismatic constraint along u on an EE pulled along e: it opposes the off-axis
    part of the motion, so it is perpendicular to u."""
    return -stiffness * projection(u) @ e


def test_haptic_update_rotates_toward_the_constraint_axis():
    u = horizontal(0.0)
    e0 = horizontal(np.deg2rad(20))
    est = OnlineDirectionEstimator(OnlineEstimationConfig(), 0.05, n_startup=40)
    est.reset(e0)
    force_ee = prismatic_reaction(e0, u)
    est.update(0, force_ee, np.zeros(3), np.eye(3), GRAVITY_EE)
    assert angle(est.last_haptic, u) == pytest.approx(angle(e0, u) - 0.1, abs=5e-3)  # step alpha, eq. 4.3
    assert angle(est.estimate, u) < angle(e0, u)
    # the perpendicular force for the new estimate is smaller
    assert np.linalg.norm(prismatic_reaction(est.last_haptic, u)) < np.linalg.norm(force_ee)
    # the opposite sign convention (force on the environment fed as force_ee) diverges
    est.reset(e0)
    est.update(0, -force_ee, np.zeros(3), np.eye(3), GRAVITY_EE)
    assert angle(est.last_haptic, u) > angle(e0, u)


def test_estimator_converges_with_pca_mixing():
    u = horizontal(0.0)
    R_world_ee = np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]])  # EE frame rotated w.r.t. world
    est = OnlineDirectionEstimator(OnlineEstimationConfig(), 0.05, n_startup=20)
    est.reset(horizontal(np.deg2rad(40)))
    p = np.zeros(3)
    errors = []
    for k in range(150):
        e = est.estimate
        p = p + 0.005 * (R_world_ee @ u) * max(0.0, e @ u)  # the handle only moves along u
        est.update(k, prismatic_reaction(e, u), p, R_world_ee, GRAVITY_EE)
        errors.append(np.rad2deg(angle(est.estimate, u)))
    assert est.last_pca_ee is not None and angle(est.last_pca_ee, u) < 1e-6
    assert np.mean(errors[-30:]) < 3.0
