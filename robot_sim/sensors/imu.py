"""Discrete-time IMU model: white noise plus random-walk bias on accelerometer and gyro.

Per axis and sample of period ``dt`` (s), the standard continuous-to-discrete model
(e.g. the Kalibr IMU noise model):

    b[k]    = b[k-1] + sigma_rw * sqrt(dt) * N(0, 1)      bias random walk
    meas[k] = true[k] + b[k] + sigma_n / sqrt(dt) * N(0, 1)   white noise

with ``sigma_n`` the noise density and ``sigma_rw`` the bias random walk. Biases start at
``N(0, initial_*_bias_std**2)`` per axis. The figures are the IMU's datasheet record,
:class:`robot_model.imu.ImuParams`, which the estimator reads as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_model.imu import ImuParams

from . import _common as c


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
