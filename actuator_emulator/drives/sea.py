"""Series-elastic leg drives (ANYdrive-like), vectorized over n drives.

Per drive the state is the spring's motor end: theta (rad, output-referred) and
dtheta (rad/s). At each substep h (10 kHz):

* joint estimate ``q(t) = q_k + dq_k t`` (the joint state comes in once per tick);
* setpoint law ``tau_set = tau_ff + kp (q_des - q) + kd (dq_des - dq)``, clipped to the
  joint torque limit and faded to zero in the direction of motion over a band below
  the speed limit (never a torque that drives further past the speed limit);
* spring torque (the joint-torque sensor) ``tau_s = k (theta - q) + d (dtheta - dq)``;
* torque loop ``tau_m = tau_set + Kp (tau_set - tau_s) - Kd (dtheta - dq)``
  (gains from :class:`SeaParams`), clipped at the current limit; zero when limp;
* deflection guard: where the spring end moves faster than full braking could stop
  it before the torque limit deflection, brake at full current (keeps |tau_s| <= limit
  when the loop saturates, e.g. a -80 -> +80 Nm flip);
* motor side ``J dtheta' = tau_m - tau_s - friction(dtheta)``, semi-implicit Euler.
"""

from __future__ import annotations

import numpy as np

from actuator_emulator.drives.coupling import DriveBank, DriveCouplingOutput
from actuator_emulator.drives.firmware import Mode
from actuator_emulator.drives.params import FirmwareParams, SeaParams


