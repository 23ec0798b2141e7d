"""Terrain plane and control frame (thesis section 3.3.2; Gehring et al. 2016).

A least-squares plane through the most recent contact points of the legs in contact
(a ring buffer): the normal is the singular vector of the centred points with the
smallest singular value, oriented up. The control (plan) frame has its z axis along the
terrain normal and its x axis along the base heading projected onto the plane; its
origin is the footprint centre projected onto the plane along the normal.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .params import TerrainParams

_UP = np.array([0.0, 0.0, 1.0])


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
    k = pts.shape[0]
    if k < 3:
        return None
    A = np.ones((k, 4))
    A[:, :3] = pts - pts[-1]
    return _plane_from_moments(A.T @ A, pts[-1], min_spread_m)


def _plane_from_moments(M: np.ndarray, ref: np.ndarray, min_spread_m: float) -> Plane | None:
    """:func:`fit_plane` from the moments ``M = A^T A`` (4, 4) of ``A = [X, 1]``, X (k, 3)
    the points relative to ``ref`` (3,) [m], one of them (so X is small: the scatter
    ``sum X X^T - s s^T / k`` loses nothing to cancellation).

    The normal is the eigenvector of the centred points' scatter matrix with the smallest
    eigenvalue (the last right singular vector of the centred points), in closed form: a
    LAPACK SVD or eigh, cheap in a loop, costs ~40 us when called once every few ticks."""
    (xx, xy, xz, sx), (_, yy, yz, sy), (_, _, zz, sz), (_, _, _, k) = M.tolist()
    C = ((xx - sx * sx / k, xy - sx * sy / k, xz - sx * sz / k),
         (0.0, yy - sy * sy / k, yz - sy * sz / k), (0.0, 0.0, zz - sz * sz / k))
    eig = _scatter_plane(C)
    if eig is None:
        return None
    lam_mid, (nx, ny, nz) = eig
    if math.sqrt(max(lam_mid, 0.0) / k) < min_spread_m:
        return None
    if nz < 0.0:
        nx, ny, nz = -nx, -ny, -nz
    if nz < 1e-3:  # a vertical "terrain": not a ground plane
        return None
    rx, ry, rz = ref.tolist()
    offset = nx * (rx + sx / k) + ny * (ry + sy / k) + nz * (rz + sz / k)  # n . mean
    return Plane(np.array([nx, ny, nz]), offset)


def _scatter_plane(C) -> tuple[float, tuple[float, float, float]] | None:
    """For a symmetric positive semi-definite 3x3 matrix C (nested sequences, upper
    triangle read): its middle eigenvalue and the unit eigenvector of its smallest one;
    None if all three eigenvalues are equal.

    Eigenvalues by the trigonometric method (Smith 1961); the eigenvector is the largest
    cross product of two rows of ``C - lambda_min I`` (its rows span the other two
    eigenvectors' plane; accurate while lambda_min is separated from the middle one, which
    the plane fit's spread test asks for)."""
    (a, b, c), (_, d, e), (_, _, f) = C
    q = (a + d + f) / 3.0
    p1 = b * b + c * c + e * e
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1
    if p2 <= 0.0:
        return None
    p = math.sqrt(p2 / 6.0)
    ba, bd, bf, bb, bc, be = (a - q) / p, (d - q) / p, (f - q) / p, b / p, c / p, e / p
    r = 0.5 * (ba * (bd * bf - be * be) - bb * (bb * bf - be * bc) + bc * (bb * be - bd * bc))
    phi = math.acos(max(-1.0, min(1.0, r))) / 3.0
    lam_max = q + 2.0 * p * math.cos(phi)
    lam_min = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    lam_mid = 3.0 * q - lam_max - lam_min
    r0, r1, r2 = (a - lam_min, b, c), (b, d - lam_min, e), (c, e, f - lam_min)
    best, best_n2 = None, 0.0
    for u, w in ((r0, r1), (r0, r2), (r1, r2)):
        cr = (u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0])
        n2 = cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]
        if n2 > best_n2:
            best, best_n2 = cr, n2
    if best is None:
        return None
    s = 1.0 / math.sqrt(best_n2)
    return lam_mid, (best[0] * s, best[1] * s, best[2] * s)


