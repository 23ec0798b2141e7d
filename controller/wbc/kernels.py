"""The wheel terms of :meth:`controller.wbc.dynamics.DynamicsModel.compute`, compiled.

Why compiled: after Pinocchio's terms (~10 us) the per-wheel geometry (axis, contact
point, their rates, the two contact Jacobians and drifts) took ~100 us per control tick
as ~60 small numpy operations on (4, 3) stacks, a quarter of the WBC step. The kernel
is the same formulas (see :mod:`controller.wbc.dynamics`; :func:`contact_geometry` there
is the readable form of the contact-point part and a test holds the two together) as
scalar loops. Its signature is given, so it compiles (or loads from numba's cache next
to this file) when the module is imported, never inside a control tick.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# Rows of the (k, 12, 3) output: one 3-vector per leg each.
AXIS, OMEGA, CENTER_VEL, CONTACT, CONTACT_VEL, CX, CY, DJV_C, DJV_CP, A_ROLL = range(10)
N_VEC = 10


@numba.njit("void(float64[:], float64[:], float64[:])", cache=True, nogil=True)
def _cross(a, b, out):  # noqa: ANN001
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@numba.njit("float64(float64[:], float64[:])", cache=True, nogil=True)
def _dot(a, b):  # noqa: ANN001
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@numba.njit("void(float64, float64, float64, float64[:, :])", cache=True, nogil=True)
def _skew(x, y, z, out):  # noqa: ANN001
    out[0, 0], out[0, 1], out[0, 2] = 0.0, -z, y
    out[1, 0], out[1, 1], out[1, 2] = z, 0.0, -x
    out[2, 0], out[2, 1], out[2, 2] = -y, x, 0.0


@numba.njit("void(float64[:, ::1], float64[:, :, ::1], float64[:, :, ::1], float64[:, ::1], "
            "float64[::1], float64[:, ::1], float64[::1], float64, float64[:, :, ::1], "
            "float64[:, :, :, ::1])", cache=True, nogil=True)
def wheel_terms(c, R, J6, acc, v, axes_local, n, r, vec, jac):  # noqa: ANN001
    """Per wheel i of k: c (k, 3) centre, R (k, 3, 3) wheel frame rotation, J6 (k, 6, nv)
    its LOCAL_WORLD_ALIGNED Jacobian, acc (k, 6) its classical drift acceleration,
    v (nv,), axes_local (k, 3) wheel axes in the wheel frame, n (3,) unit terrain
    normal, r wheel radius [m]. Writes vec (k, N_VEC, 3) (rows named above) and
    jac (2, k, 3, nv): the wheel-fixed (J_C) and leg-fixed (J_C') contact Jacobians."""
    k, nv = J6.shape[0], J6.shape[2]
    vel = np.empty(6)
    a = np.empty(3)
    adot = np.empty(3)
    addot = np.empty(3)
    e = np.empty(3)
    ed = np.empty(3)
    edd = np.empty(3)
    d = np.empty(3)
    dd = np.empty(3)
    ddd = np.empty(3)
    rho = np.empty(3)
    tmp = np.empty(3)
    L = np.empty((3, 3))
    K0 = np.empty((3, 3))
    K1 = np.empty((3, 3))
    Sa = np.empty((3, 3))
    for i in range(k):
        for row in range(6):
            s = 0.0
            for j in range(nv):
                s += J6[i, row, j] * v[j]
            vel[row] = s
        ax = R[i, 0, 0] * axes_local[i, 0] + R[i, 0, 1] * axes_local[i, 1] + R[i, 0, 2] * axes_local[i, 2]
        ay = R[i, 1, 0] * axes_local[i, 0] + R[i, 1, 1] * axes_local[i, 1] + R[i, 1, 2] * axes_local[i, 2]
        az = R[i, 2, 0] * axes_local[i, 0] + R[i, 2, 1] * axes_local[i, 1] + R[i, 2, 2] * axes_local[i, 2]
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        a[0], a[1], a[2] = ax / norm, ay / norm, az / norm
        # adot = omega x a; addot (drift) = alpha x a + omega x adot
        _cross(vel[3:6], a, adot)
        _cross(acc[i, 3:6], a, addot)
        _cross(vel[3:6], adot, tmp)
        for j in range(3):
            addot[j] += tmp[j]
        # contact geometry: d = e/|e|, e = n - (n.a) a, and its rates
        na = a[0] * n[0] + a[1] * n[1] + a[2] * n[2]
        nad = adot[0] * n[0] + adot[1] * n[1] + adot[2] * n[2]
        nadd = addot[0] * n[0] + addot[1] * n[1] + addot[2] * n[2]
        for j in range(3):
            e[j] = n[j] - na * a[j]
            ed[j] = -nad * a[j] - na * adot[j]
            edd[j] = -nadd * a[j] - 2.0 * nad * adot[j] - na * addot[j]
        s = math.sqrt(_dot(e, e))
        inv_s = 1.0 / s
        for j in range(3):
            d[j] = e[j] * inv_s
        sd = _dot(d, ed)
        sdd = (_dot(ed, ed) + _dot(e, edd)) * inv_s - sd * sd * inv_s
        g = sd * inv_s
        for j in range(3):
            dd[j] = (ed[j] - e[j] * g) * inv_s
            ddd[j] = (edd[j] - 2.0 * ed[j] * g - e[j] * (sdd * inv_s - 2.0 * g * g)) * inv_s
        da = _dot(d, a)
        for j in range(3):
            Pa = a[j] - d[j] * da
            for m in range(3):
                eye = 1.0 if j == m else 0.0
                L[j, m] = -(Pa * n[m] + na * (eye - d[j] * d[m])) * inv_s
        for j in range(3):
            rho[j] = -r * d[j]
            vec[i, AXIS, j] = a[j]
            vec[i, OMEGA, j] = vel[3 + j]
            vec[i, CENTER_VEL, j] = vel[j]
            vec[i, CONTACT, j] = c[i, j] + rho[j]
            vec[i, CONTACT_VEL, j] = vel[j] - r * dd[j]
            vec[i, DJV_CP, j] = acc[i, j] - r * ddd[j]
        # J_C = Jv - [rho]x Jw = Jv + [-rho]x Jw, J_C' = Jv + r L [a]x Jw
        _skew(-rho[0], -rho[1], -rho[2], K0)
        _skew(a[0], a[1], a[2], Sa)
        for j in range(3):
            for m in range(3):
                K1[j, m] = r * (L[j, 0] * Sa[0, m] + L[j, 1] * Sa[1, m] + L[j, 2] * Sa[2, m])
        for j in range(3):
            for col in range(nv):
                jv = J6[i, j, col]
                w0, w1, w2 = J6[i, 3, col], J6[i, 4, col], J6[i, 5, col]
                jac[0, i, j, col] = (K0[j, 0] * w0 + K0[j, 1] * w1 + K0[j, 2] * w2) + jv
                jac[1, i, j, col] = (K1[j, 0] * w0 + K1[j, 1] * w1 + K1[j, 2] * w2) + jv
        # dJv_C = a_c + alpha x rho + omega x (omega x rho)
        _cross(vel[3:6], rho, tmp)
        _cross(vel[3:6], tmp, e)
        _cross(acc[i, 3:6], rho, ed)
        for j in range(3):
            vec[i, DJV_C, j] = acc[i, j] + ed[j] + e[j]
        # a_roll = -omega x pdot
        _cross(vel[3:6], vec[i, CONTACT_VEL], tmp)
        for j in range(3):
            vec[i, A_ROLL, j] = -tmp[j]
        # cx = a x n / |a x n|, cy = n x cx
        _cross(a, n, tmp)
        norm = math.sqrt(_dot(tmp, tmp))
        for j in range(3):
            vec[i, CX, j] = tmp[j] / norm
        _cross(n, vec[i, CX], tmp)
        for j in range(3):
            vec[i, CY, j] = tmp[j]
