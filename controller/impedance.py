"""Joint-space impedance controller: the "freeze" fallback the system always keeps.

Holds a joint posture with PD gains that the drives evaluate at their own
rate, plus a constant feed-forward that carries the robot's weight: each leg
supports a quarter of m g along the base z axis in the reference posture,
mapped to joint torques through the wheel-contact Jacobian, tau = -J_c^T f.
It needs only the joint encoders, never an estimator, so it still works when
everything above it has failed.

Why constant: a feed-forward that follows the measured posture or the
measured tilt (accelerometer) feeds posture errors back into the torques; in
simulation either made the stance drift sideways or pitch over, while the
constant one holds the base within millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controller.config import ImpedanceGains
from robot_model import LEGS, wheel_contact_from_pose, wheel_site_name
from robot_model.robot import RobotDescription, pin_model

N = 16
G_MPS2 = 9.81


@dataclass(frozen=True)
class ImpedanceOutput:
    """Joint-level command (16,) each, as the drives take it."""

    q_des: np.ndarray
    dq_des: np.ndarray
    tau_ff: np.ndarray
    kp: np.ndarray
    kd: np.ndarray


class ImpedanceController:
    """Pure core: ``step(q) -> ImpedanceOutput``.

    Args:
        desc: robot description (stance posture, mass, wheel geometry).
        gains: joint gains.
        q_ref: posture to hold (16,); default the nominal stance. Wheel entries
            are replaced by the wheel angles measured at the first step.
    """

    def __init__(self, desc: RobotDescription, gains: ImpedanceGains,
                 q_ref: np.ndarray | None = None) -> None:
        self.desc, self.gains = desc, gains
        self.model = pin_model(desc.wheel)
        self.data = self.model.createData()
        self.q_ref = np.array(desc.q_stand_joints if q_ref is None else q_ref, dtype=float)
        self.kp, self.kd = gains.arrays()
        self._wheels_latched = False
        self._frames = [self.model.getFrameId(wheel_site_name(leg)) for leg in LEGS]
        self.tau_ff = (self.weight_feedforward(self.q_ref, np.array([0.0, 0.0, 1.0]))
                       if gains.gravity_feedforward else np.zeros(N))

    def weight_feedforward(self, q_joints: np.ndarray, up_B: np.ndarray) -> np.ndarray:
        """tau (16,) carrying m g / 4 per wheel along ``up_B`` (base frame), base fixed.

        With the base frame as world, the contact point c_i moves with the joints as
        J_c = J_v - [c_i - p_i]x J_w (wheel-frame Jacobian, LOCAL_WORLD_ALIGNED); the
        ground pushes f_i = (m g / 4) up_B on it, and the drives must supply -J_c^T f_i.
        """
        model, data = self.model, self.data
        q = pin.neutral(model)
        q[7:] = q_joints
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        f = self.desc.total_mass_kg * G_MPS2 / 4.0 * np.asarray(up_B, dtype=float)
        tau = np.zeros(N)
        for i, fid in enumerate(self._frames):
            pose = data.oMf[fid]
            c = wheel_contact_from_pose(pose.translation, pose.rotation,
                                        self.desc.wheel_axes_local[i],
                                        self.desc.wheel.radius_m, up_B)
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            Jc = J[:3] - pin.skew(c - pose.translation) @ J[3:]
            tau -= (Jc.T @ f)[6:]
        return tau

    def step(self, q: np.ndarray) -> ImpedanceOutput:
        """One control step from the measured joint positions q (16,) [rad]."""
        if not self._wheels_latched:
            self.q_ref[3::4] = q[3::4]
            self._wheels_latched = True
        return ImpedanceOutput(self.q_ref.copy(), np.zeros(N), self.tau_ff.copy(),
                               self.kp, self.kd)
