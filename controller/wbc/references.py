"""WBC references and the driving reference generator (a plan frame integrated from a
velocity command).

With non-steerable wheels the robot turns by yawing its base; the lateral wheel
velocity is constrained to zero, so only small curvatures (yaw rate / speed) are
drivable without the wheels skidding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot_model import wheel_site_name
from robot_model.robot import RobotDescription, wheel_contacts_pin
from robot_model.so3 import quat_xyzw_from_rot, rot_from_xyzw


def _unit3(v: np.ndarray) -> tuple[float, float, float]:
    """A 3-vector normalised, as floats (np.linalg.norm costs ~5 us at this size)."""
    x, y, z = np.asarray(v, dtype=float).tolist()
    s = math.sqrt(x * x + y * y + z * z)
    return x / s, y / s, z / s


def _skew(x: float, y: float, z: float) -> np.ndarray:
    """Cross-product matrix (3, 3): ``_skew(*w) @ r == cross(w, r)``."""
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@dataclass(frozen=True, eq=False)
class WbcReference:
    """Operational-space references of one control step (world frame W, SI units).

    base_pos_W (3,) [m]; base_quat_xyzw (4,) base orientation; base_linvel_W (3,) [m/s];
    base_angvel_W (3,) [rad/s]; base_linacc_W (3,) [m/s^2]; base_angacc_W (3,)
    [rad/s^2] (feed-forward).
    wheel_pos_W, wheel_vel_W, wheel_acc_W (4, 3): wheel-centre references, used for
        swing legs (eq 3.11).
    contact_pos_W, contact_vel_W, contact_acc_W (4, 3): leg-fixed contact point
        references, used along the rolling direction for ground legs (eq 3.13).
    contact_force_W (4, 3) [N] or None: planned contact forces (an MPC plan's); the
        contact-force task at priority 3 pulls the forces towards them instead of zero.
    """

    base_pos_W: np.ndarray
    base_quat_xyzw: np.ndarray
    base_linvel_W: np.ndarray
    base_angvel_W: np.ndarray
    base_linacc_W: np.ndarray
    base_angacc_W: np.ndarray
    wheel_pos_W: np.ndarray
    wheel_vel_W: np.ndarray
    wheel_acc_W: np.ndarray
    contact_pos_W: np.ndarray
    contact_vel_W: np.ndarray
    contact_acc_W: np.ndarray
    contact_force_W: np.ndarray | None = None


@dataclass(frozen=True)
class StanceGeometry:
    """Nominal stance, relative to the base in the plan frame (x heading, z normal).

    contact_offsets_P, wheel_offsets_P (4, 3) [m]: contact point and wheel centre minus
    base position. base_height_m: base height above the terrain plane [m].
    """

    contact_offsets_P: np.ndarray
    wheel_offsets_P: np.ndarray
    base_height_m: float

    @staticmethod
    def from_description(desc: RobotDescription, model: pin.Model) -> StanceGeometry:
        """The stance of ``desc.q_stand_pin()`` (base level at the stand height)."""
        data = model.createData()
        q = desc.q_stand_pin()
        pin.framesForwardKinematics(model, data, q)
        base = q[:3]
        contacts = wheel_contacts_pin(model, data, desc) - base
        centres = np.array([data.oMf[model.getFrameId(wheel_site_name(leg))].translation
                            for leg in desc.leg_names]) - base
        return StanceGeometry(contacts, centres, float(desc.stand_base_height_m))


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


def plan_rotation(yaw_rad: float, normal: np.ndarray) -> np.ndarray:
    """Plan frame R_WP (3, 3): z along the terrain normal, x the heading projected on
    the terrain plane."""
    return _plan_rotation(yaw_rad, *_unit3(normal))


def _plan_rotation(yaw_rad: float, nx: float, ny: float, nz: float) -> np.ndarray:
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


def hold_reference(plan: PlanState, geometry: StanceGeometry,
                   normal: np.ndarray = (0.0, 0.0, 1.0)) -> WbcReference:
    """Reference of the stance at rest over ``plan`` (no motion)."""
    return _reference(plan, 0.0, 0.0, geometry, normal)


def _reference(plan: PlanState, accel: float, yaw_accel: float, geometry: StanceGeometry,
               normal, R: np.ndarray | None = None) -> WbcReference:
    nx, ny, nz = _unit3(normal)
    n = np.array([nx, ny, nz])
    if R is None:
        R = _plan_rotation(plan.yaw_rad, nx, ny, nz)
    x = R[:, 0]
    y = R[:, 1]  # n x x
    base = plan.pos_W + geometry.base_height_m * n
    vel = plan.speed_mps * x
    wz = plan.yaw_rate_radps
    omega = wz * n
    acc = accel * x + plan.speed_mps * wz * y
    alpha = yaw_accel * n
    # Rigid-body point kinematics of all 8 offsets at once: v = vel + omega x r,
    # a = acc + alpha x r + omega x (omega x r), the cross products as matrices.
    Sw = _skew(wz * nx, wz * ny, wz * nz)
    Sa = _skew(yaw_accel * nx, yaw_accel * ny, yaw_accel * nz)
    r = np.concatenate((geometry.wheel_offsets_P, geometry.contact_offsets_P)) @ R.T
    v = r @ Sw.T
    v += vel
    a = r @ (Sa + Sw @ Sw).T
    a += acc
    p = r + base
    return WbcReference(base, quat_xyzw_from_rot(R), vel, omega, acc, alpha,
                        p[:4], v[:4], a[:4], p[4:], v[4:], a[4:])


def drive_reference(plan: PlanState, cmd: VelocityCommand, limits: DriveLimits,
                    geometry: StanceGeometry, dt_s: float,
                    normal: np.ndarray = (0.0, 0.0, 1.0)) -> tuple[PlanState, WbcReference]:
    """Advance the plan frame by dt_s under the rate-limited command; the reference.

    The base follows the plan pose at the stand height along the terrain normal; each
    ground wheel's contact-point reference follows the plan twist at its nominal
    contact point (v + omega x r), so its rolling-direction velocity is the base
    twist there. Returns (new plan state, reference at the new state).
    """
    target_v = min(max(float(cmd.forward_mps), -limits.max_speed_mps), limits.max_speed_mps)
    target_w = min(max(float(cmd.yaw_rate_radps), -limits.max_yaw_rate_radps),
                   limits.max_yaw_rate_radps)
    speed, accel = _rate_limit(plan.speed_mps, target_v, limits.max_accel_mps2, dt_s)
    yaw_rate, yaw_accel = _rate_limit(plan.yaw_rate_radps, target_w,
                                      limits.max_yaw_accel_radps2, dt_s)
    nx, ny, nz = _unit3(normal)
    turning = bool(yaw_rate or plan.yaw_rate_radps)
    R0 = _plan_rotation(plan.yaw_rad, nx, ny, nz)
    # Midpoint rule: the plan advances with the mean speed and heading of the step.
    x_mid = _plan_rotation(plan.yaw_rad + 0.5 * (plan.yaw_rate_radps + yaw_rate) * 0.5 * dt_s,
                           nx, ny, nz)[:, 0] if turning else R0[:, 0]
    new = PlanState(plan.pos_W + 0.5 * (plan.speed_mps + speed) * dt_s * x_mid,
                    plan.yaw_rad + 0.5 * (plan.yaw_rate_radps + yaw_rate) * dt_s,
                    speed, yaw_rate)
    # Not turning: the new heading is the old one, and so is the plan rotation.
    R1 = R0 if new.yaw_rad == plan.yaw_rad else None
    return new, _reference(new, accel, yaw_accel, geometry, (nx, ny, nz), R1)


__all__ = [
    "DriveLimits",
    "PlanState",
    "StanceGeometry",
    "VelocityCommand",
    "WbcReference",
    "drive_reference",
    "hold_reference",
    "plan_rotation",
]
