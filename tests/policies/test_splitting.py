import numpy as np
import pytest

from policies.config import ClassicalPolicyConfig, RobotLimits, SplitterConfig
from policies.splitting import (
    FixedBaseSplitter,
    LCQPSplitter,
    QCCOSplitter,
    SOCPSplitter,
    adaptive_scaling,
    make_splitter,
    mid_range_joint_velocity,
    polygon_constraints,
    qcco_objective,
)

LIMITS = RobotLimits()
DT = 0.05


def random_instance(rng):
    lam = rng.uniform(-1, 1)
    speed = rng.uniform(0.01, 0.1)
    v_hat_des = rng.normal(size=2) * 0.1
    v_hat_mid = rng.normal(size=2) * rng.choice([0.01, 0.1])
    return v_hat_des, v_hat_mid, lam, 0.5 * speed


def project_onto_polygon(x, normals, radius):
    """Exact Euclidean projection onto {y : normals y <= radius} (convex polygon)."""
    if np.all(normals @ x <= radius + 1e-15):
        return x
    n = len(normals)
    vertices = np.array([np.linalg.solve(np.array([normals[i], normals[(i + 1) % n]]), [radius, radius]) for i in range(n)])
    best, best_dist = None, np.inf
    for i in range(n):
        a, b = vertices[i - 1], vertices[i]
        t = np.clip((x - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        y = a + t * (b - a)
        if np.linalg.norm(x - y) < best_dist:
            best, best_dist = y, np.linalg.norm(x - y)
    return best


# ---------------------------------------------------------------- eq. 5.9, 5.12-5.13


def test_adaptive_scaling_eq_5_9():
    assert adaptive_scaling(0.1, 0.1, 0.1) == 0.0
    distances = np.linspace(-50, 50, 201)
    lam = np.array([adaptive_scaling(r, 0.1, 0.1) for r in distances])
    assert np.all(np.abs(lam) < 1)
    for d in (0.01, 0.5, 3.0, 40.0):  # odd symmetry around R_lim
        assert adaptive_scaling(0.1 + d, 0.1, 0.1) == pytest.approx(-adaptive_scaling(0.1 - d, 0.1, 0.1))
    assert adaptive_scaling(0.7, 0.1, 0.1) == pytest.approx(1 - np.exp(-0.06))


def test_mid_range_velocity_points_to_mid_and_is_clipped():
    q_mid = LIMITS.q_mid
    vmax = np.asarray(LIMITS.qdot_max)
    q = q_mid + np.array([0.001, -0.001, 0.5, -0.5, 0.0, 0.002, -0.002])
    qdot = mid_range_joint_velocity(q, q_mid, DT, 0.5, -vmax, vmax)
    np.testing.assert_allclose(qdot[[0, 1, 5, 6]], 0.5 * (q_mid - q)[[0, 1, 5, 6]] / DT)  # eq. 5.12 scaled
    assert qdot[2] == -vmax[2] and qdot[3] == vmax[3]  # clipped, both signs toward mid (eq. 5.13 corrected)
    assert qdot[4] == 0


# ---------------------------------------------------------------- eq. 5.35-5.38


@pytest.mark.parametrize("n_polygon", [8, 32])
def test_polygon_contains_disk(n_polygon):
    radius = 0.05
    normals, d = polygon_constraints(n_polygon, radius)
    phi = np.linspace(0, 2 * np.pi, 2000)
    circle = radius * np.column_stack([np.cos(phi), np.sin(phi)])
    assert np.all(circle @ normals.T <= d + 1e-15)
    for i in range(n_polygon):
        vertex = np.linalg.solve(np.array([normals[i], normals[(i + 1) % n_polygon]]), d[:2])
        assert np.linalg.norm(vertex) == pytest.approx(radius / np.cos(np.pi / n_polygon))


# ---------------------------------------------------------------- solvers


def test_qcco_and_socp_reach_the_same_optimum():
    rng = np.random.default_rng(1)
    for trial in range(20):
        c1, c2 = rng.choice([0.5, 1.0, 2.0]), 1.0
        cfg = SplitterConfig(controller="c3", c1=c1, c2=c2)
        qcco, socp = QCCOSplitter(cfg, LIMITS, DT), SOCPSplitter(cfg, LIMITS, DT)
        v_des, v_mid, lam, radius = random_instance(rng)
        d3, s3 = qcco._solve(v_des, v_mid, lam, radius)
        d4, s4 = socp._solve(v_des, v_mid, lam, radius)
        assert s3 == s4 == "solved", (trial, s3, s4)
        assert np.linalg.norm(d3) <= radius * (1 + 1e-6) and np.linalg.norm(d4) <= radius * (1 + 1e-6)
        f3 = qcco_objective(d3, v_des, v_mid, lam, c1, c2)
        f4 = qcco_objective(d4, v_des, v_mid, lam, c1, c2)
        assert f3 == pytest.approx(f4, abs=1e-4), trial


@pytest.mark.parametrize("backend", ["projection", "piqp", "slsqp"])
def test_lcqp_is_the_projected_minimizer_of_5_30(backend):
    rng = np.random.default_rng(2)
    cfg = SplitterConfig(c1=1.0, c2=1.0, n_polygon=32)
    lcqp = LCQPSplitter(cfg, LIMITS, DT, backend=backend)
    normals, _ = polygon_constraints(32, 1.0)
    for _ in range(20):
        v_des, v_mid, lam, radius = random_instance(rng)
        delta, status = lcqp._solve(v_des, v_mid, lam, radius)
        assert status == "solved"
        g = cfg.c2 + cfg.c1 * lam**2  # eq. 5.33
        unconstrained = (cfg.c1 * lam * v_des + cfg.c2 * v_mid) / g  # G^-1 a, eq. 5.34
        # G is isotropic, so the constrained minimizer is the Euclidean projection onto the polygon
        np.testing.assert_allclose(delta, project_onto_polygon(unconstrained, normals, radius), atol=1e-6)
        # and it lies within the polygon's slack of the projection onto the disk
        n = np.linalg.norm(unconstrained)
        disk = unconstrained if n <= radius else unconstrained * radius / n
        assert np.linalg.norm(delta - disk) <= radius * np.pi / 32 + 1e-9


@pytest.mark.parametrize("controller", ["c1", "c2", "c3", "c4"])
def test_split_interface(controller):
    cfg = ClassicalPolicyConfig(splitter=SplitterConfig(controller=controller))
    splitter = make_splitter(cfg)
    rng = np.random.default_rng(3)
    J = rng.normal(size=(3, 7)) * 0.3
    q = LIMITS.q_mid + rng.normal(size=7) * 0.3
    v_des = np.array([0.05, -0.03, 0.02])
    result = splitter.split(v_des, np.array([0.6, 0.2, 0.4]), J, q, np.linalg.norm(v_des))
    assert result.ok, result.status
    np.testing.assert_allclose(result.v_arm_base + result.v_base_base, v_des, atol=1e-12)  # eq. 5.7
    assert result.v_base_base[2] == 0 and result.v_arm_base[2] == v_des[2]  # eq. 5.10-5.11
    if controller == "c1":
        np.testing.assert_allclose(result.v_arm_base, v_des)
    else:
        assert np.linalg.norm(result.delta) <= 0.5 * np.linalg.norm(v_des) / np.cos(np.pi / 32) + 1e-9
        assert result.lam == pytest.approx(adaptive_scaling(np.hypot(0.6, 0.2), 0.1, 0.1))
    assert result.solve_time_s >= 0


def test_make_splitter_types():
    kinds = {c: type(make_splitter(ClassicalPolicyConfig(splitter=SplitterConfig(controller=c)))) for c in "c1 c2 c3 c4".split()}
    assert kinds == {"c1": FixedBaseSplitter, "c2": LCQPSplitter, "c3": QCCOSplitter, "c4": SOCPSplitter}
    ref = make_splitter(ClassicalPolicyConfig(splitter=SplitterConfig(controller="c4")), reference=True)
    assert isinstance(ref, QCCOSplitter)
    assert make_splitter(ClassicalPolicyConfig(), reference=True).backend == "slsqp"


def test_failure_falls_back_to_the_arm(monkeypatch):
    splitter = make_splitter(ClassicalPolicyConfig())

    def boom(*args):
        raise RuntimeError("solver crashed")

    monkeypatch.setattr(splitter, "_solve", boom)
    v_des = np.array([0.05, 0.01, -0.02])
    result = splitter.split(v_des, np.array([0.6, 0.0, 0.4]), np.ones((3, 7)), LIMITS.q_mid, 0.05)
    assert not result.ok and result.status.startswith("fallback")
    np.testing.assert_allclose(result.v_arm_base, v_des)
    np.testing.assert_allclose(result.v_base_base, 0)


def test_zero_speed_and_zero_lambda_are_safe():
    for controller in ("c2", "c3", "c4"):
        splitter = make_splitter(ClassicalPolicyConfig(splitter=SplitterConfig(controller=controller)))
        res = splitter.split(np.zeros(3), np.array([0.1, 0.0, 0.4]), np.ones((3, 7)), LIMITS.q_mid + 0.1, 0.0)
        assert res.ok and np.allclose(res.delta, 0) and res.lam == 0.0
        res = splitter.split(np.array([0.05, 0, 0]), np.array([0.1, 0.0, 0.4]), np.ones((3, 7)), LIMITS.q_mid + 0.1, 0.05)
        assert res.ok and np.all(np.isfinite(res.v_base_base)), res.status
        np.testing.assert_allclose(res.v_base_base, [0.05, 0, 0], atol=1e-12)  # lambda = 0: all to the base


@pytest.mark.parametrize("n_polygon", [3, 4, 5, 8, 32])
def test_closed_form_polygon_projection_is_the_exact_projection(n_polygon):
    """project_onto_regular_polygon (c2's default LCQP solve, v2.3) against the brute-force
    projection onto the polygon's edges, from inside, near the boundary and far outside."""
    from policies.splitting import project_onto_regular_polygon

    rng = np.random.default_rng(n_polygon)
    normals, _ = polygon_constraints(n_polygon, 1.0)
    for _ in range(400):
        radius = rng.uniform(0.001, 2.0)
        x = rng.normal(size=2) * rng.choice([0.1, 1.0, 5.0]) * radius
        got = project_onto_regular_polygon(float(x[0]), float(x[1]), radius, n_polygon)
        np.testing.assert_allclose(got, project_onto_polygon(x, normals, radius), atol=1e-12 * (1 + np.linalg.norm(x)))


def test_lcqp_backend_field_is_checked():
    with pytest.raises(ValueError, match="SplitterConfig.lcqp_backend"):
        SplitterConfig(lcqp_backend="osqp")
    with pytest.raises(ValueError, match="backend"):
        LCQPSplitter(SplitterConfig(), LIMITS, DT, backend="osqp")


def test_exact_socp_solve_is_the_conic_optimum():
    """c4's default solve (v2.3: solve_qcco_on_the_disk) against clarabel on random instances of
    eq. 5.16-5.17, weights and lambda of both signs: feasible, never a worse objective than
    clarabel's point (after clipping its tolerance-level infeasibility), and certified almost always."""
    from policies.splitting import solve_qcco_on_the_disk

    rng = np.random.default_rng(5)
    uncertified = 0
    for trial in range(600):
        c1, c2 = (1.0, 1.0) if trial % 2 else (rng.uniform(0.2, 3.0), rng.uniform(0.2, 3.0))
        v_des = rng.normal(size=2) * rng.choice([0.01, 0.05, 0.2])
        v_mid = rng.normal(size=2) * rng.choice([0.001, 0.05, 0.5])
        lam = rng.uniform(-1.5, 1.5) if trial % 3 == 0 else rng.uniform(0.03, 0.6)
        radius = rng.uniform(0.001, 0.06)
        x = solve_qcco_on_the_disk(v_des.tolist(), v_mid.tolist(), lam, radius, c1, c2)
        if x is None:
            uncertified += 1
            continue
        x = np.array(x)
        assert np.linalg.norm(x) <= radius * (1 + 1e-12), trial
        conic = SOCPSplitter(SplitterConfig(controller="c4", c1=c1, c2=c2, socp_backend="clarabel"), LIMITS, DT)
        y, status = conic._solve(v_des, v_mid, lam, radius)
        assert status == "solved"
        y = y * min(1.0, radius / np.linalg.norm(y))
        f = lambda d: qcco_objective(d, v_des, v_mid, lam, c1, c2)  # noqa: E731
        assert f(x) <= f(y) + 1e-12, trial
        assert f(x) == pytest.approx(f(y), abs=1e-6)
    assert uncertified <= 3
    # the splitter falls back to clarabel where the exact solve is not certified, so it always solves
    exact = SOCPSplitter(SplitterConfig(controller="c4"), LIMITS, DT)
    assert exact.backend == "exact"
    delta, status = exact._solve(np.array([0.03, 0.0]), np.array([0.0, 0.02]), 0.0, 0.01)  # lambda = 0
    assert status == "solved" and np.allclose(delta, [0.0, 0.01])


def test_socp_backend_field_is_checked():
    with pytest.raises(ValueError, match="SplitterConfig.socp_backend"):
        SplitterConfig(socp_backend="ecos")
    with pytest.raises(ValueError, match="backend"):
        SOCPSplitter(SplitterConfig(), LIMITS, DT, backend="ecos")


@pytest.mark.parametrize("controller", ["c2", "c4"])
def test_exact_solves_fall_back_safely_on_non_finite_input(controller):
    """A NaN in the split's input gives the safe split (all to the arm), never an exception."""
    splitter = make_splitter(ClassicalPolicyConfig(splitter=SplitterConfig(controller=controller)))
    v_des = np.array([np.nan, 0.01, 0.0])
    result = splitter.split(v_des, np.array([0.6, 0.2, 0.4]), np.zeros((3, 7)), LIMITS.q_mid, 0.05)
    assert not result.ok and "non_finite" in result.status, result.status
