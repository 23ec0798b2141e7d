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

from robot_sim.description import LEGS, RobotDescription, wheel_site_name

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


def _skew(w: np.ndarray) -> np.ndarray:
    """Skew matrices of a stack of vectors (k, 3) -> (k, 3, 3)."""
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (k, 3) stacks (np.cross costs ~25 us at this size)."""
    out = np.empty(a.shape)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a * b).sum(axis=1)[:, None]


def contact_geometry(
    a: np.ndarray, n: np.ndarray, adot: np.ndarray, addot: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Direction d from the wheel centre to the contact point (times -1) and its rates.

    d = e/|e|, e = n - (n.a) a, for unit axes a (k, 3), unit normal n (3,) (constant),
    axis rates adot, addot (k, 3). Returns d, ddot, dddot (k, 3) and
    L (k, 3, 3) = d(ddot)/d(adot).
    """
    na = a @ n
    e = n - na[:, None] * a
    s = np.linalg.norm(e, axis=1)[:, None]
    d = e / s
    nad = (adot @ n)[:, None]
    nadd = (addot @ n)[:, None]
    ed = -nad * a - na[:, None] * adot
    edd = -nadd * a - 2.0 * nad * adot - na[:, None] * addot
    sd = _dot(d, ed)
    sdd = (_dot(ed, ed) + _dot(e, edd)) / s - sd**2 / s
    dd = ed / s - e * sd / s**2
    ddd = edd / s - 2.0 * ed * sd / s**2 - e * sdd / s**2 + 2.0 * e * sd**2 / s**3
    P = np.eye(3) - d[:, :, None] * d[:, None, :]
    Ade = a[:, :, None] * n[None, None, :] + na[:, None, None] * np.eye(3)
    L = -(P @ Ade) / s[:, :, None]
    return d, dd, ddd, L


class DynamicsModel:
    """Pinocchio model + data reused across steps; :meth:`compute` is the only entry.

    Args:
        model: the Pinocchio model (``robot_sim.description.pin_model()``).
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

    def compute(self, q: np.ndarray, v: np.ndarray, normal: np.ndarray) -> Dynamics:
        """All terms at (q (23,), v (22,)) for terrain normal ``normal`` (3,) (world)."""
        model, data, r = self.model, self.data, self.radius_m
        n = np.asarray(normal, dtype=float)
        n = n / np.linalg.norm(n)
        pin.computeAllTerms(model, data, q, v)
        # computeAllTerms leaves data.a undefined; the drifts need the a = 0 pass.
        pin.forwardKinematics(model, data, q, v, self._zero_a)
        pin.updateFramePlacements(model, data)
        M = np.triu(data.M) + np.triu(data.M, 1).T
        h = data.nle.copy()

        k = len(self.frames)
        c = np.empty((k, 3))
        R = np.empty((k, 3, 3))
        J6 = np.empty((k, 6, model.nv))
        vel = np.empty((k, 6))
        acc = np.empty((k, 6))
        for i, fid in enumerate(self.frames):
            pose = data.oMf[fid]
            c[i] = pose.translation
            R[i] = pose.rotation
            J6[i] = pin.getFrameJacobian(model, data, fid, _LWA)
            vel[i] = pin.getFrameVelocity(model, data, fid, _LWA).vector
            acc[i] = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
        a = (R @ self.axes_local[:, :, None])[:, :, 0]
        a /= np.linalg.norm(a, axis=1)[:, None]
        v_c, omega = vel[:, :3], vel[:, 3:]
        a_c, alpha = acc[:, :3], acc[:, 3:]
        adot = _cross(omega, a)
        addot_drift = _cross(alpha, a) + _cross(omega, adot)
        d, dd, ddd, L = contact_geometry(a, n, adot, addot_drift)
        p = c - r * d
        pdot = v_c - r * dd
        rho = p - c
        Jv, Jw = J6[:, :3], J6[:, 3:]
        J_C = Jv - _skew(rho) @ Jw
        dJv_C = a_c + _cross(alpha, rho) + _cross(omega, _cross(omega, rho))
        J_Cp = Jv + r * ((L @ _skew(a)) @ Jw)
        dJv_Cp = a_c - r * ddd
        cx = _cross(a, np.broadcast_to(n, a.shape))
        cx /= np.linalg.norm(cx, axis=1)[:, None]
        cy = _cross(np.broadcast_to(n, cx.shape), cx)
        wheels = WheelTerms(
            center=c, center_vel=v_c, axis=a, omega=omega, contact=p, contact_vel=pdot,
            cx=cx, cy=cy, J_center=Jv.copy(), dJv_center=a_c, J_C=J_C, dJv_C=dJv_C,
            a_roll=-_cross(omega, pdot), J_Cp=J_Cp, dJv_Cp=dJv_Cp,
        )
        R_WB = data.oMi[1].rotation.copy()
        v_B, w_B = v[0:3], v[3:6]
        return Dynamics(
            q=np.asarray(q, dtype=float), v=np.asarray(v, dtype=float), M=M, h=h, R_WB=R_WB,
            base_pos=data.oMi[1].translation.copy(), base_vel=R_WB @ v_B,
            base_omega=R_WB @ w_B, base_acc_drift=R_WB @ _cross(w_B[None], v_B[None])[0], normal=n,
            wheels=wheels,
        )
