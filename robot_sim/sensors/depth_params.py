"""Depth sensors of the plant as frozen parameter records, with their ray patterns.

Two kinds, each a record with the figures it stands for and where they come from:

* :class:`LidarParams`, a rotating multi-beam LiDAR after the Velodyne VLP-16 (the
  ANYmal C's puck): 16 beams from -15 to +15 deg in 2 deg steps, 300-1200 RPM with an
  azimuth resolution of 0.1-0.4 deg (0.2 deg at 600 RPM, 10 Hz), 289,344 single-return
  measurements per second (VLP-16 User Manual 63-9243 Rev. D, sections 8.2.4, 8.3 and
  9.2); range up to 100 m, accuracy +-3 cm typical (VLP-16 datasheet).
* :class:`DepthCameraParams`, a stereo depth camera after the Intel RealSense D435 in
  the ANYmal C's front and rear faces: depth field of view 87 x 58 deg (D435 datasheet),
  and the depth noise model sigma(z) = a + b (z - c)^2 fitted to the D435 (the
  ``realsense_d435`` sensor processor of ANYbotics/elevation_mapping: a = 0.000611,
  b = 0.003587, c = 0.3515, depth cut 0.2-3.25 m).

A sensor's scan period is cast in slices, one per plant tick (:func:`slice_bounds`), so
that every tick casts about the same number of rays. The pattern's rays are ordered by
firing time: LiDAR columns of 16 beams by azimuth, camera pixels row by row.

Sensor frames: x forward (azimuth 0, or the optical axis), y left, z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rwlink.config import positive
from rwlink.errors import ConfigError


def _period_ticks(owner: str, rate_hz: float, tick_s: float) -> int:
    ticks = 1.0 / (rate_hz * tick_s)
    n = int(round(ticks))
    if n < 1 or abs(ticks - n) > 1e-6 * ticks:
        raise ConfigError(f"{owner}.rate_hz={rate_hz!r} must divide the tick rate "
                          f"{1.0 / tick_s:g} Hz into a whole number of ticks")
    return n


def _probability(owner: str, field: str, value: float) -> float:
    out = positive(owner, field, value, allow_zero=True)
    if out >= 1.0:
        raise ConfigError(f"{owner}.{field} must be in [0, 1), got {value!r}")
    return out


@dataclass(frozen=True)
class LidarParams:
    """A rotating multi-beam LiDAR (defaults: the VLP-16 at 600 RPM).

    Fields:
        name: sensor name (its mount in ``robot_model.sensor_mounts``).
        beams: number of lasers (VLP-16: 16).
        elevation_min_deg, elevation_max_deg: lowest and highest beam (VLP-16: -15, +15,
            evenly spaced, 2 deg apart).
        rate_hz: revolutions per second (VLP-16: 5-20 Hz; 10 Hz here).
        azimuth_resolution_deg: azimuth step. The VLP-16 gives 0.2 deg at 10 Hz (1800
            columns); 0.4 deg (900 columns, its step at 20 Hz) is used: at 4 cm map
            cells it still puts a return in every cell a ring crosses out to 5.7 m
            (0.04 m / 0.4 deg), while the 2 deg ring spacing, not the azimuth step, is
            what leaves cells between rings empty. It halves the cost: 14,400 rays per
            revolution, 360 per 400 Hz tick (about 50 us at 7 M rays/s).
        max_range_m: VLP-16: 100 m. min_range_m: returns nearer than this are dropped.
        range_noise_std_m: 0.015 m, the datasheet's +-3 cm typical accuracy taken as
            two standard deviations.
        dropout: probability that a ray with a surface in range returns nothing
            (absorbing or specular surfaces, which the ray cast does not model).
    """

    name: str = "lidar"
    beams: int = 16
    elevation_min_deg: float = -15.0
    elevation_max_deg: float = 15.0
    rate_hz: float = 10.0
    azimuth_resolution_deg: float = 0.4
    max_range_m: float = 100.0
    min_range_m: float = 0.3
    range_noise_std_m: float = 0.015
    dropout: float = 0.01

    def __post_init__(self) -> None:
        o = "lidar"
        if isinstance(self.beams, bool) or not isinstance(self.beams, int) or not 1 <= self.beams <= 256:
            raise ConfigError(f"{o}.beams must be an integer in [1, 256], got {self.beams!r}")
        for f in ("elevation_min_deg", "elevation_max_deg"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not -90.0 < v < 90.0:
                raise ConfigError(f"{o}.{f} must be in (-90, 90), got {v!r}")
            object.__setattr__(self, f, float(v))
        if self.elevation_max_deg < self.elevation_min_deg:
            raise ConfigError(f"{o}.elevation_max_deg must be >= elevation_min_deg")
        for f in ("rate_hz", "azimuth_resolution_deg", "max_range_m", "min_range_m"):
            object.__setattr__(self, f, positive(o, f, getattr(self, f)))
        object.__setattr__(self, "range_noise_std_m",
                           positive(o, "range_noise_std_m", self.range_noise_std_m, allow_zero=True))
        object.__setattr__(self, "dropout", _probability(o, "dropout", self.dropout))
        if self.min_range_m >= self.max_range_m:
            raise ConfigError(f"{o}.min_range_m must be < max_range_m")
        cols = 360.0 / self.azimuth_resolution_deg
        if abs(cols - round(cols)) > 1e-6:
            raise ConfigError(f"{o}.azimuth_resolution_deg={self.azimuth_resolution_deg!r} "
                              "must divide 360")

    @property
    def columns(self) -> int:
        """Azimuth steps per revolution."""
        return int(round(360.0 / self.azimuth_resolution_deg))

    @property
    def rays(self) -> int:
        return self.columns * self.beams

    def period_ticks(self, tick_s: float) -> int:
        return _period_ticks("lidar", self.rate_hz, tick_s)

    def directions(self) -> np.ndarray:
        """(columns * beams, 3) unit rays in S, column by column (azimuth from 0 to 360 deg,
        counter-clockwise about z), the beams of a column from lowest to highest."""
        az = np.radians(np.arange(self.columns) * self.azimuth_resolution_deg)
        el = np.radians(np.linspace(self.elevation_min_deg, self.elevation_max_deg, self.beams))
        a, e = np.meshgrid(az, el, indexing="ij")
        d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1)
        return d.reshape(-1, 3)

    def slice_bounds(self, tick_s: float) -> np.ndarray:
        """(period_ticks + 1,) ray index bounds of each tick's slice (whole columns)."""
        cols = slice_bounds(self.columns, self.period_ticks(tick_s))
        return cols * self.beams

    @property
    def cutoff_m(self) -> float:
        """Ray length beyond which nothing is returned [m]."""
        return self.max_range_m

    def ray_model(self, dirs_S: np.ndarray) -> RayModel:
        """The noise and range gate of rays ``dirs_S`` (n, 3): a constant range noise, the
        gate on the range itself."""
        n = len(dirs_S)
        return RayModel(np.full(n, self.range_noise_std_m), np.zeros(n), np.zeros(n),
                        np.ones(n), self.min_range_m, self.max_range_m, self.dropout)


