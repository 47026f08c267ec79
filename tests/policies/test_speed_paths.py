"""The control step's fast paths compute what the plain formulas compute.

The hot path replaces numpy calls on 3- and 7-vectors with float arithmetic, an SVD with a 3x3
eigen-decomposition, frozen-dataclass constructors with a direct fill, and re-setup with solver
updates. These tests pin each of them to the straightforward formulation (bit for bit where the
arithmetic is the same, to rounding where only the summation order differs).
"""

import dataclasses
import pickle

import numpy as np
import pytest

from policies._records import make
from policies.classical import ClassicalPolicy, _yaw_rot
from policies.config import ClassicalPolicyConfig, JointQPConfig, OnlineEstimationConfig, RobotLimits, SplitterConfig
from policies.estimation import ButterworthFilter, OnlineDirectionEstimator, butterworth_coefficients, pca_direction
from policies.joint_qp import JointQPProblem, JointQPResult, JointVelocityQP
from policies.planner import PlannerInput, PlannerOutput
from policies.splitting import SplitResult, adaptive_scaling, make_splitter, mid_range_joint_velocity

LIMITS = RobotLimits()
DT = 0.05


@pytest.mark.parametrize("cls", [PlannerInput, PlannerOutput, SplitResult, JointQPProblem, JointQPResult])
def test_make_equals_the_constructor(cls):
    fields = {f.name: np.arange(3.0) + i if f.type in ("np.ndarray",) else f"value{i}"
              for i, f in enumerate(dataclasses.fields(cls))}
    made, built = make(cls, **fields), cls(**fields)
    assert type(made) is cls and set(vars(made)) == set(vars(built))
    for name in fields:
        assert getattr(made, name) is getattr(built, name)
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.__setattr__(dataclasses.fields(cls)[0].name, None)
    assert pickle.loads(pickle.dumps(made)).__dict__.keys() == made.__dict__.keys()


def _numpy_box_bounds(q, qdot, limits, dt, use_acceleration_limits=True):
    """Eqs. 5.46-5.50 and box_bounds's relaxation with numpy: the readable reference (the package
    has one implementation, on floats, ``policies.joint_qp._joint_box``)."""
    q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
    q_min, q_max = np.asarray(limits.q_min, dtype=float), np.asarray(limits.q_max, dtype=float)
    v_max = np.asarray(limits.qdot_max, dtype=float)
    v_min = -v_max
    pos_lo, pos_hi = (q_min - q) / dt, (q_max - q) / dt  # eq. 5.46
    if use_acceleration_limits:
        a_max_dt = np.asarray(limits.qddot_max, dtype=float) * dt
        hard_lo, hard_hi = np.maximum(v_min, qdot - a_max_dt), np.minimum(v_max, qdot + a_max_dt)  # 5.47-5.48
    else:
        hard_lo, hard_hi = v_min, v_max
    lower, upper = np.maximum(pos_lo, hard_lo), np.minimum(pos_hi, hard_hi)  # eq. 5.49-5.50
    relaxed = []
    for i in np.flatnonzero(lower > upper + 1e-9):
        relaxed.append(int(i))
        if hard_lo[i] <= hard_hi[i]:
            value = hard_hi[i] if pos_lo[i] > hard_hi[i] else hard_lo[i]
        else:
            value = np.clip(qdot[i], -v_max[i], v_max[i])
        lower[i] = upper[i] = value
    return lower, np.maximum(upper, lower), tuple(relaxed)


def _numpy_joint_problem(qp, J, v, q, qdot, bias):
    """The joint QP's data with numpy (the pre-optimization build)."""
    cfg = qp.config
    P = J.T @ J + cfg.regularization * np.eye(7)
    c = -J.T @ v
    lower, upper, relaxed = _numpy_box_bounds(q, qdot, LIMITS, DT, cfg.use_acceleration_limits)
    out = {"P": P, "c": c, "lower": lower, "upper": upper, "relaxed": relaxed}
    if cfg.use_torque_limits:
        tau = np.asarray(LIMITS.tau_max)
        offset = qp.kd * qdot - bias
        out.update(h_l=-tau + offset, h_u=tau + offset, G=np.diag(qp.torque_gain))
        gain = qp.torque_gain
        out["infeasible"] = bool(np.any(np.maximum(out["h_l"] / gain, lower) > np.minimum(out["h_u"] / gain, upper) + 1e-9))
    return out


@pytest.mark.parametrize("config", [JointQPConfig(limit_horizon=None), JointQPConfig(limit_horizon=None, use_acceleration_limits=False),
                                    JointQPConfig(limit_horizon=None, use_torque_limits=False)])
