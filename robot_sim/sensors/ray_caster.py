"""Depth sensors cast with MuJoCo's batched ray casting, slice by slice over a scan period.

Each plant tick casts one slice of each sensor's pattern (``mujoco.mj_multiRay``: one
origin, many directions) from the sensor's pose at that tick, so every tick carries about
the same number of rays instead of one tick a whole revolution. A scan is published when
its last slice is cast, with each slice's sim time: the points of a slice are in the
sensor frame at that time.

Only geoms of the terrain group are seen (terrain elements and artifacts); the robot's own
geoms are not in that group, so no ray stops on the robot.

Per slice the sensor draws, from its own generator, one standard normal (range noise) and
one uniform (dropout) per ray, hit or not: the draws do not depend on what was hit.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robot_model.sensor_mounts import SensorMount, mount
from robot_sim.terrain.build import TERRAIN_GROUP
from rwlink.messages import DepthScan

from . import _common as c
from .depth_params import DepthParams

#: mjvOption-style group mask: only the terrain group is cast against.
RAY_GEOMGROUP = np.array([g == TERRAIN_GROUP for g in range(6)], dtype=np.uint8)


def base_pose(data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """The base's position (3,) W and rotation B -> W (3, 3) from the free joint's qpos:
    the state at the tick, not the kinematics of the last substep's start."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, data.qpos[3:7])
    return data.qpos[0:3].copy(), R.reshape(3, 3)


class DepthSensor:
    """One depth sensor: its pattern, its slices and its noise, cast from a compiled model.

    Args:
        model: the plant's model (its static geoms).
        params: the sensor's record (:class:`~.depth_params.LidarParams` or
            :class:`~.depth_params.DepthCameraParams`).
        tick_s: the plant tick [s]; the period must be a whole number of ticks.
        rng: the sensor's own generator.
        sensor_mount: where it sits (default: the shared mount of ``params.name``).
        phase_ticks: the tick (mod the period) of a scan's first slice, so that sensors
            of one period can finish their scans on different ticks.
    """

    def __init__(self, model: mujoco.MjModel, params: DepthParams, tick_s: float,
                 rng: np.random.Generator, sensor_mount: SensorMount | None = None,
                 phase_ticks: int = 0) -> None:
        self.model, self.params = model, params
        self.mount = sensor_mount or mount(params.name)
        self._pos_BS, self._R_BS = np.array(self.mount.pos_B_m), self.mount.R_BS
        self.tick_s = float(tick_s)
        self._rng = c.check_rng(rng)
        self.dirs_S = np.ascontiguousarray(params.directions())
        self.bounds = params.slice_bounds(self.tick_s)
        self.period_ticks = len(self.bounds) - 1
        self.phase_ticks = int(phase_ticks) % self.period_ticks
        self._cutoff = params.cutoff_m
        width = int(np.diff(self.bounds).max())
        self._geomid = np.empty(width, dtype=np.int32)
        self._dist = np.empty(width, dtype=np.float64)
        self._vec = np.empty((width, 3))
        self._slices = [np.ascontiguousarray(self.dirs_S[a:b])
                        for a, b in zip(self.bounds[:-1], self.bounds[1:], strict=True)]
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

    def cast(self, data: mujoco.MjData, tick: int,
             base: tuple[np.ndarray, np.ndarray] | None = None) -> DepthScan | None:
        """Cast the slice of ``tick`` (sim time ``tick * tick_s``) from the base pose in
        ``data`` (or ``base``, its :func:`base_pose`, when the caller has it); the
        completed scan when this was its last slice, else None. A scan whose first slice
        was not cast (the sensor started mid-period) is not published."""
        k = self.slice_of(tick)
        if k == 0:
            self._active, self._points, self._times = True, [], []
        # The draws are taken every tick, cast or not, so a late start changes nothing after.
        a, b = int(self.bounds[k]), int(self.bounds[k + 1])
        m = b - a
        z = self._rng.standard_normal(m)
        u = self._rng.random(m)
        if not self._active:
            return None
        pos_W, R_WB = base if base is not None else base_pose(data)
        origin, R_WS = pos_W + R_WB @ self._pos_BS, R_WB @ self._R_BS
        dirs = self._slices[k]
        vec = np.matmul(dirs, R_WS.T, out=self._vec[:m])
        geomid, dist = self._geomid[:m], self._dist[:m]
        mujoco.mj_multiRay(self.model, data, origin, vec.reshape(-1), RAY_GEOMGROUP, 1, -1,
                           geomid, dist, None, m, self._cutoff)
        p = self.params
        hit = (geomid >= 0) & (u >= p.dropout)
        r = dist + p.range_std_m(dist, dirs) * z
        ok = np.flatnonzero(hit & p.in_range(r, dirs))
        self._points.append(dirs[ok] * r[ok, None])
        self._times.append(tick * self.tick_s)
        if k < self.period_ticks - 1:
            return None
        pts = np.concatenate(self._points)
        ends = np.cumsum([len(x) for x in self._points])
        scan = DepthScan.from_arrays(p.name, self.seq, tick, tick * self.tick_s, self.rays,
                                     np.array(self._times), ends, pts)
        self.seq += 1
        self._active, self._points, self._times = False, [], []
        return scan
