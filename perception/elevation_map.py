"""A robot-centric 2.5D elevation map with a height variance per cell.

The fusion follows ANYbotics' elevation_mapping (Fankhauser et al., 2014 and 2018), written
anew and vectorised over a batch of points (a whole scan):

* each point comes with a height variance from a range-dependent sensor model and the
  pose's attitude uncertainty (:mod:`perception.sensor_models`);
* a measurement within the Mahalanobis gate of its cell's estimate is fused as a 1-D
  Kalman update: h <- (V z + v h) / (V + v), V <- V v / (V + v). Updates of one cell by
  several points of one batch are order-free, so they are summed in information form;
* a 2.5D map keeps the highest surface: in a cell seen for the first time, the batch's
  highest point sets the reference and lower points outside its gate (the foot of a
  wall, ground under an overhang the robot passes below) are dropped; against an
  existing estimate, an outlier (a moved object, a wrong earlier estimate) is not fused
  but raises the cell's variance by ``multi_height_noise_m2``, so that repeated
  evidence is taken in after a few scans;
* points higher than ``max_height_above_base_m`` over the robot's base are overhangs
  (ceilings) and are not mapped;
* variances are clamped below at ``min_variance_m2``; a cell whose variance exceeds
  ``max_variance_m2`` is forgotten;
* as the robot moves, every cell's variance grows with the distance travelled
  (``drift_variance_per_m_m2``): the odometry frame drifts, and old cells should yield to
  new measurements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rwlink.errors import ConfigError
from rwlink.grid_map import GridMapView

from .grid import LayeredGrid

LAYERS = ("elevation", "variance", "time", "traversability", "slope", "step_height",
          "roughness")


def _pos(owner: str, field: str, value: float, zero_ok: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{owner}.{field} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not zero_ok):
        raise ConfigError(f"{owner}.{field} must be finite and {'>=' if zero_ok else '>'} 0, "
                          f"got {value!r}")
    return v


@dataclass(frozen=True)
class ElevationMapParams:
    """The local map's geometry and fusion parameters.

    Fields:
        resolution_m: cell size (0.04 m: a wheel is ~0.1 m wide).
        length_m: side of the square map around the robot (8 m: 200 x 200 cells).
        mahalanobis_threshold: gate on |z - h| / sqrt(V + v) (elevation_mapping: 2.5).
        min_variance_m2, max_variance_m2: clamp and forget bounds (elevation_mapping's
            minimum 0.003^2; the maximum here 0.1^2).
        multi_height_noise_m2: variance added per outlier (elevation_mapping: 0.003^2).
        max_height_above_base_m: points higher over the base are not mapped.
        drift_variance_per_m_m2: variance added to every cell per metre travelled.
    """

    resolution_m: float = 0.04
    length_m: float = 8.0
    mahalanobis_threshold: float = 2.5
    min_variance_m2: float = 0.003**2
    max_variance_m2: float = 0.1**2
    multi_height_noise_m2: float = 0.003**2
    max_height_above_base_m: float = 0.6
    drift_variance_per_m_m2: float = 0.01**2

    def __post_init__(self) -> None:
        o = "elevation_map"
        for f in ("resolution_m", "length_m", "mahalanobis_threshold", "min_variance_m2",
                  "max_variance_m2"):
            object.__setattr__(self, f, _pos(o, f, getattr(self, f)))
        for f in ("multi_height_noise_m2", "max_height_above_base_m",
                  "drift_variance_per_m_m2"):
            object.__setattr__(self, f, _pos(o, f, getattr(self, f), zero_ok=True))
        if self.min_variance_m2 >= self.max_variance_m2:
            raise ConfigError(f"{o}.min_variance_m2 must be < max_variance_m2")
        if self.cells > 2048:
            raise ConfigError(f"{o}: length_m / resolution_m = {self.cells} cells a side, "
                              "more than 2048")

    @property
    def cells(self) -> int:
        """Cells along a side."""
        return int(round(self.length_m / self.resolution_m))


@dataclass(frozen=True)
class FusionStats:
    """What one batch did: points fused, dropped (outside the map or above the overhang
    height), rejected by the gate, and cells started."""

    fused: int = 0
    outside: int = 0
    overhang: int = 0
    rejected: int = 0
    new_cells: int = 0


class ElevationMap:
    """The local elevation map: one :class:`~perception.grid.LayeredGrid` with the layers
    :data:`LAYERS` (elevation [m], variance [m^2], time of the last fusion [s] and the
    traversability layers, see :mod:`perception.traversability`)."""

    def __init__(self, params: ElevationMapParams = ElevationMapParams(),
                 centre_xy: tuple[float, float] = (0.0, 0.0)) -> None:
        self.params = params
        n = params.cells
        self.grid = LayeredGrid(params.resolution_m, (n, n))
        for name in LAYERS:
            self.grid.add(name, math.nan)
        self.grid.move_to(centre_xy)
        self._travelled_from: np.ndarray | None = None

    def __getitem__(self, layer: str) -> np.ndarray:
        return self.grid[layer]

    def move(self, base_pos: np.ndarray) -> None:
        """Follow the robot to ``base_pos`` (3,) [m]: re-centre on it (whole cells) and let
        every variance grow with the distance travelled since the last call."""
        p = np.asarray(base_pos, dtype=np.float64)
        if self._travelled_from is not None and self.params.drift_variance_per_m_m2 > 0:
            d = float(np.linalg.norm(p[:2] - self._travelled_from[:2]))
            if d > 0:
                v = self.grid["variance"]
                v += self.params.drift_variance_per_m_m2 * d
                self._forget()
        self._travelled_from = p.copy()
        self.grid.move_to((float(p[0]), float(p[1])))

    def _forget(self) -> None:
        v = self.grid["variance"]
        bad = v > self.params.max_variance_m2
        if bad.any():
            for name in LAYERS:
                self.grid[name][bad] = math.nan

    def fuse(self, points: np.ndarray, variances: np.ndarray, stamp_s: float,
             base_z_m: float | None = None) -> FusionStats:
        """Fuse points (n, 3) [m] of the odometry frame with height variances (n,) [m^2]
        measured at ``stamp_s``. ``base_z_m``: the base height, for the overhang cut.
        Points with a non-finite coordinate or variance must have been filtered."""
        p = self.params
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        var = np.asarray(variances, dtype=np.float64).reshape(-1)
        if var.shape[0] != pts.shape[0]:
            raise ValueError(f"{pts.shape[0]} points but {var.shape[0]} variances")
        n0 = pts.shape[0]
        overhang = 0
        if base_z_m is not None:
            low = pts[:, 2] <= base_z_m + p.max_height_above_base_m
            overhang = int(n0 - low.sum())
            pts, var = pts[low], var[low]
        flat, inside = self.grid.flat_index(pts[:, :2])
        outside = int((~inside).sum())
        f, z, v = flat[inside], pts[inside, 2], np.maximum(var[inside], p.min_variance_m2)
        if f.size == 0:
            return FusionStats(0, outside, overhang, 0, 0)
        H = self.grid["elevation"].reshape(-1)
        V = self.grid["variance"].reshape(-1)
        T = self.grid["time"].reshape(-1)
        # Points sorted by cell, then height: each cell's run ends with its highest point.
        order = np.lexsort((z, f))
        f, z, v = f[order], z[order], v[order]
        start = np.r_[True, f[1:] != f[:-1]]
        run = np.cumsum(start) - 1
        last = np.r_[start[1:], True]
        cells = f[last]
        h0, V0 = H[cells], V[cells]
        known = np.isfinite(h0) & np.isfinite(V0)
        ref_h = np.where(known, h0, z[last])
        ref_V = np.where(known, V0, v[last])
        dz = z - ref_h[run]
        gate = np.abs(dz) <= p.mahalanobis_threshold * np.sqrt(ref_V[run] + v)
        w = np.where(gate, 1.0 / v, 0.0)
        sw = np.bincount(run, w, minlength=cells.size)
        swz = np.bincount(run, w * z, minlength=cells.size)
        prior_w = np.where(known, 1.0 / ref_V, 0.0)
        upd = sw > 0
        new_V = 1.0 / (prior_w + sw)
        new_h = (prior_w * ref_h + swz) * new_V
        c = cells[upd]
        H[c] = new_h[upd]
        V[c] = np.maximum(new_V[upd], p.min_variance_m2)
        T[c] = stamp_s
        # Outliers against an existing estimate make it less certain.
        out_known = np.bincount(run, (~gate) & known[run], minlength=cells.size)
        inflate = out_known > 0
        if p.multi_height_noise_m2 > 0 and inflate.any():
            V[cells[inflate]] += p.multi_height_noise_m2 * out_known[inflate]
            self._forget()
        return FusionStats(int(gate.sum()), outside, overhang, int((~gate).sum()),
                           int((upd & ~known).sum()))

    def view(self) -> GridMapView:
        """The map interface for locomotion over this map's layers (shared arrays)."""
        return self.grid.view()
