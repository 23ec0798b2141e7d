"""Whole-body MPC: constraints of returned plans, RTI vs converged SQP, failure handling,
driving at the commanded speed. Tolerances are stated in each test."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from motion.gait import ContactScheduler, gait_by_name, swing_height
from motion.plan import predicted_com, sample_plan
from motion.plan_frame import PlanState, VelocityCommand
from planner.config import MpcParams, SolverSettings
from planner.mpc import (
    WholeBodyMpc,
    build_qp,
    linearize,
    reference_from_command,
    swing_normal_velocity,
)
from planner.mpc.cost import input_reference
from planner.mpc.model import QJ, VEL
from planner.mpc.qp_build import node_normal_B
from rwlink.errors import ConfigError

UP = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def mpc() -> WholeBodyMpc:
    return WholeBodyMpc(MpcParams())


def _problem(mpc: WholeBodyMpc, gait: str, speed: float, t0: float = 0.0, moving: bool = False):
    m, p = mpc.model, mpc.params
    x0 = m.nominal_state((0.0, 0.0, m.const.base_height_m))
    if moving:
        x0[VEL] = (speed, 0.0, 0.0)
    plan = PlanState(np.zeros(3), 0.0, speed_mps=speed if moving else 0.0)
    ref = reference_from_command(plan, VelocityCommand(speed, 0.0), m.const, mpc.N, p.dt_s, t0)
    contact = ContactScheduler(gait_by_name(gait)).horizon(t0, p.horizon_s, p.dt_s)
    return x0, ref, contact


def test_params_validate():
    with pytest.raises(ConfigError, match="integrator"):
        MpcParams(integrator="rk4")
    with pytest.raises(ConfigError):
        MpcParams(dt_s=0.0)
    assert MpcParams().n_intervals == 20
    with pytest.raises(ConfigError, match="qp_kkt_solver.*sparse_ldlt"):
        SolverSettings(qp_kkt_solver="dense")


def test_multistage_kkt_backend_gives_the_sparse_ldlt_solution():
    """piqp's multistage KKT backend (the default) solves the MPC's QP to the same plan as
    its general sparse LDL^T: states within 1e-7, forces within 1e-5 N."""
    plans = []
    for kkt in ("sparse_ldlt", "sparse_multistage"):
        m = WholeBodyMpc(dataclasses.replace(MpcParams(), solver=SolverSettings(qp_kkt_solver=kkt)))
        x0, ref, contact = _problem(m, "trot", 1.0, moving=True)
        plans.append(m.solve(x0, 0.0, ref, contact, UP))
    a, b = plans
    assert a.status == b.status == "solved"
    np.testing.assert_allclose(a.x, b.x, atol=1e-7)
    np.testing.assert_allclose(a.u, b.u, atol=1e-5)


def test_qp_solver_reuses_its_setup_only_for_the_same_pattern():
    """Consecutive RTIs while driving have one QP pattern: the solver is set up once and
    updated after (the cold start's QP has other exact zeros: its own setup), and every plan
    is the plan of a fresh solver per QP to rounding (states 1e-12, forces 1e-9 N; measured
    5e-16 and 1.4e-13). A trot's contact switch changes the pattern: set up again."""
    from planner.mpc.qp_solver import QpSolver

    reuse, fresh = WholeBodyMpc(MpcParams()), WholeBodyMpc(MpcParams())
    x0, ref, contact = _problem(reuse, "drive", 1.0, moving=True)
    x = x0.copy()
    for k in range(4):
        fresh.qp_solver = QpSolver(fresh.params)  # no reuse
        a = reuse.solve(x, 0.02 * k, ref, contact, UP)
        b = fresh.solve(x, 0.02 * k, ref, contact, UP)
        assert a.status == b.status == "solved"
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9)
        x = a.x[1]
    assert reuse.qp_solver.setups + reuse.qp_solver.updates == 4
    assert reuse.qp_solver.updates >= 2
    n_setups = reuse.qp_solver.setups
    _, ref_t, trot = _problem(reuse, "trot", 1.0, moving=True)
    assert reuse.solve(x, 0.1, ref_t, trot, UP).ok
    assert reuse.qp_solver.setups == n_setups + 1


