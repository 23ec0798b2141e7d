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

from actuator_emulator.drives.coupling import DriveBank, DriveCouplingOutput, setpoint_band
from actuator_emulator.drives.firmware import Mode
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
        self.tau_m = np.zeros(n)
        self._alpha = 1.0 - math.exp(-2 * math.pi * p.current_bandwidth_hz * p.substep_s)
        self._t = np.arange(self.substeps) * p.substep_s
        self._kt_n = p.torque_constant_nm_per_a * p.gear_ratio
        self._ts = self._t.tolist()

    def _velocity_gain(self) -> float:
        return self.params.velocity_gain_nms_per_rad

    def _advance(self, q, dq, law, powered):
        p = self.params
        tau_ff, q_des, dq_des, kp, kd = law
        m, lim, tmax = self.substeps, p.torque_limit_nm, p.motor_peak_torque_nm
        mlim, mtmax = -lim, -tmax
        vlim, band = p.speed_limit_radps, p.speed_limit_band_radps
        fc, eps, b = p.coulomb_friction_nm, p.friction_smoothing_radps, p.viscous_friction_nms_per_rad
        alpha, ts, kt, i2_den = self._alpha, self._ts, self._kt_n, m * self._kt_n ** 2
        tau_ms = self.tau_m.tolist()
        tau_out, torque, current, i2_out, sat_out = [], [], [], [], []
        # Plain floats per drive; the tick's constants hoisted out of the substep loop.
        for j in range(self.n):
            qj, dqj = q[j], dq[j]
            a0, slope, lo, hi = setpoint_band(tau_ff[j], kp[j], kd[j], q_des[j], dq_des[j],
                                              qj, dqj, lim, vlim, band)
            fric = fc * math.tanh(dqj / eps) + b * dqj
            vary = slope != 0.0
            if not vary:
                tau_set = lo if a0 < lo else a0
                tau_set = hi if tau_set > hi else tau_set
            pw = powered[j]
            on = 1.0 if pw else 0.0
            tau_m = tau_ms[j]
            acc = i2 = 0.0
            nsat = 0
            for t in ts:
                if vary:
                    x = a0 + slope * t
                    tau_set = lo if x < lo else x
                    tau_set = hi if tau_set > hi else tau_set
                tau_m = (tau_m + alpha * (tau_set - tau_m)) * on
                if tau_m >= tmax:
                    tau_m = tmax
                    if pw:
                        nsat += 1
                elif tau_m <= mtmax:
                    tau_m = mtmax
                    if pw:
                        nsat += 1
                i2 += tau_m * tau_m
                x = tau_m - fric
                acc += mlim if x < mlim else lim if x > lim else x
            tau_ms[j] = tau_m
            tau_out.append(acc / m)
            x = tau_m - fric
            torque.append(mlim if x < mlim else lim if x > lim else x)
            current.append(tau_m / kt)
            i2_out.append(i2 / i2_den)
            sat_out.append(nsat / m)
        self.tau_m = np.array(tau_ms)
        n = self.n
        z = np.zeros(n)
        out = DriveCouplingOutput(z, np.zeros(n), np.array(tau_out), np.zeros(n), np.zeros(n))
        return out, torque, current, i2_out, sat_out
