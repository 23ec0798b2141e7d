"""Kinodynamic model of the wheeled quadruped (thesis eq 5.4) and its discretisation.

State x (24,): ``theta`` ZYX Euler angles (roll, pitch, yaw) of the torso [rad], ``p``
CoM position in W [m], ``omega`` torso angular rate in B [rad/s], ``v`` CoM linear
velocity in W [m/s], ``q_j`` the 12 leg joint positions (LF, RF, LH, RH x HAA, HFE, KFE)
[rad]. Input u (24,): 4 contact forces in W [N] (3 each), 12 leg joint velocities [rad/s].

    theta_dot = T(theta) omega
    p_dot     = v
    omega_dot = I^-1 (sum_i r_i(q_j) x R^T lambda_i - omega x I omega)
    v_dot     = g + sum_i lambda_i / m
    q_j_dot   = u_j

The torso is a single rigid body with the robot's total mass and its centroidal inertia
at the nominal stance (SRBD: limb momentum neglected). The thesis writes v in B; we
keep it in W, which makes p and v linear. Each wheel is a moving point contact with a
locked wheel angle: r_i is the leg's forward kinematics to the rim point closest to the
terrain, relative to the CoM. That rim point depends on the terrain normal seen from the
base, n_B = R^T n; the model takes n_B as a per-node parameter (fixed from the
linearisation point) rather than a function of theta: it moves the point by at most
r (1 - cos(tilt error)), under a millimetre for a few degrees.

Every function takes leading batch dimensions ``...`` (e.g. the N nodes of a horizon at
once): the SQP linearises a whole trajectory with one vectorised evaluation.

Derivatives are analytic. The leg Jacobians come from the legs' joint axes and origins
(:mod:`.leg_chain`: Pinocchio's joint placements, evaluated for all nodes at once; a
test holds them to Pinocchio's computeJointJacobians with the base at the origin);
the derivative of J(q) u with respect to q follows from the revolute-chain identities
d z_j / d q_i = z_i x z_j (i < j), d c / d q_i = J_v,i.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot_model import wheel_site_name
from robot_model.robot import RobotDescription, load_description, pin_model
from robot_model.so3 import rot_from_xyzw
from rwlink.errors import ModelError

from .leg_chain import LegChain

NX = 24
NU = 24
N_LEGS = 4
TH, POS, OMG, VEL, QJ = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 24)
FRC, UJ = slice(0, 12), slice(12, 24)
G_MPS2 = 9.81
_I3 = np.eye(3)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis with broadcasting (np.cross is slow on tiny arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrices (..., 3, 3) of w (..., 3): skew(w) @ y == cross(w, y)."""
    w = np.asarray(w, dtype=float)
    out = np.zeros((*w.shape, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


# --- ZYX Euler angles -------------------------------------------------------------------


def _trig(theta: np.ndarray):
    t = np.asarray(theta, dtype=float)
    return np.cos(t[..., 0]), np.sin(t[..., 0]), np.cos(t[..., 1]), np.sin(t[..., 1]), \
        np.cos(t[..., 2]), np.sin(t[..., 2])


def rot_zyx(theta: np.ndarray) -> np.ndarray:
    """R_WB (..., 3, 3) = Rz(yaw) Ry(pitch) Rx(roll) of theta (..., 3) = (roll, pitch, yaw) [rad]."""
    cr, sr, cp, sp, cy, sy = _trig(theta)
    R = np.empty((*np.shape(cr), 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -sp, cp * sr, cp * cr
    return R


def drot_zyx(theta: np.ndarray) -> np.ndarray:
    """(..., 3, 3, 3) derivatives dR/dtheta_k (axis -3 is k = roll, pitch, yaw)."""
    R = rot_zyx(theta)
    cr, sr, cp, sp, cy, sy = _trig(theta)
    out = np.empty((*np.shape(cr), 3, 3, 3))
    out[..., 0, :, :] = R @ _EX  # d/droll: R [e_x]x
    out[..., 2, :, :] = _EZ @ R  # d/dyaw: [e_z]x R
    # d/dpitch = Rz dRy Rx, written out
    d = out[..., 1, :, :]
    d[..., 0, 0], d[..., 0, 1], d[..., 0, 2] = -cy * sp, cy * cp * sr, cy * cp * cr
    d[..., 1, 0], d[..., 1, 1], d[..., 1, 2] = -sy * sp, sy * cp * sr, sy * cp * cr
    d[..., 2, 0], d[..., 2, 1], d[..., 2, 2] = -cp, -sp * sr, -sp * cr
    return out


def euler_rate_map(theta: np.ndarray) -> np.ndarray:
    """T(theta) (..., 3, 3): Euler-angle rates from the body angular rate (singular at pitch +-90 deg)."""
    cr, sr, cp, sp, _, _ = _trig(theta)
    tp = sp / cp
    T = np.zeros((*np.shape(cr), 3, 3))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2] = 1.0, sr * tp, cr * tp
    T[..., 1, 1], T[..., 1, 2] = cr, -sr
    T[..., 2, 1], T[..., 2, 2] = sr / cp, cr / cp
    return T


def euler_rate_map_jac(theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """d(T(theta) omega)/d theta (..., 3, 3)."""
    cr, sr, cp, sp, _, _ = _trig(theta)
    tp = sp / cp
    wy, wz = omega[..., 1], omega[..., 2]
    a = sr * wy + cr * wz
    b = cr * wy - sr * wz
    J = np.zeros((*np.shape(cr), 3, 3))
    J[..., 0, 0], J[..., 0, 1] = b * tp, a / cp**2
    J[..., 1, 0] = -a
    J[..., 2, 0], J[..., 2, 1] = b / cp, a * sp / cp**2
    return J


def euler_from_matrix(R: np.ndarray, yaw_hint_rad: float = 0.0) -> np.ndarray:
    """ZYX Euler angles (3,) (roll, pitch, yaw) of R (3, 3); yaw unwrapped to within pi of
    ``yaw_hint_rad`` so that a trajectory's yaw stays continuous."""
    pitch = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    yaw += 2.0 * np.pi * np.round((yaw_hint_rad - yaw) / (2.0 * np.pi))
    return np.array([roll, pitch, yaw])


_EX, _EY, _EZ = skew(_I3[0]), skew(_I3[1]), skew(_I3[2])


# --- robot constants and leg kinematics -------------------------------------------------


@dataclass(frozen=True, eq=False)
class RobotConstants:
    """SRBD constants from the description, at the nominal stance ``q_stand_pin``.

    mass_kg: total mass. inertia_B (3, 3): centroidal rotational inertia [kg m^2] (CCRBA).
    com_B (3,): CoM minus base origin in B [m]. q_nominal (12,): stance leg joints [rad].
    q_lower, q_upper (12,): leg joint limits [rad]. wheel_radius_m [m].
    base_height_m: stance base height above the terrain [m].
    """

    mass_kg: float
    inertia_B: np.ndarray
    com_B: np.ndarray
    q_nominal: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    wheel_radius_m: float
    base_height_m: float

    @property
    def inertia_inv(self) -> np.ndarray:
        return np.linalg.inv(self.inertia_B)


LEG_JOINT_IDX = np.array([4 * i + j for i in range(N_LEGS) for j in range(3)])  # of the 16
WHEEL_JOINT_IDX = np.array([4 * i + 3 for i in range(N_LEGS)])


def robot_constants(desc: RobotDescription, model: pin.Model) -> RobotConstants:
    """Mass, CCRBA inertia and CoM offset of the nominal stance."""
    data = model.createData()
    q = desc.q_stand_pin()
    pin.ccrba(model, data, q, np.zeros(model.nv))
    com = pin.centerOfMass(model, data, q)
    return RobotConstants(
        mass_kg=float(desc.total_mass_kg),
        inertia_B=np.array(data.Ig.inertia),  # base level at the stance: W-aligned == B
        com_B=com - q[:3],
        q_nominal=np.asarray(desc.q_stand_joints)[LEG_JOINT_IDX].copy(),
        q_lower=np.asarray(desc.position_lower)[LEG_JOINT_IDX].copy(),
        q_upper=np.asarray(desc.position_upper)[LEG_JOINT_IDX].copy(),
        wheel_radius_m=float(desc.wheel.radius_m),
        base_height_m=float(desc.stand_base_height_m),
    )


# Index masks of the revolute-chain identities (joint i upstream of joint j when i < j).
_UPPER = np.triu(np.ones((3, 3)))  # j >= i
_STRICT_UPPER = np.triu(np.ones((3, 3)), 1)  # j > i
_LOWER = np.tril(np.ones((3, 3)), -1)  # j < i


@dataclass(frozen=True, eq=False)
class LegKinematics:
    """Leg kinematics in B (base at the origin), per leg i = LF, RF, LH, RH; leading batch dims ``...``.

    p (..., 4, 3): wheel contact point (rim point closest to the terrain) minus base origin [m].
    Jc (..., 4, 3, 3): d p_i / d q_i (the leg's 3 joints) [m/rad].
    a (..., 4, 3): unit wheel axis. Z (..., 4, 3, 3): joint axes as columns (angular Jacobian
    of the wheel frame). V (..., 4, 3, 3): linear Jacobian of the wheel centre.
    Aq (..., 4, 3, 3): d a_i / d q_i. n_B (..., 3): terrain normal in B used for the rim point.
    radius_m: wheel radius. The rim direction d^ = normalize(n - (n.a) a) enters through
    dh (..., 4, 3), its norm s (..., 4), P = I - dh dh', M = a n' + (n.a) I and
    D = d dh / d a (each (..., 4, 3, 3)).
    """

    p: np.ndarray
    Jc: np.ndarray
    a: np.ndarray
    Z: np.ndarray
    V: np.ndarray
    Aq: np.ndarray
    n_B: np.ndarray
    radius_m: float
    dh: np.ndarray
    s: np.ndarray
    P: np.ndarray
    M: np.ndarray
    D: np.ndarray

    def dJc_u(self, uj: np.ndarray) -> np.ndarray:
        """d(Jc_i(q) u_i)/dq_i (..., 4, 3, 3) for leg joint velocities uj (..., 4, 3)."""
        Zc, Vc = np.swapaxes(self.Z, -1, -2), np.swapaxes(self.V, -1, -2)  # (..., leg, joint, xyz)
        a, r = self.a, self.radius_m
        n = self.n_B[..., None, :]  # (..., 1, 3) against the leg axis
        omega = np.einsum("...kj,...j->...k", self.Z, uj)
        C_zv = cross(Zc[..., :, None, :], Vc[..., None, :, :])  # [i, j] = z_i x V_j
        dJv = (np.einsum("ij,...j,...ijk->...ik", _UPPER, uj, C_zv)
               + np.einsum("ij,...j,...jik->...ik", _LOWER, uj, C_zv))
        C_zz = cross(Zc[..., :, None, :], Zc[..., None, :, :])
        domega = np.einsum("ij,...j,...ijk->...ik", _STRICT_UPPER, uj, C_zz)
        Aq_c = np.swapaxes(self.Aq, -1, -2)
        adot = cross(omega, a)
        dadot = cross(domega, a[..., None, :]) + cross(omega[..., None, :], Aq_c)  # (..., i, xyz)
        P, M, D, dh, s = self.P, self.M, self.D, self.dh, self.s
        w = np.einsum("...ij,...j->...i", M, adot)
        ds = -np.einsum("...i,...ij->...j", dh, M)
        dw = np.sum(adot * n, axis=-1)[..., None, None] * _I3 + adot[..., :, None] * n[..., None, :]
        Pw = np.einsum("...ij,...j->...i", P, w)
        wD = np.einsum("...i,...ij->...j", w, D)
        dhw = np.sum(dh * w, axis=-1)
        s2 = s[..., None, None]
        Dh = (Pw[..., :, None] * ds[..., None, :] / s2**2
              - (P @ dw - dh[..., :, None] * wD[..., None, :] - dhw[..., None, None] * D) / s2)
        return np.swapaxes(dJv, -1, -2) - r * (Dh @ self.Aq + D @ np.swapaxes(dadot, -1, -2))


class KinodynamicModel:
    """Continuous and discrete kinodynamic model with analytic Jacobians.

    Holds a Pinocchio model and a scratch data (not thread-safe: one per thread).
    """

    def __init__(self, desc: RobotDescription | None = None, model: pin.Model | None = None) -> None:
        self.desc = desc if desc is not None else load_description()
        self.pin = model if model is not None else pin_model(self.desc.wheel)
        self.data = self.pin.createData()
        self.const = robot_constants(self.desc, self.pin)
        self._Iinv = self.const.inertia_inv
        self._fids = [self.pin.getFrameId(wheel_site_name(leg)) for leg in self.desc.leg_names]
        self._chain = LegChain(self.pin, tuple(self.desc.leg_names))
        self._wheel_jids = [self.pin.getJointId(f"{leg}_WHEEL") for leg in self.desc.leg_names]
        for fid, jid in zip(self._fids, self._wheel_jids, strict=True):
            f = self.pin.frames[fid]
            if f.parentJoint != jid or not f.placement.isIdentity():
                raise ModelError(f"frame {f.name!r} is not at its wheel joint's origin")
        self.gravity_W = np.array([0.0, 0.0, -G_MPS2])
        self._force_to_acc = np.tile(_I3 / self.const.mass_kg, (1, N_LEGS))
        self._eye12 = np.eye(12)

    # kinematics --------------------------------------------------------------------------

    def leg_kinematics(self, qj: np.ndarray, n_B: np.ndarray) -> LegKinematics:
        """Contact points and Jacobians (B) of leg joints qj (..., 12) for terrain normal n_B (..., 3)."""
        qj = np.asarray(qj, dtype=float)
        batch = qj.shape[:-1]
        fr = self._chain.frames(qj.reshape(-1, 12))
        Z, c, a = fr.z, fr.c, fr.a
        # linear velocity of the wheel centre per joint rate: z_j x (c - p_j)
        V = np.swapaxes(cross(np.swapaxes(Z, -1, -2), c[:, :, None, :] - np.swapaxes(fr.p, -1, -2)),
                        -1, -2)
        c, a = c.reshape(*batch, 4, 3), a.reshape(*batch, 4, 3)
        Z, V = Z.reshape(*batch, 4, 3, 3), V.reshape(*batch, 4, 3, 3)
        nB = np.asarray(n_B, dtype=float)
        nB = np.broadcast_to(nB / np.linalg.norm(nB, axis=-1, keepdims=True), (*batch, 3))
        n = nB[..., None, :]
        r = self.const.wheel_radius_m
        beta = np.sum(a * n, axis=-1)
        d = n - beta[..., None] * a
        s = np.sqrt(np.sum(d * d, axis=-1))
        dh = d / s[..., None]
        P = _I3 - dh[..., :, None] * dh[..., None, :]
        M = a[..., :, None] * n[..., None, :] + beta[..., None, None] * _I3
        D = -(P @ M) / s[..., None, None]
        Aq = np.swapaxes(cross(np.swapaxes(Z, -1, -2), a[..., None, :]), -1, -2)  # columns z_i x a
        return LegKinematics(c - r * dh, V - r * D @ Aq, a, Z, V, Aq, nB, r, dh, s, P, M, D)

    # continuous dynamics -------------------------------------------------------------------

    def dynamics(self, x: np.ndarray, u: np.ndarray, n_B: np.ndarray, jacobians: bool = False,
                 kin: LegKinematics | None = None
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """x_dot = f(x, u) (..., 24); with ``jacobians`` also df/dx, df/du (..., 24, 24).

        x, u (..., 24); n_B (..., 3) the rim-point normal parameter; ``kin``: the leg
        kinematics of x's joints and n_B, if already computed.
        """
        c = self.const
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        th, om, qj = x[..., TH], x[..., OMG], x[..., QJ]
        if kin is None:
            kin = self.leg_kinematics(qj, n_B)
        batch = x.shape[:-1]
        R = rot_zyx(th)
        lam = u[..., FRC].reshape(*batch, 4, 3)
        lamB = lam @ R  # rows R^T lambda_i
        r = kin.p - c.com_B
        Iw = om @ c.inertia_B.T
        tau = cross(r, lamB).sum(axis=-2)
        T = euler_rate_map(th)
        f = np.empty((*batch, NX))
        f[..., TH] = np.einsum("...ij,...j->...i", T, om)
        f[..., POS] = x[..., VEL]
        f[..., OMG] = (tau - cross(om, Iw)) @ self._Iinv.T
        f[..., VEL] = self.gravity_W + lam.sum(axis=-2) / c.mass_kg
        f[..., QJ] = u[..., UJ]
        if not jacobians:
            return f, None, None
        Fx = np.zeros((*batch, NX, NX))
        Fu = np.zeros((*batch, NX, NU))
        Fx[..., TH, TH] = euler_rate_map_jac(th, om)
        Fx[..., TH, OMG] = T
        Fx[..., POS, VEL] = _I3
        dR = drot_zyx(th)
        lam_dR = np.einsum("...li,...kij->...klj", lam, dR)  # [k, leg] = dR_k^T lambda_leg
        Fx[..., OMG, TH] = np.swapaxes(cross(r[..., None, :, :], lam_dR).sum(axis=-2) @ self._Iinv.T, -1, -2)
        Fx[..., OMG, OMG] = self._Iinv @ (skew(Iw) - skew(om) @ c.inertia_B)
        blocks = -np.einsum("ab,...lbc,...lcd->...lad", self._Iinv, skew(lamB), kin.Jc)
        Fx[..., OMG, QJ] = np.swapaxes(blocks, -3, -2).reshape(*batch, 3, 12)
        blocks = np.einsum("ab,...lbc,...dc->...lad", self._Iinv, skew(r), R)
        Fu[..., OMG, FRC] = np.swapaxes(blocks, -3, -2).reshape(*batch, 3, 12)
        Fu[..., VEL, FRC] = self._force_to_acc
        Fu[..., QJ, UJ] = self._eye12
        return f, Fx, Fu

    # discretisation ------------------------------------------------------------------------

    def step(self, x: np.ndarray, u: np.ndarray, n_B: np.ndarray, dt: float, integrator: str = "rk2",
             jacobians: bool = False, kin: LegKinematics | None = None
             ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """x_{k+1} = F(x_k, u_k) (..., 24) over dt [s] (zero-order-hold input); with ``jacobians``
        also A = dF/dx, B = dF/du (..., 24, 24). ``kin``: leg kinematics at x, if known."""
        f1, A1, B1 = self.dynamics(x, u, n_B, jacobians, kin)
        if integrator == "euler":
            xn = x + dt * f1
            if not jacobians:
                return xn, None, None
            return xn, np.eye(NX) + dt * A1, dt * B1
        xm = x + 0.5 * dt * f1
        f2, A2, B2 = self.dynamics(xm, u, n_B, jacobians)
        xn = x + dt * f2
        if not jacobians:
            return xn, None, None
        A = np.eye(NX) + dt * (A2 + 0.5 * dt * A2 @ A1)
        B = dt * (0.5 * dt * A2 @ B1 + B2)
        return xn, A, B

    # conversions ---------------------------------------------------------------------------

    def state_from_pin(self, q: np.ndarray, v: np.ndarray, yaw_hint_rad: float | None = None) -> np.ndarray:
        """MPC state (24,) of a Pinocchio configuration q (23,) and velocity v (22,)
        (v = [v_B, omega_B, joints], base-frame twist of the base origin)."""
        R = rot_from_xyzw(q[3:7])
        hint = float(np.arctan2(R[1, 0], R[0, 0])) if yaw_hint_rad is None else yaw_hint_rad
        x = np.empty(NX)
        x[TH] = euler_from_matrix(R, hint)
        x[POS] = q[:3] + R @ self.const.com_B
        x[OMG] = v[3:6]
        x[VEL] = R @ (v[:3] + np.cross(v[3:6], self.const.com_B))
        x[QJ] = np.asarray(q[7:])[LEG_JOINT_IDX]
        return x

    def base_pose(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Base origin position in W (3,) [m] and R_WB (3, 3) of state x (24,)."""
        R = rot_zyx(x[TH])
        return x[POS] - R @ self.const.com_B, R

    def nominal_state(self, base_pos_W: np.ndarray = (0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> np.ndarray:
        """State (24,) of the nominal stance at rest with the base at base_pos_W, level, yawed."""
        x = np.zeros(NX)
        x[TH] = (0.0, 0.0, yaw_rad)
        x[POS] = np.asarray(base_pos_W, dtype=float) + rot_zyx(x[TH]) @ self.const.com_B
        x[QJ] = self.const.q_nominal
        return x
