"""The MPC's output: a motion plan over the horizon, and pure functions that read it.

The WBC consumes a plan by sampling it at its own (400 Hz) time: the torso pose and twist
as operational-space references, the contact forces as feed-forward, the leg joint
positions/velocities and the wheel velocities recovered from the rolling contact
(thesis 6.5.2 turns the optimised inputs into accelerations and torques the same way).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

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

Status = Literal["solved", "max_iter", "qp_failed", "diverged", "non_finite", "invalid_input"]
STATUSES: tuple[str, ...] = ("solved", "max_iter", "qp_failed", "diverged", "non_finite", "invalid_input")
#: Statuses of a plan fresh from its own solve (the others carry the previous safe plan).
OK_STATUSES: tuple[str, ...] = ("solved", "max_iter")


@dataclass(frozen=True, eq=False)
class MpcPlan:
    """A whole-body motion plan, nodes at t0_s + k dt_s (k = 0..N) [s, sim time].

    status: "solved" if this plan came out of the solve just made (also "max_iter" when
        the QP hit its iteration cap but returned a finite, accepted step); otherwise the
        reason the solve was rejected, and the arrays are the previous safe plan
        re-sampled from t0_s (or a stand-still plan when there was none).
    ok: the arrays are fresh (status "solved" or "max_iter").
    iterations: SQP iterations accepted; qp_iterations: piqp iterations of the last QP.
    x (N+1, 24), u (N, 24): MPC states and inputs (see ``model``).
    contact (N, 4) bool: the contact sequence planned with.
    forces_W (N, 4, 3): contact forces in W [N] (zero-order hold over each interval).
    base_pos_W (N+1, 3) [m], base_quat_xyzw (N+1, 4), base_linvel_W (N+1, 3) [m/s],
    base_angvel_W (N+1, 3) [rad/s]: base (torso frame origin) trajectory.
    com_pos_W (N+1, 3) [m]: CoM (torso) position.
    joint_pos (N+1, 16) [rad]: all joints in JOINT_NAMES order; wheel angles integrated
        from 0 at t0_s (the MPC locks them, only their rates matter).
    joint_vel (N, 16) [rad/s]: leg joint rates u_j and wheel rates recovered from the contact
        point velocity along the rolling direction and the radius.
    contact_vel_W (N, 4, 3) [m/s]: contact point velocities.
    max_defect, max_contact_vel: largest dynamics defect (inf-norm over the states) and
        largest lateral/normal ground-leg velocity [m/s] along the returned trajectory.
    swing_apex_m (4,) or None: the swing apex per leg [m] the planner asked for (None: the
        MPC's nominal one); the loop shapes a stepping swing from it.
    """

    t0_s: float
    dt_s: float
    status: str
    iterations: int
    qp_iterations: int
    x: np.ndarray
    u: np.ndarray
    contact: np.ndarray
    forces_W: np.ndarray
    base_pos_W: np.ndarray
    base_quat_xyzw: np.ndarray
    base_linvel_W: np.ndarray
    base_angvel_W: np.ndarray
    com_pos_W: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    contact_vel_W: np.ndarray
    max_defect: float = 0.0
    max_contact_vel: float = 0.0
    swing_apex_m: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.status in OK_STATUSES

    @property
    def n_intervals(self) -> int:
        return self.u.shape[0]

    @property
    def horizon_s(self) -> float:
        return self.n_intervals * self.dt_s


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


def _node_weights(plan: MpcPlan, t_into_s: float) -> tuple[int, float]:
    s = float(np.clip(t_into_s / plan.dt_s, 0.0, plan.n_intervals))
    k = min(int(np.floor(s)), plan.n_intervals - 1)
    return k, s - k


def predicted_com(plan: MpcPlan, t_into_s: float) -> np.ndarray:
    """Predicted CoM (torso) position in W (3,) [m] at t_into_s [s] after plan.t0_s.

    Linear interpolation between nodes, clamped to [0, horizon]. For the prediction error
    of eq 5.8, store predicted_com(plan, T) and compare it with the CoM measured at
    plan.t0_s + T.
    """
    k, w = _node_weights(plan, t_into_s)
    return (1.0 - w) * plan.com_pos_W[k] + w * plan.com_pos_W[k + 1]


@dataclass(frozen=True, eq=False)
class PlanSample:
    """The plan at one instant (what the WBC tracks). Shapes as in :class:`MpcPlan`, one node."""

    base_pos_W: np.ndarray
    base_quat_xyzw: np.ndarray
    base_linvel_W: np.ndarray
    base_angvel_W: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    forces_W: np.ndarray
    contact: np.ndarray


def sample_plan(plan: MpcPlan, t_into_s: float) -> PlanSample:
    """Plan at t_into_s [s] after plan.t0_s: states interpolated linearly (the quaternion by
    normalised lerp), inputs held over their interval."""
    k, w = _node_weights(plan, t_into_s)

    def lerp(a):
        return (1.0 - w) * a[k] + w * a[k + 1]

    q0, q1 = plan.base_quat_xyzw[k], plan.base_quat_xyzw[k + 1]
    q1 = q1 if q0 @ q1 >= 0 else -q1
    quat = (1.0 - w) * q0 + w * q1
    return PlanSample(lerp(plan.base_pos_W), quat / np.linalg.norm(quat), lerp(plan.base_linvel_W),
                      lerp(plan.base_angvel_W), lerp(plan.joint_pos), plan.joint_vel[k].copy(),
                      plan.forces_W[k].copy(), plan.contact[k].copy())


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


__all__ = ["OK_STATUSES", "STATUSES", "MpcPlan", "PlanSample", "Status", "fallback_plan",
           "make_plan", "predicted_com", "resample_trajectory", "sample_plan"]
