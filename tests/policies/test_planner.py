import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from policies.config import ClassicalPolicyConfig, InitialEstimationConfig, SplitterConfig
from policies.planner import PlannerInput, WholeBodyPlanner


def _thesis(n_total: int = 400, **changes):
    """The thesis's per-iteration pipeline at 0.05 s (these are module tests of its equations)."""
    import dataclasses

    return dataclasses.replace(ClassicalPolicyConfig.thesis(control_dt=0.05, n_total=n_total), **changes)


def yaw_grasp(yaw_deg):
    """EE->world rotation: z_EE horizontal into the handle (+x world turned by yaw), y_EE down."""
    c, s = np.cos(np.deg2rad(yaw_deg)), np.sin(np.deg2rad(yaw_deg))
    z = np.array([c, s, 0.0])
    y = np.array([0.0, 0.0, -1.0])
    return np.column_stack([np.cross(y, z), y, z])


class PrismaticPlant:
    """Kinematic plant: fixed arm Jacobian, base translating without yaw (R_world_base = I) and
    a handle that only slides along u. The hand stays on the handle. The joint impedance
    controller re-anchors q_des = q_k + zeta dt at the measured q every step (eq. 5.51), so the
    constraint's reaction is a spring of stiffness k over one step's off-axis displacement."""

    def __init__(self, yaw_deg=30.0, stiffness=2000.0, seed=0, dt=0.05):
        rng = np.random.default_rng(seed)
        while True:
            self.J = rng.normal(size=(6, 7)) * 0.4
            if np.linalg.cond(self.J) < 6:
                break
        self.dt = dt
        self.u = np.array([-1.0, 0.0, 0.0])  # the drawer opens toward the robot
        self.handle = np.array([0.7, 0.0, 0.5])
        self.base = np.zeros(3)
        self.q = ClassicalPolicyConfig().limits.q_mid.copy()
        self.qdot = np.zeros(7)
        self.R = yaw_grasp(yaw_deg)
        self.stiffness = stiffness
        self.force_world = np.zeros(3)

    def measure(self):
        return PlannerInput(
            q=self.q.copy(), qdot=self.qdot.copy(), force_ee=self.R.T @ self.force_world,
            p_base_ee=self.handle - self.base, R_base_ee=self.R.copy(), J_base_ee=self.J.copy(),
            bias_torque=np.zeros(7), p_world_ee=self.handle.copy(), R_world_ee=self.R.copy(),
        )

    def apply(self, out):
        base_velocity = np.array([out.base_velocity[0], out.base_velocity[1], 0.0])
        step = (base_velocity + self.J[:3] @ out.qdot_arm) * self.dt  # commanded EE displacement
        along = (step @ self.u) * self.u
        self.force_world = -self.stiffness * (step - along)  # reaction to the off-axis part
        self.handle = self.handle + along
        self.R = Rotation.from_rotvec(self.J[3:] @ out.qdot_arm * self.dt).as_matrix() @ self.R
        self.q = self.q + out.qdot_arm * self.dt
        self.qdot = out.qdot_arm.copy()
        self.base = self.base + base_velocity * self.dt


def run(planner, plant, steps):
    outputs = []
    for _ in range(steps):
        out = planner.step(plant.measure())
        plant.apply(out)
        outputs.append(out)
    return outputs


@pytest.mark.parametrize("controller", ["c1", "c2"])
def test_estimate_converges_on_prismatic_plant(controller):
    cfg = _thesis(n_total=160, splitter=SplitterConfig(controller=controller))
    planner, plant = WholeBodyPlanner(cfg), PrismaticPlant(yaw_deg=30.0)
    outputs = run(planner, plant, 165)
    phases = [o.phase for o in outputs]
    assert phases[0] == "startup" and phases.count("startup") == cfg.n_startup + 1
    assert phases[-5:] == ["done"] * 5 and phases.count("regular") == 160 - cfg.n_startup - 1
    errors = [
        np.rad2deg(np.arccos(np.clip(plant_dir @ plant.u, -1, 1)))
        for plant_dir in (o.unconstrained_direction_base for o in outputs[130:160])
    ]
    assert max(errors) < 3.0, errors
    first_error = np.rad2deg(np.arccos(outputs[0].unconstrained_direction_base @ plant.u))
    assert first_error > 25
    z_misalignment = np.rad2deg(np.arccos(-plant.R[:, 2] @ plant.u))
    assert z_misalignment < 25  # the angular planner (eq. 5.6) turned z_EE toward -u from 30 deg
    for o in outputs:
        assert o.qp_status.startswith("solved") or o.phase == "done", o.qp_status
        assert o.splitter_status in ("solved", "fixed_base", "zero_speed", "done")
        assert o.base_velocity[2] == 0
    if controller == "c1":
        assert all(np.allclose(o.base_velocity, 0) for o in outputs)
    else:
        assert max(np.linalg.norm(o.base_velocity) for o in outputs) > 0.01
    done = outputs[-1]
    assert np.all(done.qdot_arm == 0) and np.all(done.base_velocity == 0)
    assert {"estimation", "splitter", "joint_qp", "total"} <= set(outputs[50].timings)


def test_probing_phase_then_online():
    cfg = _thesis(n_total=40, initial=InitialEstimationConfig(enabled=True, probe_time=0.15, settle_time=0.0))  # N_m = 3 at 0.05 s
    planner, plant = WholeBodyPlanner(cfg), PrismaticPlant(yaw_deg=0.0)
    outputs = run(planner, plant, 2 * 3 * 13 + 2)
    probing = [o for o in outputs if o.phase == "probing"]
    assert len(probing) == 78 and outputs[78].phase == "startup"
    first = probing[0]
    assert np.allclose(first.base_velocity, 0) and np.allclose(first.omega_ee, 0)
    # joint velocities realize V d (base frame) for the first candidate
    plant2 = PrismaticPlant(yaw_deg=0.0)
    v_expected = plant2.R @ (0.005 * planner.prober.candidates[0])
    np.testing.assert_allclose(plant2.J[:3] @ first.qdot_arm, v_expected, atol=1e-6)
    np.testing.assert_allclose(first.v_arm_base, v_expected)
    assert np.linalg.norm(outputs[78].unconstrained_direction_ee) == pytest.approx(1.0)


def test_reset_and_reference_pipeline_agree():
    cfg = _thesis(n_total=30)
    fast, ref = WholeBodyPlanner(cfg), WholeBodyPlanner(cfg, reference=True)
    out_fast = run(fast, PrismaticPlant(), 20)
    out_ref = run(ref, PrismaticPlant(), 20)
    J = PrismaticPlant().J
    for a, b in zip(out_fast, out_ref):
        # the regularized null space (eps = 1e-6) is barely resolved by SLSQP: compare task space
        np.testing.assert_allclose(J @ a.qdot_arm, J @ b.qdot_arm, atol=1e-5)
        np.testing.assert_allclose(a.unconstrained_direction_ee, b.unconstrained_direction_ee, atol=1e-5)
        np.testing.assert_allclose(a.base_velocity, b.base_velocity, atol=1e-5)
    fast.reset()
    again = run(fast, PrismaticPlant(), 20)
    np.testing.assert_allclose(again[-1].qdot_arm, out_fast[-1].qdot_arm, atol=1e-9)