def test_swing_profile_returns_to_ground():
    """Midpoint-integrated swing velocity: back to 0 at touch-down (1e-12 m), apex within 5 %."""
    contact = np.ones((20, 4), bool)
    contact[3:12, 0] = False
    c = swing_normal_velocity(contact, 0.05, 0.425, 0.08)
    h = np.cumsum(c[:, 0]) * 0.05
    assert abs(h[11]) < 1e-12
    assert abs(h.max() - 0.08) < 0.05 * 0.08
    assert np.all(c[contact] == 0.0)


def test_swing_in_progress_timed_from_its_lift_off():
    """A swing cut by the horizon start, 0.1 s after lift-off, 0.35 s long: with
    ``elapsed_s`` the remaining velocity integrates to minus the profile's height at 0.1 s
    (it lands where it lifted off); the nominal-duration guess (0.425 s) does not. A height
    error is made up over the first intervals, on top; per-leg apexes scale per leg."""
    dt, el = 0.05, 0.1
    contact = np.ones((20, 4), bool)
    contact[:5, :2] = False  # touch-down at 0.25 s: 0.35 s swings
    h0 = swing_height(el / 0.35, 0.35, 0.08).pos_m
    c = swing_normal_velocity(contact, dt, 0.425, 0.08, elapsed_s=[el, el, np.nan, np.nan])
    assert np.sum(c[:5, 0]) * dt == pytest.approx(-h0, abs=2e-3)
    guess = swing_normal_velocity(contact, dt, 0.425, 0.08)
    assert abs(np.sum(guess[:5, 0]) * dt + h0) > 5e-3
    c2 = swing_normal_velocity(contact, dt, 0.425, np.array([0.08, 0.16, 0.08, 0.08]),
                               elapsed_s=[el, el, np.nan, np.nan],
                               height_error_m=[0.05, 0.0, np.nan, np.nan])
    assert np.sum(c2[:5, 0]) * dt == pytest.approx(-h0 + 0.05, abs=2e-3)
    assert np.allclose(c2[4:, 0], c[4:, 0])  # the error only on the first 4 intervals
    assert np.allclose(c2[:5, 1], 2.0 * c[:5, 1])
    assert np.all(c2[contact] == 0.0)


def test_build_qp_structure(mpc):
    """The QP has the documented rows; z = 0 leaves exactly the defects as residuals."""
    x0, ref, contact = _problem(mpc, "trot", 1.0)
    m, p = mpc.model, mpc.params
    u_ref = input_reference(contact, m.const.mass_kg, m.gravity_W)
    xs = ref.x.copy()
    lin = linearize(m, xs, u_ref, UP, p)
    sw = swing_normal_velocity(contact, p.dt_s, p.nominal_swing_s, p.swing_apex_m)
    qp = build_qp(lin, x0, ref.x, u_ref, mpc.Q, mpc.R, contact, sw, UP, m.const.q_lower, m.const.q_upper, p)
    N, nc, ns = mpc.N, int(contact.sum()), int((~contact).sum())
    assert qp.n_var == N * 48 + 24
    assert qp.A.shape == (24 * (N + 1) + 4 * N + nc + 3 * ns, qp.n_var)
    assert qp.G.shape == (5 * nc, qp.n_var)
    assert np.all(qp.P.diagonal() >= 0)
    np.testing.assert_allclose(qp.b[24:24 * (N + 1)], -lin.defect.ravel())
    # the forces of the input reference sit inside the cone: G z = 0 within the bounds
    assert np.all(qp.h_l <= 1e-9) and np.all(qp.h_u >= -1e-9)


def test_plan_satisfies_constraints(mpc):
    """After 6 SQP iterations on a hybrid trot at 1 m/s:
    friction pyramid violated by <= 1e-3 N, swing forces <= 1e-3 N, ground-leg lateral and
    normal contact velocity <= 5e-3 m/s, dynamics defect <= 5e-3 (inf-norm)."""
    x0, ref, contact = _problem(mpc, "trot", 1.0)
    mpc.reset()
    plan = mpc.solve(x0, 0.0, ref, contact, UP, iterations=6)
    assert plan.ok, plan.status
    mu = mpc.params.friction_coeff / np.sqrt(2.0)
    f = plan.forces_W
    fn = f[..., 2]
    slack = np.maximum(np.abs(f[..., 0]), np.abs(f[..., 1])) - mu * fn
    assert slack[contact].max() <= 1e-3
    assert fn[contact].min() >= -1e-3
    assert np.abs(f[~contact]).max() <= 1e-3
    assert plan.max_contact_vel <= 5e-3
    assert plan.max_defect <= 5e-3
    # the plan's own contact-point velocities agree with the residual figure
    vE = plan.contact_vel_W[contact]
    assert np.abs(vE[:, 2]).max() <= 5e-3 + 1e-9


