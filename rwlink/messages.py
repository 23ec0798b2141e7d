"""Typed message schemas, SI units, versioned by tag.

Every message is a frozen msgspec Struct encoded as a msgpack array whose first
element is the tag ``rw.<Name>/<version>``: a payload of another schema or
version fails to decode instead of being misread. Validation happens on decode
(lengths through annotations, finiteness and enums in ``__post_init__``).

Joint arrays have shape (16,) in the order LF, RF, LH, RH and, within a leg,
HAA, HFE, KFE, WHEEL.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import msgspec
import numpy as np

N_JOINTS = 16

Vec3 = Annotated[list[float], msgspec.Meta(min_length=3, max_length=3)]
Quat = Annotated[list[float], msgspec.Meta(min_length=4, max_length=4)]
Joints = Annotated[list[float], msgspec.Meta(min_length=N_JOINTS, max_length=N_JOINTS)]
Flags4 = Annotated[list[bool], msgspec.Meta(min_length=4, max_length=4)]
Tick = Annotated[int, msgspec.Meta(ge=0)]
Name = Annotated[str, msgspec.Meta(min_length=1, max_length=64)]


def _finite(msg: msgspec.Struct, *fields: str) -> None:
    for f in fields:
        v = getattr(msg, f)
        vals = v if isinstance(v, list) else (v,)
        if not all(math.isfinite(x) for x in vals):
            raise ValueError(f"field `{f}` of {type(msg).__name__} is not finite")


class _Msg(msgspec.Struct, array_like=True, frozen=True, tag_field="schema"):
    pass


class SensorFrame(_Msg, tag="rw.SensorFrame/1"):
    """What the robot senses at one tick (published by the plant).

    tick: plant tick k; sim_time_s = k * tick_s.
    imu_accel_mps2 (3,): specific force in the IMU frame (= base frame), m/s^2.
    imu_gyro_radps (3,): angular rate in the IMU frame, rad/s.
    joint_pos_rad (16,), joint_vel_radps (16,): encoder readings.
    joint_tau_nm (16,): joint torque measured by the drives, N m.
    """

    tick: Tick
    sim_time_s: float
    imu_accel_mps2: Vec3
    imu_gyro_radps: Vec3
    joint_pos_rad: Joints
    joint_vel_radps: Joints
    joint_tau_nm: Joints

    def __post_init__(self) -> None:
        _finite(self, "sim_time_s", "imu_accel_mps2", "imu_gyro_radps", "joint_pos_rad",
                "joint_vel_radps", "joint_tau_nm")


class JointCommand(_Msg, tag="rw.JointCommand/1"):
    """A joint-level command, as real drives take it, per joint (16,):

    tau = tau_ff_nm + kp_nm_per_rad * (q_des_rad - q) + kd_nms_per_rad * (dq_des_radps - dq),
    evaluated by the drive (or the ideal actuator) at its own rate, then clipped
    to the drive's limits.

    due_tick: the tick from which it applies; source_tick: the input it was computed from.
    """

    due_tick: Tick
    source_tick: Tick
    q_des_rad: Joints
    dq_des_radps: Joints
    tau_ff_nm: Joints
    kp_nm_per_rad: Joints
    kd_nms_per_rad: Joints

    def __post_init__(self) -> None:
        _finite(self, "q_des_rad", "dq_des_radps", "tau_ff_nm", "kp_nm_per_rad", "kd_nms_per_rad")
        if any(k < 0 for k in self.kp_nm_per_rad) or any(k < 0 for k in self.kd_nms_per_rad):
            raise ValueError("JointCommand gains must be >= 0")
        if self.due_tick < self.source_tick:
            raise ValueError("JointCommand due_tick precedes source_tick")


class TruthState(_Msg, tag="rw.TruthState/1"):
    """Ground truth of the plant at one tick (world/truth only).

    base_pos_m (3,) in W; base_quat_wxyz (4,) rotation B->W; base_linvel_mps (3,) in W;
    base_angvel_radps (3,) in B; joints (16,); wheel_contact (4,) LF, RF, LH, RH.
    """

    tick: Tick
    sim_time_s: float
    base_pos_m: Vec3
    base_quat_wxyz: Quat
    base_linvel_mps: Vec3
    base_angvel_radps: Vec3
    joint_pos_rad: Joints
    joint_vel_radps: Joints
    joint_tau_nm: Joints
    wheel_contact: Flags4

    def __post_init__(self) -> None:
        _finite(self, "sim_time_s", "base_pos_m", "base_quat_wxyz", "base_linvel_mps",
                "base_angvel_radps", "joint_pos_rad", "joint_vel_radps", "joint_tau_nm")


NodeState = Literal["starting", "ready", "running", "waiting", "done", "failed", "stopping"]


class Heartbeat(_Msg, tag="rw.Heartbeat/1"):
    """Published by every node from its main loop (never a side thread), so a
    hung loop goes silent. ``seq`` counts heartbeats; ``tick`` is the last tick
    the node handled (or -1)."""

    node: Name
    state: NodeState
    seq: Tick
    tick: int
    sim_time_s: float
    detail: str = ""

    def __post_init__(self) -> None:
        _finite(self, "sim_time_s")


class Control(_Msg, tag="rw.Control/1"):
    """Operator -> all nodes of a run."""

    command: Literal["stop"]
    reason: str = ""


SCHEMAS: tuple[type[_Msg], ...] = (SensorFrame, JointCommand, TruthState, Heartbeat, Control)


class TickAck(_Msg, tag="rw.TickAck/1"):
    """Output of a participant that only takes part in the clock (benchmarks, idle nodes)."""

    due_tick: Tick
    source_tick: Tick


Legs4 = Annotated[list[float], msgspec.Meta(min_length=4, max_length=4)]
BusName = Literal["LF", "RF", "LH", "RH"]


class ImuSample(_Msg, tag="rw.ImuSample/1"):
    """The IMU at one tick (wired to the locomotion PC, not on CAN), base frame."""

    tick: Tick
    sim_time_s: float
    accel_mps2: Vec3
    gyro_radps: Vec3

    def __post_init__(self) -> None:
        _finite(self, "sim_time_s", "accel_mps2", "gyro_radps")


class JointState(_Msg, tag="rw.JointState/1"):
    """The joints' physical state at one tick, plant -> drive emulators (the link side
    of each drive; the drives measure it with their own encoders). (16,) each."""

    tick: Tick
    sim_time_s: float
    q_rad: Joints
    dq_radps: Joints

    def __post_init__(self) -> None:
        _finite(self, "sim_time_s", "q_rad", "dq_radps")


class BusDriveOutput(_Msg, tag="rw.BusDriveOutput/1"):
    """What the 4 drives of one bus apply over tick ``due_tick`` (drive -> plant), as
    the joint-level rule tau = tau_ff + kp (q_des - q) + kd (dq_des - dq); (4,) each
    in the order HAA, HFE, KFE, WHEEL. For series-elastic drives this is the spring
    seen from the link (kp, kd = spring stiffness and damping)."""

    due_tick: Tick
    source_tick: Tick
    bus: BusName
    q_des_rad: Legs4
    dq_des_radps: Legs4
    tau_ff_nm: Legs4
    kp_nm_per_rad: Legs4
    kd_nms_per_rad: Legs4

    def __post_init__(self) -> None:
        _finite(self, "q_des_rad", "dq_des_radps", "tau_ff_nm", "kp_nm_per_rad", "kd_nms_per_rad")
        if any(k < 0 for k in self.kp_nm_per_rad) or any(k < 0 for k in self.kd_nms_per_rad):
            raise ValueError("BusDriveOutput gains must be >= 0")


class VelocityCommand(_Msg, tag="rw.VelocityCommand/1"):
    """A live driving command (teleop): forward speed along the base heading [m/s] and
    yaw rate [rad/s]. It overrides the mission's scripted command while fresh."""

    forward_mps: Annotated[float, msgspec.Meta(ge=-4.5, le=4.5)]
    yaw_rate_radps: Annotated[float, msgspec.Meta(ge=-1.5, le=1.5)]

    def __post_init__(self) -> None:
        _finite(self, "forward_mps", "yaw_rate_radps")


