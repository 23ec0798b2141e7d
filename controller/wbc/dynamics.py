"""Rigid-body terms of the wheeled ANYmal for the WBC: M, h, base and wheel kinematics.

Conventions (Pinocchio free-flyer): q (23,) = [p_W, quat xyzw, 16 joints],
u = v (22,) = [v_B (base-frame linear velocity), omega_B, 16 joint rates]. Every
Cartesian quantity below is in world coordinates W. Legs in LEGS order (LF, RF, LH, RH).

Three points per wheel (Fig. 3.2 of the thesis):

* the wheel centre c (on the axis; its motion does not depend on the wheel angle);
* the *wheel-fixed* contact point C: the material point of the rim touching the ground
  now. Its Jacobian J_C = J_c - [rho]x J_omega (rho = p - c) has a wheel-joint column;
  rolling without slipping means J_C u = 0;
* the *leg-fixed* contact point C': the geometric contact point
  p = c - r d,  d = e / |e|,  e = n - (n.a) a  (a wheel axis, n terrain normal),
  which slides along the ground with the wheel and does not depend on the wheel angle.

Rolling-constraint acceleration (eq 3.3 / 3.10), derived here in vector form. The
material velocity field of the wheel is v(x) = v_c + omega x (x - c). Rolling without
slip means v(p(t), t) = 0 for all t, p(t) the geometric contact point. Differentiating,

    d/dt v(p(t), t) = a_C + omega x pdot = 0   =>   a_C = J_C udot + Jdot_C u = -omega x pdot,

with omega the wheel's angular velocity and pdot the velocity of the geometric contact
point C'. For a planar wheel rolling at speed V (omega = V/r about its axis, pdot = V
along c_x) this is V^2/r towards the wheel centre: the centripetal term
R_IW [0, 0, r (chi_dot + theta_dot)^2] of the thesis; yawing and rolling of the wheel
plane add the other components of eq 3.3 through pdot and omega.

Jacobian of C': pdot = v_c - r ddot with ddot = L adot, L = (I - d d^T)(a n^T + (n.a) I)
(-1/|e|), adot = omega x a, so J_C' = J_c + r L [a]x J_omega. Its drift
(Jdot_C' u) is a_c,drift - r dddot evaluated at the drift angular acceleration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot_model import LEGS, wheel_site_name
from robot_model.robot import RobotDescription

from . import kernels as K

NV = 22
NJ = 16
N_LEGS = 4
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True, eq=False)
class WheelTerms:
    """Per-leg wheel kinematics, every array stacked over the 4 legs (world frame).

    center, center_vel: wheel centre position [m] and velocity [m/s], (4, 3).
    axis: unit wheel axis (4, 3); omega: wheel angular velocity [rad/s] (4, 3).
    contact, contact_vel: leg-fixed contact point C' [m], its velocity [m/s], (4, 3).
    cx, cy: rolling and lateral directions in the terrain plane (4, 3);
        cx = a x n / |a x n|, cy = n x cx.
    J_center, dJv_center: wheel-centre Jacobian (4, 3, 22) and drift [m/s^2] (4, 3).
    J_C, dJv_C: wheel-fixed (material) contact point Jacobian (4, 3, 22) and drift (4, 3).
    a_roll: acceleration of the material contact point while rolling without slip,
        -omega x pdot [m/s^2] (4, 3) (the right-hand side term of eq 3.10).
    J_Cp, dJv_Cp: leg-fixed contact point C' Jacobian (4, 3, 22) and drift (4, 3).
    """

    center: np.ndarray
    center_vel: np.ndarray
    axis: np.ndarray
    omega: np.ndarray
    contact: np.ndarray
    contact_vel: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    J_center: np.ndarray
    dJv_center: np.ndarray
    J_C: np.ndarray
    dJv_C: np.ndarray
    a_roll: np.ndarray
    J_Cp: np.ndarray
    dJv_Cp: np.ndarray


@dataclass(frozen=True, eq=False)
class Dynamics:
    """Everything the tasks need from one state (q, v).

    q (23,), v (22,): the state. M (22, 22) mass matrix; h (22,) Coriolis, centrifugal
    and gravity terms (M udot + h = S^T tau + J_C^T lambda). R_WB (3, 3) base
    orientation; base_pos [m], base_vel [m/s], base_omega [rad/s] (3,) in world;
    base_acc_drift (3,) world acceleration of the base origin at udot = 0 [m/s^2].
    normal (3,) unit terrain normal. wheels: :class:`WheelTerms`.
    """

    q: np.ndarray
    v: np.ndarray
    M: np.ndarray
    h: np.ndarray
    R_WB: np.ndarray
    base_pos: np.ndarray
    base_vel: np.ndarray
    base_omega: np.ndarray
    base_acc_drift: np.ndarray
    normal: np.ndarray
    wheels: WheelTerms


_I1, _I2 = np.array([1, 2, 0]), np.array([2, 0, 1])  # cross-product index cycles


def _skew(w: np.ndarray) -> np.ndarray:
    """Skew matrices of a stack of vectors (k, 3) -> (k, 3, 3)."""
    out = np.zeros(w.shape[:-1] + (9,))
    out[..., 1], out[..., 2] = -w[..., 2], w[..., 1]
    out[..., 3], out[..., 5] = w[..., 2], -w[..., 0]
    out[..., 6], out[..., 7] = -w[..., 1], w[..., 0]
    return out.reshape(w.shape[:-1] + (3, 3))


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (..., 3) stacks (np.cross costs ~25 us at this size)."""
    return a.take(_I1, axis=-1) * b.take(_I2, axis=-1) - a.take(_I2, axis=-1) * b.take(_I1, axis=-1)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a * b).sum(axis=-1)[..., None]


