"""One grid, many layers: the geometry every map layer shares.

Cells lie on a fixed lattice of the odometry frame: cell (i, j) of a grid whose first cell
is lattice cell (i0, j0) is centred at ((i0 + i) r, (j0 + j) r), r the resolution. Moving
the grid shifts it by whole cells, so a cell keeps its place in the world and its value
in every layer (``grid_map``'s move, done by copying instead of a circular buffer).
"""

from __future__ import annotations

import math

import numpy as np

from rwlink.errors import ConfigError
from rwlink.grid_map import GridMapView
from rwlink.messages import ElevationMapMsg


class LayeredGrid:
    """Named float64 layers of shape (rows, cols) over one geometry.

    Args:
        resolution_m: cell size [m]. shape: (rows, cols); rows along x, columns along y.
        start_cell: lattice index (i0, j0) of cell (0, 0).
    """

    def __init__(self, resolution_m: float, shape: tuple[int, int],
                 start_cell: tuple[int, int] = (0, 0)) -> None:
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise ConfigError(f"grid resolution_m must be finite and > 0, got {resolution_m!r}")
        rows, cols = (int(n) for n in shape)
        if rows < 1 or cols < 1:
            raise ConfigError(f"grid shape must be positive, got {shape!r}")
        self.resolution_m = float(resolution_m)
        self.shape = (rows, cols)
        self.start_cell = (int(start_cell[0]), int(start_cell[1]))
        self._layers: dict[str, np.ndarray] = {}
        self._fill: dict[str, float] = {}

    # -- layers ---------------------------------------------------------------
    def add(self, name: str, fill: float = math.nan) -> np.ndarray:
        """Add layer ``name`` filled with ``fill`` (also what moved-in cells get)."""
        if name in self._layers:
            raise ConfigError(f"layer {name!r} exists; layers: {', '.join(self._layers)}")
        self._layers[name] = np.full(self.shape, fill, dtype=np.float64)
        self._fill[name] = float(fill)
        return self._layers[name]

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._layers[name]
        except KeyError:
            raise KeyError(f"no layer {name!r}; layers: {', '.join(self._layers)}") from None

    def __contains__(self, name: str) -> bool:
        return name in self._layers

    @property
    def layers(self) -> tuple[str, ...]:
        return tuple(self._layers)

    # -- geometry ------------------------------------------------------------
    @property
    def origin_m(self) -> tuple[float, float]:
        """Centre of cell (0, 0) [m]."""
        return (self.start_cell[0] * self.resolution_m, self.start_cell[1] * self.resolution_m)

    @property
    def centre_m(self) -> tuple[float, float]:
        """Centre of the grid [m] (of its middle cell for odd sizes)."""
        r = self.resolution_m
        return ((self.start_cell[0] + (self.shape[0] - 1) / 2) * r,
                (self.start_cell[1] + (self.shape[1] - 1) / 2) * r)

    def lattice_cell(self, xy: np.ndarray) -> np.ndarray:
        """(n, 2) int64 lattice indices of the cells containing points ``xy`` (n, 2) [m]."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return np.floor(p / self.resolution_m + 0.5).astype(np.int64)

    def flat_index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(flat index (n,), inside (n,)) of points ``xy`` (n, 2) [m]; flat indices of
        points outside are 0 (mask them with ``inside``). Non-finite points are outside."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        f = np.floor(p / self.resolution_m + 0.5)
        ok = np.isfinite(f).all(axis=1)
        f = np.where(ok[:, None], f, 0.0)
        i = f[:, 0].astype(np.int64) - self.start_cell[0]
        j = f[:, 1].astype(np.int64) - self.start_cell[1]
        rows, cols = self.shape
        inside = ok & (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
        return np.where(inside, i * cols + j, 0), inside

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x (rows,) and y (cols,) of the cell centres [m]."""
        r = self.resolution_m
        return ((self.start_cell[0] + np.arange(self.shape[0])) * r,
                (self.start_cell[1] + np.arange(self.shape[1])) * r)

    def move_to(self, centre_xy: tuple[float, float]) -> tuple[int, int]:
        """Shift the grid by whole cells so that its centre is the lattice cell nearest
        ``centre_xy``; cells that stay keep their values, cells moved in get each layer's
        fill. Returns the shift (di, dj) in cells."""
        rows, cols = self.shape
        c = self.lattice_cell(np.array(centre_xy))[0]
        new = (int(c[0]) - (rows - 1) // 2, int(c[1]) - (cols - 1) // 2)
        di, dj = new[0] - self.start_cell[0], new[1] - self.start_cell[1]
        if di == 0 and dj == 0:
            return 0, 0
        for name, a in self._layers.items():
            out = np.full_like(a, self._fill[name])
            # Destination rows/cols of the cells both grids hold.
            src_i = slice(max(di, 0), rows + min(di, 0))
            dst_i = slice(max(-di, 0), rows + min(-di, 0))
            src_j = slice(max(dj, 0), cols + min(dj, 0))
            dst_j = slice(max(-dj, 0), cols + min(-dj, 0))
            if abs(di) < rows and abs(dj) < cols:
                out[dst_i, dst_j] = a[src_i, src_j]
            self._layers[name] = out
        self.start_cell = new
        return di, dj

    # -- reading -------------------------------------------------------------
    def view(self, layers: tuple[str, ...] | None = None) -> GridMapView:
        """A query view over ``layers`` (default all), sharing the arrays."""
        names = self.layers if layers is None else layers
        return GridMapView(self.resolution_m, self.origin_m, {n: self[n] for n in names})

    def to_msg(self, tick: int, sim_time_s: float, kind: str,
               layers: tuple[str, ...] | None = None) -> ElevationMapMsg:
        names = self.layers if layers is None else layers
        return ElevationMapMsg.from_layers(tick, sim_time_s, kind, self.resolution_m,
                                           self.origin_m, {n: self[n] for n in names})