def control_frame(normal: np.ndarray, R_WB: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) of the control frame in W: columns x, y, z; z = terrain normal,
    x = base heading projected onto the plane."""
    # Python floats: 3-vectors, where numpy's per-call cost would be most of the time.
    z0, z1, z2 = np.asarray(normal, dtype=float).tolist()
    (r00, r01, _), (r10, r11, _), (r20, r21, _) = np.asarray(R_WB, dtype=float).tolist()
    hz = r00 * z0 + r10 * z1 + r20 * z2
    x0, x1, x2 = r00 - hz * z0, r10 - hz * z1, r20 - hz * z2
    nx = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if nx < 1e-6:  # base x along the normal: fall back to its y axis
        hz = r01 * z0 + r11 * z1 + r21 * z2
        y0, y1, y2 = r01 - hz * z0, r11 - hz * z1, r21 - hz * z2
        ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        y0, y1, y2 = y0 / ny, y1 / ny, y2 / ny
        x0, x1, x2 = y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0  # y x z
    else:
        x0, x1, x2 = x0 / nx, x1 / nx, x2 / nx
    y0, y1, y2 = z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0  # z x x
    return np.array([x0, y0, z0, x1, y1, z1, x2, y2, z2]).reshape(3, 3)


class TerrainPlaneEstimator:
    """Ring buffer of contact points and the plane fitted through it.

    Args:
        params: buffer size, push rate, degeneracy threshold.
        initial: the plane before any fit (default: z = 0).
    """

    def __init__(self, params: TerrainParams, initial: Plane | None = None) -> None:
        self.params = params
        self.plane = initial or Plane(_UP.copy(), 0.0)
        # Rows [x, y, z, 1]: the fit's moments are one product (see _plane_from_moments).
        self._buf = np.ones((params.buffer_size, 4))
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
        cap, m = self._buf.shape[0], pts.shape[0]
        if m > cap:  # only the newest cap points stay
            pts, m = pts[m - cap:], cap
        head = self._head
        first = min(m, cap - head)  # up to the end of the buffer, the rest from its start
        self._buf[head:head + first, :3] = pts[:first]
        if first < m:
            self._buf[:m - first, :3] = pts[first:]
        self._head = (head + m) % cap
        self._n = min(self._n + m, cap)

    def update(self, contact_points: np.ndarray, in_contact: np.ndarray) -> Plane:
        """Add the points (4, 3) W of the legs in contact (4,) bool every
        ``push_every_ticks`` calls and refit; returns the current plane."""
        self._tick += 1
        if self._tick % self.params.push_every_ticks == 0 and in_contact.any():
            self._push(contact_points if in_contact.all() else contact_points[in_contact])
            ref = self._buf[self._head - 1].copy()  # the newest point (head > 0 or -1: last)
            ref[3] = 0.0
            X = self._buf[: self._n] - ref
            fit = _plane_from_moments(X.T @ X, ref[:3], self.params.min_spread_m)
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
        self._contact = [True] * 4
        self._air_s = [0.0] * 4
        self._liftoff_normal: list[np.ndarray] = [_UP] * 4
        self._pairs_down: set[int] = set()
        self._until_s = 0.0

    def update(self, time_s: float, dt_s: float, contact: list[bool],
               points_W: Callable[[], np.ndarray], plane: Plane) -> None:
        """One tick: the contact flags (4 bools) and a function giving the legs'
        kinematic contact points (4, 3) W [m] (evaluated only at a landing after a
        flight), the current plane. Python lists: four legs, every tick."""
        p = self.params
        pts = None
        for i, (now, was) in enumerate(zip(contact, self._contact, strict=True)):
            if was and not now:
                self._liftoff_normal[i] = plane.normal
            elif now and not was and self._air_s[i] >= p.step_flight_s:
                pts = points_W() if pts is None else pts
                if abs(float(plane.normal @ pts[i]) - plane.offset) > p.step_detect_m:
                    self._stepped(i // 2, self._liftoff_normal[i], time_s)  # LF RF | LH RH
            self._air_s[i] = 0.0 if now else self._air_s[i] + dt_s
        self._contact = list(contact)
        if self.normal is not None and time_s >= self._until_s:
            self.normal = None

    def _stepped(self, pair: int, normal_before: np.ndarray, time_s: float) -> None:
        """A wheel of ``pair`` (0 front, 1 hind) landed over a step."""
        p = self.params
        if self.normal is None:
            self.normal = normal_before.copy()
            self._pairs_down = {pair}
            self._until_s = time_s + p.step_timeout_s
        elif pair not in self._pairs_down:
            self._pairs_down.add(pair)
            self._until_s = min(self._until_s, time_s + p.step_settle_s)
