"""Kinodynamic MPC model: analytic Jacobians against central finite differences.

Tolerance: max abs error <= 1e-5 * (1 + max |J|) with step 1e-6 (central differences
have O(h^2) ~ 1e-12 truncation error; round-off ~ 1e-10 / h ~ 1e-4 relative at worst
for these magnitudes, so 1e-5 relative leaves margin while catching any wrong term).
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.mpc.constraints import contact_velocity
from planner.mpc.model import (
    NX,
    QJ,
    KinodynamicModel,
    drot_zyx,
    euler_from_matrix,
    euler_rate_map,
    euler_rate_map_jac,
    rot_zyx,
)

H = 1e-6


@pytest.fixture(scope="module")
def model() -> KinodynamicModel:
    return KinodynamicModel()


def _random_point(model: KinodynamicModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    x = model.nominal_state((0.1, -0.2, 0.62), yaw_rad=0.3)
    x[:3] += rng.uniform(-0.2, 0.2, 3)
    x[6:12] += rng.normal(0.0, 0.5, 6)
    x[QJ] += rng.uniform(-0.3, 0.3, 12)
    u = np.concatenate([rng.normal(0, 60, 12) + np.tile([0, 0, 140.0], 4), rng.normal(0, 1.0, 12)])
    return x, u


def _fd(fun, z: np.ndarray) -> np.ndarray:
    cols = []
    for j in range(z.size):
        e = np.zeros_like(z)
        e[j] = H
        cols.append((fun(z + e) - fun(z - e)) / (2 * H))
    return np.stack(cols, axis=-1)


def _close(J: np.ndarray, J_fd: np.ndarray) -> None:
    tol = 1e-5 * (1.0 + np.abs(J_fd).max())
    err = np.abs(J - J_fd).max()
    assert err <= tol, f"Jacobian error {err:.3e} > {tol:.3e}"


def test_euler_helpers():
    rng = np.random.default_rng(0)
    for _ in range(5):
        th = rng.uniform(-0.6, 0.6, 3)
        om = rng.normal(size=3)
        _close(drot_zyx(th).transpose(1, 2, 0), _fd(rot_zyx, th))
        _close(euler_rate_map_jac(th, om), _fd(lambda t, om=om: euler_rate_map(t) @ om, th))
        R = rot_zyx(th)
        np.testing.assert_allclose(euler_from_matrix(R, th[2]), th, atol=1e-12)
        # T(theta) maps body rates to Euler rates: R(theta + T omega h) ~ R exp(omega h)
        h = 1e-7
        dR = (rot_zyx(th + h * euler_rate_map(th) @ om) - R) / h
        np.testing.assert_allclose(dR, R @ _skew(om), atol=1e-5)


def _skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def test_contact_point_matches_description(model):
    """The model's rim point equals robot_sim's wheel_contacts_pin at the stance."""
    import pinocchio as pin

    from robot_model.robot import wheel_contacts_pin

    q = model.desc.q_stand_pin()
    data = model.pin.createData()
    pin.framesForwardKinematics(model.pin, data, q)
    ref = wheel_contacts_pin(model.pin, data, model.desc) - q[:3]
    kin = model.leg_kinematics(model.const.q_nominal, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(kin.p, ref, atol=1e-9)
    np.testing.assert_allclose(kin.p[:, 2], -model.desc.stand_base_height_m, atol=1e-9)


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("leg", range(4))
def test_leg_kinematics_jacobians(model, seed, leg):
    """Contact-point Jacobian Jc and d(Jc u)/dq against finite differences, tilted terrain."""
    x, u = _random_point(model, np.random.default_rng(seed))
    n = np.array([0.1, -0.05, 1.0]) / np.linalg.norm([0.1, -0.05, 1.0])
    nB = rot_zyx(x[:3]).T @ n
    uj = u[12:].reshape(4, 3)
    kin = model.leg_kinematics(x[QJ], nB)
    cols = slice(3 * leg, 3 * leg + 3)

    def with_leg(qi):
        q = x[QJ].copy()
        q[cols] = qi
        return model.leg_kinematics(q, nB)

    qi0 = x[QJ][cols]
    _close(kin.Jc[leg], _fd(lambda qi: with_leg(qi).p[leg], qi0))
    _close(kin.dJc_u(uj)[leg], _fd(lambda qi: with_leg(qi).Jc[leg] @ uj[leg], qi0))


@pytest.mark.parametrize("seed", [4, 5, 6])
@pytest.mark.parametrize("integrator", ["euler", "rk2"])
def test_dynamics_jacobians(model, integrator, seed):
    """f_x, f_u and the discrete A, B against finite differences."""
    nB = np.array([0.0, 0.0, 1.0])
    x, u = _random_point(model, np.random.default_rng(seed))
    _, Fx, Fu = model.dynamics(x, u, nB, jacobians=True)
    _close(Fx, _fd(lambda z: model.dynamics(z, u, nB)[0], x))
    _close(Fu, _fd(lambda z: model.dynamics(x, z, nB)[0], u))
    _, A, B = model.step(x, u, nB, 0.05, integrator, jacobians=True)
    _close(A, _fd(lambda z: model.step(z, u, nB, 0.05, integrator)[0], x))
    _close(B, _fd(lambda z: model.step(x, z, nB, 0.05, integrator)[0], u))
    assert A.shape == (NX, NX)


def test_batched_dynamics_match_single(model):
    """The vectorised (N, 24) evaluation equals the per-node one to 1e-12."""
    rng = np.random.default_rng(7)
    pts = [_random_point(model, rng) for _ in range(3)]
    X, U = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
    nB = np.array([0.0, 0.0, 1.0])
    xn, A, B = model.step(X, U, nB, 0.05, "rk2", jacobians=True)
    for k in range(3):
        x1, A1, B1 = model.step(X[k], U[k], nB, 0.05, "rk2", jacobians=True)
        np.testing.assert_allclose(xn[k], x1, atol=1e-12)
        np.testing.assert_allclose(A[k], A1, atol=1e-12)
        np.testing.assert_allclose(B[k], B1, atol=1e-12)


@pytest.mark.parametrize("seed", [8, 9, 10])
def test_contact_velocity_jacobians(model, seed):
    """Lateral (wheel axis) and normal contact velocity rows against finite differences."""
    n = np.array([0.1, -0.05, 1.0]) / np.linalg.norm([0.1, -0.05, 1.0])
    x, u = _random_point(model, np.random.default_rng(seed))
    nB = rot_zyx(x[:3]).T @ n  # held fixed: it is a per-node parameter of the model

    def cv(z, w):
        cvz = contact_velocity(z, w, model.leg_kinematics(z[QJ], nB), model.const.com_B, n)
        return np.concatenate([cvz.lateral, cvz.normal])

    c = contact_velocity(x, u, model.leg_kinematics(x[QJ], nB), model.const.com_B, n, jacobians=True)
    _close(np.vstack([c.lateral_x, c.normal_x]), _fd(lambda z: cv(z, u), x))
    _close(np.vstack([c.lateral_u, c.normal_u]), _fd(lambda z: cv(x, z), u))


def test_contact_velocity_is_world_point_velocity(model):
    """n . v_E and a . v_E equal the time derivative of the W contact point along a motion."""
    n = np.array([0.0, 0.0, 1.0])
    x, u = _random_point(model, np.random.default_rng(11))
    nB = rot_zyx(x[:3]).T @ n
    xdot = model.dynamics(x, u, nB)[0]

    def point_W(z):
        kin = model.leg_kinematics(z[QJ], nB)
        return z[3:6] + (kin.p - model.const.com_B) @ rot_zyx(z[:3]).T

    h = 1e-6
    vE = (point_W(x + h * xdot) - point_W(x - h * xdot)) / (2 * h)
    kin = model.leg_kinematics(x[QJ], nB)
    aW = kin.a @ rot_zyx(x[:3]).T
    c = contact_velocity(x, u, kin, model.const.com_B, n)
    np.testing.assert_allclose(c.normal, vE @ n, atol=1e-6)
    np.testing.assert_allclose(c.lateral, np.sum(aW * vE, axis=1), atol=1e-6)


def test_leg_chain_matches_pinocchio_joint_jacobians():
    """The batched leg kinematics equal Pinocchio's computeJointJacobians (base at the
    origin): joint axes, wheel-centre Jacobian, wheel axis and centre, to 1e-12."""
    import pinocchio as pin

    from planner.mpc.model import LEG_JOINT_IDX, KinodynamicModel

    m = KinodynamicModel()
    rng = np.random.default_rng(3)
    qs = m.const.q_nominal + rng.uniform(-0.6, 0.6, (7, 12))
    q = m.desc.q_stand_pin()
    q[:3], q[3:7] = 0.0, (0.0, 0.0, 0.0, 1.0)
    data = m.pin.createData()
    cols = np.array([6 + 4 * i + np.arange(3) for i in range(4)])
    wheel_ids = [m.pin.getJointId(f"{leg}_WHEEL") for leg in m.desc.leg_names]
    fr = m._chain.frames(qs)
    kin = m.leg_kinematics(qs, np.array([0.0, 0.0, 1.0]))
    for k, qk in enumerate(qs):
        q[7:][LEG_JOINT_IDX] = qk
        q[7:][[3, 7, 11, 15]] = rng.uniform(-3, 3, 4)  # the wheel angles change nothing
        J = pin.computeJointJacobians(m.pin, data, q)
        Z = J[3:, cols].transpose(1, 0, 2)
        c = np.array([data.oMi[j].translation for j in wheel_ids])
        V = J[:3, cols].transpose(1, 0, 2) + np.swapaxes(
            np.cross(np.swapaxes(Z, -1, -2), c[:, None, :]), -1, -2)
        np.testing.assert_allclose(fr.z[k], Z, atol=1e-12)
        np.testing.assert_allclose(fr.c[k], c, atol=1e-12)
        np.testing.assert_allclose(fr.a[k], J[3:, 6 + 4 * np.arange(4) + 3].T, atol=1e-12)
        np.testing.assert_allclose(kin.V[k], V, atol=1e-12)
