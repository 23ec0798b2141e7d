"""Reading a 2.5D grid map: height and variance under given points.

The map interface the locomotion side uses (the planner cannot import the perception
package, which sits after it): a view over named (rows, cols) layers of one geometry,
built from an :class:`~rwlink.messages.ElevationMapMsg` or handed out by the perception
map itself. Cell (i, j) is centred at ``origin_m + (i, j) * resolution_m`` in the map's
frame (the odometry frame); a query takes the cell containing each point.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from rwlink.messages import ElevationMapMsg


class GridMapView:
    """Named layers (rows, cols) over one grid: ``resolution_m``, and ``origin_m`` (2,), the
    centre of cell (0, 0) [m]. The arrays are read, never copied or written."""

    def __init__(self, resolution_m: float, origin_m: tuple[float, float],
                 layers: Mapping[str, np.ndarray]) -> None:
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise ValueError(f"resolution_m must be finite and > 0, got {resolution_m!r}")
        shapes = {np.shape(a) for a in layers.values()}
        if len(shapes) != 1 or len(next(iter(shapes))) != 2:
            raise ValueError(f"layers must be 2-D arrays of one shape, got {shapes}")
        self.resolution_m = float(resolution_m)
        self.origin_m = np.array(origin_m, dtype=np.float64)
        self.layers = dict(layers)
        self.shape: tuple[int, int] = next(iter(shapes))

    @classmethod
    def from_msg(cls, msg: ElevationMapMsg) -> GridMapView:
        return cls(msg.resolution_m, (msg.origin_m[0], msg.origin_m[1]),
                   {n: msg.layer(n) for n in msg.layers})

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(i (n,), j (n,), inside (n,)) of the cells containing points ``xy`` (n, 2) [m]
        (indices clipped into the grid where outside)."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        o = self.origin_m / self.resolution_m
        if np.allclose(o, np.round(o), rtol=0.0, atol=1e-6):
            # Cells on the lattice of the frame (as the perception maps are): the same
            # cell for a point whatever the map's current origin, ties included.
            ij = np.floor(p / self.resolution_m + 0.5) - np.round(o)
        else:
            ij = np.floor((p - self.origin_m) / self.resolution_m + 0.5)
        ij = np.where(np.isfinite(ij), ij, -1)
        rows, cols = self.shape
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < rows) & (ij[:, 1] >= 0) & (ij[:, 1] < cols)
        i = np.clip(ij[:, 0], 0, rows - 1).astype(np.int64)
        j = np.clip(ij[:, 1], 0, cols - 1).astype(np.int64)
        return i, j, inside

    def sample(self, layer: str, xy: np.ndarray) -> np.ndarray:
        """(n,) values of ``layer`` under points ``xy`` (n, 2); NaN outside the grid."""
        try:
            a = self.layers[layer]
        except KeyError:
            raise KeyError(f"no layer {layer!r}; layers: {', '.join(self.layers)}") from None
        i, j, inside = self.index(xy)
        return np.where(inside, a[i, j], np.nan).astype(np.float64)

    def height_at(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Elevation (n,) [m] and its variance (n,) [m^2] under points ``xy`` (n, 2) [m];
        NaN where the map knows nothing (unobserved, or outside)."""
        h = self.sample("elevation", xy)
        v = self.sample("variance", xy) if "variance" in self.layers else np.full(h.shape, np.nan)
        return h, np.where(np.isfinite(h), v, np.nan)

    def path_profile(self, start_xy: np.ndarray, heading_rad: float, length_m: float,
                     step_m: float | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The map along a straight path, e.g. a wheel's track ahead: from ``start_xy``
        (2,) along ``heading_rad`` for ``length_m``, every ``step_m`` (default: one cell).

        Returns (s (k,) distance along the path [m], xy (k, 2), elevation (k,),
        variance (k,)), NaN where unknown.
        """
        if not (math.isfinite(length_m) and length_m >= 0):
            raise ValueError(f"length_m must be finite and >= 0, got {length_m!r}")
        step = self.resolution_m if step_m is None else float(step_m)
        if not (math.isfinite(step) and step > 0):
            raise ValueError(f"step_m must be finite and > 0, got {step_m!r}")
        s = np.arange(int(math.floor(length_m / step + 1e-9)) + 1) * step
        d = np.array([math.cos(heading_rad), math.sin(heading_rad)])
        xy = np.asarray(start_xy, dtype=np.float64).reshape(2) + s[:, None] * d
        h, v = self.height_at(xy)
        return s, xy, h, v
