"""Task builders of table 3.2: pure functions from :class:`Dynamics` to task matrices.

Decision vector xi = [udot (22), lambda (12)] (n = 34): generalized accelerations in
Pinocchio's convention and the contact force of every leg (world frame, LEGS order;
swing legs have theirs pinned to zero). Equality tasks are ``A xi = b``
(:class:`EqualityTask`), inequality tasks ``D xi <= f`` (:class:`InequalityTask`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .dynamics import N_LEGS, NJ, NV, Dynamics

NX = NV + 3 * N_LEGS
_LAM = slice(NV, NX)


@dataclass(frozen=True, eq=False)
class EqualityTask:
    """``A xi = b``: A (m, 34), b (m,); ``name`` for reports."""

    name: str
    A: np.ndarray
    b: np.ndarray


@dataclass(frozen=True, eq=False)
class InequalityTask:
    """``D xi <= f``: D (k, 34), f (k,); ``name`` for reports."""

    name: str
    D: np.ndarray
    f: np.ndarray


_KFE_V = 6 + 4 * np.arange(4) + 2  # knee (KFE) rows of v (22,) / udot, legs LF RF LH RH
_KFE_Q = 7 + 4 * np.arange(4) + 2  # the same in q (23,)


def _clip_norm(e: np.ndarray, limit: float) -> np.ndarray:
    n = math.sqrt(float(e @ e))
    return e if n <= limit else e * (limit / n)


def stacked_contact_jacobian(dyn: Dynamics) -> np.ndarray:
    """Support Jacobian J_S (12, 22) of the wheel-fixed contact points, all legs."""
    return dyn.wheels.J_C.reshape(3 * N_LEGS, NV)


def floating_base_eom(dyn: Dynamics) -> EqualityTask:
    """The 6 unactuated rows of M udot + h = S^T tau + J_S^T lambda (eq 3.2)."""
    A = np.empty((6, NX))
    A[:, :NV] = dyn.M[:6]
    A[:, _LAM] = -stacked_contact_jacobian(dyn)[:, :6].T
    return EqualityTask("floating_base_eom", A, -dyn.h[:6])


def swing_force_zero(contact: np.ndarray) -> EqualityTask:
    """lambda_i = 0 for every leg not in contact (3 rows per swing leg)."""
    legs = np.flatnonzero(~np.asarray(contact, dtype=bool))
    A = np.zeros((3 * len(legs), NX))
    for row, i in enumerate(legs):
        A[3 * row:3 * row + 3, NV + 3 * i:NV + 3 * i + 3] = np.eye(3)
    return EqualityTask("swing_force_zero", A, np.zeros(3 * len(legs)))


def rolling_constraint(dyn: Dynamics, contact: np.ndarray) -> EqualityTask:
    """Nonholonomic rolling constraint (eq 3.10) of the legs in contact.

    J_C udot = -Jdot_C u + a_roll with a_roll = -omega x pdot (see
    :mod:`controller.wbc.dynamics`): the material contact point keeps its velocity in
    all three directions while the wheel rolls, so the leg-fixed contact point may
    only accelerate along the rolling direction (by spinning the wheel).
    """
    legs = np.flatnonzero(np.asarray(contact, dtype=bool))
    w = dyn.wheels
    A = np.zeros((3 * len(legs), NX))
    A[:, :NV] = w.J_C[legs].reshape(-1, NV)
    b = (w.a_roll[legs] - w.dJv_C[legs]).reshape(-1)
    return EqualityTask("rolling_constraint", A, b)


def torque_limits(dyn: Dynamics, tau_max: np.ndarray) -> InequalityTask:
    """-tau_max <= M_j udot + h_j - J_Sj^T lambda <= tau_max (eq 3.14 rows), 32 rows."""
    T = np.empty((NJ, NX))
    T[:, :NV] = dyn.M[6:]
    T[:, _LAM] = -stacked_contact_jacobian(dyn)[:, 6:].T
    hj = dyn.h[6:]
    return InequalityTask("torque_limits", np.vstack([T, -T]),
                          np.concatenate([tau_max - hj, tau_max + hj]))


def knee_bend(dyn: Dynamics, bend_sign: np.ndarray, min_bend_rad: float,
              horizon_s: float) -> InequalityTask:
    """Knees never straighten (priority 1), 4 rows.

    Per leg with knee angle q, rate dq and bend direction s (+1 or -1: the sign of the
    stance knee angle), the knee angle predicted ``horizon_s`` ahead under the step's
    acceleration stays bent: s (q + dq T + udot T^2 / 2) >= min_bend_rad. A straight
    knee is a singularity a torque-controlled leg passes through and inverts (measured:
    a wheel stopped by a bump while the base drove on stretched its leg until the knee
    flipped, KFE -48 deg -> +76 deg; braking from 4 m/s, a front knee at -18 deg
    flipped to +100 deg).
    """
    T = float(horizon_s)
    q, dq = dyn.q[_KFE_Q], dyn.v[_KFE_V]
    s = np.asarray(bend_sign, dtype=float)
    D = np.zeros((4, NX))
    D[np.arange(4), _KFE_V] = -s * 0.5 * T * T
    f = s * (q + dq * T) - float(min_bend_rad)
    return InequalityTask("knee_bend", D, f)


_LEG_V = np.array([6 + 4 * i + j for i in range(4) for j in range(3)])  # HAA HFE KFE rows of v


def joint_speed_limits(dyn: Dynamics, max_radps: float, horizon_s: float) -> InequalityTask:
    """Leg joints stay below the speed their drives give torque at (priority 1), one row
    per leg joint already faster than half the limit (0 to 12 rows).

    Per such joint with rate dq: sign(dq) (dq + udot T) <= max_radps, T = ``horizon_s``.
    The series-elastic drives fade their torque in the direction of motion to zero over
    the last 1 rad/s before their 7.5 rad/s limit and brake beyond it; the ideal
    actuators do not. Measured on drive_course's 0.20 m step, the cascade without this
    asked up to 16 rad/s (58 ticks above 7.5 rad/s), and through the drives the robot
    fell there. Only the side towards the limit, only for fast joints: 24 always-present
    rows kept piqp from converging on a lower level (test_wbc_hierarchy).
    """
    inv_T = 1.0 / float(horizon_s)
    vmax = float(max_radps)
    dq = dyn.v[_LEG_V]
    fast = np.flatnonzero(np.abs(dq) > 0.5 * vmax)
    sign = np.sign(dq[fast])
    D = np.zeros((fast.size, NX))
    D[np.arange(fast.size), _LEG_V[fast]] = sign
    # As a bound on udot [rad/s^2]: rows of unit scale, like the QP's other rows.
    return InequalityTask("joint_speed_limits", D, (vmax - sign * dq[fast]) * inv_T)


def friction_pyramid(dyn: Dynamics, contact: np.ndarray, mu: float,
                     min_normal_n: float = 0.0) -> InequalityTask:
    """Friction pyramid aligned with the terrain normal n and the rolling direction.

    Per contact leg (5 rows): |lambda.c_x| <= mu lambda.n, |lambda.c_y| <= mu lambda.n,
    lambda.n >= min_normal_n (unilateral).
    """
    legs = np.flatnonzero(np.asarray(contact, dtype=bool))
    k = len(legs)
    w, n = dyn.wheels, dyn.normal
    cx, cy, mn = w.cx[legs], w.cy[legs], mu * n
    faces = np.empty((k, 5, 3))
    faces[:, 0] = cx - mn
    faces[:, 1] = -cx - mn
    faces[:, 2] = cy - mn
    faces[:, 3] = -cy - mn
    faces[:, 4] = -n
    D = np.zeros((k, 5, NX))
    for row, i in enumerate(legs):
        D[row, :, NV + 3 * i:NV + 3 * i + 3] = faces[row]
    f = np.zeros((k, 5))
    f[:, 4] = -min_normal_n
    D, f = D.reshape(5 * k, NX), f.reshape(5 * k)
    return InequalityTask("friction_pyramid", D, f)


def orientation_error(R_des: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) [rad] in world taking R to R_des: log(R_des R^T)."""
    Re = R_des @ R.T
    cos = min(max((Re[0, 0] + Re[1, 1] + Re[2, 2] - 1.0) / 2.0, -1.0), 1.0)
    angle = math.acos(cos)
    axis = np.array([Re[2, 1] - Re[1, 2], Re[0, 2] - Re[2, 0], Re[1, 0] - Re[0, 1]])
    if angle < 1e-6:
        return 0.5 * axis
    return angle / (2.0 * math.sin(angle)) * axis


