"""Making the MPC's plan (``motion.plan.MpcPlan``) from its trajectory: the W-frame
quantities of a solve, the warm start re-sampled from the previous plan, and the plan
handed out when a solve is rejected."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from motion.plan import MpcPlan
from robot_model.so3 import quat_xyzw_from_rot

from .cost import input_reference
from .model import (
    FRC,
    LEG_JOINT_IDX,
    N_LEGS,
    OMG,
    POS,
    QJ,
    TH,
    UJ,
    VEL,
    WHEEL_JOINT_IDX,
    KinodynamicModel,
    cross,
    rot_zyx,
)
from .qp_build import node_normal_B


def make_plan(model: KinodynamicModel, t0_s: float, dt_s: float, x: np.ndarray, u: np.ndarray,
              contact: np.ndarray, normal_W: np.ndarray, status: str = "solved", iterations: int = 0,
              qp_iterations: int = 0, max_defect: float = 0.0, max_contact_vel: float = 0.0) -> MpcPlan:
    """Derive the plan's W-frame quantities from an MPC trajectory x (N+1, 24), u (N, 24)."""
    N = u.shape[0]
    n = np.asarray(normal_W, dtype=float)
    R = rot_zyx(x[:, TH])  # (N+1, 3, 3)
    com_B = model.const.com_B
    off_W = R @ com_B
    omega_W = np.einsum("kij,kj->ki", R, x[:, OMG])
    base_pos = x[:, POS] - off_W
    base_vel = x[:, VEL] - cross(omega_W, off_W)
    quats = np.array([quat_xyzw_from_rot(Rk) for Rk in R])
    # contact point velocities and the wheel rates that roll without slip
    xk = x[:-1]
    kin = model.leg_kinematics(xk[:, QJ], node_normal_B(xk, n))
    uj = u[:, UJ].reshape(N, 4, 3)
    r = kin.p - com_B
    y = cross(x[:-1, OMG][:, None, :], r) + np.einsum("klij,klj->kli", kin.Jc, uj)
    Rk = R[:-1]
    vE = x[:-1, VEL][:, None, :] + np.einsum("kij,klj->kli", Rk, y)
    aW = np.einsum("kij,klj->kli", Rk, kin.a)
    roll = cross(aW, np.broadcast_to(n, aW.shape))
    roll /= np.linalg.norm(roll, axis=-1, keepdims=True)
    omega_leg_B = x[:-1, OMG][:, None, :] + np.einsum("klij,klj->kli", kin.Z, uj)
    omega_leg_W = np.einsum("kij,klj->kli", Rk, omega_leg_B)
    wheel_rate = np.sum(vE * roll, axis=-1) / model.const.wheel_radius_m - np.sum(omega_leg_W * aW, axis=-1)
    joint_vel = np.zeros((N, 16))
    joint_vel[:, LEG_JOINT_IDX] = u[:, UJ]
    joint_vel[:, WHEEL_JOINT_IDX] = wheel_rate
    joint_pos = np.zeros((N + 1, 16))
    joint_pos[:, LEG_JOINT_IDX] = x[:, QJ]
    joint_pos[1:, WHEEL_JOINT_IDX] = np.cumsum(wheel_rate, axis=0) * dt_s
    return MpcPlan(float(t0_s), float(dt_s), status, int(iterations), int(qp_iterations), x.copy(), u.copy(),
                   np.asarray(contact, dtype=bool).copy(), u[:, FRC].reshape(N, N_LEGS, 3).copy(),
                   base_pos, quats, base_vel, omega_W, x[:, POS].copy(), joint_pos, joint_vel, vE,
                   float(max_defect), float(max_contact_vel))


def resample_trajectory(x: np.ndarray, u: np.ndarray, shift_s: float, dt_s: float
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Trajectory (x (N+1, 24), u (N, 24)) re-sampled shift_s [s] later: states interpolated,
    inputs held, both extended by their last value past the horizon (the warm start)."""
    N = u.shape[0]
    t = shift_s / dt_s + np.arange(N + 1)
    t = np.clip(t, 0.0, N)
    k = np.minimum(np.floor(t).astype(int), N - 1)
    w = (t - k)[:, None]
    xs = (1.0 - w) * x[k] + w * x[k + 1]
    ku = np.minimum(np.floor(shift_s / dt_s + np.arange(N) + 1e-9).astype(int), N - 1)
    return xs, u[np.clip(ku, 0, N - 1)].copy()


def fallback_plan(model: KinodynamicModel, previous: MpcPlan | None, x0: np.ndarray, t0_s: float,
                  dt_s: float, contact: np.ndarray, normal_W: np.ndarray, status: str) -> MpcPlan:
    """The plan to hand out when a solve is rejected: the previous safe plan re-sampled from
    t0_s, or (without one, or with a non-finite x0) a stand-still plan at x0 (or the nominal
    stance) with gravity-compensating forces on the ground legs."""
    N = contact.shape[0]
    if previous is not None and previous.n_intervals == N:
        xs, us = resample_trajectory(previous.x, previous.u, t0_s - previous.t0_s, dt_s)
        plan = make_plan(model, t0_s, dt_s, xs, us, previous.contact, normal_W, status)
        return replace(plan, max_defect=previous.max_defect, max_contact_vel=previous.max_contact_vel)
    x_hold = np.asarray(x0, dtype=float).copy() if np.all(np.isfinite(x0)) else model.nominal_state()
    x_hold[OMG] = 0.0
    x_hold[VEL] = 0.0
    us = input_reference(contact, model.const.mass_kg, model.gravity_W)
    return make_plan(model, t0_s, dt_s, np.tile(x_hold, (N + 1, 1)), us, contact, normal_W, status)


__all__ = ["fallback_plan", "make_plan", "resample_trajectory"]
