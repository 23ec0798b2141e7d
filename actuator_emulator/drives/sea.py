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
from actuator_emulator.drives.kernels import sea_substeps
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
        self._consts_for: SeaParams | None = None
        self._consts: tuple = ()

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

    def _constants(self) -> tuple:
        """Per-params constants of the substep loop (recomputed if ``params`` is replaced)."""
        p = self.params
        if self._consts_for is not p:
            h = p.substep_s
            k, d = p.spring_stiffness_nm_per_rad, p.spring_damping_nms_per_rad
            inv_j = 1.0 / p.reflected_inertia_kgm2
            lim, tm = p.torque_limit_nm, p.motor_peak_torque_nm
            # 2 * braking deceleration (rad/s^2; at the limit the spring helps, so tm/J is
            # conservative) and the deflection at the torque limit less the largest share
            # the spring damping d * rel can add along the braking curve rel = sqrt(a x):
            # max_x (d sqrt(a x) - k x) = d^2 a / (4 k)  (0.8 Nm with the defaults).
            a_brake = 2.0 * tm * inv_j
            dmax = (lim - d * d * a_brake / (4.0 * k)) / k
            self._consts = (h, k, d, p.torque_loop_kp, p.torque_loop_kd_nms_per_rad,
                            h * inv_j, lim, tm, p.coulomb_friction_nm,
                            p.friction_smoothing_radps, p.viscous_friction_nms_per_rad,
                            p.speed_limit_radps, p.speed_limit_band_radps, a_brake, dmax)
            self._consts_for = p
        return self._consts

    def _advance(self, q, dq, law, powered):
        (h, k, d, kpt, kdt, hj, lim, tm, fc, eps, b, vlim, band, a_brake,
         dmax) = self._constants()
        n = self.n
        f = np.asarray
        q_out, dq_out, torque, current, i2, sat = (np.empty(n) for _ in range(6))
        # New state arrays each tick (the kernel writes in place; a caller may hold the old).
        self.theta, self.dtheta = np.array(self.theta, float), np.array(self.dtheta, float)
        sea_substeps(f(q, float), f(dq, float), *(f(x, float) for x in law),
                     f(powered, bool), self.theta, self.dtheta, self._t, self._plant_mean_t,
                     self._kt_n, h, k, d, kpt, kdt, hj, lim, tm, fc, eps, b, vlim, band,
                     a_brake, dmax, q_out, dq_out, torque, current, i2, sat)
        out = DriveCouplingOutput(q_out, dq_out, np.zeros(n), np.full(n, k), np.full(n, d))
        return out, torque, current, i2, sat
