import numpy as np
import pytest

from policies.config import JointQPConfig, RobotLimits
from policies.joint_qp import JointVelocityQP, JointVelocitySLSQP, box_bounds

LIMITS = RobotLimits()
CFG = JointQPConfig(limit_horizon=None)  # eq. 5.46 as printed
DT = 0.05
TOL = 1e-6
Q_MIN, Q_MAX = np.asarray(LIMITS.q_min), np.asarray(LIMITS.q_max)
V_MAX, A_MAX, T_MAX = (np.asarray(x) for x in (LIMITS.qdot_max, LIMITS.qddot_max, LIMITS.tau_max))
KP, KD = np.asarray(CFG.kp), np.asarray(CFG.kd)


def random_instance(rng):
    J = rng.normal(size=(6, 7)) * 0.4
    v_total = np.concatenate([rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.5])
    q = rng.uniform(Q_MIN + 0.01, Q_MAX - 0.01)
    near = rng.random(7) < 0.3  # some joints right at a limit
    q[near] = np.where(rng.random(near.sum()) < 0.5, Q_MIN[near] + 0.005, Q_MAX[near] - 0.005)
    qdot = rng.uniform(-0.5, 0.5, size=7)
    bias = rng.uniform(-0.6, 0.6, size=7) * T_MAX
    return J, v_total, q, qdot, bias


def assert_feasible(zeta, q, qdot, bias):
    q_next = q + zeta * DT
    assert np.all(q_next >= Q_MIN - TOL) and np.all(q_next <= Q_MAX + TOL)  # eq. 5.46
    assert np.all(np.abs(zeta) <= V_MAX + TOL)  # eq. 5.47
    acc = (zeta - qdot) / DT
    assert np.all(np.abs(acc) <= A_MAX + TOL / DT)  # eq. 5.48
    tau = (KP * DT + KD) * zeta - KD * qdot + bias  # eq. 5.51 with q_des = q + zeta dt
    assert np.all(np.abs(tau) <= T_MAX + TOL)  # eq. 5.53


def objective(J, v, z):
    return float(np.sum((J @ z - v) ** 2) + CFG.regularization * z @ z)


def test_random_instances_feasible_and_optimal():
    rng = np.random.default_rng(0)
    qp, ref = JointVelocityQP(CFG, LIMITS, DT), JointVelocitySLSQP(CFG, LIMITS, DT)
    for trial in range(20):
        J, v, q, qdot, bias = random_instance(rng)
        res = qp.solve(J, v, q, qdot, bias)
        assert res.status == "solved", (trial, res.status)
        assert_feasible(res.qdot, q, qdot, bias)
        res_ref = ref.solve(J, v, q, qdot, bias)
        assert res_ref.ok, res_ref.status
        assert objective(J, v, res.qdot) <= objective(J, v, res_ref.qdot) + 1e-6, trial
        assert objective(J, v, res.qdot) == pytest.approx(objective(J, v, res_ref.qdot), abs=1e-5)


def test_unconstrained_case_tracks_v_total():
    rng = np.random.default_rng(1)
    J = rng.normal(size=(6, 7)) * 0.5
    v = J @ (rng.normal(size=7) * 0.05)
    res = JointVelocityQP(CFG, LIMITS, DT).solve(J, v, LIMITS.q_mid, np.zeros(7), np.zeros(7))
    np.testing.assert_allclose(J @ res.qdot, v, atol=1e-5)


def test_infeasible_torque_returns_zeros():
    bias = np.zeros(7)
    bias[0] = 1000.0  # no command keeps joint 1 within 87 Nm
    res = JointVelocityQP(CFG, LIMITS, DT).solve(np.ones((6, 7)), np.ones(6), LIMITS.q_mid, np.zeros(7), bias)
    assert res.status == "infeasible_torque" and not res.ok
    np.testing.assert_array_equal(res.qdot, np.zeros(7))


