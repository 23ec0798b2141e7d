"""Wheel drives: motor + low-ratio gearbox, no spring, vectorized over n drives.

The rotor's reflected inertia is rigid with the wheel (plant armature), so the drive
state is only the motor torque behind its current loop (first-order lag at
``current_bandwidth_hz``, exact discretization). Per substep: setpoint law (TORQUE,
VELOCITY with the derived gain, JOINT_PD, FREEZE) against ``q(t) = q_k + dq_k t``,
clipped to 32 Nm and faded to zero in the direction of motion near the speed limit;
output torque = motor torque - gearbox friction(dq), clipped to the joint limit.
The coupling returns tau_ff = the tick-mean output torque, kp = kd = 0.
"""

from __future__ import annotations

import math

import numpy as np

from actuator_emulator.drives.coupling import DriveBank, DriveCouplingOutput
from actuator_emulator.drives.firmware import Mode
from actuator_emulator.drives.kernels import wheel_substeps
from actuator_emulator.drives.params import FirmwareParams, WheelDriveParams


class WheelDriveBank(DriveBank):
    """n wheel drives with firmware (arguments as :class:`SeaDriveBank`)."""

    SUPPORTED_MODES = (Mode.FREEZE, Mode.TORQUE, Mode.JOINT_PD, Mode.VELOCITY, Mode.DISABLE)

    def __init__(self, n: int, params: WheelDriveParams = WheelDriveParams(),
                 firmware: FirmwareParams = FirmwareParams(), tick_s: float = 0.0025,
                 q_min_rad=None, q_max_rad=None, t0_s: float = 0.0) -> None:
        super().__init__(n, firmware, params.thermal, tick_s, params.torque_loop_rate_hz,
                         q_min_rad, q_max_rad, t0_s)
        self.params = p = params
        # A wheel's safe reaction is damping, whatever the legs' is: a wheel that froze
        # its angle at speed would lock and throw the robot over it.
        self.fw.safe_freeze = False
        self.tau_m = np.zeros(n)
        self._alpha = 1.0 - math.exp(-2 * math.pi * p.current_bandwidth_hz * p.substep_s)
        self._t = np.arange(self.substeps) * p.substep_s
        self._kt_n = p.torque_constant_nm_per_a * p.gear_ratio

    def _velocity_gain(self) -> float:
        return self.params.velocity_gain_nms_per_rad

    def _advance(self, q, dq, law, powered):
        p = self.params
        n = self.n
        f = np.asarray
        tau_out, torque, current, i2, sat = (np.empty(n) for _ in range(5))
        self.tau_m = np.array(self.tau_m, float)  # a new state array (the kernel writes in place)
        wheel_substeps(f(q, float), f(dq, float), *(f(x, float) for x in law),
                       f(powered, bool), self.tau_m, self._t, self._alpha, self._kt_n,
                       p.torque_limit_nm, p.motor_peak_torque_nm, p.speed_limit_radps,
                       p.speed_limit_band_radps, p.coulomb_friction_nm,
                       p.friction_smoothing_radps, p.viscous_friction_nms_per_rad,
                       tau_out, torque, current, i2, sat)
        z = np.zeros(n)
        out = DriveCouplingOutput(z, np.zeros(n), tau_out, np.zeros(n), np.zeros(n))
        return out, torque, current, i2, sat
