"""Frozen, validated parameters of the state estimator.

Noise values are continuous-time densities; the filter discretizes them with the tick
``dt`` (variance ``sigma**2 * dt`` per step for a random walk driven by white noise).
IMU densities default to the IMU's datasheet record :class:`~robot_model.imu.ImuParams` (the Xsens
MTi-100 class datasheet values) times an inflation factor: the filter's linearization,
the rigid-body assumption and the 400 Hz Euler integration add error the datasheet does
not know about. Use :meth:`EstimatorParams.from_imu` to derive them from another IMU
record, and :func:`dataclasses.replace` for variants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from robot_model.imu import ImuParams
from rwlink.config import positive, positive_fields
from rwlink.errors import ConfigError

G_MPS2 = 9.81


@dataclass(frozen=True)
class EkfNoise:
    """Process and measurement noise of the EKF.

    Fields (continuous-time densities unless stated):
        accel_noise: m/s^2/sqrt(Hz), accelerometer white noise as the filter models it.
        gyro_noise: rad/s/sqrt(Hz), gyro white noise.
        accel_bias_walk: m/s^3/sqrt(Hz), accelerometer bias random walk.
        gyro_bias_walk: rad/s^2/sqrt(Hz), gyro bias random walk.
        accel_motion_noise: m/s^2/sqrt(Hz) per rad/s, specific-force error that grows
            with the leg joints' rate (norm over the 12 HAA/HFE/KFE joints), for an IMU
            whose sample is one instant of the body's acceleration: under series-elastic
            legs the acceleration varies within the tick as the joints move, and such a
            sample is off the tick mean by ~0.1 m/s^2 at 0.15 rad/s (measured on the
            emulated drives). 0 (default) for the plant's tick-mean IMU
            (``ImuParams.sampling``): with it the term only made the filter distrust the
            accelerometer on rough ground (EKF velocity error on 3 cm bumps 0.12 m/s
            RMSE with 1.0, 0.02 with 1e-4, the controller on ground truth).
        position_noise: m/sqrt(s), a small base position random walk (keeps P well
            conditioned; the double integration alone makes it singular in one step).
        contact_slip_rolling: m/sqrt(s), contact-point random walk along the wheel's
            rolling direction while in contact (slip, radius error).
        contact_slip_lateral: m/sqrt(s), the same across it and along the normal.
        contact_swing: m/sqrt(s), contact-point random walk of a leg not in contact
            (large: its point carries no information).
        kinematics_std_m: m, std of the kinematic base->contact vector per axis
            (encoder quantization through the leg, wheel/terrain contact model error).
        touchdown_std_m: m, std a contact point is re-initialized with at touch-down.
    """

    accel_noise: float
    gyro_noise: float
    accel_bias_walk: float
    gyro_bias_walk: float
    accel_motion_noise: float = 0.0
    position_noise: float = 1e-3
    contact_slip_rolling: float = 0.03
    contact_slip_lateral: float = 0.01
    contact_swing: float = 1.0
    kinematics_std_m: float = 0.004
    touchdown_std_m: float = 0.05

    def __post_init__(self) -> None:
        positive_fields(self, *(k for k in self.__dataclass_fields__ if k != "accel_motion_noise"),
                        owner="ekf_noise")
        positive("ekf_noise", "accel_motion_noise", self.accel_motion_noise, allow_zero=True)


@dataclass(frozen=True)
class InitialStd:
    """Initial standard deviations of the error state.

    position_m, velocity_mps: per axis. tilt_rad: roll/pitch from the accelerometer.
    yaw_rad: the given heading. accel_bias_mps2, gyro_bias_radps: per axis (defaults
    from the IMU's turn-on bias spread). contact_m: contact points per axis.
    """

    position_m: float = 0.01
    velocity_mps: float = 0.05
    tilt_rad: float = math.radians(1.0)
    yaw_rad: float = math.radians(0.1)
    accel_bias_mps2: float = 0.05
    gyro_bias_radps: float = math.radians(0.3)
    contact_m: float = 0.01

    def __post_init__(self) -> None:
        positive_fields(self, *self.__dataclass_fields__, owner="initial_std")


@dataclass(frozen=True)
class MomentumObserverParams:
    """Generalized-momentum observer (De Luca): residual r -> tau_ext at rate ``gain_1ps``.

    gain_1ps: 1/s, observer gain K (first-order response, time constant 1/K); K * dt
        must stay below 1 at the tick (the rectangle-rule discretization). 200/s (5 ms)
        rather than 60/s: on drive_course the contact flags of a 17 ms observer lagged
        a rocking of the standing robot that grew until it fell (24 s run, seed 0,
        fell at 23.8 s; with ground-truth contact flags and all seeds at 200/s: none).
    settle_s: s, time after (re)start during which the residual is still converging
        from zero; contact flags keep their initial value meanwhile (~5 / K).
    """

    gain_1ps: float = 200.0
    settle_s: float = 0.08

    def __post_init__(self) -> None:
        positive_fields(self, "gain_1ps", "settle_s", owner="momentum_observer")


@dataclass(frozen=True)
class ContactDetectionParams:
    """Contact flag from the estimated normal force, with hysteresis.

    on_threshold_n: N, normal force above which a leg in the air is declared in contact.
    off_threshold_n: N, normal force below which a leg in contact is declared in the air
        (< on_threshold_n).
    """

    on_threshold_n: float = 30.0
    off_threshold_n: float = 12.0

    def __post_init__(self) -> None:
        positive_fields(self, "on_threshold_n", "off_threshold_n", owner="contact")
        if self.off_threshold_n >= self.on_threshold_n:
            raise ConfigError(
                f"contact.off_threshold_n={self.off_threshold_n} must be below "
                f"on_threshold_n={self.on_threshold_n}")


@dataclass(frozen=True)
class SlipDetectionParams:
    """Slip flag from the speed of the wheel's material point at the contact.

    on_mps: m/s, slip speed above which a leg in contact is declared slipping.
    off_mps: m/s, slip speed below which it rolls again (< on_mps).
    """

    on_mps: float = 0.15
    off_mps: float = 0.06

    def __post_init__(self) -> None:
        positive_fields(self, "on_mps", "off_mps", owner="slip")
        if self.off_mps >= self.on_mps:
            raise ConfigError(f"slip.off_mps={self.off_mps} must be below on_mps={self.on_mps}")


@dataclass(frozen=True)
class TerrainParams:
    """Terrain-plane fit (thesis section 3.3.2): least squares through recent contacts.

    buffer_size: contact points kept (ring buffer, all legs together), >= 3.
    push_every_ticks: a leg in contact adds its point every this many ticks (so the
        buffer spans ``buffer_size / (n_contacts / push_every_ticks)`` ticks).
    min_spread_m: m, smallest second singular value of the centred points (per sqrt of
        the count) for the fit to be trusted; below it the previous plane is kept.
    step_detect_m: m, a wheel landing this far off the plane has gone over a step.
    step_flight_s: s, least time in the air for such a landing to count (a wheel
        hopping on bumps lands on the plane it left).
    step_settle_s: s, the normal from before a step is held this long after the other
        pair has gone over it too; step_timeout_s: s, and never longer than this.
    """

    buffer_size: int = 32
    push_every_ticks: int = 10
    min_spread_m: float = 0.05
    step_detect_m: float = 0.05
    step_flight_s: float = 0.05
    step_settle_s: float = 0.3
    step_timeout_s: float = 3.0

    def __post_init__(self) -> None:
        if not (isinstance(self.buffer_size, int) and self.buffer_size >= 3):
            raise ConfigError(f"terrain.buffer_size={self.buffer_size!r} must be an int >= 3")
        if not (isinstance(self.push_every_ticks, int) and self.push_every_ticks >= 1):
            raise ConfigError(
                f"terrain.push_every_ticks={self.push_every_ticks!r} must be an int >= 1")
        positive_fields(self, "min_spread_m", "step_detect_m", "step_flight_s", "step_settle_s",
                        "step_timeout_s", owner="terrain")


@dataclass(frozen=True)
class EstimatorParams:
    """Everything the estimator is tuned by.

    dt_s: nominal tick [s] (used only to validate the ``dt`` passed to ``step``).
    max_dt_s: [s] a ``dt`` above this (a stall) is clamped for the propagation.
    gravity_mps2: [m/s^2] magnitude of gravity (world -z).
    """

    noise: EkfNoise
    initial: InitialStd = field(default_factory=InitialStd)
    momentum: MomentumObserverParams = field(default_factory=MomentumObserverParams)
    contact: ContactDetectionParams = field(default_factory=ContactDetectionParams)
    slip: SlipDetectionParams = field(default_factory=SlipDetectionParams)
    terrain: TerrainParams = field(default_factory=TerrainParams)
    dt_s: float = 0.0025
    max_dt_s: float = 0.02
    gravity_mps2: float = G_MPS2

    def __post_init__(self) -> None:
        positive_fields(self, "dt_s", "max_dt_s", "gravity_mps2", owner="estimator")
        if self.momentum.gain_1ps * self.dt_s >= 1.0:
            raise ConfigError(
                f"momentum_observer.gain_1ps={self.momentum.gain_1ps} times "
                f"dt_s={self.dt_s} must be below 1 (the observer's discretization)")

    @classmethod
    def from_imu(cls, imu: ImuParams | None = None, inflation: float = 5.0,
                 bias_walk_inflation: float = 3.0, **kw) -> EstimatorParams:
        """Parameters with the IMU noise taken from ``imu`` (default: the plant's defaults).

        Args:
            imu: IMU datasheet record; zero entries (an ideal IMU) get a floor so the
                filter stays well posed.
            inflation: factor on the white-noise densities (model error, see module doc).
            bias_walk_inflation: factor on the bias random walks.
            kw: further :class:`EstimatorParams` fields (``initial``, ``contact``, ...).
        """
        imu = imu or ImuParams()
        floor_a, floor_g = 1e-3, 1e-5
        noise = EkfNoise(
            accel_noise=max(imu.accel_noise_density * inflation, floor_a),
            gyro_noise=max(imu.gyro_noise_density * inflation, floor_g),
            accel_bias_walk=max(imu.accel_bias_random_walk * bias_walk_inflation, 1e-6),
            gyro_bias_walk=max(imu.gyro_bias_random_walk * bias_walk_inflation, 1e-8),
        )
        initial = kw.pop("initial", None) or InitialStd(
            accel_bias_mps2=max(2.0 * imu.initial_accel_bias_std, 0.01),
            gyro_bias_radps=max(2.0 * imu.initial_gyro_bias_std, math.radians(0.05)),
        )
        return cls(noise=noise, initial=initial, **kw)
