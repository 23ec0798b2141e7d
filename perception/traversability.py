"""Traversability from the elevation layer: slope, step height and roughness, in [0, 1].

In the manner of the traversability filters used with elevation_mapping (Wermelinger et
al., 2016): three local measures, each against a critical value the robot cannot pass,

    t = w_s (1 - s / s_crit) + w_h (1 - h / h_crit) + w_r (1 - r / r_crit),

and t = 0 where any measure reaches its critical value. All measures ignore unknown cells
(NaN-aware box filters); t is NaN where the elevation is unknown.

* slope s: the angle of the gradient of the elevation smoothed over ``slope_window_m``;
* step h: the largest height difference within ``step_window_m`` of the lightly smoothed
  elevation (3 x 3 cells, so that cell noise does not read as steps);
* roughness r: the RMS deviation of the elevation from its smoothed surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from rwlink.errors import ConfigError


@dataclass(frozen=True)
class TraversabilityParams:
    """Critical values and weights.

    Fields:
        slope_critical_deg: 30 deg (the WBC's inclines are of 10-20 deg).
        step_critical_m: 0.20 m, the highest riser the blind step-up has climbed.
        roughness_critical_m: 0.05 m.
        weight_slope, weight_step, weight_roughness: sum to 1.
        slope_window_m, step_window_m: window sides [m]. The slope window is twice the
            step window, so that a step edge below the critical height does not read as
            a critical slope: a 0.15 m riser over 0.4 m is 21 deg.
    """

    slope_critical_deg: float = 30.0
    step_critical_m: float = 0.20
    roughness_critical_m: float = 0.05
    weight_slope: float = 0.3
    weight_step: float = 0.5
    weight_roughness: float = 0.2
    slope_window_m: float = 0.4
    step_window_m: float = 0.3

    def __post_init__(self) -> None:
        for f in ("slope_critical_deg", "step_critical_m", "roughness_critical_m",
                  "slope_window_m", "step_window_m"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise ConfigError(f"traversability.{f} must be finite and > 0, got {v!r}")
        w = (self.weight_slope, self.weight_step, self.weight_roughness)
        if min(w) < 0 or abs(sum(w) - 1.0) > 1e-9:
            raise ConfigError(f"traversability weights must be >= 0 and sum to 1, got {w}")
        if self.slope_critical_deg >= 90:
            raise ConfigError("traversability.slope_critical_deg must be < 90")


def _window(side_m: float, res_m: float) -> int:
    return max(3, 2 * int(round(side_m / res_m / 2)) + 1)


def _nan_mean(h: np.ndarray, known: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Box mean of the known cells and the fraction known, window ``size`` cells."""
    m = known.astype(np.float64)
    num = ndimage.uniform_filter(np.where(known, h, 0.0), size, mode="constant")
    den = ndimage.uniform_filter(m, size, mode="constant")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 1e-9, num / np.maximum(den, 1e-12), np.nan), den


@dataclass(frozen=True)
class Traversability:
    """The layers, (rows, cols) each: slope [rad], step height [m], roughness [m],
    traversability [0..1]; NaN where the elevation is unknown."""

    slope_rad: np.ndarray
    step_height_m: np.ndarray
    roughness_m: np.ndarray
    traversability: np.ndarray


def traversability(elevation: np.ndarray, resolution_m: float,
                   params: TraversabilityParams = TraversabilityParams()) -> Traversability:
    """The traversability layers of an elevation layer (rows, cols) [m] (NaN unknown)."""
    h = np.asarray(elevation, dtype=np.float64)
    known = np.isfinite(h)
    ws = _window(params.slope_window_m, resolution_m)
    smooth, _ = _nan_mean(h, known, ws)
    gx, gy = np.gradient(np.where(np.isfinite(smooth), smooth, 0.0), resolution_m)
    # A gradient across the edge of the known area is not a slope.
    edge = ~(ndimage.minimum_filter(np.isfinite(smooth).astype(np.uint8), 3) > 0)
    slope = np.arctan(np.hypot(gx, gy))
    slope[edge] = 0.0
    dev2, _ = _nan_mean((h - smooth) ** 2, known & np.isfinite(smooth), ws)
    rough = np.sqrt(np.maximum(dev2, 0.0))
    light, _ = _nan_mean(h, known, 3)
    lk = np.isfinite(light)
    wh = _window(params.step_window_m, resolution_m)
    hi = ndimage.maximum_filter(np.where(lk, light, -np.inf), wh, mode="constant", cval=-np.inf)
    lo = ndimage.minimum_filter(np.where(lk, light, np.inf), wh, mode="constant", cval=np.inf)
    step = np.where(np.isfinite(hi) & np.isfinite(lo), hi - lo, 0.0)
    s_r = slope / math.radians(params.slope_critical_deg)
    h_r = step / params.step_critical_m
    r_r = np.nan_to_num(rough) / params.roughness_critical_m
    t = (params.weight_slope * (1 - s_r) + params.weight_step * (1 - h_r)
         + params.weight_roughness * (1 - r_r))
    t = np.where((s_r >= 1) | (h_r >= 1) | (r_r >= 1), 0.0, np.clip(t, 0.0, 1.0))
    nan = ~known
    for a in (slope, step, rough, t):
        a[nan] = np.nan
    return Traversability(slope, step, rough, t)