def test_joint_qp_float_path_is_the_numpy_build(config):
    qp = JointVelocityQP(config, LIMITS, DT)
    rng = np.random.default_rng(0)
    q_min, q_max = np.asarray(LIMITS.q_min), np.asarray(LIMITS.q_max)
    n_relaxed = n_infeasible = 0
    for trial in range(400):
        J, v = rng.normal(size=(6, 7)), rng.normal(size=6)
        q = rng.uniform(q_min - 0.3, q_max + 0.3)  # some past a limit
        qdot = rng.normal(size=7) * rng.choice([0.5, 3.0])  # some beyond qdot_max + qddot_max dt
        bias = rng.normal(size=7) * rng.choice([5.0, 60.0])
        if trial % 25 == 0:  # non-finite input: a clear error, and solve() a safe zero command
            [q, qdot, bias][trial % 3][trial % 7] = np.nan
            if trial % 3 < 2 or config.use_torque_limits:
                with pytest.raises(ValueError, match="finite"):
                    qp._assemble(J, v, q, qdot, bias)
                res = qp.solve(J, v, q, qdot, bias)
                assert res.status == "failed_non_finite_input" and np.all(res.qdot == 0)
                continue
        problem, infeasible = qp._assemble(J, v, q, qdot, bias)
        ref = _numpy_joint_problem(qp, J, v, q, qdot, bias)
        for name in ("P", "c", "lower", "upper", "h_l", "h_u", "G"):
            value = getattr(problem, name)
            if name in ref:
                np.testing.assert_array_equal(value, ref[name], err_msg=name)
            else:
                assert value is None
        assert problem.relaxed_joints == ref["relaxed"]
        assert infeasible == ref.get("infeasible", False)
        n_relaxed += bool(ref["relaxed"])
        n_infeasible += infeasible
        assert qp.build(J, v, q, qdot, bias).relaxed_joints == ref["relaxed"]
    assert n_relaxed > 50 and (n_infeasible > 20 or not config.use_torque_limits)


def test_split_mid_range_term_is_the_public_formula():
    cfg = ClassicalPolicyConfig(splitter=SplitterConfig(controller="c2", mid_range_rate=10.0))  # gamma 0.5 at 0.05 s
    splitter = make_splitter(cfg)
    seen = []

    def record(v_hat_des, v_hat_mid, lam, radius):
        seen.append((v_hat_des, v_hat_mid, lam, radius))
        return np.zeros(2), "solved"

    splitter._solve = record
    rng = np.random.default_rng(1)
    vmax = np.asarray(LIMITS.qdot_max)
    for _ in range(200):
        J = rng.normal(size=(3, 7))
        q = LIMITS.q_mid + rng.normal(size=7) * rng.choice([0.01, 1.0])
        p = rng.normal(size=3)
        v_des = rng.normal(size=3) * 0.05
        splitter.split(v_des, p, J, q, 0.05)
        v_hat_des, v_hat_mid, lam, radius = seen[-1]
        expected_lam = adaptive_scaling(float(np.hypot(p[0], p[1])), cfg.splitter.r_lim, cfg.splitter.lambda_rate)
        assert lam == pytest.approx(expected_lam, abs=1e-15)
        lam_safe = lam if abs(lam) >= 1e-4 else np.copysign(1e-4, lam if lam != 0 else 1.0)
        mid = (J @ mid_range_joint_velocity(q, LIMITS.q_mid, DT, 0.5, -vmax, vmax))[:2] / lam_safe
        np.testing.assert_array_equal(v_hat_mid, mid)
        np.testing.assert_array_equal(v_hat_des, v_des[:2])
        assert radius == cfg.splitter.beta * 0.05


def test_filter_float_path_is_eq_4_10():
    b, a = butterworth_coefficients(1.0, DT)
    filt = ButterworthFilter(1.0, DT, initial=np.array([0.1, -0.2, 0.3]))
    x1 = x2 = y1 = y2 = np.array([0.1, -0.2, 0.3])
    rng = np.random.default_rng(2)
    for _ in range(100):
        x = rng.normal(size=3)
        y = b[0] * x + b[1] * x1 + b[2] * x2 - a[1] * y1 - a[2] * y2
        np.testing.assert_array_equal(filt(x), y)
        x1, x2, y1, y2 = x, x1, y, y1


