"""Finite-difference checks of the WBC's kinematic terms (Jacobians and drifts).

Along q(t) = q (+) (v t + a t^2 / 2), v(t) = v + a t, a point's numerical first and
second derivatives must equal J v and J a + Jdot v. Central differences with
h = 1e-4 s have truncation error ~h^2 and rounding ~1e-16/h^2; tolerance 1e-5.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller.wbc.dynamics import DynamicsModel
from robot_model import LEGS, wheel_contact_point, wheel_site_name
from robot_model.robot import load_description, pin_model

H = 1e-4
TOL = 1e-5


@pytest.fixture(scope="module")
def setup():
    desc = load_description()
    model = pin_model()
    return desc, model, DynamicsModel(model, desc)


def random_state(desc, model, rng):
    q = desc.q_stand_pin()
    q[7:] += rng.uniform(-0.2, 0.2, 16)
    rpy = rng.uniform(-0.2, 0.2, 3)
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(rpy)).coeffs()
    v = rng.normal(0.0, 1.0, model.nv)
    v[9::4] *= 10.0  # wheels spin fast
    a = rng.normal(0.0, 3.0, model.nv)
    return q, v, a


def normal_of(rng):
    n = np.array([0.0, 0.0, 1.0]) + rng.uniform(-0.3, 0.3, 3)
    return n / np.linalg.norm(n)


def points_along(model, desc, q, v, a, fn):
    """fn(data) at t = -H, 0, H along the trajectory."""
    data = model.createData()
    out = []
    for t in (-H, 0.0, H):
        qt = pin.integrate(model, q, v * t + 0.5 * a * t * t)
        pin.framesForwardKinematics(model, data, qt)
        out.append(fn(data))
    return out


def fd(pm, p0, pp):
    return (pp - pm) / (2 * H), (pp - 2 * p0 + pm) / H**2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_wheel_point_jacobians_and_drifts(setup, seed):
    desc, model, dm = setup
    rng = np.random.default_rng(seed)
    q, v, a = random_state(desc, model, rng)
    n = normal_of(rng)
    dyn = dm.compute(q, v, n)
    w = dyn.wheels
    r = desc.wheel.radius_m
    fids = [model.getFrameId(wheel_site_name(leg)) for leg in LEGS]
    data0 = model.createData()
    pin.framesForwardKinematics(model, data0, q)
    # Material point of each rim now touching the plane, in wheel coordinates.
    p_loc = [data0.oMf[f].rotation.T @ (w.contact[i] - data0.oMf[f].translation)
             for i, f in enumerate(fids)]

    def centre(d):
        return np.array([d.oMf[f].translation for f in fids])

    def material(d):
        return np.array([d.oMf[f].act(p_loc[i]) for i, f in enumerate(fids)])

    def geometric(d):
        return np.array([wheel_contact_point(d.oMf[f].translation,
                                             d.oMf[f].rotation @ desc.wheel_axes_local[i], r, n)
                         for i, f in enumerate(fids)])

    for fn, J, drift in ((centre, w.J_center, w.dJv_center), (material, w.J_C, w.dJv_C),
                         (geometric, w.J_Cp, w.dJv_Cp)):
        vel, acc = fd(*points_along(model, desc, q, v, a, fn))
        np.testing.assert_allclose(J @ v, vel, atol=TOL * 10, rtol=TOL)
        np.testing.assert_allclose(J @ a + drift, acc, atol=1e-3, rtol=1e-4)
    # Geometric contact velocity as reported, and the leg-fixed point ignores the wheel angle.
    np.testing.assert_allclose(w.contact_vel, w.J_Cp @ v, atol=1e-9)
    assert np.abs(w.J_Cp[:, :, 9::4]).max() < 1e-9
    assert np.abs(w.J_C[:, :, 9::4]).max() > 0.05


def test_base_acceleration_drift(setup):
    desc, model, dm = setup
    rng = np.random.default_rng(5)
    q, v, a = random_state(desc, model, rng)
    dyn = dm.compute(q, v, np.array([0.0, 0.0, 1.0]))
    vel, acc = fd(*points_along(model, desc, q, v, a, lambda d: d.oMi[1].translation.copy()))
    np.testing.assert_allclose(dyn.base_vel, vel, atol=TOL)
    np.testing.assert_allclose(dyn.R_WB @ a[:3] + dyn.base_acc_drift, acc, atol=1e-3)


def test_mass_matrix_and_bias_match_rnea(setup):
    desc, model, dm = setup
    rng = np.random.default_rng(7)
    q, v, a = random_state(desc, model, rng)
    dyn = dm.compute(q, v, np.array([0.0, 0.0, 1.0]))
    tau = pin.rnea(model, model.createData(), q, v, a)
    np.testing.assert_allclose(dyn.M @ a + dyn.h, tau, atol=1e-8)
    np.testing.assert_allclose(dyn.M, dyn.M.T, atol=0)


@pytest.mark.parametrize("seed", [0, 3])
def test_rolling_constraint_keeps_contact_velocity_zero(setup, seed):
    """The centripetal term is what keeps rolling: with it, the material velocity at the
    (moving) contact point stays zero to O(h^2); without it, it grows like h |a_roll|."""
    desc, model, dm = setup
    rng = np.random.default_rng(seed)
    q, v, _ = random_state(desc, model, rng)
    n = normal_of(rng)
    dyn0 = dm.compute(q, v, n)
    J = dyn0.wheels.J_C.reshape(12, -1)
    v = v - np.linalg.pinv(J) @ (J @ v)  # rolling without slip now
    dyn = dm.compute(q, v, n)
    J = dyn.wheels.J_C.reshape(12, -1)
    assert np.abs(J @ v).max() < 1e-9
    assert np.linalg.norm(dyn.wheels.a_roll, axis=1).max() > 1.0  # a real test

    def slip_after(h, with_term):
        rhs = (dyn.wheels.a_roll if with_term else 0.0) - dyn.wheels.dJv_C
        a = np.linalg.pinv(J) @ rhs.reshape(-1)
        qh = pin.integrate(model, q, v * h + 0.5 * a * h * h)
        dh = dm.compute(qh, v + a * h, n)
        return np.abs(dh.wheels.J_C.reshape(12, -1) @ (v + a * h)).max()

    h = 1e-4
    assert slip_after(h, True) < 1e-6
    assert slip_after(h, False) > 0.3 * h * np.linalg.norm(dyn.wheels.a_roll, axis=1).max()
