"""The whole-body plan: the MPC's output over its horizon, and pure functions that read it.

The planner (``planner.mpc``) makes plans; the 400 Hz loop (``controller.plan_tracking``)
consumes the newest one by sampling it at its own time: the torso pose and twist as
operational-space references, the contact forces as feed-forward, the leg joint
positions/velocities and the wheel velocities recovered from the rolling contact (thesis
6.5.2). The wire form is ``motion.plan_message``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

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
    x (N+1, 24), u (N, 24): MPC states and inputs (see ``planner.mpc.model``).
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


__all__ = ["OK_STATUSES", "STATUSES", "MpcPlan", "PlanSample", "Status", "predicted_com",
           "sample_plan"]
