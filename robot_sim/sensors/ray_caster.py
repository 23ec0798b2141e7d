"""Depth sensors cast with MuJoCo's batched ray casting, slice by slice over a scan period.

Each plant tick casts one slice of each sensor's pattern (``mujoco.mj_multiRay``: one
origin, many directions) from the sensor's pose at that tick, so every tick carries about
the same number of rays instead of one tick a whole revolution. A scan is published when
its last slice is cast, with each slice's sim time: the points of a slice are in the
sensor frame at that time.

Only geoms of the terrain group are seen (terrain elements and artifacts); the robot's own
geoms are not in that group, so no ray stops on the robot.

The sensors of one :class:`DepthBank` are cast separately (one origin each) and then take
their noise, dropouts and range gates together, as one array over the tick's rays: per
ray the same arithmetic, with a tenth of the array operations (per-call overhead, not
the arithmetic, is what costs at a few hundred rays). Per tick the bank draws, from its
generator, one standard normal (range noise) and one uniform (dropout) per ray of the
tick, hit or not: the draws do not depend on what was hit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from robot_model.sensor_mounts import SensorMount, mount
from robot_sim.terrain.build import TERRAIN_GROUP
from rwlink.errors import ConfigError
from rwlink.messages import DepthScan

from . import _common as c
from .depth_params import DepthParams

#: mjvOption-style group mask: only the terrain group is cast against.
RAY_GEOMGROUP = np.array([g == TERRAIN_GROUP for g in range(6)], dtype=np.uint8)
#: Longest cycle of slice combinations a bank precomputes (the lcm of the periods).
_MAX_CYCLE_TICKS = 4000


def base_pose(data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """The base's position (3,) W and rotation B -> W (3, 3) from the free joint's qpos:
    the state at the tick, not the kinematics of the last substep's start."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, data.qpos[3:7])
    return data.qpos[0:3].copy(), R.reshape(3, 3)


class DepthSensor:
    """One sensor's static part (pattern, slices, mount, ray model) and its scan in progress.

    Args:
        params: the sensor's record. tick_s: the plant tick [s] (the period must be a
            whole number of ticks). sensor_mount: where it sits (default: the shared
            mount of ``params.name``). phase_ticks: the tick (mod the period) of a scan's
            first slice, so that sensors of one period finish on different ticks.
    """

    def __init__(self, params: DepthParams, tick_s: float,
                 sensor_mount: SensorMount | None = None, phase_ticks: int = 0) -> None:
        self.params = params
        self.mount = sensor_mount or mount(params.name)
        self.pos_BS, self.R_BS = np.array(self.mount.pos_B_m), self.mount.R_BS
        self.tick_s = float(tick_s)
        self.dirs_S = np.ascontiguousarray(params.directions())
        self.bounds = params.slice_bounds(self.tick_s)
        self.period_ticks = len(self.bounds) - 1
        self.phase_ticks = int(phase_ticks) % self.period_ticks
        self.cutoff_m = params.cutoff_m
        self.model = params.ray_model(self.dirs_S)
        self.seq = 0
        self._active = False
        self._points: list[np.ndarray] = []
        self._times: list[float] = []

    @property
    def rays(self) -> int:
        return self.dirs_S.shape[0]

    def slice_of(self, tick: int) -> int:
        """The slice cast at ``tick`` (slice 0 starts a scan)."""
        return (tick - self.phase_ticks) % self.period_ticks

    def _begin(self, k: int) -> None:
        if k == 0:
            self._active, self._points, self._times = True, [], []

    def _add(self, k: int, tick: int, points: np.ndarray) -> DepthScan | None:
        if not self._active:
            return None
        self._points.append(points)
        self._times.append(tick * self.tick_s)
        if k < self.period_ticks - 1:
            return None
        pts = np.concatenate(self._points)
        ends = np.cumsum([len(x) for x in self._points])
        scan = DepthScan.from_arrays(self.params.name, self.seq, tick, tick * self.tick_s,
                                     self.rays, np.array(self._times), ends, pts)
        self.seq += 1
        self._active, self._points, self._times = False, [], []
        return scan


class _Combo:
    """What one tick of the cycle casts: per sensor its slice, and the tick's rays of all
    sensors as one array each (directions in S, ray model)."""

    def __init__(self, sensors: Sequence[DepthSensor], tick: int) -> None:
        self.k = [s.slice_of(tick) for s in sensors]
        spans = [(int(s.bounds[k]), int(s.bounds[k + 1])) for s, k in zip(sensors, self.k,
                                                                        strict=True)]
        sizes = [b - a for a, b in spans]
        self.offsets = np.r_[0, np.cumsum(sizes)].astype(np.int64)
        self.n = int(self.offsets[-1])
        self.dirs = [np.ascontiguousarray(s.dirs_S[a:b]) for s, (a, b) in zip(sensors, spans,
                                                                            strict=True)]
        self.dirs_all = np.concatenate(self.dirs) if self.n else np.zeros((0, 3))

        pairs = list(zip(sensors, spans, strict=True))
        # Per-ray fields sliced, per-sensor scalars repeated over the sensor's rays.
        self.a, self.b, self.c, self.w = (
            np.concatenate([getattr(s.model, f)[a:b] for s, (a, b) in pairs])
            for f in ("a", "b", "c", "w"))
        self.lo, self.hi, self.drop = (
            np.concatenate([np.full(b - a, getattr(s.model, f)) for s, (a, b) in pairs])
            for f in ("lo", "hi", "dropout"))