def base_motion(dyn: Dynamics, pos_W, R_des, vel_W, omega_W, acc_W, alpha_W,
                gains) -> EqualityTask:
    """Base linear and angular acceleration tracking (priority 2), 6 rows.

    World base-origin acceleration R (vdot_B + omega_B x v_B) and angular acceleration
    R omegadot_B equal feed-forward + PD (errors saturated, see :class:`TaskGains`).
    """
    g = gains
    e_p = _clip_norm(np.asarray(pos_W) - dyn.base_pos, g.max_pos_error_m)
    e_r = _clip_norm(orientation_error(np.asarray(R_des), dyn.R_WB), g.max_rot_error_rad)
    a_lin = np.asarray(acc_W) + g.base_kp_lin * e_p + g.base_kd_lin * (vel_W - dyn.base_vel)
    a_ang = (np.asarray(alpha_W) + g.base_kp_ang * e_r
             + g.base_kd_ang * (np.asarray(omega_W) - dyn.base_omega))
    A = np.zeros((6, NX))
    A[0:3, 0:3] = dyn.R_WB
    A[3:6, 3:6] = dyn.R_WB
    b = np.empty(6)
    b[:3] = a_lin - dyn.base_acc_drift
    b[3:] = a_ang
    return EqualityTask("base_motion", A, b)


