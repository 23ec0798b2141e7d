"""Tracking cost of the MPC (thesis eq 5.3) and the torso reference it tracks.

The reference torso trajectory is integrated from a velocity command (forward speed,
yaw rate) with the loop's plan-frame integrator (motion.plan_frame): the base
rides at the stance height along the terrain normal, level with the terrain plane.
The remaining state (leg joints) is regularised to the nominal stance, joint velocities
to zero and contact forces to the gravity-compensating share of each ground leg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motion.plan_frame import DriveLimits, PlanState, VelocityCommand, advance_plan, plan_rotation
from planner.config import CostWeights

from .model import FRC, NU, NX, OMG, POS, QJ, TH, VEL, RobotConstants, euler_from_matrix


@dataclass(frozen=True, eq=False)
class TorsoReference:
    """Reference state trajectory x_ref (N+1, 24) at times t0_s + k dt_s [s]."""

    t0_s: float
    dt_s: float
    x: np.ndarray

    @property
    def n_intervals(self) -> int:
        return self.x.shape[0] - 1


def _plan_to_state(plan: PlanState, const: RobotConstants, normal: np.ndarray) -> np.ndarray:
    R = plan_rotation(plan.yaw_rad, normal)
    omega_W = plan.yaw_rate_radps * normal
    com_off_W = R @ const.com_B
    x = np.zeros(NX)
    x[TH] = euler_from_matrix(R, plan.yaw_rad)
    x[POS] = plan.pos_W + const.base_height_m * normal + com_off_W
    x[OMG] = R.T @ omega_W
    x[VEL] = plan.speed_mps * R[:, 0] + np.cross(omega_W, com_off_W)
    x[QJ] = const.q_nominal
    return x


def reference_from_command(plan: PlanState, cmd: VelocityCommand, const: RobotConstants, n_intervals: int,
                           dt_s: float, t0_s: float = 0.0, normal_W: np.ndarray = (0.0, 0.0, 1.0),
                           limits: DriveLimits = DriveLimits()) -> TorsoReference:
    """Integrate the plan frame from ``plan`` under the rate-limited command over N intervals.

    Node 0 is ``plan`` itself; node k the plan after k steps of dt_s [s] (midpoint rule of
    :func:`motion.plan_frame.advance_plan`).
    """
    n = np.asarray(normal_W, dtype=float)
    n = n / np.linalg.norm(n)
    xs = [_plan_to_state(plan, const, n)]
    p = plan
    for _ in range(n_intervals):
        p = advance_plan(p, cmd, limits, dt_s, n).plan
        xs.append(_plan_to_state(p, const, n))
    return TorsoReference(float(t0_s), float(dt_s), np.array(xs))


def weight_diagonals(w: CostWeights) -> tuple[np.ndarray, np.ndarray]:
    """Diagonals of Q (24,) and R (24,) (eq 5.3)."""
    Q = np.concatenate([w.orientation, w.position, w.angular_rate, w.linear_velocity,
                        np.full(12, w.joint_position)])
    R = np.concatenate([np.full(12, w.force), np.full(12, w.joint_velocity)])
    return Q, R


def input_reference(contact: np.ndarray, mass_kg: float, gravity_W: np.ndarray) -> np.ndarray:
    """u_ref (N, 24): each ground leg carries m g / n_ground against gravity; zero joint rates.

    A node with no ground leg (flight) gets zero force references.
    """
    contact = np.asarray(contact, dtype=bool)
    N = contact.shape[0]
    u = np.zeros((N, NU))
    n_c = contact.sum(axis=1)
    share = np.where(n_c > 0, mass_kg / np.maximum(n_c, 1), 0.0)
    f = -np.asarray(gravity_W)[None, None, :] * (share[:, None, None] * contact[:, :, None])
    u[:, FRC] = f.reshape(N, 12)
    return u


__all__ = ["TorsoReference", "input_reference", "reference_from_command", "weight_diagonals"]