_EYE3 = np.eye(3)


def contact_geometry(
    a: np.ndarray, n: np.ndarray, adot: np.ndarray, addot: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Direction d from the wheel centre to the contact point (times -1) and its rates.

    d = e/|e|, e = n - (n.a) a, for unit axes a (k, 3), unit normal n (3,) (constant),
    axis rates adot, addot (k, 3). Returns d, ddot, dddot (k, 3) and
    L (k, 3, 3) = d(ddot)/d(adot).
    """
    na, nad, nadd = (a @ n)[:, None], (adot @ n)[:, None], (addot @ n)[:, None]
    e = n - na * a
    ed = -nad * a - na * adot
    edd = -nadd * a - 2.0 * nad * adot - na * addot
    s = np.sqrt(_dot(e, e))
    inv_s = 1.0 / s
    d = e * inv_s
    sd = _dot(d, ed)
    sdd = (_dot(ed, ed) + _dot(e, edd)) * inv_s - sd * sd * inv_s
    g = sd * inv_s  # sdot / s
    dd = (ed - e * g) * inv_s
    ddd = (edd - 2.0 * ed * g - e * (sdd * inv_s - 2.0 * g * g)) * inv_s
    # L = -(I - d d^T)(a n^T + (n.a) I) / s
    Pa = a - d * _dot(d, a)  # (I - d d^T) a
    L = -(Pa[:, :, None] * n[None, None, :]
          + na[:, :, None] * (_EYE3 - d[:, :, None] * d[:, None, :])) * inv_s[:, :, None]
    return d, dd, ddd, L


class DynamicsModel:
    """Pinocchio model + data reused across steps; :meth:`compute` is the only entry.

    Args:
        model: the Pinocchio model (``robot_model.robot.pin_model()``).
        desc: the robot description (wheel radius, wheel axes).
    """

    def __init__(self, model: pin.Model, desc: RobotDescription) -> None:
        self.model = model
        self.data = model.createData()
        self.desc = desc
        self.radius_m = float(desc.wheel.radius_m)
        self.frames = [model.getFrameId(wheel_site_name(leg)) for leg in LEGS]
        self.axes_local = np.array(desc.wheel_axes_local, dtype=float)
        self._zero_a = np.zeros(model.nv)
        self._il = np.tril_indices(model.nv, -1)
        # computeAllTerms leaves the drift accelerations (data.a at a = 0) and the full
        # symmetric M in data in recent Pinocchio versions; check once, else recompute.
        q = pin.neutral(model)
        v = np.linspace(-1.0, 1.0, model.nv)
        pin.computeAllTerms(model, self.data, q, v)
        a_cat = [m.vector.copy() for m in self.data.a]
        full_M = bool(np.array_equal(self.data.M, self.data.M.T))
        pin.forwardKinematics(model, self.data, q, v, self._zero_a)
        self._cat_drift = all(np.array_equal(x, m.vector) for x, m in zip(a_cat, self.data.a, strict=True))
        self._full_M = full_M

    def compute(self, q: np.ndarray, v: np.ndarray, normal: np.ndarray) -> Dynamics:
        """All terms at (q (23,), v (22,)) for terrain normal ``normal`` (3,) (world)."""
        model, data, r = self.model, self.data, self.radius_m
        n = np.asarray(normal, dtype=float)
        n = n / np.sqrt(n @ n)
        pin.computeAllTerms(model, data, q, v)
        if not self._cat_drift:  # the drifts need the a = 0 pass
            pin.forwardKinematics(model, data, q, v, self._zero_a)
        pin.updateFramePlacements(model, data)
        M = data.M.copy()
        if not self._full_M:
            M[self._il] = M.T[self._il]
        h = data.nle.copy()

        k = len(self.frames)
        c = np.empty((k, 3))
        R = np.empty((k, 3, 3))
        J6 = np.empty((k, 6, model.nv))
        acc = np.empty((k, 6))
        for i, fid in enumerate(self.frames):
            pose = data.oMf[fid]
            c[i] = pose.translation
            R[i] = pose.rotation
            J6[i] = pin.getFrameJacobian(model, data, fid, _LWA)
            acc[i] = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
        vec = np.empty((k, K.N_VEC, 3))
        jac = np.empty((2, k, 3, model.nv))
        K.wheel_terms(c, R, J6, acc, np.array(v, dtype=float), self.axes_local,
                      n, r, vec, jac)
        wheels = WheelTerms(
            center=c, center_vel=vec[:, K.CENTER_VEL], axis=vec[:, K.AXIS],
            omega=vec[:, K.OMEGA], contact=vec[:, K.CONTACT], contact_vel=vec[:, K.CONTACT_VEL],
            cx=vec[:, K.CX], cy=vec[:, K.CY], J_center=J6[:, :3].copy(),
            dJv_center=acc[:, :3], J_C=jac[0], dJv_C=vec[:, K.DJV_C], a_roll=vec[:, K.A_ROLL],
            J_Cp=jac[1], dJv_Cp=vec[:, K.DJV_CP],
        )
        base = data.oMi[1]
        R_WB = base.rotation.copy()
        v_B, w_B = v[0:3], v[3:6]
        return Dynamics(
            q=np.asarray(q, dtype=float), v=np.asarray(v, dtype=float), M=M, h=h, R_WB=R_WB,
            base_pos=base.translation.copy(), base_vel=R_WB @ v_B,
            base_omega=R_WB @ w_B, base_acc_drift=R_WB @ cross_rows(w_B, v_B), normal=n,
            wheels=wheels,
        )
