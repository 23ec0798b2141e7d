"""The IMU watchdog: is the IMU alive? From its samples alone.

A live IMU's samples carry noise: two bit-identical samples in a row do not happen, and
``frozen_after`` in a row mean a frozen sensor (a stuck driver buffer, a dead bus
repeating its last frame). A missing sample (None or NaN) is a dropout; ``lost_after``
in a row lose the IMU. The estimator must not be fed a frozen IMU: the shell drops the
samples while the watchdog calls them bad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ImuWatchdogParams:
    """frozen_after: identical samples in a row that call the IMU frozen; lost_after:
    missing samples in a row that call it lost."""

    frozen_after: int = 3
    lost_after: int = 3


class ImuWatchdog:
    def __init__(self, params: ImuWatchdogParams = ImuWatchdogParams()) -> None:
        self.params = params
        self._last: np.ndarray | None = None
        self.same_in_row = 0
        self.missing_in_row = 0

    def update(self, accel: np.ndarray | None, gyro: np.ndarray | None) -> str | None:
        """One sample (3,) each (None/NaN: missing). Returns "frozen", "lost" or None."""
        if accel is None or gyro is None:
            sample = None
        else:
            sample = np.concatenate([np.asarray(accel, float), np.asarray(gyro, float)])
            if not np.isfinite(sample).all():
                sample = None
        if sample is None:
            self.missing_in_row += 1
            self.same_in_row = 0
        else:
            self.missing_in_row = 0
            same = self._last is not None and np.array_equal(sample, self._last)
            self.same_in_row = self.same_in_row + 1 if same else 0
            self._last = sample
        if self.missing_in_row >= self.params.lost_after:
            return "lost"
        if self.same_in_row >= self.params.frozen_after - 1:
            return "frozen"
        return None
