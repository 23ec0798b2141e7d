"""The plan frame: a velocity command, its limits, and the frame integrated from it.

With non-steerable wheels the robot turns by yawing its base; the lateral wheel
velocity is constrained to zero, so only small curvatures (yaw rate / speed) are
drivable without the wheels skidding. The loop's WBC references
(``controller.wbc.references.drive_reference``) and the MPC's torso reference
(``planner.mpc.cost.reference_from_command``) both ride on this one integrator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_model.so3 import rot_from_xyzw


@dataclass(frozen=True)
class VelocityCommand:
    """Driving command: forward speed [m/s] along the heading, yaw rate [rad/s]."""

    forward_mps: float = 0.0
    yaw_rate_radps: float = 0.0


@dataclass(frozen=True)
class DriveLimits:
    """Rate and magnitude limits applied to :class:`VelocityCommand`."""

    max_accel_mps2: float = 1.0
    max_yaw_accel_radps2: float = 1.0
    max_speed_mps: float = 4.0
    max_yaw_rate_radps: float = 1.0


@dataclass(frozen=True, eq=False)
class PlanState:
    """The integrated plan frame: a point on the terrain under the base [m] (3,),
    heading yaw [rad], speed [m/s], yaw rate [rad/s]."""

    pos_W: np.ndarray
    yaw_rad: float
    speed_mps: float = 0.0
    yaw_rate_radps: float = 0.0

    @staticmethod
    def from_base(q: np.ndarray, base_height_m: float) -> PlanState:
        """Plan frame under the base pose of q (23,) (Pinocchio), at rest."""
        R = rot_from_xyzw(q[3:7])
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
        return PlanState(np.array([q[0], q[1], q[2] - base_height_m]), yaw)


@dataclass(frozen=True, eq=False)
class PlanStep:
    """One step of :func:`advance_plan`: the new plan state, the rate-limited accelerations
    that led to it (forward [m/s^2], yaw [rad/s^2]), the unit terrain normal used (3 floats)
    and the plan rotation R_WP (3, 3) of the new state when it equals the old one (not
    turning), else None."""

    plan: PlanState
    accel_mps2: float
    yaw_accel_radps2: float
    normal: tuple[float, float, float]
    rotation: np.ndarray | None


def unit3(v: np.ndarray) -> tuple[float, float, float]:
    """A 3-vector normalised, as floats (np.linalg.norm costs ~5 us at this size)."""
    x, y, z = np.asarray(v, dtype=float).tolist()
    s = math.sqrt(x * x + y * y + z * z)
    return x / s, y / s, z / s


def plan_rotation(yaw_rad: float, normal: np.ndarray) -> np.ndarray:
    """Plan frame R_WP (3, 3): z along the terrain normal, x the heading projected on
    the terrain plane."""
    return plan_rotation_unit(yaw_rad, *unit3(normal))


def plan_rotation_unit(yaw_rad: float, nx: float, ny: float, nz: float) -> np.ndarray:
    """:func:`plan_rotation` for a normal given as unit components."""
    # Scalar arithmetic: numpy's per-call overhead dominates on 3-vectors.
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    d = c * nx + s * ny
    x0, x1, x2 = c - d * nx, s - d * ny, -d * nz
    k = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    x0, x1, x2 = x0 / k, x1 / k, x2 / k
    return np.array([[x0, ny * x2 - nz * x1, nx],
                     [x1, nz * x0 - nx * x2, ny],
                     [x2, nx * x1 - ny * x0, nz]])


def _rate_limit(value: float, target: float, max_rate: float, dt: float) -> tuple[float, float]:
    rate = min(max((target - value) / dt, -max_rate), max_rate)
    return value + rate * dt, float(rate)


def advance_plan(plan: PlanState, cmd: VelocityCommand, limits: DriveLimits, dt_s: float,
                 normal: np.ndarray = (0.0, 0.0, 1.0)) -> PlanStep:
    """Advance the plan frame by dt_s [s] under the rate-limited command, on the terrain
    plane of ``normal`` (3,) (need not be unit): the speed and yaw rate move towards the
    command within the limits, the position and heading by the midpoint rule (the mean
    speed and heading of the step)."""
    target_v = min(max(float(cmd.forward_mps), -limits.max_speed_mps), limits.max_speed_mps)
    target_w = min(max(float(cmd.yaw_rate_radps), -limits.max_yaw_rate_radps),
                   limits.max_yaw_rate_radps)
    speed, accel = _rate_limit(plan.speed_mps, target_v, limits.max_accel_mps2, dt_s)
    yaw_rate, yaw_accel = _rate_limit(plan.yaw_rate_radps, target_w,
                                      limits.max_yaw_accel_radps2, dt_s)
    nx, ny, nz = unit3(normal)
    turning = bool(yaw_rate or plan.yaw_rate_radps)
    R0 = plan_rotation_unit(plan.yaw_rad, nx, ny, nz)
    # Midpoint rule: the plan advances with the mean speed and heading of the step.
    x_mid = plan_rotation_unit(plan.yaw_rad + 0.5 * (plan.yaw_rate_radps + yaw_rate) * 0.5 * dt_s,
                               nx, ny, nz)[:, 0] if turning else R0[:, 0]
    new = PlanState(plan.pos_W + 0.5 * (plan.speed_mps + speed) * dt_s * x_mid,
                    plan.yaw_rad + 0.5 * (plan.yaw_rate_radps + yaw_rate) * dt_s,
                    speed, yaw_rate)
    # Not turning: the new heading is the old one, and so is the plan rotation.
    R1 = R0 if new.yaw_rad == plan.yaw_rad else None
    return PlanStep(new, accel, yaw_accel, (nx, ny, nz), R1)


__all__ = [
    "DriveLimits",
    "PlanState",
    "PlanStep",
    "VelocityCommand",
    "advance_plan",
    "plan_rotation",
    "plan_rotation_unit",
    "unit3",
]
