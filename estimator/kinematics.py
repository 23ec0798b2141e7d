"""Leg kinematics and rigid-body dynamics terms from Pinocchio, once per tick.

Everything is evaluated with the floating base at the identity pose, so "world" in
Pinocchio is the base frame B here: the mass matrix and the Coriolis terms of a
free-flyer (with Pinocchio's body-frame base velocity) do not depend on the base pose,
and the only pose-dependent term, gravity, is handled by setting the model's gravity to
the base-frame gravity vector ``R^T g`` before the call. One ``pin.Data`` is reused.

Wheel contact point (thesis section 3.3.2): the rim point furthest along the terrain
normal's opposite, ``c = w - r d``, ``d = normalize(n - (n.a) a)``, with w the wheel
centre, a the wheel axis and n the terrain normal (base frame). Its Jacobian is the one
of the wheel-body material point at c, ``J_c = J_v - [c - w]x J_w``.

Rolling velocity of the (geometric) contact point: the material point of the wheel at c
has zero velocity without slip, ``0 = v_w + omega x (c - w)``, hence the wheel centre
moves with ``r (a . omega) (a x d)``; the contact point moves with the centre (up to the
change of d, small, left to the slip noise). ``a . omega`` is the wheel's absolute spin
rate: its joint rate plus the shank's rotation about the axis (a pitching leg rolls the
wheel too), taken from the wheel frame's angular velocity. Part of it is the base's own
rate (the gyro minus its bias): ``rolling_gyro_map_B`` is the rolling velocity's
derivative with respect to it, so the filter can propagate the contact points as a
function of its state (orientation and gyro bias), not as a fixed world-frame input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot_model import LEGS, wheel_site_name
from robot_model.robot import RobotDescription

N_JOINTS = 16
_ONES3 = np.ones(3)
# [I | [c]x^T] (3, 6) for each row c of a (4, 3) stack of points, as the constant part
# plus c @ _W_MAP (3, 18) reshaped: [c]x^T = [[0, c2, -c1], [-c2, 0, c0], [c1, -c0, 0]].
_W_CONST = np.zeros((4, 3, 6))
_W_CONST[:, :, :3] = np.eye(3)
_W_CONST.setflags(write=False)
_W_MAP = np.zeros((3, 3, 6))
for _r, _c, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _W_MAP[_k, _r, 3 + _c] = 1.0
for _r, _c, _k in ((0, 2, 1), (1, 0, 2), (2, 1, 0)):
    _W_MAP[_k, _r, 3 + _c] = -1.0
_W_MAP = _W_MAP.reshape(3, 18)
_W_MAP.setflags(write=False)


def _unit_rows(x: np.ndarray) -> np.ndarray:
    """Rows of x (k, 3) normalized (np.linalg.norm costs ~5 us at this size)."""
    return x / np.sqrt((x * x) @ _ONES3)[:, None]


@dataclass(frozen=True)
class KinematicsResult:
    """One tick's kinematics and dynamics terms, base frame B.

    contact_B: (4, 3) base->contact vectors [m].
    contact_jac_B: (4, 3, 22) contact-point Jacobians (Pinocchio v order).
    contact_vel_B: (4, 3) velocities J_c v of the wheels' material points at the contacts
        [m/s] (zero when rolling without slip on a still ground).
    axis_B: (4, 3) unit wheel axes.
    rolling_vel_B: (4, 3) contact-point rolling velocities [m/s] (base frame axes,
        relative to the ground, not to the base).
    rolling_dir_B: (4, 3) unit rolling directions.
    rolling_gyro_map_B: (4, 3, 3) d rolling_vel_B / d omega_B [m/s per rad/s] (omega_B the
        base angular velocity, base frame): rolling_vel_B is affine in it.
    M: (22, 22) mass matrix; nle: (22,) C v + g (Coriolis, centrifugal and gravity).
    """

    contact_B: np.ndarray
    contact_jac_B: np.ndarray
    contact_vel_B: np.ndarray
    axis_B: np.ndarray
    rolling_vel_B: np.ndarray
    rolling_dir_B: np.ndarray
    rolling_gyro_map_B: np.ndarray
    M: np.ndarray
    nle: np.ndarray


class LegKinematics:
    """Pinocchio evaluation for the estimator (one model, one data).

    Args:
        desc: robot description (wheel radius and axes).
        model: the Pinocchio model (a copy is taken: its gravity is set per call).
    """

    def __init__(self, desc: RobotDescription, model: pin.Model) -> None:
        self.model = pin.Model(model)
        self.data = self.model.createData()
        self.radius_m = float(desc.wheel.radius_m)
        self.axes_local = _unit_rows(np.array(desc.wheel_axes_local, dtype=float))
        self._fids = [self.model.getFrameId(wheel_site_name(leg)) for leg in LEGS]
        nv = self.model.nv
        # (4, 1, nv) 1 on the columns of the joints that move wheel i (data.J holds every
        # joint's column; a frame Jacobian keeps those of the frame's support only).
        self._support = np.zeros((4, 1, nv))
        for i, fid in enumerate(self._fids):
            joint = self.model.frames[fid].parentJoint
            while joint > 0:
                j = self.model.joints[joint]
                self._support[i, 0, j.idx_v:j.idx_v + j.nv] = 1.0
                joint = self.model.parents[joint]
        self._support_v = self._support[:, 0, :]  # (4, nv)
        # Each wheel frame is on its (1-dof) wheel joint: the joint's angular column of
        # data.J is the wheel axis in the base frame (checked against the description's
        # axes below).
        self._wheel_cols = np.array([self.model.joints[self.model.frames[f].parentJoint].idx_v
                                     for f in self._fids])
        if any(self.model.joints[self.model.frames[f].parentJoint].nv != 1 for f in self._fids):
            raise RuntimeError("a wheel frame is not on a 1-dof wheel joint")
        # Rows 0-3: each wheel's support of v (written per call); rows 4-7 pick the wheel
        # joints' columns: J @ this^T gives the wheels' spatial velocities (at the base
        # origin) and their axes in one product.
        self._vel_sel = np.zeros((8, nv))
        self._vel_sel[4 + np.arange(4), self._wheel_cols] = 1.0
        self._q = pin.neutral(self.model)
        self._zero_nv = np.zeros(nv)
        # The gravity vector is written in place each call (a new pin.Motion per call
        # costs more); check that this Pinocchio version hands out a reference.
        self._gravity = self.model.gravity
        self._gravity.linear = np.array([0.0, 0.0, -1.0])
        if self.model.gravity.linear[2] != -1.0:
            raise RuntimeError("pinocchio Model.gravity is not a reference in this version")
        # Some Pinocchio versions fill only the upper triangle of M: check once.
        q = pin.randomConfiguration(self.model, -np.ones(self.model.nq), np.ones(self.model.nq))
        q[3:7] = (0.0, 0.0, 0.0, 1.0)
        M = pin.crba(self.model, self.data, q, pin.Convention.WORLD)
        self._full_M = bool(np.allclose(M, M.T))
        # The rolling velocity's gyro map below uses that the base's angular columns of
        # every body's angular velocity are the identity (free flyer at the identity pose).
        if not np.array_equal(self.data.J[3:, 3:6], np.eye(3)):
            raise RuntimeError("the base's angular-velocity Jacobian block is not the identity")
        rots = np.array([pin.updateFramePlacement(self.model, self.data, f).rotation
                         for f in self._fids])
        if not np.allclose(self.data.J[3:, self._wheel_cols].T,
                           (rots @ self.axes_local[:, :, None])[:, :, 0], atol=1e-9):
            raise RuntimeError("the wheel joints' axes are not the description's wheel axes")

    def compute(self, q_joints: np.ndarray, v: np.ndarray, gravity_B: np.ndarray,
                normal_B: np.ndarray) -> KinematicsResult:
        """Evaluate at joint positions q_joints (16,) [rad], generalized velocity v (22,)
        ``[v_B, omega_B, dq]``, gravity in the base frame (3,) [m/s^2] and the terrain
        normal in the base frame (3,) (unit)."""
        model, data = self.model, self.data
        q = self._q
        q[7:] = q_joints
        self._gravity.linear = gravity_B
        # crba in the WORLD convention leaves the joint placements and the joint Jacobians
        # data.J (6, 22) in the base frame (the "world" here), so no separate kinematics
        # pass; rnea at zero acceleration is C v + g.
        pin.crba(model, data, q, pin.Convention.WORLD)
        nle = pin.rnea(model, data, q, v, self._zero_nv).copy()
        # Wheel centres (4, 3); refreshes the wheel frames' data.oMf.
        centers = [pin.updateFramePlacement(model, data, f).translation.tolist()
                   for f in self._fids]
        J = data.J  # (6, 22), linear rows: velocity of the body point at the base origin
        # J @ sel^T (6, 8): columns 0-3 the wheel bodies' spatial velocities [v_0; omega]
        # (v_0 the velocity of their point at the base origin), columns 4-7 the wheel
        # joints' columns [., a], a the unit wheel axis.
        sel = self._vel_sel
        np.multiply(self._support_v, v, out=sel[:4])
        V = (J @ sel.T).T.tolist()
        # Per wheel in Python floats (four 3-vectors: numpy's per-call cost would be most
        # of the time): d = unit(n - (n.a) a), the contact c = w - r d, the rolling
        # direction e = a x d = (a x n) / |n - (n.a) a|, the rolling velocity r (a . omega)
        # e and the material point's velocity v_0 + omega x c. One row per wheel.
        r = self.radius_m
        nx, ny, nz = np.asarray(normal_B, dtype=float).tolist()
        rows: list[float] = []
        for (wx, wy, wz), (v0x, v0y, v0z, ox, oy, oz), (_, _, _, ax, ay, az) in zip(
                centers, V[:4], V[4:], strict=True):
            s = nx * ax + ny * ay + nz * az
            dx, dy, dz = nx - s * ax, ny - s * ay, nz - s * az
            inv = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
            rd = r * inv
            cx, cy, cz = wx - rd * dx, wy - rd * dy, wz - rd * dz
            ex, ey, ez = (ay * nz - az * ny) * inv, (az * nx - ax * nz) * inv, (ax * ny - ay * nx) * inv
            rs = r * (ax * ox + ay * oy + az * oz)
            rows += (cx, cy, cz, ex, ey, ez, rs * ex, rs * ey, rs * ez, ax, ay, az,
                     v0x + oy * cz - oz * cy, v0y + oz * cx - ox * cz, v0z + ox * cy - oy * cx)
        # (4, 15) rows [c, e, rolling velocity, a, J_c v] (flat, then reshaped: numpy
        # converts a flat list faster); the results are views of it.
        A = np.array(rows).reshape(4, 15)
        contact, roll_dir, axis = A[:, 0:3], A[:, 3:6], A[:, 9:12]
        # J_c = [I | [c]x^T] J on the wheel's support: the velocity of the body point at c
        # is v_0 + omega x c (v_0 the one at the base origin).
        W = (contact @ _W_MAP).reshape(4, 3, 6)
        W += _W_CONST
        Jc = (W @ J) * self._support
        # d spin / d omega_B = a^T Jw_base = a^T (the identity block, checked in __init__):
        # the gyro map is r e a^T.
        gyro_map = (r * roll_dir)[:, :, None] * axis[:, None, :]
        M = data.M if self._full_M else np.triu(data.M) + np.triu(data.M, 1).T
        return KinematicsResult(contact, Jc, A[:, 12:15], axis, A[:, 6:9], roll_dir, gyro_map,
                                M, nle)
