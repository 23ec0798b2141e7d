"""Parameter records of the emulated drives, with the gains derived from them.

All values are *approximate*, of the published order of magnitude, not a data sheet:

* ANYdrive (series-elastic leg drive): Hutter et al., "ANYmal - a highly mobile and
  dynamic quadrupedal robot", IROS 2016, and Hutter et al., "ANYmal - toward legged
  robots for harsh environments", Advanced Robotics 2017 (torque bandwidth > 70 Hz,
  gear ratio ~50, series spring of a few thousand Nm/rad); joint torque limit 80 Nm
  and speed limit 7.5 rad/s from the ANYmal C robot description.
* Wheel drive: Bjelonic 2021 thesis (ETH), Sec. 1.5: low-ratio gearbox, 32 Nm peak;
  50 rad/s speed limit = 5 m/s at the 0.10 m wheel radius (4 m/s with 25 % margin).

Units are in the field names; every record validates itself and raises
:class:`rwlink.errors.ConfigError` naming the offending field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import Enum

from rwlink.config import positive_fields
from rwlink.errors import ConfigError


def _bandwidth_over_natural(zeta: float) -> float:
    """-3 dB bandwidth / natural frequency of 1 / (s^2/w^2 + 2 zeta s/w + 1)."""
    a = 1.0 - 2.0 * zeta * zeta
    return math.sqrt(a + math.sqrt(a * a + 1.0))


@dataclass(frozen=True)
class ThermalParams:
    """First-order winding thermal model: C dT/dt = R I^2 - (T - T_amb) / R_th.

    Approximate values for a ~0.5 kW frameless BLDC motor (order of magnitude only).
    """

    winding_resistance_ohm: float = 0.15
    thermal_resistance_k_per_w: float = 0.8
    thermal_capacitance_j_per_k: float = 60.0
    ambient_c: float = 25.0
    temperature_limit_c: float = 110.0
    #: FAULT_RESET of OVER_TEMPERATURE is refused until the winding cooled below this.
    reset_temperature_c: float = 90.0

    def __post_init__(self) -> None:
        positive_fields(self, "winding_resistance_ohm", "thermal_resistance_k_per_w",
                  "thermal_capacitance_j_per_k")
        for n in ("ambient_c", "temperature_limit_c", "reset_temperature_c"):
            if not math.isfinite(getattr(self, n)):
                raise ConfigError(f"ThermalParams.{n} must be finite")
        if not self.ambient_c < self.reset_temperature_c <= self.temperature_limit_c:
            raise ConfigError("ThermalParams: need ambient_c < reset_temperature_c <= "
                              "temperature_limit_c")


class _GearedMotor:
    """What a motor behind a gearbox gives at the output (shared by both drive records)."""

    rotor_inertia_kgm2: float
    gear_ratio: float
    torque_constant_nm_per_a: float
    current_limit_a: float
    torque_loop_rate_hz: float

    @property
    def reflected_inertia_kgm2(self) -> float:
        """Motor-side inertia seen at the output, J_rotor N^2, kg m^2."""
        return self.rotor_inertia_kgm2 * self.gear_ratio ** 2

    @property
    def motor_peak_torque_nm(self) -> float:
        """Output-referred motor torque at the current limit, Nm."""
        return self.torque_constant_nm_per_a * self.current_limit_a * self.gear_ratio

    @property
    def substep_s(self) -> float:
        """Drive loop period, s."""
        return 1.0 / self.torque_loop_rate_hz


@dataclass(frozen=True)
class SeaParams(_GearedMotor):
    """Series-elastic leg drive (ANYdrive-like), output-referred unless said otherwise.

    Source: Hutter et al. 2016/2017 (ANYdrive), ANYmal C description for the limits;
    values approximate. Torque loop (derivation, joint clamped, spring damping d):
    motor side ``J th'' = tau_m - tau_s``, ``tau_s = k th + d th'``, ``J = J_rotor N^2``;
    control ``tau_m = tau_set + Kp (tau_set - tau_s) - Kd (th' - q')`` gives
    ``J th'' + (Kd + d (1 + Kp)) th' + k (1 + Kp) th = (1 + Kp) tau_set``, so
    ``w_n^2 = k (1 + Kp) / J`` and ``2 zeta w_n J = Kd + d (1 + Kp)``. w_n is chosen so
    the second-order -3 dB bandwidth equals ``torque_bandwidth_hz`` for ``damping_ratio``.
    With zeta = 1 (default) the step response is monotone (the spring damping adds a zero
    at -k/d, far above w_n, which keeps the impulse response >= 0), so the spring torque
    never overshoots a saturated setpoint in the linear range.
    """

    rotor_inertia_kgm2: float = 4.0e-5          # reflected: 0.1 kg m^2 at N = 50
    torque_constant_nm_per_a: float = 0.08      # motor side
    current_limit_a: float = 30.0               # -> 120 Nm motor peak at the output
    gear_ratio: float = 50.0
    coulomb_friction_nm: float = 1.0            # gearbox, output-referred
    viscous_friction_nms_per_rad: float = 0.3
    #: Coulomb friction is smoothed as tanh(v / this) (no stick-slip chattering at 10 kHz).
    friction_smoothing_radps: float = 0.05
    spring_stiffness_nm_per_rad: float = 3000.0
    spring_damping_nms_per_rad: float = 2.0
    torque_limit_nm: float = 80.0
    speed_limit_radps: float = 7.5
    #: Torque in the direction of motion fades to 0 over this band below the limit and turns
    #: into braking (full at limit + band) above it.
    speed_limit_band_radps: float = 1.0
    torque_loop_rate_hz: float = 10000.0
    torque_bandwidth_hz: float = 80.0           # design; published ANYdrive: > 70 Hz
    damping_ratio: float = 1.0
    thermal: ThermalParams = ThermalParams()

    def __post_init__(self) -> None:
        positive_fields(self, *(f.name for f in fields(self) if f.name not in (
            "coulomb_friction_nm", "viscous_friction_nms_per_rad", "spring_damping_nms_per_rad",
            "thermal")))
        positive_fields(self, "coulomb_friction_nm", "viscous_friction_nms_per_rad",
                        "spring_damping_nms_per_rad", allow_zero=True)
        if self.torque_loop_rate_hz < 2500.0:
            raise ConfigError(f"SeaParams.torque_loop_rate_hz={self.torque_loop_rate_hz} "
                              "must be >= 2500 Hz")
        if self.motor_peak_torque_nm < self.torque_limit_nm:
            raise ConfigError("SeaParams: current_limit_a * torque_constant * gear_ratio must "
                              "reach torque_limit_nm")
        if not 0.5 <= self.damping_ratio <= 1.5:
            raise ConfigError(f"SeaParams.damping_ratio={self.damping_ratio} must lie in [0.5, 1.5]")
        if self.torque_loop_kp < 0 or self.torque_loop_kd_nms_per_rad < 0:
            raise ConfigError("SeaParams: torque_bandwidth_hz too low for this spring/inertia "
                              "(derived torque-loop gain < 0)")
        if self.natural_frequency_radps * self.substep_s > 0.2:
            raise ConfigError("SeaParams: torque_loop_rate_hz too low for torque_bandwidth_hz "
                              "(w_n * dt > 0.2)")

    @property
    def natural_frequency_radps(self) -> float:
        """Closed-loop w_n giving the -3 dB bandwidth torque_bandwidth_hz, rad/s."""
        return 2 * math.pi * self.torque_bandwidth_hz / _bandwidth_over_natural(self.damping_ratio)

    @property
    def torque_loop_kp(self) -> float:
        """Proportional gain on spring-torque error, Nm/Nm: Kp = J w_n^2 / k - 1."""
        wn = self.natural_frequency_radps
        return self.reflected_inertia_kgm2 * wn * wn / self.spring_stiffness_nm_per_rad - 1.0

    @property
    def torque_loop_kd_nms_per_rad(self) -> float:
        """Damping on spring deflection rate, Nm s/rad: Kd = 2 zeta w_n J - d (1 + Kp)."""
        wn = self.natural_frequency_radps
        return (2 * self.damping_ratio * wn * self.reflected_inertia_kgm2
                - self.spring_damping_nms_per_rad * (1.0 + self.torque_loop_kp))


@dataclass(frozen=True)
class WheelDriveParams(_GearedMotor):
    """Wheel drive: motor + low-ratio gearbox, no spring (Bjelonic 2021, Sec. 1.5).

    Approximate. The rotor's reflected inertia is rigidly attached to the wheel, so it
    belongs to the plant (MuJoCo armature), not to the drive's state. The current loop
    is a first-order lag at ``current_bandwidth_hz``. VELOCITY mode gain derived as
    ``kv = 2 pi f_v J_ref`` (first-order velocity loop of bandwidth f_v on the nominal
    wheel-side inertia J_ref = reflected rotor inertia + wheel inertia).
    """

    rotor_inertia_kgm2: float = 1.2e-4
    torque_constant_nm_per_a: float = 0.1
    current_limit_a: float = 40.0               # -> 32 Nm at N = 8
    gear_ratio: float = 8.0
    coulomb_friction_nm: float = 0.3
    viscous_friction_nms_per_rad: float = 0.02
    friction_smoothing_radps: float = 0.05
    torque_limit_nm: float = 32.0
    speed_limit_radps: float = 50.0             # 5 m/s at r = 0.10 m
    speed_limit_band_radps: float = 2.5
    wheel_radius_m: float = 0.10
    wheel_inertia_kgm2: float = 0.006           # nominal load for the velocity gain
    current_bandwidth_hz: float = 1000.0
    velocity_bandwidth_hz: float = 15.0
    torque_loop_rate_hz: float = 10000.0
    thermal: ThermalParams = ThermalParams(winding_resistance_ohm=0.1)

    def __post_init__(self) -> None:
        positive_fields(self, *(f.name for f in fields(self) if f.name not in (
            "coulomb_friction_nm", "viscous_friction_nms_per_rad", "thermal")))
        positive_fields(self, "coulomb_friction_nm", "viscous_friction_nms_per_rad", allow_zero=True)
        if self.torque_loop_rate_hz < 2500.0:
            raise ConfigError("WheelDriveParams.torque_loop_rate_hz must be >= 2500 Hz")
        if self.motor_peak_torque_nm < self.torque_limit_nm:
            raise ConfigError("WheelDriveParams: current limit cannot reach torque_limit_nm")
        if self.speed_limit_radps * self.wheel_radius_m < 4.0:
            raise ConfigError("WheelDriveParams: speed_limit_radps * wheel_radius_m < 4 m/s")

    @property
    def velocity_gain_nms_per_rad(self) -> float:
        """kv = 2 pi f_v (J_rotor N^2 + J_wheel), Nm s/rad."""
        return (2 * math.pi * self.velocity_bandwidth_hz
                * (self.reflected_inertia_kgm2 + self.wheel_inertia_kgm2))


class SafeReaction(Enum):
    """What a drive does in FAULT / on a command timeout."""

    FREEZE = "freeze"     # hold the position at entry, with damping
    DAMPING = "damping"   # pure joint damping (a slowly sinking leg)


@dataclass(frozen=True)
class FirmwareParams:
    """Drive firmware: watchdog, fault thresholds, safe-reaction gains (design values)."""

    command_timeout_s: float = 0.020
    safe_reaction: SafeReaction = SafeReaction.FREEZE
    #: Sustained current saturation for longer than this -> OVER_CURRENT.
    over_current_time_s: float = 0.2
    freeze_kp_nm_per_rad: float = 150.0
    freeze_kd_nms_per_rad: float = 4.0
    damping_kd_nms_per_rad: float = 4.0

    def __post_init__(self) -> None:
        positive_fields(self, "command_timeout_s", "over_current_time_s")
        positive_fields(self, "freeze_kp_nm_per_rad", "freeze_kd_nms_per_rad",
                        "damping_kd_nms_per_rad", allow_zero=True)
        if not isinstance(self.safe_reaction, SafeReaction):
            raise ConfigError(f"FirmwareParams.safe_reaction={self.safe_reaction!r}; valid: "
                              f"{[r.value for r in SafeReaction]}")
