"""Terrain plane and control frame (thesis section 3.3.2; Gehring et al. 2016).

A least-squares plane through the most recent contact points of the legs in contact
(a ring buffer): the normal is the singular vector of the centred points with the
smallest singular value, oriented up. The control (plan) frame has its z axis along the
terrain normal and its x axis along the base heading projected onto the plane; its
origin is the footprint centre projected onto the plane along the normal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import TerrainParams

_UP = np.array([0.0, 0.0, 1.0])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross costs ~10 us of Python overhead per call on 3-vectors.
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


@dataclass(frozen=True)
class Plane:
    """Plane ``n . x = offset`` (n (3,) unit, n_z > 0; offset [m])."""

    normal: np.ndarray
    offset: float

    def height_at(self, x: float, y: float) -> float:
        """World z [m] of the plane at (x, y)."""
        n = self.normal
        return float((self.offset - n[0] * x - n[1] * y) / n[2])


def fit_plane(points: np.ndarray, min_spread_m: float) -> Plane | None:
    """Least-squares plane through points (k, 3) [m], or None if they do not span one
    (fewer than 3, or collinear: second singular value / sqrt(k) < min_spread_m)."""
    pts = np.asarray(points, dtype=float)
    if pts.shape[0] < 3:
        return None
    mean = pts.mean(axis=0)
    _, s, vt = np.linalg.svd(pts - mean, full_matrices=False)
    if s[1] / np.sqrt(pts.shape[0]) < min_spread_m:
        return None
    n = vt[2]
    if n[2] < 0.0:
        n = -n
    if n[2] < 1e-3:  # a vertical "terrain": not a ground plane
        return None
    return Plane(n, float(n @ mean))


def control_frame(normal: np.ndarray, R_WB: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) of the control frame in W: columns x, y, z; z = terrain normal,
    x = base heading projected onto the plane."""
    z = np.asarray(normal, dtype=float)
    hx = R_WB[:, 0]
    x = hx - (hx @ z) * z
    nx = math.sqrt(float(x @ x))
    if nx < 1e-6:  # base x along the normal: fall back to its y axis
        hy = R_WB[:, 1]
        y = hy - (hy @ z) * z
        y /= np.linalg.norm(y)
        x = _cross(y, z)
    else:
        x = x / nx
    # The dot products stay numpy's (BLAS) for the same rounding; the rest in Python
    # floats (3-vectors: numpy's per-call cost would be most of the time).
    (x0, x1, x2), (z0, z1, z2) = x.tolist(), z.tolist()
    y0, y1, y2 = z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0  # z x x
    return np.array([[x0, y0, z0], [x1, y1, z1], [x2, y2, z2]])


class TerrainPlaneEstimator:
    """Ring buffer of contact points and the plane fitted through it.

    Args:
        params: buffer size, push rate, degeneracy threshold.
        initial: the plane before any fit (default: z = 0).
    """

    def __init__(self, params: TerrainParams, initial: Plane | None = None) -> None:
        self.params = params
        self.plane = initial or Plane(_UP.copy(), 0.0)
        self._buf = np.zeros((params.buffer_size, 3))
        self._n = 0
        self._head = 0
        self._tick = 0

    def reset(self, points: np.ndarray, plane: Plane | None = None) -> None:
        """Empty the buffer and seed it with points (k, 3); set the plane if given."""
        self._n = self._head = self._tick = 0
        if plane is not None:
            self.plane = plane
        self._push(np.asarray(points, dtype=float))

    def _push(self, pts: np.ndarray) -> None:
        cap = self._buf.shape[0]
        for p in pts:
            self._buf[self._head] = p
            self._head = (self._head + 1) % cap
            self._n = min(self._n + 1, cap)

    def update(self, contact_points: np.ndarray, in_contact: np.ndarray) -> Plane:
        """Add the points (4, 3) W of the legs in contact (4,) bool every
        ``push_every_ticks`` calls and refit; returns the current plane."""
        self._tick += 1
        if self._tick % self.params.push_every_ticks == 0 and in_contact.any():
            self._push(contact_points[in_contact])
            fit = fit_plane(self._buf[: self._n], self.params.min_spread_m)
            if fit is not None:
                self.plane = fit
        return self.plane


class StepCrossing:
    """Detects a step in the ground from where wheels land, and holds the terrain
    normal from before it while the wheels straddle it.

    Across a step the two wheel pairs stand on parallel planes at different heights,
    and the least-squares plane through the contact points of all four is tilted
    (~15 deg for 0.20 m over the 0.75 m wheelbase). The wheels' contact model (contact
    point on the rim, rolling direction) taken along that normal moves every contact
    point up or down a slope that is not there; measured after a 0.20 m step down at
    1 m/s, the filter's velocity was 0.15-0.25 m/s off for seconds. Nothing in the
    contact points tells a step from a slope while straddling (the two pairs' tracks
    span a tilted plane exactly); the landing does: a wheel that comes down after a
    flight of at least ``step_flight_s`` more than ``step_detect_m`` off the plane has
    gone over a step. Its normal at lift-off is held from then until the other pair has
    landed off the plane too, plus ``step_settle_s`` (the plane's buffer then holds
    points of one level only), or ``step_timeout_s`` at most.

    Args:
        params: the step thresholds of :class:`.params.TerrainParams`.
    """

    def __init__(self, params: TerrainParams) -> None:
        self.params = params
        self.normal: np.ndarray | None = None  # (3,) W, held while straddling a step
        self._air_s = np.zeros(4)
        self._liftoff_normal = np.tile(_UP, (4, 1))
        self._pairs_down: set[int] = set()
        self._until_s = 0.0

    def update(self, time_s: float, dt_s: float, contact: np.ndarray, landed: np.ndarray,
               points_W: np.ndarray, plane: Plane) -> None:
        """One tick: contact, landed (4,) bool (flags, and legs that just made contact),
        the legs' kinematic contact points (4, 3) W [m], the current plane."""
        p = self.params
        lifted = ~contact & (self._air_s == 0.0)
        if lifted.any():
            self._liftoff_normal[lifted] = plane.normal
        for i in np.flatnonzero(landed & (self._air_s >= p.step_flight_s)).tolist():
            off = float(plane.normal @ points_W[i]) - plane.offset
            if abs(off) <= p.step_detect_m:
                continue
            pair = i // 2  # legs LF, RF, LH, RH: pairs front 0, hind 1
            if self.normal is None:
                self.normal = self._liftoff_normal[i].copy()
                self._pairs_down = {pair}
                self._until_s = time_s + p.step_timeout_s
            elif pair not in self._pairs_down:
                self._pairs_down.add(pair)
                self._until_s = min(self._until_s, time_s + p.step_settle_s)
        self._air_s = np.where(contact, 0.0, self._air_s + dt_s)
        if self.normal is not None and time_s >= self._until_s:
            self.normal = None
