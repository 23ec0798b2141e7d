"""The WBC's references from a whole-body MPC plan (thesis section 6.5.2).

Between plans (20-50 Hz) the 400 Hz loop samples the newest plan at its own time:
the base pose and twist, the leg joint positions and velocities (turned into
wheel-centre and contact-point references by forward kinematics at the planned
base pose), and the planned contacts.

Terrain anchoring. The EKF's height drifts while only two legs carry the robot
(measured: ~0.1 m in 1.5 s of trotting in place), and both the MPC's state and the
plan live in the EKF's frame. A plan whose base height is right in that frame
stretches the real legs out of contact as the estimate sinks. So the plan is
re-anchored along the terrain normal to the ground under the wheels: the shift is
the estimated ground (the normal-height of the estimated contact points of the
legs on the ground, forward kinematics at the estimated state) minus the ground
the plan stands on (the same of its planned contact points). The base then keeps
its planned height above the wheels, which is what the MPC optimised.
:func:`anchored_plan_frame` does the same for the MPC's reference.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from controller.wbc.references import WbcReference
from motion.plan import MpcPlan, sample_plan
from motion.plan_frame import PlanState
from robot_model import wheel_contact_point, wheel_site_name
from robot_model.robot import RobotDescription
from robot_model.so3 import rot_from_xyzw


class PlanTracker:
    """Turns an MpcPlan into WbcReferences (one or two Pinocchio passes per tick)."""

    def __init__(self, desc: RobotDescription, model: pin.Model,
                 force_feedforward: bool = True) -> None:
        self.desc, self.model = desc, model
        self.force_feedforward = force_feedforward  # hand the planned forces to the WBC
        self.data = model.createData()
        self.frames = [model.getFrameId(wheel_site_name(leg)) for leg in desc.leg_names]
        self.last_shift_m = 0.0  # the last re-anchoring shift along the normal [m]
        self.last_shift_vel_mps = 0.0  # and of the velocities [m/s]

    def wheel_centres(self, q: np.ndarray) -> np.ndarray:
        """Wheel centres (4, 3) in W [m] of a Pinocchio configuration q (23,)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array([self.data.oMf[f].translation for f in self.frames])

    def contact_points(self, q: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """Wheel contact points (4, 3) in W [m] of a Pinocchio configuration q (23,)."""
        m, d = self.model, self.data
        pin.framesForwardKinematics(m, d, q)
        out = np.empty((4, 3))
        for i, f in enumerate(self.frames):
            M = d.oMf[f]
            out[i] = wheel_contact_point(M.translation, M.rotation @ self.desc.wheel_axes_local[i],
                                         self.desc.wheel.radius_m, normal)
        return out

    def ground_height(self, q: np.ndarray, contact: np.ndarray, normal: np.ndarray,
                      v: np.ndarray | None = None) -> tuple[float, float] | None:
        """Mean normal-height [m] of the contact points of the legs in ``contact`` and, with
        v (22,), their mean normal velocity [m/s] (0 without); None when no leg is in it."""
        contact = np.asarray(contact, dtype=bool)
        if not contact.any():
            return None
        n = _unit(normal)
        h = float(np.mean(self.contact_points(q, n)[contact] @ n))
        if v is None:
            return h, 0.0
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q, v)
        vn = [pin.getFrameVelocity(m, d, self.frames[i], pin.LOCAL_WORLD_ALIGNED).linear @ n
              for i in np.flatnonzero(contact)]
        return h, float(np.mean(vn))

    def reference(self, plan: MpcPlan, t_s: float, normal: np.ndarray,
                  q_est: np.ndarray | None = None, v_est: np.ndarray | None = None,
                  felt: np.ndarray | None = None) -> tuple[WbcReference, np.ndarray]:
        """(reference, planned contact (4,) bool) at sim time t_s [s].

        q_est (23,), v_est (22,): the estimated state; with it (and ``felt`` (4,) bool, the
        estimator's contacts) the reference is re-anchored to the estimated ground: shifted
        along the normal by the height of the estimated ground contact points over the
        planned ones, and its velocities by their mean normal velocity (zero on firm
        ground: what is left is the EKF's velocity bias, which the base's damping would
        otherwise push the real robot with).
        """
        s = sample_plan(plan, t_s - plan.t0_s)
        s_next = sample_plan(plan, t_s - plan.t0_s + plan.dt_s)
        acc = (s_next.base_linvel_W - s.base_linvel_W) / plan.dt_s
        alpha = (s_next.base_angvel_W - s.base_angvel_W) / plan.dt_s
        R = rot_from_xyzw(s.base_quat_xyzw, normalize=False)  # unit: sample_plan normalized it
        q = np.concatenate([s.base_pos_W, s.base_quat_xyzw, s.joint_pos])
        v = np.concatenate([R.T @ s.base_linvel_W, R.T @ s.base_angvel_W, s.joint_vel])
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacements(m, d)
        n = _unit(normal)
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
        planned = np.asarray(s.contact, dtype=bool)
        base, base_vel = s.base_pos_W, s.base_linvel_W
        if q_est is not None:
            ground = planned & (np.ones(4, bool) if felt is None else np.asarray(felt, dtype=bool))
            g = self.ground_height(q_est, ground, n, v_est)
            if g is not None:
                self.last_shift_m = g[0] - float(np.mean(cp[ground] @ n))
                self.last_shift_vel_mps = g[1]
            shift, dv = self.last_shift_m * n, self.last_shift_vel_mps * n
            base, wp, cp = base + shift, wp + shift, cp + shift
            base_vel = base_vel + dv
            wv, cv = wv + dv, cv
        zero = np.zeros((4, 3))
        ref = WbcReference(base, s.base_quat_xyzw, base_vel, s.base_angvel_W,
                           acc, alpha, wp, wv, zero, cp, cv, zero,
                           s.forces_W if self.force_feedforward else None)
        return ref, planned


def anchored_plan_frame(tracker: PlanTracker, plan: PlanState, q_est: np.ndarray,
                        felt: np.ndarray, normal: np.ndarray) -> PlanState:
    """The loop's plan frame moved along the normal onto the ground under the estimated
    wheels in contact (``felt`` (4,) bool; unchanged when none is): the MPC's reference
    then asks for the stance height above the wheels, not above a drifting origin."""
    n = _unit(normal)
    g = tracker.ground_height(q_est, felt, n)
    if g is None:
        return plan
    h = g[0]
    pos = np.asarray(plan.pos_W, dtype=float)
    return dataclasses.replace(plan, pos_W=pos + (h - float(pos @ n)) * n)


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)