class DepthBank:
    """Depth sensors cast together each tick from a compiled model.

    Args:
        model: the plant's model (its static geoms). params: the sensors' records.
        tick_s: the plant tick [s]. rng: the bank's generator.
        mounts: per sensor (default: each sensor's shared mount).
        phases: per sensor the tick of its first slice (default: staggered over the
            period, so that the scans end on different ticks).
    """

    def __init__(self, model: mujoco.MjModel, params: Sequence[DepthParams], tick_s: float,
                 rng: np.random.Generator, mounts: Sequence[SensorMount | None] | None = None,
                 phases: Sequence[int] | None = None) -> None:
        self.model = model
        self._rng = c.check_rng(rng)
        n = len(params)
        mounts = list(mounts) if mounts is not None else [None] * n
        if phases is None:
            phases = [i * p.period_ticks(tick_s) // n for i, p in enumerate(params)]
        if not (len(mounts) == len(phases) == n):
            raise ConfigError("depth bank: one mount and one phase per sensor")
        self.sensors = tuple(DepthSensor(p, tick_s, m, ph)
                             for p, m, ph in zip(params, mounts, phases, strict=True))
        cycle = math.lcm(*(s.period_ticks for s in self.sensors)) if n else 1
        if cycle > _MAX_CYCLE_TICKS:
            raise ConfigError(f"depth sensors' periods repeat only every {cycle} ticks; keep "
                              f"them within {_MAX_CYCLE_TICKS} (rates dividing each other)")
        self._combos = [_Combo(self.sensors, t) for t in range(cycle)]
        width = max((cb.n for cb in self._combos), default=0)
        self._geomid = np.empty(width, dtype=np.int32)
        self._dist = np.empty(width, dtype=np.float64)
        self._vec = np.empty((width, 3))

    @property
    def rays_per_tick(self) -> int:
        """The most rays a tick casts."""
        return int(self._geomid.shape[0])

    def rays_by_tick(self) -> np.ndarray:
        """(cycle,) the rays cast at each tick of the cycle of slices."""
        return np.array([cb.n for cb in self._combos])

    def step(self, data: mujoco.MjData, tick: int,
             base: tuple[np.ndarray, np.ndarray] | None = None) -> list[DepthScan]:
        """Cast the slices of ``tick`` (sim time ``tick * tick_s``) from the base pose in
        ``data`` (or ``base``, its :func:`base_pose`); the scans this tick completed. A
        scan whose first slice was not cast (started mid-period) is not published."""
        cb = self._combos[tick % len(self._combos)]
        m = cb.n
        z = self._rng.standard_normal(m)
        u = self._rng.random(m)
        for s, k in zip(self.sensors, cb.k, strict=True):
            s._begin(k)
        if not any(s._active for s in self.sensors):
            return []
        pos_W, R_WB = base if base is not None else base_pose(data)
        geomid, dist = self._geomid[:m], self._dist[:m]
        for i, s in enumerate(self.sensors):
            a, b = int(cb.offsets[i]), int(cb.offsets[i + 1])
            if b == a:
                continue
            if not s._active:
                geomid[a:b] = -1
                continue
            origin, R_WS = pos_W + R_WB @ s.pos_BS, R_WB @ s.R_BS
            vec = np.matmul(cb.dirs[i], R_WS.T, out=self._vec[a:b])
            mujoco.mj_multiRay(self.model, data, origin, vec.reshape(-1), RAY_GEOMGROUP, 1, -1,
                               geomid[a:b], dist[a:b], None, b - a, s.cutoff_m)
        depth = cb.w * dist
        r = dist + (cb.a + cb.b * (depth - cb.c) ** 2) * z
        depth_meas = cb.w * r
        ok = np.flatnonzero((geomid >= 0) & (u >= cb.drop) & (depth_meas >= cb.lo)
                            & (depth_meas <= cb.hi))
        pts = cb.dirs_all[ok] * r[ok, None]
        cuts = np.searchsorted(ok, cb.offsets)
        out = []
        for i, (s, k) in enumerate(zip(self.sensors, cb.k, strict=True)):
            scan = s._add(k, tick, pts[cuts[i]:cuts[i + 1]])
            if scan is not None:
                out.append(scan)
        return out
