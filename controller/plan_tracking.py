"""The WBC's references from a whole-body MPC plan (thesis section 6.5.2).

Between plans (20-50 Hz) the 400 Hz loop samples the newest plan at its own time:
the base pose and twist, the leg joint positions and velocities (turned into
wheel-centre and contact-point references by forward kinematics at the planned
base pose), and the planned contacts.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controller.wbc.references import WbcReference, quat_xyzw_from_matrix  # noqa: F401
from planner.mpc import MpcPlan, sample_plan
from robot_sim.description import RobotDescription, wheel_contact_point, wheel_site_name


class PlanTracker:
    """Turns an MpcPlan into WbcReferences (one Pinocchio pass per tick)."""

    def __init__(self, desc: RobotDescription, model: pin.Model) -> None:
        self.desc, self.model = desc, model
        self.data = model.createData()
        self.frames = [model.getFrameId(wheel_site_name(leg)) for leg in desc.leg_names]

    def reference(self, plan: MpcPlan, t_s: float,
                  normal: np.ndarray) -> tuple[WbcReference, np.ndarray]:
        """(reference, planned contact (4,) bool) at sim time t_s [s]."""
        s = sample_plan(plan, t_s - plan.t0_s)
        s_next = sample_plan(plan, t_s - plan.t0_s + plan.dt_s)
        acc = (s_next.base_linvel_W - s.base_linvel_W) / plan.dt_s
        alpha = (s_next.base_angvel_W - s.base_angvel_W) / plan.dt_s
        R = pin.Quaternion(s.base_quat_xyzw[3], *s.base_quat_xyzw[:3]).toRotationMatrix()
        q = np.concatenate([s.base_pos_W, s.base_quat_xyzw, s.joint_pos])
        v = np.concatenate([R.T @ s.base_linvel_W, R.T @ s.base_angvel_W, s.joint_vel])
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacements(m, d)
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        wp, wv = np.empty((4, 3)), np.empty((4, 3))
        cp, cv = np.empty((4, 3)), np.empty((4, 3))
        for i, f in enumerate(self.frames):
            M = d.oMf[f]
            wp[i] = M.translation
            wv[i] = pin.getFrameVelocity(m, d, f, pin.LOCAL_WORLD_ALIGNED).linear
            axis = M.rotation @ self.desc.wheel_axes_local[i]
            cp[i] = wheel_contact_point(M.translation, axis, self.desc.wheel.radius_m, n)
            # The contact point rides with the wheel centre (no slip): its velocity is the
            # centre's minus the rolling part, i.e. the centre's velocity in the plane.
            cv[i] = wv[i] - (wv[i] @ n) * n
        zero = np.zeros((4, 3))
        ref = WbcReference(s.base_pos_W, s.base_quat_xyzw, s.base_linvel_W, s.base_angvel_W,
                           acc, alpha, wp, wv, zero, cp, cv, zero)
        return ref, np.asarray(s.contact, dtype=bool)