def test_rti_close_to_converged(mpc):
    """Warm start = a converged plan shifted by 0.02 s, the state propagated 0.02 s by the
    model and pushed by 0.05 m/s sideways. One RTI lands within 1 cm (max CoM position
    difference over the horizon) and 3 % of m g (max force difference) of a 25-iteration
    SQP solve from the same warm start; a cold-started single iteration does not."""
    x0, ref, contact = _problem(mpc, "trot", 1.0)
    m, p = mpc.model, mpc.params
    mpc.reset()
    converged = mpc.solve(x0, 0.0, ref, contact, UP, iterations=25)
    assert converged.ok
    dt = 0.02
    x1 = m.step(x0, converged.u[0], node_normal_B(x0, UP), dt, p.integrator)[0]
    x1[VEL][1] += 0.05
    ref1 = reference_from_command(PlanState(np.zeros(3), 0.0), VelocityCommand(1.0, 0.0), m.const, mpc.N,
                                  p.dt_s, 0.0)
    ref1 = dataclasses.replace(ref1, x=_shifted_ref(ref1.x, dt, p.dt_s), t0_s=dt)
    contact1 = ContactScheduler(gait_by_name("trot")).horizon(dt, p.horizon_s, p.dt_s)
    rti = mpc.solve(x1, dt, ref1, contact1, UP, iterations=1)
    mpc._last = converged
    full = mpc.solve(x1, dt, ref1, contact1, UP, iterations=25)
    mpc.reset()
    cold = mpc.solve(x1, dt, ref1, contact1, UP, iterations=1)
    assert rti.ok and full.ok and cold.ok
    mg = m.const.mass_kg * 9.81
    d_com = np.abs(rti.com_pos_W - full.com_pos_W).max()
    d_f = np.abs(rti.forces_W - full.forces_W).max() / mg
    assert d_com <= 0.01, d_com
    assert d_f <= 0.03, d_f
    assert np.abs(cold.forces_W - full.forces_W).max() / mg > d_f


def _shifted_ref(x, shift, dt):
    from planner.mpc.plan import resample_trajectory

    xs, _ = resample_trajectory(x, np.zeros((x.shape[0] - 1, 24)), shift, dt)
    return xs


def test_failures_are_reported_and_previous_plan_kept(mpc):
    """NaN state, an infeasible QP (joints far outside their limits, unreachable at the rate
    limit) and a step beyond max_state_step each come back as a non-ok status carrying the
    previous plan re-sampled at the new start (CoM within 1e-9 m of the shifted original)."""
    x0, ref, contact = _problem(mpc, "trot", 1.0)
    mpc.reset()
    good = mpc.solve(x0, 0.0, ref, contact, UP, iterations=3)
    assert good.ok
    t1 = 0.05  # exactly one node later: the re-sampled plan is the original shifted by one
    bad = x0.copy()
    bad[5] = np.nan
    out = mpc.solve(bad, t1, ref, contact, UP)
    assert out.status == "non_finite" and not out.ok
    np.testing.assert_allclose(out.com_pos_W[:-1], good.com_pos_W[1:], atol=1e-9)
    assert out.t0_s == t1

    far = x0.copy()
    far[QJ][0] = 3.0  # LF HAA: limit 0.49 rad, 7.5 rad/s x 0.05 s per node can't get back in time
    far[QJ.start] = 3.0
    out = mpc.solve(far, t1, ref, contact, UP)
    assert not out.ok and out.status.startswith("qp_failed"), out.status
    np.testing.assert_allclose(out.com_pos_W[:-1], good.com_pos_W[1:], atol=1e-9)

    strict = WholeBodyMpc(dataclasses.replace(mpc.params, solver=SolverSettings(max_state_step=1e-6)),
                          mpc.model)
    strict._last = good
    x_push = x0.copy()
    x_push[VEL] = (0.5, 0.3, 0.0)
    out = strict.solve(x_push, t1, ref, contact, UP)
    assert out.status == "diverged"
    np.testing.assert_allclose(out.com_pos_W[:-1], good.com_pos_W[1:], atol=1e-9)
    # a broken input shape is reported, not raised
    assert mpc.solve(x0[:5], t1, ref, contact, UP).status == "invalid_input"
    # the accepted plan is still the good one: the next solve warm-starts from it
    assert mpc.last_plan is good


