"""The compiled wheel terms against their numpy form (the vectorized formulas the
dynamics used before, with :func:`contact_geometry`), on random states and normals,
and the compiled kernel against its own Python function, bitwise."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller.wbc import kernels as K
from controller.wbc.dynamics import (
    _LWA,
    DynamicsModel,
    _skew,
    contact_geometry,
    cross_rows,
)
from robot_model.robot import load_description, pin_model


def numpy_wheel_terms(c, R, J6, acc, v, axes_local, n, r):
    vel = J6 @ v
    a = R @ axes_local[:, :, None]
    a = a[:, :, 0] / np.sqrt((a * a).sum(axis=1))
    v_c, omega = vel[:, :3], vel[:, 3:]
    a_c, alpha = acc[:, :3], acc[:, 3:]
    W = _skew(omega)
    adot = (W @ a[:, :, None])[:, :, 0]
    addot_drift = cross_rows(alpha, a) + (W @ adot[:, :, None])[:, :, 0]
    d, dd, ddd, L = contact_geometry(a, n, adot, addot_drift)
    rho = -r * d
    pdot = v_c - r * dd
    Jv, Jw = J6[:, :3], J6[:, 3:]
    J_C = _skew(-rho) @ Jw + Jv
    J_Cp = r * (L @ _skew(a)) @ Jw + Jv
    w_rho = (W @ rho[:, :, None])[:, :, 0]
    S_n = _skew(n)
    cx = a @ S_n
    cx /= np.sqrt((cx * cx).sum(axis=1))[:, None]
    vec = {K.AXIS: a, K.OMEGA: omega, K.CENTER_VEL: v_c, K.CONTACT: c + rho,
           K.CONTACT_VEL: pdot, K.CX: cx, K.CY: -(cx @ S_n),
           K.DJV_C: a_c + cross_rows(alpha, rho) + (W @ w_rho[:, :, None])[:, :, 0],
           K.DJV_CP: a_c - r * ddd, K.A_ROLL: -(W @ pdot[:, :, None])[:, :, 0]}
    return vec, J_C, J_Cp


@pytest.fixture(scope="module")
def model():
    desc = load_description()
    return DynamicsModel(pin_model(desc.wheel), desc)


def _inputs(dm, rng):
    model, data = dm.model, dm.data
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v = rng.normal(0.0, 2.0, model.nv)
    pin.computeAllTerms(model, data, q, v)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    k = len(dm.frames)
    c, R = np.empty((k, 3)), np.empty((k, 3, 3))
    J6, acc = np.empty((k, 6, model.nv)), np.empty((k, 6))
    for i, fid in enumerate(dm.frames):
        c[i], R[i] = data.oMf[fid].translation, data.oMf[fid].rotation
        J6[i] = pin.getFrameJacobian(model, data, fid, _LWA)
        acc[i] = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
    n = np.array([0.0, 0.0, 1.0]) + rng.uniform(-0.4, 0.4, 3)
    return c, R, J6, acc, v, dm.axes_local, n / np.linalg.norm(n), dm.radius_m


@pytest.mark.parametrize("seed", range(5))
def test_compiled_wheel_terms_equal_the_numpy_formulas(model, seed):
    args = _inputs(model, np.random.default_rng(seed))
    k, nv = args[2].shape[0], args[2].shape[2]
    vec, jac = np.empty((k, K.N_VEC, 3)), np.empty((2, k, 3, nv))
    K.wheel_terms(*args, vec, jac)
    ref, J_C, J_Cp = numpy_wheel_terms(*args)
    for row, value in ref.items():
        np.testing.assert_allclose(vec[:, row], value, rtol=1e-12, atol=1e-12, err_msg=str(row))
    np.testing.assert_allclose(jac[0], J_C, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(jac[1], J_Cp, rtol=1e-12, atol=1e-12)
    vec2, jac2 = np.empty_like(vec), np.empty_like(jac)
    K.wheel_terms.py_func(*args, vec2, jac2)
    assert np.array_equal(vec, vec2) and np.array_equal(jac, jac2)
