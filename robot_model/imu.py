"""The IMU's datasheet record: noise densities, bias random walks, rate, sampling.

A contract of both sides of the wire: the plant's IMU model
(``robot_sim.sensors.ImuModel``) draws its noise from it, and the estimator derives its
filter noise from the same figures (``estimator.params.EstimatorParams.from_imu``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rwlink.config import positive
from rwlink.errors import ConfigError

_G = 9.80665  # standard gravity (m/s^2), to convert datasheet micro-g values
_DEG = math.pi / 180.0


SAMPLINGS = ("last", "tick_mean")


@dataclass(frozen=True)
class ImuParams:
    """IMU noise parameters (continuous-time densities, per axis).

    Defaults are *approximate* values for a tactical/industrial MEMS IMU of the class used
    on ANYmal (Xsens MTi-100 series datasheet: gyro noise density 0.01 deg/s/sqrt(Hz),
    accelerometer noise density 60 ug/sqrt(Hz); the bias random walks and turn-on bias
    spreads are rounded values consistent with that datasheet class's in-run bias
    stability, ~10 deg/h gyro and ~15-40 ug accelerometer, not quoted figures).

    Fields:
        accel_noise_density: m/s^2/sqrt(Hz).
        accel_bias_random_walk: m/s^3/sqrt(Hz).
        gyro_noise_density: rad/s/sqrt(Hz).
        gyro_bias_random_walk: rad/s^2/sqrt(Hz).
        initial_accel_bias_std: m/s^2, spread of the turn-on accelerometer bias.
        initial_gyro_bias_std: rad/s, spread of the turn-on gyro bias.
        rate_hz: Hz, the sample rate the plant samples the IMU at (``robot_sim.sensors.ImuModel``).
        sampling: what one sample holds: "last", the physics step at the sample time;
            "tick_mean", the mean over the sample period's physics steps, as a MEMS
            IMU's internal high-rate sampling and decimation filter gives (an impact's
            millisecond spike is averaged, not held for a whole period).
    """

    accel_noise_density: float = 60e-6 * _G
    accel_bias_random_walk: float = 1e-4
    gyro_noise_density: float = 0.01 * _DEG
    gyro_bias_random_walk: float = 1e-5
    initial_accel_bias_std: float = 0.02
    initial_gyro_bias_std: float = 0.1 * _DEG
    rate_hz: float = 400.0
    sampling: str = "tick_mean"

    def __post_init__(self) -> None:
        if self.sampling not in SAMPLINGS:
            raise ConfigError(f"imu.sampling={self.sampling!r}: valid choices are "
                              + ", ".join(SAMPLINGS))
        for name in (
            "accel_noise_density",
            "accel_bias_random_walk",
            "gyro_noise_density",
            "gyro_bias_random_walk",
            "initial_accel_bias_std",
            "initial_gyro_bias_std",
        ):
            object.__setattr__(self, name, positive("imu", name, getattr(self, name), allow_zero=True))
        object.__setattr__(self, "rate_hz", positive("imu", "rate_hz", self.rate_hz))

    @classmethod
    def ideal(cls, rate_hz: float = 400.0) -> ImuParams:
        """Noise-free, bias-free parameters (measurements equal the truth)."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, rate_hz)  # sampling: the default

    @property
    def period_s(self) -> float:
        """Sample period (s)."""
        return 1.0 / self.rate_hz