ControllerMode = Literal["stand", "wbc", "fallback", "user"]
Forces4x3 = Annotated[list[float], msgspec.Meta(min_length=12, max_length=12)]


class LocomotionState(_Msg, tag="rw.LocomotionState/2"):
    """What the locomotion loop believes and wants at one tick (its own estimate only).

    est_*: the EKF's base position (3,) W [m], orientation quat wxyz B->W, linear
    velocity (3,) W [m/s], angular velocity (3,) B [rad/s]; contact (4,) detected;
    contact_force_n (12,) = (4, 3) W [N] row-major per leg; terrain_normal (3,) W.
    cmd_*: the velocity command in force (scripted or teleop) [m/s, rad/s];
    ref_linvel_mps (3,) W and ref_yaw_rate_radps: the reference the WBC tracks.
    mode: stand (start-up hold), wbc, fallback (safe controller after a failed QP or
    unusable commands), user (a user's controller, ``controller.type``).
    """

    tick: Tick
    sim_time_s: float
    est_pos_m: Vec3
    est_quat_wxyz: Quat
    est_linvel_mps: Vec3
    est_angvel_radps: Vec3
    contact: Flags4
    contact_force_n: Forces4x3
    terrain_normal: Vec3
    cmd_forward_mps: float
    cmd_yaw_rate_radps: float
    ref_linvel_mps: Vec3
    ref_yaw_rate_radps: float
    mode: ControllerMode
    qp_failures: Annotated[int, msgspec.Meta(ge=0)]
    solve_ms: float
    joint_pos_rad: Joints | None = None  # the drives' joint states (the planner's input)
    joint_vel_radps: Joints | None = None

    def __post_init__(self) -> None:
        for f in ("joint_pos_rad", "joint_vel_radps"):
            if getattr(self, f) is not None:
                _finite(self, f)
        _finite(self, "sim_time_s", "est_pos_m", "est_quat_wxyz", "est_linvel_mps",
                "est_angvel_radps", "contact_force_n", "terrain_normal", "cmd_forward_mps",
                "cmd_yaw_rate_radps", "ref_linvel_mps", "ref_yaw_rate_radps", "solve_ms")


