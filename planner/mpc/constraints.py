"""Contact constraints of the MPC (thesis eqs 5.5, 5.6) and the swing profile.

Per leg i and node k, with the contact point velocity in W

    v_Ei = v + R (omega x r_i + J_c,i u_i),

a leg in contact (eq 5.5) keeps its force in the friction pyramid of the terrain normal
n, has no velocity along the wheel axis a_i (perpendicular to the rolling direction) and
none along n; a leg in swing (eq 5.6) has zero force and follows a prescribed velocity
c_k along n. Since n . v_Ei = 0 in contact, a_W,i . v_Ei = 0 is the same as zero velocity
along the in-plane lateral direction (a_W projected onto the terrain), and it is
polynomial in the state, so we constrain a_W,i . v_Ei.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motion.gait import swing_height

from .model import FRC, N_LEGS, NU, NX, OMG, QJ, TH, UJ, VEL, LegKinematics, cross, drot_zyx, rot_zyx, skew


@dataclass(frozen=True, eq=False)
class ContactVelocity:
    """Lateral and normal contact-point velocities [m/s] of the 4 legs and their Jacobians.

    lateral, normal (4,); lateral_x, normal_x (4, 24) w.r.t. x; lateral_u, normal_u (4, 24)
    w.r.t. u (None when not asked for).
    """

    lateral: np.ndarray
    normal: np.ndarray
    lateral_x: np.ndarray | None = None
    lateral_u: np.ndarray | None = None
    normal_x: np.ndarray | None = None
    normal_u: np.ndarray | None = None


def contact_velocity(x: np.ndarray, u: np.ndarray, kin: LegKinematics, com_B: np.ndarray,
                     normal_W: np.ndarray, jacobians: bool = False) -> ContactVelocity:
    """a_W,i . v_Ei and n . v_Ei for states x (..., 24), inputs u (..., 24) and the leg
    kinematics of x's joints (``kin``), with CoM offset com_B (3,) and unit terrain normal
    normal_W (3,). Outputs carry the batch dims: (..., 4) and (..., 4, 24)."""
    n = np.asarray(normal_W, dtype=float)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    batch = x.shape[:-1]
    R = rot_zyx(x[..., TH])
    om, v = x[..., OMG], x[..., VEL]
    uj = u[..., UJ].reshape(*batch, 4, 3)
    r = kin.p - com_B
    y = cross(om[..., None, :], r) + np.einsum("...ijk,...ik->...ij", kin.Jc, uj)  # B, rel. CoM
    nB = n @ R  # R^T n
    Rtv = np.einsum("...ji,...j->...i", R, v)
    lat = np.sum(kin.a * Rtv[..., None, :], axis=-1) + np.sum(kin.a * y, axis=-1)
    nrm = (v @ n)[..., None] + np.sum(y * nB[..., None, :], axis=-1)
    if not jacobians:
        return ContactVelocity(lat, nrm)
    dR = drot_zyx(x[..., TH])
    lat_x, nrm_x = np.zeros((*batch, N_LEGS, NX)), np.zeros((*batch, N_LEGS, NX))
    lat_u, nrm_u = np.zeros((*batch, N_LEGS, NU)), np.zeros((*batch, N_LEGS, NU))
    lat_x[..., TH] = np.einsum("...li,...ki->...lk", kin.a, np.einsum("...kij,...i->...kj", dR, v))
    nrm_x[..., TH] = np.einsum("...li,...ki->...lk", y, np.einsum("...kij,i->...kj", dR, n))
    lat_x[..., VEL] = kin.a @ np.swapaxes(R, -1, -2)
    nrm_x[..., VEL] = n
    lat_x[..., OMG] = cross(r, kin.a)
    nrm_x[..., OMG] = cross(r, nB[..., None, :])
    dy_dq = skew(om)[..., None, :, :] @ kin.Jc + kin.dJc_u(uj)
    lat_q = (np.einsum("...m,...lmc->...lc", Rtv, kin.Aq) + np.einsum("...lm,...lmc->...lc", y, kin.Aq)
             + np.einsum("...lm,...lmc->...lc", kin.a, dy_dq))
    nrm_q = np.einsum("...m,...lmc->...lc", nB, dy_dq)
    lat_x[..., _LEG_ROWS, QJ.start + _LEG_COLS] = lat_q.reshape(*batch, 12)
    nrm_x[..., _LEG_ROWS, QJ.start + _LEG_COLS] = nrm_q.reshape(*batch, 12)
    lat_u[..., _LEG_ROWS, UJ.start + _LEG_COLS] = np.einsum("...lmc,...lm->...lc", kin.Jc, kin.a).reshape(
        *batch, 12)
    nrm_u[..., _LEG_ROWS, UJ.start + _LEG_COLS] = np.einsum("...lmc,...m->...lc", kin.Jc, nB).reshape(
        *batch, 12)
    return ContactVelocity(lat, nrm, lat_x, lat_u, nrm_x, nrm_u)


_LEG_ROWS = np.repeat(np.arange(N_LEGS), 3)
_LEG_COLS = np.arange(3 * N_LEGS)


def friction_pyramid(normal_W: np.ndarray, mu: float) -> np.ndarray:
    """Rows G (4, 3) with G @ lambda <= 0 iff the force lies in the pyramid inscribed in
    the friction cone of coefficient mu about the unit normal n (3,): |t_j . lambda| <=
    mu / sqrt(2) (n . lambda), j = 1, 2."""
    n = np.asarray(normal_W, dtype=float)
    t1, t2 = tangent_basis(n)
    m = mu / np.sqrt(2.0)
    return np.stack([t1 - m * n, -t1 - m * n, t2 - m * n, -t2 - m * n])


def tangent_basis(normal_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (3,) orthogonal to the unit normal (t1 along the projected x axis)."""
    n = np.asarray(normal_W, dtype=float)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = ref - (ref @ n) * n
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def swing_normal_velocity(contact: np.ndarray, dt_s: float, nominal_swing_s: float,
                          apex_m: float | np.ndarray, elapsed_s: np.ndarray | None = None,
                          height_error_m: np.ndarray | None = None,
                          correction_intervals: int = 4) -> np.ndarray:
    """Normal velocity c_k [m/s] (N, 4) of the swing profile for each interval k (0 in contact).

    Each swing run of the (N, 4) bool contact sequence is timed from its own first and last
    interval; a run cut by the start (end) of the horizon is assumed to end (start) there
    with ``nominal_swing_s`` duration. The profile (motion.gait.swing_height) is
    sampled at the interval midpoint, so the midpoint-integrated height returns to zero
    at touch-down. ``apex_m`` [m] is one apex for all legs or one per leg (4,).

    A swing in progress at the start of the horizon: with ``elapsed_s`` (4,) [s] (the time
    since each leg lifted off; NaN where unknown) it is timed from its actual lift-off
    instead of the nominal duration; with ``height_error_m`` (4,) [m] (the profile's
    height at t0 minus the wheel's actual height above the ground it left; NaN or 0:
    none) that error is made up over its first ``correction_intervals`` intervals, so a
    wheel held back by an obstacle (or one that lags its profile) is still asked to reach
    the apex, not the apex minus what it lags: the profile is a velocity, and each solve
    starts from the measured state.
    """
    contact = np.asarray(contact, dtype=bool)
    apex = np.broadcast_to(np.asarray(apex_m, dtype=float), (N_LEGS,))
    elapsed = (np.full(N_LEGS, np.nan) if elapsed_s is None
               else np.broadcast_to(np.asarray(elapsed_s, dtype=float), (N_LEGS,)))
    err = (np.zeros(N_LEGS) if height_error_m is None
           else np.nan_to_num(np.broadcast_to(np.asarray(height_error_m, dtype=float), (N_LEGS,))))
    N = contact.shape[0]
    out = np.zeros((N, N_LEGS))
    for leg in range(N_LEGS):
        k = 0
        while k < N:
            if contact[k, leg]:
                k += 1
                continue
            k0 = k
            while k < N and not contact[k, leg]:
                k += 1
            k1 = k
            t_lo, t_td = k0 * dt_s, k1 * dt_s
            if k0 == 0 and np.isfinite(elapsed[leg]) and elapsed[leg] >= 0.0:
                t_lo = -float(elapsed[leg])
                if k1 == N:
                    t_td = max(t_td, t_lo + nominal_swing_s)
            elif k0 == 0 and k1 < N:
                t_lo = min(t_lo, t_td - nominal_swing_s)
            elif k1 == N and k0 > 0:
                t_td = max(t_td, t_lo + nominal_swing_s)
            elif k0 == 0 and k1 == N:
                t_td = max(t_td, nominal_swing_s)
            dur = t_td - t_lo
            tm = (np.arange(k0, k1) + 0.5) * dt_s
            out[k0:k1, leg] = swing_height((tm - t_lo) / dur, dur, float(apex[leg])).vel_mps
            if k0 == 0 and err[leg] != 0.0:
                m = max(1, min(int(correction_intervals), k1))
                out[:m, leg] += err[leg] / (m * dt_s)
    return out


__all__ = ["FRC", "ContactVelocity", "contact_velocity", "friction_pyramid", "swing_normal_velocity",
           "tangent_basis"]