def test_pca_eigen_path_matches_the_svd():
    rng = np.random.default_rng(3)
    for trial in range(100):
        n = int(rng.integers(2, 60))
        direction = rng.normal(size=3)
        points = rng.normal(size=3) + np.outer(np.linspace(0, rng.uniform(0.01, 1), n), direction)
        points += rng.uniform(1e-5, 0.3) * rng.normal(size=(n, 3)) * np.linalg.norm(direction)
        centered = points - points.mean(axis=0)
        _, sigma, vt = np.linalg.svd(centered, full_matrices=False)
        v1 = vt[0] * np.sign(vt[0] @ (points[-1] - points[0]))
        d = pca_direction(points)
        gap = (sigma[0] ** 2 - sigma[1] ** 2) / sigma[0] ** 2
        np.testing.assert_allclose(d, v1, atol=1e-13 / gap)
    assert pca_direction(np.zeros((5, 3))) is None and pca_direction(np.ones((1, 3))) is None


def test_estimator_ring_buffer_pca_is_pca_of_the_buffer():
    """The estimator's ring buffer and running mean give pca_direction(buffer), also after it wraps."""
    est = OnlineDirectionEstimator(OnlineEstimationConfig(), DT, n_startup=10)
    rng = np.random.default_rng(4)
    p = np.array([0.8, -0.3, 0.6])
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    for k in range(200):
        p = p + rng.normal(size=3) * 0.004 + np.array([0.002, 0.001, 0.0])
        est.update(k, rng.normal(size=3), p, R, np.array([0.0, 1.0, 0.0]))
        if k > 10:
            expected = R.T @ pca_direction(np.array(est.buffer))
            np.testing.assert_allclose(est.last_pca_ee, expected, atol=1e-12)
    assert len(est.buffer) == 10


def test_planner_input_is_the_plain_formula():
    policy = ClassicalPolicy()
    rng = np.random.default_rng(5)
    for _ in range(20):
        obs = {"arm_qpos": rng.uniform(LIMITS.q_min, LIMITS.q_max), "arm_qvel": rng.normal(size=7),
               "base_pose": rng.normal(size=3), "wrench_ee": rng.normal(size=6)}
        inp = policy.planner_input(obs)
        r_world_base = _yaw_rot(obs["base_pose"][2])
        np.testing.assert_allclose(inp.R_world_ee, r_world_base @ inp.R_base_ee, atol=1e-15)
        np.testing.assert_allclose(inp.p_world_ee, np.r_[obs["base_pose"][:2], 0.0] + r_world_base @ inp.p_base_ee, atol=1e-15)
        np.testing.assert_array_equal(inp.force_ee, obs["wrench_ee"][:3])
    with pytest.raises(ValueError, match="finite"):
        policy.planner_input({**obs, "arm_qvel": np.full(7, np.inf)})


def _episode(policy, n=60):
    policy.reset()
    q = LIMITS.q_mid.copy()
    out = []
    for k in range(n):
        obs = {"arm_qpos": q + 0.01 * np.sin(0.1 * k + np.arange(7)), "arm_qvel": 0.05 * np.cos(0.1 * k + np.arange(7)),
               "arm_torque": np.zeros(7), "base_pose": np.array([0.01 * k, -0.005 * k, 0.002 * k]),
               "base_velocity": np.zeros(3), "ee_pos_base": np.zeros(3), "ee_quat_base": np.array([1.0, 0, 0, 0]),
               "wrench_ee": np.array([0.5 * np.sin(0.3 * k), 2.0, -1.0, 0.0, 0.0, 0.0]), "gripper_opening": np.zeros(1)}
        action, _ = policy.predict(obs)
        out.append((action, policy.diagnostics))
    return out


@pytest.mark.parametrize("controller", ["c1", "c2", "c4"])
def test_outputs_are_fresh_and_a_pickled_policy_continues_identically(controller):
    fresh = ClassicalPolicy(controller=controller)
    clone = pickle.loads(pickle.dumps(fresh))  # picklable before its first step (as door_gym.wrappers needs)
    a, b = _episode(fresh), _episode(clone)
    for (action_a, diag_a), (action_b, diag_b) in zip(a, b):
        np.testing.assert_array_equal(action_a, action_b)
        for key in ("direction_ee", "qdot_arm", "v_arm_base", "base_velocity"):
            np.testing.assert_array_equal(diag_a[key], diag_b[key])
    # no array is shared between steps or between fields (each step's outputs are its own)
    ids = [id(v) for _, diag in a for v in diag.values() if isinstance(v, np.ndarray)]
    assert len(ids) == len(set(ids))
