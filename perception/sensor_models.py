"""The onboard side's model of its depth sensors' noise: a height variance per point.

What the perception PC believes about its sensors, kept apart from the plant's simulated
sensors (a real robot's software does not import its sensors' physics); the defaults are
the same datasheet figures.

Per point at range r along the unit ray u (map frame), with sigma_r the noise along the
ray and sigma_l across it (beam width), and sigma_att the pose's roll/pitch uncertainty
acting over the horizontal lever d from the base:

    var_z = u_z^2 sigma_r^2 + (1 - u_z^2) sigma_l^2 + d^2 sigma_att^2

(the error propagation of elevation_mapping's sensor processors, with the attitude term
for the EKF's orientation; ANYbotics' laser and structured-light models give sigma_r and
sigma_l).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rwlink.errors import ConfigError


def _nonneg(owner: str, f: str, v: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
        raise ConfigError(f"{owner}.{f} must be finite and >= 0, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class LidarNoise:
    """A LiDAR: sigma_r constant (VLP-16 +-3 cm typical, as 2 sigma), sigma_l = beam
    constant + beam_angle r (the VLP-16's beam diverges by about 3 mrad, full angle; half
    of it is taken as sigma)."""

    range_std_m: float = 0.015
    beam_constant_m: float = 0.0015
    beam_angle_rad: float = 0.0015
    max_range_m: float = 100.0
    min_range_m: float = 0.3

    def __post_init__(self) -> None:
        for f in ("range_std_m", "beam_constant_m", "beam_angle_rad", "max_range_m",
                  "min_range_m"):
            object.__setattr__(self, f, _nonneg("lidar_noise", f, getattr(self, f)))

    def sigmas(self, r: np.ndarray, axis_cos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sigma along the ray, sigma across it) [m] at ranges r (n,)."""
        return np.full(r.shape, self.range_std_m), self.beam_constant_m + self.beam_angle_rad * r


@dataclass(frozen=True)
class DepthCameraNoise:
    """A D435-like depth camera: sigma_z = a + b (z - c)^2 along the ray, sigma_l = k r
    across it (ANYbotics' ``realsense_d435`` sensor processor)."""

    a_m: float = 0.000611
    b_per_m: float = 0.003587
    c_m: float = 0.3515
    lateral_factor: float = 0.01576
    # The 4 m depth cut at the corner of the 87 x 58 deg field of view, as a range.
    max_range_m: float = 4.0 * math.hypot(1.0, math.tan(math.radians(43.5)),
                                          math.tan(math.radians(29.0)))
    min_range_m: float = 0.2

    def __post_init__(self) -> None:
        for f in ("a_m", "b_per_m", "c_m", "lateral_factor", "max_range_m", "min_range_m"):
            object.__setattr__(self, f, _nonneg("depth_camera_noise", f, getattr(self, f)))

    def sigmas(self, r: np.ndarray, axis_cos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = r * axis_cos
        return self.a_m + self.b_per_m * (z - self.c_m) ** 2, self.lateral_factor * r


SensorNoise = LidarNoise | DepthCameraNoise


def default_sensor_noise() -> dict[str, SensorNoise]:
    """The robot's depth sensors by name."""
    return {"lidar": LidarNoise(), "depth_front": DepthCameraNoise(),
            "depth_rear": DepthCameraNoise()}


def height_variance(noise: SensorNoise, points_S: np.ndarray, R_WS: np.ndarray,
                    lever_xy_m: np.ndarray, attitude_std_rad: float) -> np.ndarray:
    """(n,) height variance [m^2] of points (n, 3) in the sensor frame.

    R_WS: (n, 3, 3) or (3, 3) sensor -> map rotation per point; lever_xy_m (n,): the
    horizontal distance of each point from the base [m].
    """
    p = np.asarray(points_S, dtype=np.float64)
    r = np.linalg.norm(p, axis=1)
    u_S = p / np.maximum(r, 1e-9)[:, None]
    if np.ndim(R_WS) == 2:
        uz = u_S @ np.asarray(R_WS)[2]
    else:
        uz = np.einsum("nj,nj->n", np.asarray(R_WS)[:, 2, :], u_S)
    s_r, s_l = noise.sigmas(r, u_S[:, 0])
    uz2 = uz * uz
    return uz2 * s_r**2 + (1 - uz2) * s_l**2 + (lever_xy_m * attitude_std_rad) ** 2
