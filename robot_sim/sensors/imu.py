"""Discrete-time IMU model: white noise plus random-walk bias on accelerometer and gyro.

Per axis and sample of period ``dt`` (s), the standard continuous-to-discrete model
(e.g. the Kalibr IMU noise model):

    b[k]    = b[k-1] + sigma_rw * sqrt(dt) * N(0, 1)      bias random walk
    meas[k] = true[k] + b[k] + sigma_n / sqrt(dt) * N(0, 1)   white noise

with ``sigma_n`` the noise density and ``sigma_rw`` the bias random walk. Biases start at
``N(0, initial_*_bias_std**2)`` per axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rwlink.config import positive
from rwlink.errors import ConfigError

from . import _common as c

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
        rate_hz: Hz, the sample rate the plant should call :meth:`ImuModel.measure` at.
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


@dataclass(frozen=True)
class ImuState:
    """Snapshot of an :class:`ImuModel`: biases (3,) and the generator state."""

    accel_bias: np.ndarray
    gyro_bias: np.ndarray
    rng_state: dict


class ImuModel:
    """Noisy, biased IMU.

    The model draws from ``rng`` (its own generator, so runs are reproducible from the
    seed regardless of other consumers): first the initial biases at construction, then,
    per :meth:`measure`, the accel and gyro bias steps and the accel and gyro white noise.
    """

    def __init__(self, params: ImuParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = c.check_rng(rng)
        self._accel_bias = params.initial_accel_bias_std * rng.standard_normal(3)
        self._gyro_bias = params.initial_gyro_bias_std * rng.standard_normal(3)

    @property
    def accel_bias(self) -> np.ndarray:
        """Current accelerometer bias (3,) in m/s^2 (ground truth, a copy)."""
        return self._accel_bias.copy()

    @property
    def gyro_bias(self) -> np.ndarray:
        """Current gyro bias (3,) in rad/s (ground truth, a copy)."""
        return self._gyro_bias.copy()

    def measure(
        self, true_accel_B: np.ndarray, true_gyro_B: np.ndarray, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One sample after ``dt_s`` (s) since the previous one.

        Args:
            true_accel_B: (3,) true specific force in the IMU/body frame, m/s^2 (includes
                the reaction to gravity: about +9.81 along body z when level at rest).
            true_gyro_B: (3,) true angular velocity in the IMU/body frame, rad/s.
            dt_s: sample period, s (> 0).

        Returns:
            ``(accel (3,) m/s^2, gyro (3,) rad/s)``, new arrays.
        """
        a = c.vector("true_accel_B", true_accel_B, (3,))
        w = c.vector("true_gyro_B", true_gyro_B, (3,))
        dt = c.check_dt(dt_s)
        p, rng = self.params, self._rng
        sq = math.sqrt(dt)
        self._accel_bias += p.accel_bias_random_walk * sq * rng.standard_normal(3)
        self._gyro_bias += p.gyro_bias_random_walk * sq * rng.standard_normal(3)
        accel = a + self._accel_bias + p.accel_noise_density / sq * rng.standard_normal(3)
        gyro = w + self._gyro_bias + p.gyro_noise_density / sq * rng.standard_normal(3)
        return accel, gyro

    def state(self) -> ImuState:
        """Snapshot to resume from with :meth:`set_state` (biases and generator state)."""
        return ImuState(self.accel_bias, self.gyro_bias, c.rng_state(self._rng))

    def set_state(self, state: ImuState) -> None:
        """Restore a :meth:`state` snapshot; later samples repeat exactly."""
        self._accel_bias = c.vector("accel_bias", state.accel_bias, (3,))
        self._gyro_bias = c.vector("gyro_bias", state.gyro_bias, (3,))
        self._rng.bit_generator.state = c.rng_state_copy(state.rng_state)
