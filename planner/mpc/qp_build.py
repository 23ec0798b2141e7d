"""Build the QP of one SQP iteration: pure functions returning sparse matrices.

Multiple shooting in the step z = [dx_0, du_0, dx_1, du_1, ..., dx_N] around the
linearisation trajectory (x_bar (N+1, 24), u_bar (N, 24)):

    min  1/2 z' P z + c' z
    s.t. A z = b                  initial state, dynamics, contact/swing velocity, swing force
         h_l <= G z <= h_u        friction pyramid and normal-force bounds of ground legs
         x_l <= z <= x_u          leg joint position limits (nodes 1..N), joint rate limits

The piqp form; :func:`linearize` evaluates the model, :func:`build_qp` only assembles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from planner.config import MpcParams

from .constraints import contact_velocity, friction_pyramid
from .model import FRC, NU, NX, QJ, TH, UJ, KinodynamicModel, rot_zyx

NZ_STAGE = NX + NU


def x_index(k: int) -> int:
    """Offset of dx_k in z."""
    return k * NZ_STAGE


def u_index(k: int) -> int:
    """Offset of du_k in z."""
    return k * NZ_STAGE + NX


@dataclass(frozen=True, eq=False)
class Linearization:
    """Model evaluated along (x_bar, u_bar); N intervals.

    x_bar (N+1, 24), u_bar (N, 24); A, B (N, 24, 24) step Jacobians; defect (N, 24) =
    F(x_bar_k, u_bar_k) - x_bar_{k+1}; lat, nrm (N, 4) contact velocities [m/s] and their
    Jacobians lat_x, lat_u, nrm_x, nrm_u (N, 4, 24).
    """

    x_bar: np.ndarray
    u_bar: np.ndarray
    A: np.ndarray
    B: np.ndarray
    defect: np.ndarray
    lat: np.ndarray
    nrm: np.ndarray
    lat_x: np.ndarray
    lat_u: np.ndarray
    nrm_x: np.ndarray
    nrm_u: np.ndarray


@dataclass(frozen=True, eq=False)
class QpProblem:
    """A QP in piqp form (see module doc); sparse matrices are CSC."""

    P: sp.csc_matrix
    c: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    G: sp.csc_matrix
    h_l: np.ndarray
    h_u: np.ndarray
    x_l: np.ndarray
    x_u: np.ndarray

    @property
    def n_var(self) -> int:
        return self.c.size


def node_normal_B(x: np.ndarray, normal_W: np.ndarray) -> np.ndarray:
    """Terrain normal in B (..., 3) at states x (..., 24): the rim-point parameter of the model."""
    return np.asarray(normal_W, dtype=float) @ rot_zyx(x[..., TH])


def linearize(model: KinodynamicModel, x_bar: np.ndarray, u_bar: np.ndarray, normal_W: np.ndarray,
              params: MpcParams) -> Linearization:
    """Step Jacobians, defects and contact-velocity rows along the trajectory."""
    xk = x_bar[:-1]
    nB = node_normal_B(xk, normal_W)
    kin = model.leg_kinematics(xk[:, QJ], nB)
    xn, A, B = model.step(xk, u_bar, nB, params.dt_s, params.integrator, jacobians=True, kin=kin)
    cv = contact_velocity(xk, u_bar, kin, model.const.com_B, normal_W, jacobians=True)
    return Linearization(x_bar, u_bar, A, B, xn - x_bar[1:], cv.lateral, cv.normal, cv.lateral_x,
                         cv.lateral_u, cv.normal_x, cv.normal_u)


def _coo(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray) -> tuple[np.ndarray, ...]:
    """Broadcast (rows, cols, vals) to one shape, flatten and drop exact zeros."""
    rows, cols, vals = np.broadcast_arrays(rows, cols, vals)
    keep = vals != 0.0
    return rows[keep], cols[keep], vals[keep]


def build_qp(lin: Linearization, x0: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray, Q: np.ndarray,
             R: np.ndarray, contact: np.ndarray, swing_vel: np.ndarray, normal_W: np.ndarray,
             q_lower: np.ndarray, q_upper: np.ndarray, params: MpcParams) -> QpProblem:
    """Assemble the QP in the step z (see module doc).

    Args:
        lin: the linearisation (N intervals).
        x0: measured state (24,).
        x_ref (N+1, 24), u_ref (N, 24): references; Q, R (24,): weight diagonals.
        contact (N, 4) bool; swing_vel (N, 4): normal velocity c_k of swinging legs [m/s].
        normal_W (3,): unit terrain normal. q_lower, q_upper (12,): joint limits [rad].

    Equality rows: initial state (24), dynamics (24 N), normal velocity (4 N), lateral
    velocity of ground legs, zero force of swing legs (3 per leg). Inequality rows: 4
    pyramid faces and the normal force of each ground leg and node.
    """
    contact = np.asarray(contact, dtype=bool)
    N = lin.u_bar.shape[0]
    nz = N * NZ_STAGE + NX
    xb, ub = lin.x_bar, lin.u_bar
    ks = np.arange(N)
    xi = ks * NZ_STAGE  # x_index(k)
    ui = xi + NX  # u_index(k)
    # cost ----------------------------------------------------------------------------------
    QN = Q * params.weights.terminal_scale
    pdiag = np.concatenate([np.tile(np.concatenate([Q, R]), N), QN])
    grad = np.concatenate([np.concatenate([Q * (xb[:-1] - x_ref[:-1]), R * (ub - u_ref)], axis=1).ravel(),
                           QN * (xb[N] - x_ref[N])])
    P = sp.diags(pdiag, format="csc")
    # equalities ----------------------------------------------------------------------------
    r_, c_, v_ = [], [], []

    def add(rows, cols, vals):
        rr, cc, vv = _coo(rows, cols, vals)
        r_.append(rr)
        c_.append(cc)
        v_.append(vv)

    i24 = np.arange(NX)
    add(i24, i24, 1.0)
    dyn_rows = NX + NX * ks[:, None, None] + i24[None, :, None]  # (N, 24, 1)
    add(dyn_rows, xi[:, None, None] + i24[None, None, :], lin.A)
    add(dyn_rows, ui[:, None, None] + i24[None, None, :], lin.B)
    add(dyn_rows[:, :, 0], xi[:, None] + NZ_STAGE + i24[None, :], -1.0)
    b_parts = [x0 - xb[0], -lin.defect.ravel()]
    row = NX * (N + 1)
    # normal velocity of every leg: 0 on the ground, the swing profile in the air
    nrm_rows = row + 4 * ks[:, None, None] + np.arange(4)[None, :, None]  # (N, 4, 1)
    add(nrm_rows, xi[:, None, None] + i24[None, None, :], lin.nrm_x)
    add(nrm_rows, ui[:, None, None] + i24[None, None, :], lin.nrm_u)
    b_parts.append((np.where(contact, 0.0, swing_vel) - lin.nrm).ravel())
    row += 4 * N
    # lateral velocity of ground legs
    kc, lc = np.nonzero(contact)
    lat_rows = row + np.arange(kc.size)[:, None]
    add(lat_rows, xi[kc][:, None] + i24[None, :], lin.lat_x[kc, lc])
    add(lat_rows, ui[kc][:, None] + i24[None, :], lin.lat_u[kc, lc])
    b_parts.append(-lin.lat[kc, lc])
    row += kc.size
    # zero force of swing legs
    ksw, lsw = np.nonzero(~contact)
    i3 = np.arange(3)
    f_rows = row + 3 * np.arange(ksw.size)[:, None] + i3[None, :]
    add(f_rows, ui[ksw][:, None] + FRC.start + 3 * lsw[:, None] + i3[None, :], 1.0)
    b_parts.append(-ub[:, FRC].reshape(N, 4, 3)[ksw, lsw].ravel())
    row += 3 * ksw.size
    A = sp.csc_matrix((np.concatenate(v_), (np.concatenate(r_), np.concatenate(c_))), shape=(row, nz))
    b = np.concatenate(b_parts)
    # inequalities: friction pyramid and normal force bounds of ground legs --------------------
    Gcone = np.vstack([friction_pyramid(normal_W, params.friction_coeff), np.asarray(normal_W, float)[None]])
    lo_cone = np.array([-np.inf] * 4 + [params.min_normal_force_n])
    hi_cone = np.array([0.0] * 4 + [params.max_normal_force_n])
    g_rows = 5 * np.arange(kc.size)[:, None, None] + np.arange(5)[None, :, None]  # (nc, 5, 1)
    g_cols = ui[kc][:, None, None] + FRC.start + 3 * lc[:, None, None] + i3[None, None, :]
    gr, gc, gv = _coo(g_rows, g_cols, np.broadcast_to(Gcone, (kc.size, 5, 3)))
    G = sp.csc_matrix((gv, (gr, gc)), shape=(5 * kc.size, nz))
    val = ub[:, FRC].reshape(N, 4, 3)[kc, lc] @ Gcone.T  # (nc, 5)
    h_l = (lo_cone[None] - val).ravel()
    h_u = (hi_cone[None] - val).ravel()
    # bounds: joint limits on nodes 1..N (node 0 is pinned to the measurement, which may sit
    # outside them), joint-rate limits on every input ------------------------------------------
    x_l = np.full(nz, -np.inf)
    x_u = np.full(nz, np.inf)
    vmax = params.joint_velocity_limit_radps
    qcols = (xi[1:, None] if N > 1 else np.zeros((0, 1), int)) + QJ.start + np.arange(12)[None, :]
    qcols = np.vstack([qcols, (N * NZ_STAGE + QJ.start + np.arange(12))[None]])
    x_l[qcols] = q_lower[None] - xb[1:, QJ]
    x_u[qcols] = q_upper[None] - xb[1:, QJ]
    ucols = ui[:, None] + UJ.start + np.arange(12)[None, :]
    x_l[ucols] = -vmax - ub[:, UJ]
    x_u[ucols] = vmax - ub[:, UJ]
    return QpProblem(P, grad, A, b, G, h_l, h_u, x_l, x_u)


def unpack(z: np.ndarray, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Split a step z into (dx (N+1, 24), du (N, 24))."""
    body = z[: N * NZ_STAGE].reshape(N, NZ_STAGE)
    dx = np.vstack([body[:, :NX], z[N * NZ_STAGE:][None]])
    return dx, body[:, NX:].copy()