def test_crossed_bounds_are_relaxed_and_reported():
    q = LIMITS.q_mid.copy()
    q[3] = Q_MAX[3] + 0.1  # past the upper limit: (q_max - q)/dt = -2 < -qddot_max dt
    qdot = np.zeros(7)
    qdot[0] = 3.5  # faster than qdot_max + qddot_max dt: velocity and acceleration bounds cross
    lower, upper, relaxed = box_bounds(q, qdot, LIMITS, DT)
    assert relaxed == (0, 3)
    assert lower[3] == upper[3] == pytest.approx(-A_MAX[3] * DT)  # back toward the range at max decel
    assert lower[0] == upper[0] == V_MAX[0]
    assert np.all(lower <= upper)
    res = JointVelocityQP(JointQPConfig(use_torque_limits=False, limit_horizon=None), LIMITS, DT).solve(
        np.eye(6, 7), np.zeros(6), q, qdot, np.zeros(7)
    )
    assert res.status == "solved_relaxed" and res.relaxed_joints == (0, 3)
    assert res.qdot[3] == pytest.approx(-A_MAX[3] * DT, abs=1e-6)


def test_solver_is_reused_consistently():
    rng = np.random.default_rng(4)
    qp = JointVelocityQP(CFG, LIMITS, DT)
    J, v, q, qdot, bias = random_instance(rng)
    first = qp.solve(J, v, q, qdot, bias).qdot
    for _ in range(3):
        qp.solve(*random_instance(rng))
    np.testing.assert_allclose(qp.solve(J, v, q, qdot, bias).qdot, first, atol=1e-7)


def test_box_bounds_rejects_non_finite_input():
    with pytest.raises(ValueError, match="qdot"):
        box_bounds(LIMITS.q_mid, np.full(7, np.nan), LIMITS, DT)


def test_garbage_input_does_not_raise():
    res = JointVelocityQP(CFG, LIMITS, DT).solve(np.full((6, 7), np.nan), np.ones(6), LIMITS.q_mid, np.zeros(7), np.zeros(7))
    assert not res.ok and np.all(res.qdot == 0)


def test_limit_horizon_and_margin_of_the_position_rows():
    """v2 (JointQPConfig.limit_horizon, limit_margin): eq. 5.46 becomes (q_min + m - q) / T and
    (q_max - m - q) / T with T = max(dt, horizon); m = 0, horizon None is the printed row."""
    q = LIMITS.q_mid.copy()
    q[1] = Q_MIN[1] + 0.1  # 0.1 rad above the lower limit
    q[4] = Q_MAX[4] - 0.02  # 0.02 rad below the upper limit
    qdot = np.zeros(7)
    lo0, hi0, _ = box_bounds(q, qdot, LIMITS, DT, use_acceleration_limits=False)
    assert lo0[1] == pytest.approx(max(-0.1 / DT, -V_MAX[1]))  # printed: the limit in one step
    lo, hi, relaxed = box_bounds(q, qdot, LIMITS, DT, use_acceleration_limits=False, margin=0.01, horizon=0.25)
    assert lo[1] == pytest.approx(-(0.1 - 0.01) / 0.25)
    assert hi[4] == pytest.approx((0.02 - 0.01) / 0.25)
    assert relaxed == ()
    same, _, _ = box_bounds(q, qdot, LIMITS, DT, use_acceleration_limits=False, horizon=0.01)  # below dt: dt
    np.testing.assert_allclose(same, lo0)
    # the QP's hot path applies the same rows
    qp = JointVelocityQP(JointQPConfig(use_torque_limits=False, use_acceleration_limits=False, limit_margin=0.01,
                                       limit_horizon=0.25), LIMITS, DT)
    problem = qp.build(np.eye(6, 7), np.zeros(6), q, qdot, np.zeros(7))
    np.testing.assert_allclose(problem.lower[[1, 4]], lo[[1, 4]])
    np.testing.assert_allclose(problem.upper[[1, 4]], hi[[1, 4]])


# ---------------------------------------------------------------- v2.3: the box QP (JointQPConfig.solver)


