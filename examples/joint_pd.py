"""A joint-space PD controller for the locomotion loop: holds the stance posture.

Names in a mission file (``controller.type: examples.joint_pd:JointPd``), it replaces the
built-in controller inside the 400 Hz loop on the LPC: every tick it gets the loop's
inputs (the estimate, the drives' joint states, the velocity command) and returns the
joint command that goes to the drives over CAN, where each drive closes the loop
tau = tau_ff + kp (q_des - q) + kd (dq_des - dq) at its own rate.

It holds the description's stance posture with the gains of its ``Config``; the wheels
hold the angle they had at the first tick (a parking brake by stiffness). No gravity
feed-forward: the legs sag by the static torque over kp until the springs carry the
weight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.plugin import ControllerInputs, JointTargets, LoopSetup
from rwlink.config import positive_fields


@dataclass(frozen=True)
class JointPdConfig:
    """Joint gains: leg joints (HAA, HFE, KFE) and wheels."""

    kp_leg_nm_per_rad: float = 300.0
    kd_leg_nms_per_rad: float = 8.0
    kp_wheel_nm_per_rad: float = 20.0
    kd_wheel_nms_per_rad: float = 2.0

    def __post_init__(self) -> None:
        positive_fields(self, "kp_leg_nm_per_rad", "kd_leg_nms_per_rad", "kp_wheel_nm_per_rad",
                        "kd_wheel_nms_per_rad", allow_zero=True)


class JointPd:
    """``step(ControllerInputs) -> JointTargets``: the stance posture under PD gains."""

    Config = JointPdConfig

    def __init__(self, setup: LoopSetup) -> None:
        cfg: JointPdConfig = setup.config
        self.q_ref = np.array(setup.desc.q_stand_joints, dtype=float)
        self.kp = np.tile([cfg.kp_leg_nm_per_rad] * 3 + [cfg.kp_wheel_nm_per_rad], 4)
        self.kd = np.tile([cfg.kd_leg_nms_per_rad] * 3 + [cfg.kd_wheel_nms_per_rad], 4)
        self.steps = 0

    def step(self, inputs: ControllerInputs) -> JointTargets:
        if self.steps == 0:  # the wheels hold where they are
            self.q_ref[3::4] = inputs.q[3::4]
        self.steps += 1
        zeros = np.zeros(16)
        return JointTargets(self.q_ref.copy(), zeros, zeros, self.kp, self.kd)

    def summary(self) -> dict[str, int]:
        return {"steps": self.steps}