Floats = list[float]


class MpcPlanMsg(_Msg, tag="rw.MpcPlan/1"):
    """A whole-body MPC plan (planner -> locomotion loop), computed from the
    LocomotionState of ``source_tick``, to be used from ``due_tick`` on.

    Nodes at t0_s + k dt_s, k = 0..n (n intervals). Row-major flattened arrays:
    x (n+1, 24), u (n, 24), contact (n, 4), forces_W (n, 4, 3) [N], base_pos_W (n+1, 3)
    [m], base_quat_xyzw (n+1, 4), base_linvel_W (n+1, 3) [m/s], base_angvel_W (n+1, 3)
    [rad/s], com_pos_W (n+1, 3) [m], joint_pos (n+1, 16) [rad], joint_vel (n, 16)
    [rad/s], contact_vel_W (n, 4, 3) [m/s] (see motion.plan.MpcPlan); swing_apex_m: the
    swing apex per leg [m] (4 values), or empty for the MPC's nominal apex.
    """

    due_tick: Tick
    source_tick: Tick
    t0_s: float
    dt_s: Annotated[float, msgspec.Meta(gt=0.0)]
    n: Annotated[int, msgspec.Meta(ge=1, le=200)]
    status: Name
    iterations: Annotated[int, msgspec.Meta(ge=0)]
    qp_iterations: Annotated[int, msgspec.Meta(ge=0)]
    x: Floats
    u: Floats
    contact: list[bool]
    forces_W: Floats
    base_pos_W: Floats
    base_quat_xyzw: Floats
    base_linvel_W: Floats
    base_angvel_W: Floats
    com_pos_W: Floats
    joint_pos: Floats
    joint_vel: Floats
    contact_vel_W: Floats
    max_defect: float
    max_contact_vel: float
    solve_ms: float
    swing_apex_m: Floats = msgspec.field(default_factory=list)

    #: (field, values per node, nodes: "n1" = n + 1 or "n")
    LAYOUT = (("x", 24, "n1"), ("u", 24, "n"), ("contact", 4, "n"), ("forces_W", 12, "n"),
              ("base_pos_W", 3, "n1"), ("base_quat_xyzw", 4, "n1"), ("base_linvel_W", 3, "n1"),
              ("base_angvel_W", 3, "n1"), ("com_pos_W", 3, "n1"), ("joint_pos", 16, "n1"),
              ("joint_vel", 16, "n"), ("contact_vel_W", 12, "n"))

    def __post_init__(self) -> None:
        if self.due_tick < self.source_tick:
            raise ValueError("MpcPlanMsg due_tick precedes source_tick")
        for f, width, nodes in self.LAYOUT:
            want = width * (self.n + 1 if nodes == "n1" else self.n)
            if len(getattr(self, f)) != want:
                raise ValueError(f"field `{f}` of MpcPlanMsg has {len(getattr(self, f))} "
                                 f"values, expected {want}")
            if f != "contact":
                _finite(self, f)
        _finite(self, "t0_s", "dt_s", "max_defect", "max_contact_vel", "solve_ms")
        if len(self.swing_apex_m) not in (0, 4):
            raise ValueError(f"field `swing_apex_m` of MpcPlanMsg has {len(self.swing_apex_m)} "
                             "values, expected 0 or 4")
        _finite(self, "swing_apex_m")