class SeaDriveBank(DriveBank):
    """n series-elastic drives with firmware.

    Args:
        n: number of drives.
        params: drive parameters (shared by the n drives).
        firmware: firmware parameters.
        tick_s: exchange tick, s (a whole number of substeps).
        q0_rad: (n,) initial joint position; the spring starts unloaded there.
        q_min_rad, q_max_rad: (n,) position limits for POSITION_LIMIT (None: none).
        t0_s: sim time at construction (watchdog start).
        plant_substep_s: the plant's physics step; it samples q at each step's start.
    """

    SUPPORTED_MODES = (Mode.FREEZE, Mode.TORQUE, Mode.JOINT_PD, Mode.DISABLE)

    def __init__(self, n: int, params: SeaParams = SeaParams(),
                 firmware: FirmwareParams = FirmwareParams(), tick_s: float = 0.0025,
                 q0_rad: np.ndarray | None = None, q_min_rad=None, q_max_rad=None,
                 t0_s: float = 0.0, plant_substep_s: float = 0.0005) -> None:
        super().__init__(n, firmware, params.thermal, tick_s, params.torque_loop_rate_hz,
                         q_min_rad, q_max_rad, t0_s)
        self.params = p = params
        self.theta = np.zeros(n) if q0_rad is None else np.array(q0_rad, float)
        self.dtheta = np.zeros(n)
        h = p.substep_s
        m = self.substeps
        self._t = np.arange(m) * h                      # substep start times in the tick
        # The plant samples q at the start of each of its substeps: the mean of those
        # sample times within the tick (see _advance, momentum-consistent anchor).
        ps = min(plant_substep_s, tick_s)
        self._plant_mean_t = 0.5 * (tick_s - ps)
        self._kt_n = p.torque_constant_nm_per_a * p.gear_ratio

    def spring_torque(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Measured joint torque at joint state (q, dq), Nm (n,)."""
        p = self.params
        return (p.spring_stiffness_nm_per_rad * (self.theta - q)
                + p.spring_damping_nms_per_rad * (self.dtheta - dq))

    def energy_j(self, q: np.ndarray) -> np.ndarray:
        """Motor kinetic + spring potential energy, J (n,)."""
        p = self.params
        return (0.5 * p.reflected_inertia_kgm2 * self.dtheta ** 2
                + 0.5 * p.spring_stiffness_nm_per_rad * (self.theta - q) ** 2)

    def _advance(self, q, dq, law, powered):
        p = self.params
        tau_ff, q_des, dq_des, kp, kd = law
        h, m = p.substep_s, self.substeps
        k, d = p.spring_stiffness_nm_per_rad, p.spring_damping_nms_per_rad
        kpt, kdt = p.torque_loop_kp, p.torque_loop_kd_nms_per_rad
        inv_j = 1.0 / p.reflected_inertia_kgm2
        lim, tm = p.torque_limit_nm, p.motor_peak_torque_nm
        fc, eps, b = p.coulomb_friction_nm, p.friction_smoothing_radps, p.viscous_friction_nms_per_rad
        # Everything that depends only on the tick's (q, dq) is hoisted out of the loop.
        a0 = tau_ff + kp * (q_des - q) + kd * (dq_des - dq)
        slope = -kp * dq
        hi = lim * np.clip((p.speed_limit_radps - dq) / p.speed_limit_band_radps, -1.0, 1.0)
        lo = -lim * np.clip((p.speed_limit_radps + dq) / p.speed_limit_band_radps, -1.0, 1.0)
        on = powered.astype(float)
        # 2 * braking deceleration (rad/s^2; at the limit the spring helps, so tm/J is
        # conservative) and the deflection at the torque limit less the largest share the
        # spring damping d * rel can add along the braking curve rel = sqrt(a x):
        # max_x (d sqrt(a x) - k x) = d^2 a / (4 k)  (0.8 Nm with the defaults).
        a_brake = 2.0 * tm * inv_j
        dmax = (lim - d * d * a_brake / (4.0 * k)) / k
        th, w = self.theta, self.dtheta
        sum_dlt = np.zeros(self.n)
        sum_w = np.zeros(self.n)
        i2 = np.zeros(self.n)
        nsat = np.zeros(self.n)
        for i in range(m):
            t = self._t[i]
            qh = q + dq * t
            tau_set = np.minimum(np.maximum(a0 + slope * t, lo), hi)
            rel = w - dq
            tau_s = k * (th - qh) + d * rel
            tau_m = tau_set + kpt * (tau_set - tau_s) - kdt * rel
            # Deflection guard: above the motor speed from which full braking still stops
            # the spring end before the torque limit, brake at full current. Without it a
            # saturated -80 -> +80 flip overshoots the spring torque by ~4 %.
            dlt = th - qh
            sum_dlt += dlt
            sum_w += w
            up = np.sqrt(a_brake * np.maximum(dmax - dlt, 0.0))
            dn = np.sqrt(a_brake * np.maximum(dmax + dlt, 0.0))
            tau_m = np.where(rel > up, -tm, np.where(rel < -dn, tm, tau_m))
            sat = np.abs(tau_m) >= tm
            tau_m = np.clip(tau_m, -tm, tm) * on
            nsat += sat & powered
            i2 += tau_m * tau_m
            w = w + h * inv_j * (tau_m - tau_s - fc * np.tanh(w / eps) - b * w)
            th = th + h * w
        self.theta, self.dtheta = th, w
        q_end = q + dq * (m * h)
        torque = k * (th - q_end) + d * (w - dq)
        current = tau_m / self._kt_n
        # Momentum-consistent anchor: the motor felt sum_i k dlt_i h over the tick (left
        # points, as integrated); the plant sums k (q_des - q(t_j)) h_p at its own sample
        # times t_j, whose mean is q_k + dq_k * mean(t_j). Equal impulses <=>
        # q_des = mean(dlt) + q_k + dq_k * mean(t_j); likewise dq_des = mean(dtheta).
        out = DriveCouplingOutput(sum_dlt / m + q + dq * self._plant_mean_t, sum_w / m,
                                  np.zeros(self.n), np.full(self.n, k), np.full(self.n, d))
        return out, torque, current, i2 / (m * self._kt_n ** 2), nsat / m
