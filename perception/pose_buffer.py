"""The EKF's base poses over the last seconds, interpolated at the times of scan slices."""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from robot_model.so3 import rot_from_wxyz_batch


class PoseBuffer:
    """Poses (sim time [s], position (3,) [m], orientation quaternion wxyz B -> odom),
    in time order, kept for ``history_s``. Interpolation: linear in position,
    normalised linear in the quaternion (poses come at 100 Hz or more, where this is
    slerp to within 1e-6 rad)."""

    def __init__(self, history_s: float = 2.0) -> None:
        if not (math.isfinite(history_s) and history_s > 0):
            raise ValueError(f"history_s must be finite and > 0, got {history_s!r}")
        self.history_s = float(history_s)
        self._t: deque[float] = deque()
        self._p: deque[np.ndarray] = deque()
        self._q: deque[np.ndarray] = deque()
        self._arrays: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self._t)

    @property
    def latest_time_s(self) -> float:
        return self._t[-1] if self._t else -math.inf

    @property
    def oldest_time_s(self) -> float:
        return self._t[0] if self._t else math.inf

    def latest(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(time, position (3,), quaternion (4,)) of the newest pose."""
        if not self._t:
            raise LookupError("no pose yet")
        return self._t[-1], self._p[-1], self._q[-1]

    def add(self, t_s: float, pos: np.ndarray, quat_wxyz: np.ndarray) -> bool:
        """Append a pose; False (and ignored) if not newer than the last or not finite."""
        p, q = np.asarray(pos, dtype=np.float64), np.asarray(quat_wxyz, dtype=np.float64)
        n = float(np.linalg.norm(q))
        if not (math.isfinite(t_s) and np.isfinite(p).all() and np.isfinite(q).all()
                and n > 0.5) or t_s <= self.latest_time_s:
            return False
        q = q / n
        if self._q and float(np.dot(self._q[-1], q)) < 0:
            q = -q  # same hemisphere as its neighbour, for interpolation
        self._t.append(float(t_s))
        self._p.append(p)
        self._q.append(q)
        while self._t and self._t[0] < t_s - self.history_s:
            self._t.popleft()
            self._p.popleft()
            self._q.popleft()
        self._arrays = None
        return True

    def _arr(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._arrays is None:
            self._arrays = (np.array(self._t), np.array(self._p), np.array(self._q))
        return self._arrays

    def covers(self, t0_s: float, t1_s: float) -> bool:
        return bool(self._t) and self._t[0] <= t0_s and t1_s <= self._t[-1]

    def interpolate(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Poses at ``times_s`` (k,): positions (k, 3), rotations B -> odom (k, 3, 3), and
        a mask (k,) of the times within the buffer (others are clamped to its ends)."""
        t, p, q = self._arr()
        ts = np.asarray(times_s, dtype=np.float64)
        if t.size == 0:
            raise LookupError("no pose yet")
        inside = (ts >= t[0]) & (ts <= t[-1])
        if t.size == 1:
            k = ts.size
            return np.repeat(p, k, axis=0), np.repeat(rot_from_wxyz_batch(q), k, axis=0), inside
        i = np.clip(np.searchsorted(t, ts, side="right") - 1, 0, t.size - 2)
        a = np.clip((ts - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)[:, None]
        pos = (1 - a) * p[i] + a * p[i + 1]
        qi = (1 - a) * q[i] + a * q[i + 1]
        qi /= np.linalg.norm(qi, axis=1, keepdims=True)
        return pos, rot_from_wxyz_batch(qi), inside