SCHEMAS = (*SCHEMAS, TickAck, ImuSample, JointState, BusDriveOutput, VelocityCommand,
           LocomotionState, MpcPlanMsg)
SCHEMA_BY_NAME: dict[str, type[_Msg]] = {s.__name__: s for s in SCHEMAS}


# -- Perception: depth scans, artifact detections, maps -------------------------------------
#
# Bulk arrays travel as little-endian binary blobs (msgpack bin) inside the message, not as
# per-point lists: a LiDAR revolution is ~10^4 points. Their sizes are checked on decode;
# their values are not (a NaN point is the consumer's to filter and count, and one bad
# point must not cost the whole scan).

MAX_SCAN_POINTS = 1 << 20
MAX_MAP_CELLS = 1 << 22
ARTIFACT_CLASSES: tuple[str, ...] = ("backpack", "drill", "extinguisher", "phone", "rope",
                                     "helmet", "survivor", "vent", "gas", "cube")
ArtifactClass = Literal["backpack", "drill", "extinguisher", "phone", "rope", "helmet",
                        "survivor", "vent", "gas", "cube"]
Vec2 = Annotated[list[float], msgspec.Meta(min_length=2, max_length=2)]
Mat3 = Annotated[list[float], msgspec.Meta(min_length=9, max_length=9)]
Score = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
Count = Annotated[int, msgspec.Meta(ge=0)]


def _blob(msg: msgspec.Struct, field: str, itemsize: int, width: int = 1) -> int:
    """Number of records of ``width`` items of ``itemsize`` bytes in blob ``field``."""
    n = len(getattr(msg, field))
    if n % (itemsize * width):
        raise ValueError(f"field `{field}` of {type(msg).__name__} has {n} bytes, not a "
                         f"multiple of {itemsize * width}")
    return n // (itemsize * width)


def _view(blob: bytes, dtype: str, width: int = 1) -> np.ndarray:
    a = np.frombuffer(blob, dtype=dtype)
    return a.reshape(-1, width) if width > 1 else a