def test_first_failure_gives_stand_still_plan():
    mpc = WholeBodyMpc(MpcParams())
    x0, ref, contact = _problem(mpc, "drive", 0.0)
    x0[0] = np.inf
    out = mpc.solve(x0, 0.0, ref, contact, UP)
    assert out.status == "non_finite"
    assert np.all(np.isfinite(out.x)) and out.x.shape == (mpc.N + 1, 24)
    np.testing.assert_allclose(out.forces_W[..., 2].sum(axis=1), mpc.model.const.mass_kg * 9.81)


def test_drive_forward_at_command(mpc):
    """'drive' contacts, 1 m/s command from 1 m/s: mean CoM forward speed within 0.02 m/s of
    the command, vertical forces sum to m g within 1 % on average and 5 % per node, lateral
    speed <= 0.02 m/s, wheel rates within 2 % of v / r."""
    speed = 1.0
    x0, ref, contact = _problem(mpc, "drive", speed, moving=True)
    mpc.reset()
    plan = mpc.solve(x0, 0.0, ref, contact, UP, iterations=5)
    assert plan.ok
    v = plan.x[:, VEL]
    assert abs(v[:, 0].mean() - speed) <= 0.02
    assert np.abs(v[:, 1]).max() <= 0.02
    mg = mpc.model.const.mass_kg * 9.81
    fz = plan.forces_W[..., 2].sum(axis=1)
    assert abs(fz.mean() - mg) <= 0.01 * mg
    assert np.abs(fz - mg).max() <= 0.05 * mg
    np.testing.assert_allclose(plan.joint_vel[:, [3, 7, 11, 15]], speed / 0.1, rtol=0.02)
    assert abs(predicted_com(plan, 0.8)[0] - plan.com_pos_W[0, 0] - 0.8 * speed) <= 0.02


def test_predicted_com_and_sampling(mpc):
    """predicted_com interpolates the CoM nodes linearly and clamps to the horizon."""
    x0, ref, contact = _problem(mpc, "drive", 0.5, moving=True)
    mpc.reset()
    plan = mpc.solve(x0, 0.0, ref, contact, UP)
    dt = plan.dt_s
    np.testing.assert_allclose(predicted_com(plan, 0.0), plan.com_pos_W[0])
    np.testing.assert_allclose(predicted_com(plan, 3 * dt), plan.com_pos_W[3], atol=1e-12)
    np.testing.assert_allclose(predicted_com(plan, 2.5 * dt), 0.5 * (plan.com_pos_W[2] + plan.com_pos_W[3]))
    np.testing.assert_allclose(predicted_com(plan, 10.0), plan.com_pos_W[-1])
    s = sample_plan(plan, 0.5 * dt)
    assert abs(np.linalg.norm(s.base_quat_xyzw) - 1.0) < 1e-12
    np.testing.assert_allclose(s.forces_W, plan.forces_W[0])
    # the base trails the CoM by the fixed offset
    np.testing.assert_allclose(plan.com_pos_W[:, 2] - plan.base_pos_W[:, 2],
                               mpc.model.const.com_B[2], atol=5e-3)


def test_friction_cone_active_on_low_friction():
    """mu = 0.1 (pyramid half-width 0.071) while the reference accelerates at 1 m/s^2 (needs
    ~0.1 m g of traction): the pyramid binds and is held within 1e-3 N after 6 iterations."""
    mpc = WholeBodyMpc(MpcParams(friction_coeff=0.1))
    x0, ref, contact = _problem(mpc, "drive", 2.0)
    plan = mpc.solve(x0, 0.0, ref, contact, UP, iterations=6)
    assert plan.ok, plan.status
    f = plan.forces_W
    slack = np.maximum(np.abs(f[..., 0]), np.abs(f[..., 1])) - 0.1 / np.sqrt(2.0) * f[..., 2]
    assert slack.max() <= 1e-3
    assert slack.max() >= -1.0  # some leg is on the cone's edge: the constraint is active