@dataclass(frozen=True)
class DepthCameraParams:
    """A depth camera (defaults: the D435's depth stream at a reduced resolution).

    Fields:
        name: sensor name (its mount).
        width_px, height_px: 64 x 40. The D435 streams up to 1280 x 720; 64 x 40 gives
            1.4 deg pixels, a 4.7 cm footprint at 2 m, about one map cell, for 2,560 rays
            a frame (64 a tick at 10 Hz and 400 Hz ticks).
        hfov_deg, vfov_deg: D435 depth field of view, 87 x 58 deg.
        rate_hz: frames per second (the D435 runs 6-90; 10 here, as the LiDAR).
        min_range_m, max_range_m: depth cut-offs along the optical axis [m] (0.2 as the
            D435 sensor processor; 4.0, past which sigma(z) exceeds 5 cm).
        noise_a_m, noise_b_per_m, noise_c_m: sigma(z) = a + b (z - c)^2 [m].
        dropout: probability of an invalid pixel (the holes of stereo matching).
    """

    name: str = "depth_front"
    width_px: int = 64
    height_px: int = 40
    hfov_deg: float = 87.0
    vfov_deg: float = 58.0
    rate_hz: float = 10.0
    min_range_m: float = 0.2
    max_range_m: float = 4.0
    noise_a_m: float = 0.000611
    noise_b_per_m: float = 0.003587
    noise_c_m: float = 0.3515
    dropout: float = 0.05

    def __post_init__(self) -> None:
        o = f"depth_camera[{self.name}]"
        for f in ("width_px", "height_px"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 4096:
                raise ConfigError(f"{o}.{f} must be an integer in [1, 4096], got {v!r}")
        for f in ("hfov_deg", "vfov_deg"):
            v = positive(o, f, getattr(self, f))
            if v >= 180.0:
                raise ConfigError(f"{o}.{f} must be < 180, got {v!r}")
            object.__setattr__(self, f, v)
        for f in ("rate_hz", "min_range_m", "max_range_m"):
            object.__setattr__(self, f, positive(o, f, getattr(self, f)))
        for f in ("noise_a_m", "noise_b_per_m", "noise_c_m"):
            object.__setattr__(self, f, positive(o, f, getattr(self, f), allow_zero=True))
        object.__setattr__(self, "dropout", _probability(o, "dropout", self.dropout))
        if self.min_range_m >= self.max_range_m:
            raise ConfigError(f"{o}.min_range_m must be < max_range_m")

    @property
    def rays(self) -> int:
        return self.width_px * self.height_px

    def period_ticks(self, tick_s: float) -> int:
        return _period_ticks(f"depth_camera[{self.name}]", self.rate_hz, tick_s)

    def directions(self) -> np.ndarray:
        """(height * width, 3) unit rays in S of a pinhole camera looking along +x, row by
        row from the top, each row from left (+y) to right."""
        fx = (self.width_px / 2) / math.tan(math.radians(self.hfov_deg) / 2)
        fy = (self.height_px / 2) / math.tan(math.radians(self.vfov_deg) / 2)
        u = np.arange(self.width_px) + 0.5 - self.width_px / 2
        v = np.arange(self.height_px) + 0.5 - self.height_px / 2
        vv, uu = np.meshgrid(v, u, indexing="ij")
        d = np.stack([np.ones_like(uu), -uu / fx, -vv / fy], axis=-1).reshape(-1, 3)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def slice_bounds(self, tick_s: float) -> np.ndarray:
        """(period_ticks + 1,) ray index bounds of each tick's slice."""
        return slice_bounds(self.rays, self.period_ticks(tick_s))

    @property
    def cutoff_m(self) -> float:
        """Ray length beyond which nothing is returned [m]: max_range_m at the corners."""
        return float(self.max_range_m / self.directions()[:, 0].min())

    def ray_model(self, dirs_S: np.ndarray) -> RayModel:
        """The noise and depth gate of rays ``dirs_S`` (n, 3): sigma(z) of the depth
        z = r cos(angle to the axis), applied along the ray; the gate on z."""
        n = len(dirs_S)
        return RayModel(np.full(n, self.noise_a_m), np.full(n, self.noise_b_per_m),
                        np.full(n, self.noise_c_m), dirs_S[:, 0].copy(), self.min_range_m,
                        self.max_range_m, self.dropout)


@dataclass(frozen=True)
class RayModel:
    """Per ray (n,) of a sensor, in one form for every kind: the measured range is
    r = d + sigma N(0, 1) with sigma = a + b (w d - c)^2, and the return is kept when
    w r is within [lo, hi] and a uniform draw is >= dropout. w is 1 for a LiDAR (the
    range itself) and the cosine to the optical axis for a camera (the depth)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    w: np.ndarray
    lo: float
    hi: float
    dropout: float


def slice_bounds(n: int, slices: int) -> np.ndarray:
    """(slices + 1,) bounds splitting ``n`` items into ``slices`` runs differing by at most one."""
    return (np.arange(slices + 1) * n) // slices


DepthParams = LidarParams | DepthCameraParams


def default_depth_sensors() -> tuple[DepthParams, ...]:
    """The robot's depth sensors: the LiDAR and the front and rear depth cameras."""
    return (LidarParams(), DepthCameraParams(name="depth_front"),
            DepthCameraParams(name="depth_rear"))