class DepthScan(_Msg, tag="rw.DepthScan/1"):
    """One scan period of a depth sensor (a LiDAR revolution, a depth camera frame), plant
    -> perception PC, published under the plant's sensor keys.

    The period is cast in slices, one per plant tick; the points of a slice are in the
    sensor frame S at that slice's sim time, so the consumer places each slice with the
    base pose it estimates for that time and the sensor's mount
    (``robot_model.sensor_mounts``).

    sensor: the sensor's name (its mount). seq: scans of this sensor before this one.
    tick, sim_time_s: when the scan was completed (its last slice).
    rays: rays cast over the period (returns, no-returns and dropouts).
    slice_time_s: float64 (n_slices,), the sim time of each slice, non-decreasing.
    slice_end: uint32 (n_slices,), one past each slice's last point (cumulative).
    points_S_m: float32 (n, 3) row-major, the returns in S [m], in slice order.
    """

    sensor: Name
    seq: Tick
    tick: Tick
    sim_time_s: float
    rays: Count
    slice_time_s: bytes
    slice_end: bytes
    points_S_m: bytes

    def __post_init__(self) -> None:
        _finite(self, "sim_time_s")
        n_slices = _blob(self, "slice_time_s", 8)
        if n_slices == 0:
            raise ValueError("DepthScan has no slice")
        if _blob(self, "slice_end", 4) != n_slices:
            raise ValueError("DepthScan slice_end and slice_time_s differ in length")
        n = _blob(self, "points_S_m", 4, 3)
        if n > min(self.rays, MAX_SCAN_POINTS):
            raise ValueError(f"DepthScan has {n} points for {self.rays} rays")
        t, end = self.slice_times_s(), self.slice_ends()
        if not np.isfinite(t).all() or (np.diff(t) < 0).any() or t[-1] > self.sim_time_s + 1e-9:
            raise ValueError("DepthScan slice_time_s must be finite, non-decreasing and not "
                             "after sim_time_s")
        if (np.diff(end.astype(np.int64)) < 0).any() or int(end[-1]) != n:
            raise ValueError(f"DepthScan slice_end must be non-decreasing and end at {n}")

    @classmethod
    def from_arrays(cls, sensor: str, seq: int, tick: int, sim_time_s: float, rays: int,
                    slice_time_s: np.ndarray, slice_end: np.ndarray,
                    points_S_m: np.ndarray) -> DepthScan:
        """Pack arrays: slice_time_s (k,) s, slice_end (k,) cumulative counts, points (n, 3) m."""
        return cls(sensor, seq, tick, float(sim_time_s), int(rays),
                   np.ascontiguousarray(slice_time_s, dtype="<f8").tobytes(),
                   np.ascontiguousarray(slice_end, dtype="<u4").tobytes(),
                   np.ascontiguousarray(points_S_m, dtype="<f4").tobytes())

    def points(self) -> np.ndarray:
        """(n, 3) float32 read-only view of the points in S [m]."""
        return _view(self.points_S_m, "<f4", 3)

    def slice_times_s(self) -> np.ndarray:
        """(n_slices,) float64 read-only view."""
        return _view(self.slice_time_s, "<f8")

    def slice_ends(self) -> np.ndarray:
        """(n_slices,) uint32 read-only view."""
        return _view(self.slice_end, "<u4")

    def point_slices(self) -> np.ndarray:
        """(n,) the slice index of each point."""
        end = self.slice_ends().astype(np.int64)
        return np.repeat(np.arange(end.size), np.diff(end, prepend=0))


class ArtifactDetection(msgspec.Struct, array_like=True, frozen=True):
    """One raw detection: class, position in the camera frame S [m] (x along the optical
    axis, so bearing and range follow), detector score in [0, 1]."""

    artifact_class: ArtifactClass
    position_S_m: Vec3
    score: Score

    def __post_init__(self) -> None:
        _finite(self, "position_S_m", "score")


class ArtifactDetections(_Msg, tag="rw.ArtifactDetections/1"):
    """The raw detections of one camera frame (the plant's camera and detector network ->
    perception PC), false positives included. Sensor frame as in :class:`DepthScan`."""

    sensor: Name
    seq: Tick
    tick: Tick
    sim_time_s: float
    detections: Annotated[list[ArtifactDetection], msgspec.Meta(max_length=256)]

    def __post_init__(self) -> None:
        _finite(self, "sim_time_s")


class ArtifactTrack(msgspec.Struct, array_like=True, frozen=True):
    """A confirmed artifact in the odometry frame.

    position_m (3,) [m]; covariance_m2 (9,) its 3x3 covariance, row-major, symmetric;
    confidence in [0, 1]; views: detections fused; first/last_seen_s: sim time.
    """

    track_id: Tick
    artifact_class: ArtifactClass
    position_m: Vec3
    covariance_m2: Mat3
    confidence: Score
    views: Annotated[int, msgspec.Meta(ge=1)]
    first_seen_s: float
    last_seen_s: float

    def __post_init__(self) -> None:
        _finite(self, "position_m", "covariance_m2", "confidence", "first_seen_s",
                "last_seen_s")
        c = self.covariance_m2
        if min(c[0], c[4], c[8]) < 0 or any(abs(c[i] - c[j]) > 1e-9 * (1 + abs(c[i]))
                                           for i, j in ((1, 3), (2, 6), (5, 7))):
            raise ValueError("ArtifactTrack covariance_m2 must be symmetric with a "
                             "non-negative diagonal")
        if self.last_seen_s < self.first_seen_s:
            raise ValueError("ArtifactTrack last_seen_s precedes first_seen_s")


class ArtifactReport(_Msg, tag="rw.ArtifactReport/1"):
    """The perception PC's confirmed artifacts (all so far), odometry frame."""

    tick: Tick
    sim_time_s: float
    artifacts: Annotated[list[ArtifactTrack], msgspec.Meta(max_length=1024)]

    def __post_init__(self) -> None:
        _finite(self, "sim_time_s")