def _kkt_residual(P, c, lower, upper, x):
    """Largest violation of the box QP's KKT conditions at x (feasibility and the gradient's sign)."""
    g = P @ x + c
    viol = max(0.0, float(np.max(lower - x)), float(np.max(x - upper)))
    free = (x > lower + 1e-9) & (x < upper - 1e-9)
    viol = max(viol, float(np.max(np.abs(g[free]), initial=0.0)))
    at_lo = (x <= lower + 1e-9) & (lower < upper)
    at_hi = (x >= upper - 1e-9) & (lower < upper)
    viol = max(viol, float(np.max(-g[at_lo], initial=0.0)), float(np.max(g[at_hi], initial=0.0)))
    return viol


def test_box_qp_meets_the_kkt_conditions_and_matches_piqp():
    from policies.joint_qp import solve_box_qp

    rng = np.random.default_rng(11)
    qa = JointVelocityQP(CFG, LIMITS, DT)
    qp = JointVelocityQP(JointQPConfig(solver="piqp", limit_horizon=None), LIMITS, DT)
    n_active = n_exact = 0
    for trial in range(300):
        J, v, q, qdot, bias = random_instance(rng)
        v = v * rng.choice([0.1, 1.0, 5.0])  # from interior to many active bounds
        problem, infeasible = qa._assemble(J, v, q, qdot, bias)
        if infeasible:
            continue
        lower = np.maximum(problem.lower, problem.h_l / qa.torque_gain)
        upper = np.maximum(np.minimum(problem.upper, problem.h_u / qa.torque_gain), lower)
        x = solve_box_qp(problem.P, problem.c, lower, upper, max_iterations=40)
        assert x is not None, trial
        n_exact += 1
        scale = 1.0 + float(np.max(np.abs(problem.P @ x + problem.c)))
        assert _kkt_residual(problem.P, problem.c, lower, upper, x) <= 1e-8 * scale, trial
        n_active += not (np.all(x > lower) and np.all(x < upper))
        ra, rp = qa.solve(J, v, q, qdot, bias), qp.solve(J, v, q, qdot, bias)
        assert ra.status == rp.status, trial
        if rp.ok:  # same minimizer: objective equal within piqp's tolerance, never worse
            f = lambda z: 0.5 * z @ problem.P @ z + problem.c @ z  # noqa: E731
            assert f(ra.qdot) <= f(rp.qdot) + 1e-9, trial
            assert f(ra.qdot) == pytest.approx(f(rp.qdot), abs=1e-7)
            if ra.status == "solved":  # (relaxed rows are not the printed box)
                assert_feasible(ra.qdot, q, qdot, bias)
    assert n_exact > 200 and n_active > 100  # the bounds were really exercised


def test_box_qp_interior_case_is_the_unconstrained_minimizer_and_pinned_bounds_hold():
    from policies.joint_qp import solve_box_qp

    rng = np.random.default_rng(12)
    A = rng.normal(size=(7, 7))
    P = A @ A.T + 0.1 * np.eye(7)
    c = rng.normal(size=7)
    x = solve_box_qp(P, c, np.full(7, -1e3), np.full(7, 1e3))
    np.testing.assert_allclose(x, np.linalg.solve(P, -c), rtol=1e-10, atol=1e-12)
    lower, upper = np.full(7, -0.1), np.full(7, 0.1)
    lower[2] = upper[2] = 0.05  # a pinned joint (a relaxed row of box_bounds) stays put
    x = solve_box_qp(P, c, lower, upper, max_iterations=40)
    assert x[2] == 0.05
    assert _kkt_residual(P, c, lower, upper, x) <= 1e-9
    # not positive definite: None (the joint QP then falls back to piqp)
    assert solve_box_qp(-np.eye(7), c, lower, upper) is None


def test_joint_qp_solver_field_is_checked():
    with pytest.raises(ValueError, match="JointQPConfig.solver"):
        JointQPConfig(solver="osqp")