def swing_leg_motion(dyn: Dynamics, contact: np.ndarray, pos_W: np.ndarray,
                     vel_W: np.ndarray, acc_W: np.ndarray, gains) -> EqualityTask:
    """Wheel-centre tracking of the swing legs (eq 3.11 on the wheel centre), 3 rows each.

    pos_W, vel_W, acc_W (4, 3): references of every leg (rows of contact legs unused).
    """
    legs = np.flatnonzero(~np.asarray(contact, dtype=bool))
    w, g = dyn.wheels, gains
    A = np.zeros((3 * len(legs), NX))
    A[:, :NV] = w.J_center[legs].reshape(-1, NV)
    e = np.asarray(pos_W)[legs] - w.center[legs]
    ed = np.asarray(vel_W)[legs] - w.center_vel[legs]
    a = np.asarray(acc_W)[legs] + g.swing_kp * e + g.swing_kd * ed - w.dJv_center[legs]
    return EqualityTask("swing_leg_motion", A, a.reshape(-1))


def swing_wheel_damping(dyn: Dynamics, contact: np.ndarray, kd: float) -> EqualityTask:
    """theta_ddot_i = -kd theta_dot_i for each swing wheel (eq 3.12), 1 row each."""
    legs = np.flatnonzero(~np.asarray(contact, dtype=bool))
    A = np.zeros((len(legs), NX))
    cols = 6 + 4 * legs + 3
    A[np.arange(len(legs)), cols] = 1.0
    return EqualityTask("swing_wheel_damping", A, -kd * dyn.v[cols])


def ground_leg_motion(dyn: Dynamics, contact: np.ndarray, pos_W: np.ndarray,
                      vel_W: np.ndarray, acc_W: np.ndarray, gains,
                      weight: float = 1.0) -> EqualityTask:
    """Leg-fixed contact point tracking along the rolling direction (eq 3.13), 1 row each.

    c_x^T (J_C' udot) = c_x^T (acc + kp (pos - p) + kd (vel - pdot) - Jdot_C' u).
    pos_W, vel_W, acc_W (4, 3): leg-fixed contact-point references (world).
    """
    legs = np.flatnonzero(np.asarray(contact, dtype=bool))
    w, g = dyn.wheels, gains
    cx = w.cx[legs]
    A = np.zeros((len(legs), NX))
    A[:, :NV] = (cx[:, None, :] @ w.J_Cp[legs])[:, 0]
    e = np.asarray(pos_W)[legs] - w.contact[legs]
    ed = np.asarray(vel_W)[legs] - w.contact_vel[legs]
    a = np.asarray(acc_W)[legs] + g.ground_kp * e + g.ground_kd * ed - w.dJv_Cp[legs]
    return EqualityTask("ground_leg_motion", weight * A, weight * (cx * a).sum(axis=1))


def contact_force_minimization(weight: float,
                               reference_W: np.ndarray | None = None) -> EqualityTask:
    """weight * lambda = weight * lambda_ref (12 rows): picks the internal forces, reduces
    slippage; lambda_ref (4, 3) [N] planned forces (e.g. an MPC plan's), default zero."""
    A = np.zeros((3 * N_LEGS, NX))
    A[:, _LAM] = weight * np.eye(3 * N_LEGS)
    b = np.zeros(3 * N_LEGS) if reference_W is None else weight * np.asarray(
        reference_W, dtype=float).reshape(3 * N_LEGS)
    return EqualityTask("contact_force_minimization", A, b)


def joint_torques(dyn: Dynamics, xi: np.ndarray) -> np.ndarray:
    """tau_d (16,) [N m] = M_j udot + h_j - J_Sj^T lambda (eq 3.14)."""
    return (dyn.M[6:] @ xi[:NV] + dyn.h[6:]
            - stacked_contact_jacobian(dyn)[:, 6:].T @ xi[_LAM])
