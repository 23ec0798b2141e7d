"""The perception PC's pure core: scans and EKF poses in, maps and artifacts out.

``PerceptionCore.step(inputs) -> outputs`` with time in the inputs (never the wall clock):

1. the EKF's base poses (``LocomotionState``) go into a pose buffer, and the local map
   follows the newest one;
2. each depth scan is fused once the buffer covers all its slices: every slice's points
   are placed with the pose interpolated at the slice's time and the sensor's mount
   (``robot_model.sensor_mounts``); points that are not finite or outside the sensor's
   range are dropped and counted; a scan older than the pose buffer is dropped and
   counted;
3. each camera frame's raw detections are placed the same way and fed to the tracker;
4. at their periods: the local map (elevation, variance, traversability; 5 Hz), the
   coarse global map, and the confirmed artifacts (also as soon as one is confirmed).

Ground truth is never an input: the map lives in the EKF's odometry frame.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot_model.sensor_mounts import MOUNTS, SensorMount
from rwlink.errors import ConfigError
from rwlink.messages import (
    ArtifactDetections,
    ArtifactReport,
    DepthScan,
    ElevationMapMsg,
    LocomotionState,
)

from .elevation_map import ElevationMap, ElevationMapParams
from .global_map import GlobalMap, GlobalMapParams
from .pose_buffer import PoseBuffer
from .sensor_models import SensorNoise, default_sensor_noise, height_variance
from .tracker import ArtifactTracker, TrackerParams
from .traversability import TraversabilityParams, traversability

LOCAL_MAP_LAYERS = ("elevation", "variance", "traversability")


@dataclass(frozen=True)
class PerceptionConfig:
    """The perception core's configuration.

    Fields:
        map, traversability, global_map, tracker: the parts' records.
        sensors: onboard noise model per depth sensor name (each needs a mount).
        attitude_std_rad: the EKF's roll/pitch uncertainty taken for every pose (the
            pose messages carry no covariance); 0.2 deg.
        local_map_period_s: 0.2 (5 Hz); global_map_period_s: 2.0; report_period_s: 1.0.
        pose_history_s: poses kept for interpolation; max_pending_scans: scans waiting
            for poses before the oldest is dropped.
    """

    map: ElevationMapParams = ElevationMapParams()
    traversability: TraversabilityParams = TraversabilityParams()
    global_map: GlobalMapParams = GlobalMapParams()
    tracker: TrackerParams = TrackerParams()
    sensors: dict[str, SensorNoise] = field(default_factory=default_sensor_noise)
    attitude_std_rad: float = math.radians(0.2)
    local_map_period_s: float = 0.2
    global_map_period_s: float = 2.0
    report_period_s: float = 1.0
    pose_history_s: float = 2.0
    max_pending_scans: int = 16

    def __post_init__(self) -> None:
        for name in self.sensors:
            if name not in MOUNTS:
                raise ConfigError(f"perception.sensors: {name!r} has no mount; valid sensors: "
                                  f"{', '.join(MOUNTS)}")
        for f in ("local_map_period_s", "global_map_period_s", "report_period_s",
                  "pose_history_s"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"perception.{f} must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.attitude_std_rad) and self.attitude_std_rad >= 0):
            raise ConfigError(f"perception.attitude_std_rad must be >= 0, "
                              f"got {self.attitude_std_rad!r}")
        if isinstance(self.max_pending_scans, bool) or not isinstance(self.max_pending_scans, int) \
                or self.max_pending_scans < 1:
            raise ConfigError("perception.max_pending_scans must be an integer >= 1")


@dataclass(frozen=True)
class PerceptionInputs:
    """What arrived since the last step, and the time now (tick, sim time [s])."""

    tick: int
    sim_time_s: float
    poses: tuple[LocomotionState, ...] = ()
    scans: tuple[DepthScan, ...] = ()
    detections: tuple[ArtifactDetections, ...] = ()


@dataclass(frozen=True)
class PerceptionOutputs:
    """What is due now (None: nothing to publish)."""

    local_map: ElevationMapMsg | None = None
    global_map: ElevationMapMsg | None = None
    artifacts: ArtifactReport | None = None


@dataclass
class PerceptionCounters:
    poses: int = 0
    poses_rejected: int = 0
    scans_fused: int = 0
    scans_dropped_no_pose: int = 0
    scans_dropped_unknown_sensor: int = 0
    scans_dropped_queue: int = 0
    points_in: int = 0
    points_nonfinite: int = 0
    points_out_of_range: int = 0
    points_outside_map: int = 0
    points_overhang: int = 0
    points_fused: int = 0
    points_rejected: int = 0
    detection_frames: int = 0
    detection_frames_dropped: int = 0


class _Periodic:
    def __init__(self, period_s: float) -> None:
        self.period_s, self.next_s = period_s, -math.inf

    def due(self, t_s: float) -> bool:
        if t_s + 1e-9 < self.next_s:
            return False
        self.next_s = (math.floor(t_s / self.period_s + 1e-9) + 1) * self.period_s
        return True


class PerceptionCore:
    def __init__(self, config: PerceptionConfig = PerceptionConfig()) -> None:
        self.config = config
        self.map = ElevationMap(config.map)
        self.global_map = GlobalMap(config.global_map, config.map.resolution_m)
        self.tracker = ArtifactTracker(config.tracker)
        self.poses = PoseBuffer(config.pose_history_s)
        self.counters = PerceptionCounters()
        self._scans: deque[DepthScan] = deque()
        self._frames: deque[ArtifactDetections] = deque()
        self._mount_arrays: dict[str, tuple[np.ndarray, np.ndarray]] = {
            n: (np.array(m.pos_B_m), m.R_BS) for n, m in MOUNTS.items()}
        self._local = _Periodic(config.local_map_period_s)
        self._global = _Periodic(config.global_map_period_s)
        self._report = _Periodic(config.report_period_s)

    # -- the step ----------------------------------------------------------------
    def step(self, inputs: PerceptionInputs) -> PerceptionOutputs:
        c = self.counters
        for s in inputs.poses:
            if self.poses.add(s.sim_time_s, np.array(s.est_pos_m), np.array(s.est_quat_wxyz)):
                c.poses += 1
            else:
                c.poses_rejected += 1
        if len(self.poses):
            self.map.move(self.poses.latest()[1])
        self._scans.extend(inputs.scans)
        while len(self._scans) > self.config.max_pending_scans:
            self._scans.popleft()
            c.scans_dropped_queue += 1
        self._frames.extend(inputs.detections)
        while len(self._frames) > 4 * self.config.max_pending_scans:
            self._frames.popleft()
            c.detection_frames_dropped += 1
        self._scans = deque(s for s in self._scans if not self.fuse_scan(s))
        confirmed = False
        kept: deque[ArtifactDetections] = deque()
        for f in self._frames:
            done, new = self._try_frame(f)
            confirmed |= new
            if not done:
                kept.append(f)
        self._frames = kept
        self.tracker.expire(inputs.sim_time_s)
        return self._publish(inputs.tick, inputs.sim_time_s, confirmed)

    def _publish(self, tick: int, t_s: float, confirmed: bool) -> PerceptionOutputs:
        local = glob = report = None
        if self._local.due(t_s):
            self.update_traversability()
            local = self.map.grid.to_msg(tick, t_s, "local", LOCAL_MAP_LAYERS)
        if self._global.due(t_s):
            self.update_traversability()
            self.global_map.update(self.map.grid, t_s)
            glob = self.global_map.to_msg(tick, t_s)
        if self._report.due(t_s) or confirmed:
            report = ArtifactReport(tick, t_s, [tr.to_msg() for tr in self.tracker.confirmed])
        return PerceptionOutputs(local, glob, report)

    def update_traversability(self) -> None:
        """Recompute the traversability layers from the elevation layer."""
        g = self.map.grid
        tr = traversability(g["elevation"], g.resolution_m, self.config.traversability)
        g["traversability"][:] = tr.traversability
        g["slope"][:] = tr.slope_rad
        g["step_height"][:] = tr.step_height_m
        g["roughness"][:] = tr.roughness_m

    # -- scans -----------------------------------------------------------------
    def _mount(self, name: str) -> tuple[SensorMount, np.ndarray, np.ndarray] | None:
        m = MOUNTS.get(name)
        if m is None:
            return None
        p, R = self._mount_arrays[name]
        return m, p, R

    def fuse_scan(self, scan: DepthScan) -> bool:
        """Fuse ``scan`` if the poses cover its slices; True when it is done with (fused, or
        dropped and counted), False while it waits for poses."""
        c = self.counters
        noise = self.config.sensors.get(scan.sensor)
        mnt = self._mount(scan.sensor)
        if noise is None or mnt is None:
            c.scans_dropped_unknown_sensor += 1
            return True
        t = scan.slice_times_s()
        if t[0] < self.poses.oldest_time_s:
            c.scans_dropped_no_pose += 1
            return True
        if t[-1] > self.poses.latest_time_s:
            return False
        _, p_BS, R_BS = mnt
        pts = scan.points().astype(np.float64)
        sl = scan.point_slices()
        c.points_in += pts.shape[0]
        finite = np.isfinite(pts).all(axis=1)
        r = np.linalg.norm(np.where(finite[:, None], pts, 0.0), axis=1)
        ok = finite & (r >= noise.min_range_m) & (r <= noise.max_range_m)
        c.points_nonfinite += int((~finite).sum())
        c.points_out_of_range += int((finite & ~ok).sum())
        pts, sl = pts[ok], sl[ok]
        pos_B, R_WB, _ = self.poses.interpolate(t)
        R_WS = R_WB @ R_BS  # (k, 3, 3)
        o_W = pos_B + R_WB @ p_BS
        P = np.einsum("nij,nj->ni", R_WS[sl], pts) + o_W[sl]
        base = pos_B[sl]
        lever = np.hypot(P[:, 0] - base[:, 0], P[:, 1] - base[:, 1])
        var = height_variance(noise, pts, R_WS[sl], lever, self.config.attitude_std_rad)
        st = self.map.fuse(P, var, float(t[-1]), base_z_m=base[:, 2])
        c.points_outside_map += st.outside
        c.points_overhang += st.overhang
        c.points_fused += st.fused
        c.points_rejected += st.rejected
        c.scans_fused += 1
        return True

    # -- detections ----------------------------------------------------------------
    def _try_frame(self, f: ArtifactDetections) -> tuple[bool, bool]:
        """(done with it, it confirmed a track)."""
        c = self.counters
        mnt = self._mount(f.sensor)
        if mnt is None or f.sim_time_s < self.poses.oldest_time_s:
            c.detection_frames_dropped += 1
            return True, False
        if f.sim_time_s > self.poses.latest_time_s:
            return False, False
        c.detection_frames += 1
        if not f.detections:
            return True, False
        _, p_BS, R_BS = mnt
        pos_B, R_WB, _ = self.poses.interpolate(np.array([f.sim_time_s]))
        R_WS, o_W = R_WB[0] @ R_BS, pos_B[0] + R_WB[0] @ p_BS
        p_S = np.array([d.position_S_m for d in f.detections])
        P = p_S @ R_WS.T + o_W
        rng_m = np.linalg.norm(p_S, axis=1)
        cov = np.stack([self.tracker.detection_covariance(float(r), self.config.attitude_std_rad)
                        for r in rng_m])
        new = self.tracker.update(f.sim_time_s, [d.artifact_class for d in f.detections], P,
                                  cov, np.array([d.score for d in f.detections]))
        return True, bool(new)

    # -- reading -----------------------------------------------------------------
    def stats(self) -> dict[str, Any]:
        """Counters of the core and the tracker, for the node's report."""
        t = self.tracker.stats
        return {**vars(self.counters), "pending_scans": len(self._scans),
                "artifact_detections": t.detections, "artifact_tracks_started": t.tracks_started,
                "artifact_tracks_dropped": t.tracks_dropped, "artifacts_confirmed": t.confirmed}
