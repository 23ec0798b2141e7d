"""The cascade solver and the WBC problem: strict priorities, limits, failure handling.

Tolerances: a higher level's residual may not grow by more than 1e-6 when a lower
level is added; friction pyramid and torque limits hold within 1e-6.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller.wbc import (
    HierarchicalSolver,
    Level,
    StanceGeometry,
    WbcInput,
    WbcParams,
    WholeBodyController,
    drive_reference,
)
from controller.wbc.tasks import NX, EqualityTask, InequalityTask, joint_torques
from motion.plan_frame import DriveLimits, PlanState, VelocityCommand
from robot_model.robot import load_description, pin_model

TOL = 1e-6


def random_levels(rng, n=12, with_ineq=True):
    def eq(m, name):
        return EqualityTask(name, rng.normal(size=(m, n)), rng.normal(size=m))

    levels = [Level("a", equalities=(eq(3, "a"),))]
    if with_ineq:
        D = rng.normal(size=(6, n))
        levels.append(Level("lim", inequalities=(InequalityTask("lim", D, np.full(6, 0.1)),)))
    levels += [Level("b", equalities=(eq(4, "b"),)), Level("c", equalities=(eq(8, "c"),))]
    return levels


@pytest.mark.parametrize("fast_path", [True, False])
@pytest.mark.parametrize("seed", range(4))
def test_lower_levels_never_degrade_higher(seed, fast_path):
    rng = np.random.default_rng(seed)
    levels = random_levels(rng)
    solver = HierarchicalSolver(12, fast_path=fast_path)
    prev = None
    for k in range(1, len(levels) + 1):
        sol = solver.solve(levels[:k])
        assert sol.ok, sol.message
        if prev is not None:
            for p in range(k - 1):
                assert sol.eq_residual[p] <= prev.eq_residual[p] + TOL
                assert sol.max_slack[p] <= prev.max_slack[p] + TOL
        prev = sol
    # Level c alone would reach a smaller residual: priorities are really traded.
    alone = solver.solve([levels[-1]])
    assert alone.eq_residual[0] < prev.eq_residual[-1] - 1e-3


def test_fast_path_equals_qp_path_and_inequality_path_is_used():
    rng = np.random.default_rng(11)
    levels = random_levels(rng)
    a = HierarchicalSolver(12, fast_path=True).solve(levels)
    b = HierarchicalSolver(12, fast_path=False).solve(levels)
    assert a.path == "qp"  # the limits are active for this draw
    assert b.n_qp >= 2
    np.testing.assert_allclose(a.x, b.x, atol=1e-6)
    assert max(b.max_slack) <= TOL


def test_infeasible_inequality_level_reports_least_violation():
    n = 4
    D = np.array([[1.0, 0, 0, 0], [-1.0, 0, 0, 0]])
    f = np.array([-1.0, -1.0])  # x0 <= -1 and x0 >= 1: impossible
    levels = [Level("lim", inequalities=(InequalityTask("lim", D, f),)),
              Level("b", equalities=(EqualityTask("b", np.eye(n), np.ones(n)),))]
    sol = HierarchicalSolver(n).solve(levels)
    assert sol.status == "infeasible"
    assert abs(sol.x[0]) < 1e-5  # the slack-optimal point, kept by the lower level
    np.testing.assert_allclose(sol.x[1:], 1.0, atol=1e-5)


# --- the WBC problem ------------------------------------------------------------------
@pytest.fixture(scope="module")
def robot():
    desc = load_description()
    return desc, StanceGeometry.from_description(desc, pin_model())


def driving_input(desc, geo, speed=2.0, yaw_rate=0.2, contact=(True,) * 4, rng=None):
    q = desc.q_stand_pin()
    v = np.zeros(22)
    v[0] = speed
    v[5] = yaw_rate
    v[9::4] = speed / desc.wheel.radius_m  # rolling
    if rng is not None:
        q[7:] += rng.uniform(-0.05, 0.05, 16)
        v += rng.normal(0, 0.05, 22)
    plan = PlanState(np.array([0.0, 0.0, 0.0]), 0.0, speed, yaw_rate)
    _, ref = drive_reference(plan, VelocityCommand(speed + 1.0, yaw_rate), DriveLimits(),
                             geo, 0.0025)
    return WbcInput(q, v, np.array(contact), np.array([0.0, 0.0, 1.0]), ref)


def check_limits(wbc, dyn, x, contact, mu):
    tau = joint_torques(dyn, x)
    assert np.all(np.abs(tau) <= wbc.tau_max + TOL)
    lam = x[22:].reshape(4, 3)
    w, n = dyn.wheels, dyn.normal
    for i in range(4):
        fn = lam[i] @ n
        if contact[i]:
            assert fn >= -TOL
            assert abs(lam[i] @ w.cx[i]) <= mu * fn + TOL
            assert abs(lam[i] @ w.cy[i]) <= mu * fn + TOL
        else:
            np.testing.assert_allclose(lam[i], 0.0, atol=TOL)


@pytest.mark.parametrize("contact", [(True,) * 4, (False, True, True, True),
                                     (True, False, False, True)])
@pytest.mark.parametrize("fast_path", [True, False])
def test_wbc_priorities_and_limits(robot, contact, fast_path):
    desc, geo = robot
    rng = np.random.default_rng(3)
    params = WbcParams(fast_path=fast_path)
    wbc = WholeBodyController(params, desc)
    inp = driving_input(desc, geo, contact=contact, rng=rng)
    dyn, levels = wbc.build(inp)
    full = wbc.solver.solve(levels)
    assert full.ok, full.message
    assert full.eq_residual[0] < 1e-8  # equations of motion and rolling hold exactly
    for k in range(1, len(levels)):
        upper = wbc.solver.solve(levels[:k])
        for p in range(k):
            assert full.eq_residual[p] <= upper.eq_residual[p] + TOL, (k, p)
    check_limits(wbc, dyn, full.x, np.array(contact), params.friction_mu)
    cmd = wbc.step(inp)
    assert cmd.ok
    np.testing.assert_allclose(cmd.tau_ff, joint_torques(dyn, full.x), atol=1e-6)


def test_active_limits_take_the_qp_path_and_hold(robot):
    """A large lateral acceleration demand with a low friction coefficient: the pyramid
    binds, the fast path is rejected, the QP cascade keeps forces and torques legal."""
    desc, geo = robot
    params = WbcParams(friction_mu=0.1)
    wbc = WholeBodyController(params, desc)
    inp = driving_input(desc, geo)
    ref = dataclasses.replace(inp.reference, base_linacc_W=np.array([3.0, 4.0, 0.0]))
    inp = dataclasses.replace(inp, reference=ref)
    dyn, levels = wbc.build(inp)
    sol = wbc.solver.solve(levels)
    assert sol.ok and sol.path == "qp" and sol.n_qp >= 1
    check_limits(wbc, dyn, sol.x, np.ones(4, bool), params.friction_mu)
    unconstrained = HierarchicalSolver(NX, fast_path=False).solve(
        [lv for lv in levels if lv.name != "p1_limits"])
    assert sol.eq_residual[2] > unconstrained.eq_residual[1] + 1e-3  # really binding


def test_knee_guard_keeps_a_straightening_knee_bent(robot):
    """LF in swing, its knee 17 deg from straight and opening at 3 rad/s, its wheel
    asked 0.3 m lower than it can reach: with the guard the step's knee acceleration
    keeps the knee bent by 15 deg 50 ms ahead; without it the same demand straightens
    it (so the guard is what binds)."""
    desc, geo = robot
    inp = driving_input(desc, geo, speed=0.0, yaw_rate=0.0,
                        contact=(False, True, True, True))
    q, v = inp.q.copy(), inp.v.copy()
    q[9], v[8] = -0.30, 3.0  # LF KFE [rad], its rate [rad/s] (towards 0: straight)
    pos = inp.reference.wheel_pos_W.copy()
    pos[0, 2] -= 0.3
    inp = dataclasses.replace(inp, q=q, v=v,
                              reference=dataclasses.replace(inp.reference, wheel_pos_W=pos))
    T, margin = 0.05, np.radians(15.0)

    def predicted_bend(params: WbcParams) -> float:
        cmd = WholeBodyController(params, desc).step(inp)
        assert cmd.status in ("ok", "degraded"), cmd.message
        return -(q[9] + v[8] * T + 0.5 * cmd.udot[8] * T * T)  # front knee: bent < 0

    assert predicted_bend(WbcParams(knee_min_bend_rad=margin, knee_horizon_s=T)) >= margin - 1e-6
    assert predicted_bend(WbcParams(knee_min_bend_rad=0.0)) < margin - 0.05


def test_joint_speed_limit_holds_a_fast_swing_joint(robot):
    """LF in swing, its knee closing at 6 rad/s and its wheel asked to speed forward
    (+3 m/s, +150 m/s^2): with the limit the step's knee acceleration keeps the knee at
    6.5 rad/s 10 ms ahead; without it the same demand drives it to ~8.9 rad/s (so the
    limit is what binds)."""
    desc, geo = robot
    inp = driving_input(desc, geo, speed=0.0, yaw_rate=0.0,
                        contact=(False, True, True, True))
    v = inp.v.copy()
    v[8] = -6.0  # LF KFE [rad/s]
    acc, vel = inp.reference.wheel_acc_W.copy(), inp.reference.wheel_vel_W.copy()
    acc[0, 0] += 150.0
    vel[0, 0] += 3.0
    inp = dataclasses.replace(inp, v=v, reference=dataclasses.replace(
        inp.reference, wheel_acc_W=acc, wheel_vel_W=vel))
    T, vmax = 0.01, 6.5

    def predicted_speed(params: WbcParams) -> float:
        cmd = WholeBodyController(params, desc).step(inp)
        assert cmd.status in ("ok", "degraded"), cmd.message
        return abs(v[8] + cmd.udot[8] * T)

    assert predicted_speed(WbcParams(joint_speed_max_radps=vmax, joint_speed_horizon_s=T)) \
        <= vmax + 1e-6
    assert predicted_speed(WbcParams(joint_speed_max_radps=0.0)) > vmax + 1.0


def test_impossible_motion_demand_degrades_gracefully(robot):
    """100 m/s^2 upwards with 2 % of the torque limits: priority 1 stays met (the torques
    stay legal), the base task simply is not reached, and that is reported."""
    desc, geo = robot
    wbc = WholeBodyController(WbcParams(torque_margin=0.02), desc)  # 1.6 Nm / 0.64 Nm
    inp = driving_input(desc, geo)
    ref = dataclasses.replace(inp.reference, base_linacc_W=np.array([0.0, 0.0, 100.0]))
    cmd = wbc.step(dataclasses.replace(inp, reference=ref))
    assert cmd.ok
    assert np.all(np.abs(cmd.tau_ff) <= wbc.tau_max + TOL)
    assert cmd.residuals[2] > 50.0  # p2_motion: far from its reference


def test_infeasible_step_is_reported_not_raised(robot):
    """Priority 1 itself impossible: 400 N minimum normal force per wheel (3x the weight)
    with 5 % torque limits. Reported as infeasible, torques clipped, never raised."""
    desc, geo = robot
    wbc = WholeBodyController(WbcParams(torque_margin=0.05, min_normal_force_n=400.0), desc)
    inp = driving_input(desc, geo)
    cmd = wbc.step(inp)
    assert cmd.status == "infeasible" and not cmd.ok
    assert cmd.n_failures == 1 and max(cmd.max_slack) > 1.0
    assert np.all(np.abs(cmd.tau_ff) <= wbc.tau_max + 1e-12)
    assert np.isfinite(cmd.tau_ff).all()


@pytest.mark.parametrize("field", ["q", "v", "terrain_normal"])
def test_nan_input_is_reported_not_raised(robot, field):
    desc, geo = robot
    wbc = WholeBodyController(WbcParams(), desc)
    inp = driving_input(desc, geo)
    bad = np.array(getattr(inp, field), dtype=float)
    bad[-1] = np.nan
    cmd = wbc.step(dataclasses.replace(inp, **{field: bad}))
    assert cmd.status == "invalid_input" and field in cmd.message
    ref = dataclasses.replace(inp.reference, base_pos_W=np.array([np.nan, 0, 0]))
    cmd = wbc.step(dataclasses.replace(inp, reference=ref))
    assert cmd.status == "invalid_input" and cmd.n_failures == 2
    assert wbc.step(inp).ok  # and the next good step works again


def test_malformed_input_is_reported_not_raised(robot):
    desc, geo = robot
    wbc = WholeBodyController(WbcParams(), desc)
    inp = driving_input(desc, geo)
    cmd = wbc.step(dataclasses.replace(inp, q=np.zeros(5)))
    assert cmd.status == "invalid_input"
    cmd = wbc.step(dataclasses.replace(inp, reference=None))
    assert cmd.status == "failed" and not cmd.ok


@pytest.mark.parametrize("shape", [(3, 12), (12, 12), (8, 5), (4, 9)])
@pytest.mark.parametrize("rank_deficient", [False, True])
def test_null_space_step_matches_pseudo_inverse(shape, rank_deficient):
    """One cascade step (LAPACK QR, SVD fallback) gives the minimum-norm least-squares
    increment over the current null space and an orthonormal basis of the new one."""
    rng = np.random.default_rng(11)
    n = 14
    m, nz = shape
    Z = np.linalg.qr(rng.normal(size=(n, nz)))[0]
    AZ = rng.normal(size=(m, nz))
    if rank_deficient:
        AZ[-1] = AZ[0] + AZ[1]  # one dependent row: rank m - 1 (or nz for tall AZ)
    r = rng.normal(size=m)
    x0 = rng.normal(size=n)
    x, Zn = HierarchicalSolver(n)._reduce(x0, Z, AZ, r)
    np.testing.assert_allclose(x, x0 + Z @ (np.linalg.pinv(AZ) @ r), atol=1e-10)
    rank = np.linalg.matrix_rank(AZ)
    assert Zn.shape == (n, nz - rank)
    np.testing.assert_allclose(Zn.T @ Zn, np.eye(nz - rank), atol=1e-12)
    np.testing.assert_allclose(AZ @ (Z.T @ Zn), 0.0, atol=1e-12)


def test_strictly_active_rows_kept_by_the_null_space_change_nothing():
    """A box |x| <= 1 binding at level b (its references 10x too large): the rows active
    with a positive multiplier at b's optimum kept exactly by the null space below
    (default) or carried as inequalities relaxed by carry_tol (active_ratio None). Where
    the latter converges the two agree; it also runs out of iterations in the slab
    (degraded), the former never does."""
    n = 10
    box = InequalityTask("box", np.vstack([np.eye(n), -np.eye(n)]), np.ones(2 * n))
    degraded = 0
    for seed in range(30):
        rng = np.random.default_rng(seed)

        def eq(m, name, scale=1.0, rng=rng):
            return EqualityTask(name, rng.normal(size=(m, n)), scale * rng.normal(size=m))

        levels = [Level("a", equalities=(eq(2, "a"),)), Level("lim", inequalities=(box,)),
                  Level("b", equalities=(eq(3, "b", 10.0),)),
                  Level("c", equalities=(eq(n, "c"),))]
        a = HierarchicalSolver(n, fast_path=False).solve(levels)
        b = HierarchicalSolver(n, fast_path=False, active_ratio=None).solve(levels)
        assert a.ok and a.path == "qp" and a.eq_residual[2] > 1.0, seed  # b binds
        assert max(a.max_slack) <= TOL
        if b.status == "degraded":
            degraded += 1
            np.testing.assert_allclose(a.eq_residual[:3], b.eq_residual[:3], atol=1e-6)
            assert a.eq_residual[3] <= b.eq_residual[3] + TOL
            continue
        assert b.ok, seed
        np.testing.assert_allclose(a.eq_residual, b.eq_residual, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(a.x, b.x, atol=1e-5)
    assert degraded >= 1