MapKind = Literal["local", "global"]


class ElevationMapMsg(_Msg, tag="rw.ElevationMap/1"):
    """A 2.5D grid map in the odometry frame: named float32 layers over one geometry.

    Cell (i, j) is centred at x = origin_m[0] + i resolution_m, y = origin_m[1] + j
    resolution_m (rows along x, columns along y). kind: ``local`` (robot-centric, fine)
    or ``global`` (coarse, everything seen). layers: names, e.g. elevation [m], variance
    [m^2], traversability [0..1]; data: one blob per layer, float32 (rows, cols) row-major,
    NaN where unknown.
    """

    tick: Tick
    sim_time_s: float
    kind: MapKind
    resolution_m: Annotated[float, msgspec.Meta(gt=0.0)]
    origin_m: Vec2
    rows: Annotated[int, msgspec.Meta(ge=1, le=1 << 14)]
    cols: Annotated[int, msgspec.Meta(ge=1, le=1 << 14)]
    layers: Annotated[list[Name], msgspec.Meta(max_length=16)]
    data: Annotated[list[bytes], msgspec.Meta(max_length=16)]

    def __post_init__(self) -> None:
        _finite(self, "sim_time_s", "resolution_m", "origin_m")
        if self.rows * self.cols > MAX_MAP_CELLS:
            raise ValueError(f"ElevationMapMsg has {self.rows * self.cols} cells, more than "
                             f"{MAX_MAP_CELLS}")
        if len(self.layers) != len(self.data) or len(set(self.layers)) != len(self.layers):
            raise ValueError("ElevationMapMsg needs one blob per layer and unique layer names")
        want = 4 * self.rows * self.cols
        for name, blob in zip(self.layers, self.data, strict=True):
            if len(blob) != want:
                raise ValueError(f"ElevationMapMsg layer {name!r} has {len(blob)} bytes, "
                                 f"expected {want}")

    @classmethod
    def from_layers(cls, tick: int, sim_time_s: float, kind: str, resolution_m: float,
                    origin_m: tuple[float, float], layers: dict[str, np.ndarray]
                    ) -> ElevationMapMsg:
        """Pack (rows, cols) arrays of one shape, keyed by layer name."""
        shapes = {np.shape(a) for a in layers.values()}
        if len(shapes) != 1:
            raise ValueError(f"layers must share one (rows, cols) shape, got {shapes}")
        rows, cols = shapes.pop()
        return cls(tick, float(sim_time_s), kind, float(resolution_m),  # type: ignore[arg-type]
                   [float(origin_m[0]), float(origin_m[1])], rows, cols, list(layers),
                   [np.ascontiguousarray(a, dtype="<f4").tobytes() for a in layers.values()])

    def layer(self, name: str) -> np.ndarray:
        """(rows, cols) float32 read-only view of layer ``name``."""
        try:
            i = self.layers.index(name)
        except ValueError:
            raise KeyError(f"no layer {name!r}; layers: {', '.join(self.layers)}") from None
        return np.frombuffer(self.data[i], dtype="<f4").reshape(self.rows, self.cols)


SCHEMAS = (*SCHEMAS, DepthScan, ArtifactDetections, ArtifactReport, ElevationMapMsg)
SCHEMA_BY_NAME = {s.__name__: s for s in SCHEMAS}


# -- Monitors ---------------------------------------------------------------------------------


class Alarm(_Msg, tag="rw.Alarm/1"):
    """A monitor's verdict on one watched quantity, published when it changes.

    tick, sim_time_s: the input it was judged on. name: what is watched (e.g. ``roll``).
    active: True when the value passed its limit (raised), False when it came back
    within it (cleared). value, limit: the value and the limit, in the SI unit the
    monitor names in ``text`` (angles in rad). text: one line for a human.
    """

    tick: Tick
    sim_time_s: float
    name: Name
    active: bool
    value: float
    limit: float
    text: str = ""

    def __post_init__(self) -> None:
        _finite(self, "sim_time_s", "value", "limit")


SCHEMAS = (*SCHEMAS, Alarm)
SCHEMA_BY_NAME = {s.__name__: s for s in SCHEMAS}
