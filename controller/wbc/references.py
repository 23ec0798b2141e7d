"""WBC references and the driving reference generator: the stance carried along the plan
frame that ``motion.plan_frame`` integrates from a velocity command."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from motion.plan_frame import (
    DriveLimits,
    PlanState,
    VelocityCommand,
    advance_plan,
    plan_rotation_unit,
    unit3,
)
from robot_model import wheel_site_name
from robot_model.robot import RobotDescription, wheel_contacts_pin
from robot_model.so3 import quat_xyzw_from_rot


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


def hold_reference(plan: PlanState, geometry: StanceGeometry,
                   normal: np.ndarray = (0.0, 0.0, 1.0)) -> WbcReference:
    """Reference of the stance at rest over ``plan`` (no motion)."""
    return _reference(plan, 0.0, 0.0, geometry, normal)


def _reference(plan: PlanState, accel: float, yaw_accel: float, geometry: StanceGeometry,
               normal, R: np.ndarray | None = None) -> WbcReference:
    nx, ny, nz = unit3(normal)
    n = np.array([nx, ny, nz])
    if R is None:
        R = plan_rotation_unit(plan.yaw_rad, nx, ny, nz)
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
    """Advance the plan frame by dt_s under the rate-limited command
    (``motion.plan_frame.advance_plan``); the reference.

    The base follows the plan pose at the stand height along the terrain normal; each
    ground wheel's contact-point reference follows the plan twist at its nominal
    contact point (v + omega x r), so its rolling-direction velocity is the base
    twist there. Returns (new plan state, reference at the new state).
    """
    step = advance_plan(plan, cmd, limits, dt_s, normal)
    return step.plan, _reference(step.plan, step.accel_mps2, step.yaw_accel_radps2, geometry,
                                 step.normal, step.rotation)


__all__ = [
    "StanceGeometry",
    "WbcReference",
    "drive_reference",
    "hold_reference",
]
