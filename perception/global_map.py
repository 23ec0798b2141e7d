"""A coarse map of everything seen so far, fed from the local map.

Coarse cells are whole blocks of local cells (the resolution an odd multiple of the local
one, so that each local cell falls in exactly one coarse cell). At each update the coarse
cells the local map covers with known cells take the local map's view: the mean elevation
of their known local cells and the least traversability (a block with one untraversable
cell is not driven through). The grid grows, in steps, to hold whatever is seen, up to
``max_cells``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rwlink.errors import ConfigError
from rwlink.messages import ElevationMapMsg

from .grid import LayeredGrid

GLOBAL_LAYERS = ("elevation", "traversability", "time")


@dataclass(frozen=True)
class GlobalMapParams:
    """resolution_m: coarse cell [m] (0.2); max_cells: bound on the grid (16 M: 800 m a
    side); grow_margin_cells: room added around the seen area when the grid grows."""

    resolution_m: float = 0.2
    max_cells: int = 1 << 24
    grow_margin_cells: int = 64

    def __post_init__(self) -> None:
        if not (isinstance(self.resolution_m, (int, float)) and math.isfinite(self.resolution_m)
                and self.resolution_m > 0):
            raise ConfigError(f"global_map.resolution_m must be > 0, got {self.resolution_m!r}")
        for f in ("max_cells", "grow_margin_cells"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"global_map.{f} must be an integer >= 1, got {v!r}")


class GlobalMap:
    def __init__(self, params: GlobalMapParams, local_resolution_m: float) -> None:
        k = params.resolution_m / local_resolution_m
        if abs(k - round(k)) > 1e-6 or round(k) % 2 == 0:
            raise ConfigError(f"global_map.resolution_m={params.resolution_m!r} must be an odd "
                              f"multiple of the local map's {local_resolution_m!r}")
        self.params = params
        self.factor = int(round(k))
        self.grid: LayeredGrid | None = None

    def _cover(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Grow the grid to hold lattice cells lo..hi (inclusive, (2,) each)."""
        g = self.grid
        if g is not None:
            s = np.array(g.start_cell)
            if (lo >= s).all() and (hi < s + np.array(g.shape)).all():
                return
            lo, hi = np.minimum(lo, s), np.maximum(hi, s + np.array(g.shape) - 1)
        m = self.params.grow_margin_cells
        lo, hi = lo - m, hi + m
        shape = (int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1))
        if shape[0] * shape[1] > self.params.max_cells:
            raise ConfigError(f"global map would need {shape[0] * shape[1]} cells, more than "
                              f"global_map.max_cells={self.params.max_cells}")
        new = LayeredGrid(self.params.resolution_m, shape, (int(lo[0]), int(lo[1])))
        for name in GLOBAL_LAYERS:
            new.add(name)
        if g is not None:
            di, dj = g.start_cell[0] - new.start_cell[0], g.start_cell[1] - new.start_cell[1]
            for name in GLOBAL_LAYERS:
                new[name][di:di + g.shape[0], dj:dj + g.shape[1]] = g[name]
        self.grid = new

    def update(self, local: LayeredGrid, stamp_s: float) -> int:
        """Take in the local grid's known cells (its ``elevation`` and ``traversability``);
        returns the number of coarse cells written."""
        h = local["elevation"]
        known = np.isfinite(h)
        if not known.any():
            return 0
        ii, jj = np.nonzero(known)
        k, half = self.factor, self.factor // 2
        K = (ii + local.start_cell[0] + half) // k
        L = (jj + local.start_cell[1] + half) // k
        self._cover(np.array([K.min(), L.min()]), np.array([K.max(), L.max()]))
        g = self.grid
        assert g is not None
        flat = (K - g.start_cell[0]) * g.shape[1] + (L - g.start_cell[1])
        cells, inv, counts = np.unique(flat, return_inverse=True, return_counts=True)
        mean_h = np.bincount(inv, h[ii, jj]) / counts
        t = local["traversability"][ii, jj]
        t = np.where(np.isfinite(t), t, np.inf)
        t_min = np.full(cells.size, np.inf)
        np.minimum.at(t_min, inv, t)
        g["elevation"].reshape(-1)[cells] = mean_h
        g["traversability"].reshape(-1)[cells] = np.where(np.isfinite(t_min), t_min, np.nan)
        g["time"].reshape(-1)[cells] = stamp_s
        return int(cells.size)

    def to_msg(self, tick: int, sim_time_s: float) -> ElevationMapMsg | None:
        if self.grid is None:
            return None
        return self.grid.to_msg(tick, sim_time_s, "global", ("elevation", "traversability"))
