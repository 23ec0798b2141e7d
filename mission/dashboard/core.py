"""The dashboard's pure core: decoded messages in, batched Rerun columns out.

No Zenoh, no threads, no wall clock: the process shell (:mod:`.node`) feeds messages in
order of arrival from one thread and calls :meth:`DashboardCore.flush` when
:meth:`DashboardCore.due` says a batch is complete. Everything is stamped on the
``sim_time`` timeline (a duration: seconds of simulated time).

Messages are only kept (references) when they arrive; a flush turns each buffer into
arrays once and sends every signal with one ``send_columns``. Robot poses (one rigid
transform per moving body, from Pinocchio forward kinematics of the ground-truth base
pose and joint positions) are sampled at ``pose_hz``, time series at ``scalar_hz`` (0:
every message). Discrete signals (gait contact state, node states) are logged only on
transitions, from every message.

The locomotion loop's own view (``LocomotionState``, ~100 Hz, absent in runs with the
impedance controller) follows the same rates: its base pose, contact forces and terrain
normal at ``pose_hz``, its series at ``scalar_hz``. Estimator errors pair each sampled
``LocomotionState`` with the ground truth of the same tick (either may arrive first;
a pair whose truth never comes, e.g. with 50 Hz ``truth/preview``, is skipped).

The whole-body MPC's plans (``MpcPlanMsg``, ~50 Hz, ~22 kB each; absent in runs without
a planner) are stamped at their first node's time ``t0_s``. The planned base and CoM
trajectories over the horizon and the first node's contact forces are drawn at
``plan_hz`` (5 Hz: a plan every 0.2 s); the planner's status, solve time, iterations and
the contact planned for t0 (a lane beside the estimated and true ones) at ``scalar_hz``.
A plan drawing older than ``plan_stale_s`` (planner stopped) is cleared.

Entity paths are the constants below; the blueprint (:mod:`.blueprint`) is laid out on them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

from motion.plan import OK_STATUSES
from motion.plan_message import from_message
from robot_model.so3 import quat_xyzw_from_rot_batch, rot_from_wxyz_batch
from robot_sim.terrain import Element, height_at
from rwlink.messages import (
    BusDriveOutput,
    Heartbeat,
    ImuSample,
    JointCommand,
    JointState,
    LocomotionState,
    MpcPlanMsg,
    SensorFrame,
    TruthState,
)

from .robot_meshes import RobotPoser, RobotVisual
from .terrain import log_terrain

TIMELINE = "sim_time"
LEGS = ("LF", "RF", "LH", "RH")
LEG_JOINTS3 = ("HAA", "HFE", "KFE")
LEG_JOINTS4 = ("HAA", "HFE", "KFE", "WHEEL")

# -- 3D ----------------------------------------------------------------------------------
WORLD = "world"
ROBOT = "world/robot"                    # /<body> Transform3D; /<body>/<mesh> Mesh3D (static)
BASE_TRUTH = "world/base/truth"          # ground-truth base pose (Transform3D + axes)
BASE_ESTIMATE = "world/base/estimate"    # the estimator's base pose (Transform3D, axes, ghost box)
CONTACTS = "world/contacts"              # contact points of the wheels in contact (Points3D)
CONTACT_FORCES_EST = "world/contact_forces/estimate"  # estimated contact forces (Arrows3D)
TERRAIN_NORMAL_EST = "world/terrain_normal/estimate"  # estimated terrain normal (Arrows3D)
WHEEL_DIRECTIONS = "world/wheel_directions"  # rolling direction of each wheel (Arrows3D)
PLAN = "world/plan"                      # the latest sampled MPC plan (cleared when stale)
PLAN_BASE = "world/plan/base"            # planned base (torso) positions, t0..t0+T (LineStrips3D)
PLAN_COM = "world/plan/com"              # planned CoM positions, t0..t0+T (LineStrips3D)
PLAN_FORCES = "world/plan/forces"        # planned contact forces, first node (Arrows3D)
TERRAIN = "world/terrain"                # /<i>_<kind> Boxes3D / Cylinders3D (static)
# -- time series -------------------------------------------------------------------------
TS = "ts"
TS_BASE = "ts/base"        # velocity|yaw_rate|height/{truth,command}, attitude, position, angular_velocity
TS_LEGS = "ts/legs"        # /<LEG>/{q, tau, wheel_speed}                         (truth)
TS_COMMAND = "ts/command"  # /<LEG>/{q_des, wheel_speed_des, tau_ff, kp, kd}      (JointCommand)
TS_DRIVES = "ts/drives"    # /<BUS>/{q_des, wheel_speed_des, tau_ff, kp, kd}      (BusDriveOutput)
TS_IMU = "ts/imu"          # accel, gyro                        (SensorFrame or ImuSample)
TS_NODES = "ts/nodes"      # /<node>/<stat>        (stats: rate_hz, deadline_misses, ...)
TS_CAN = "ts/can"          # /<BUS>/{load_pct, errors, dropped}  (drive nodes' stats)
TS_HEALTH = "ts/drive_health"  # /<JOINT>/{state, errors, temperature_c} (drive nodes' stats)
TS_LOCO = "ts/locomotion"  # estimator_error/{position, velocity}, solve_ms, qp_failures, mode
TS_PLANNER = "ts/planner"  # status_ok (1/0), solve_ms, iterations              (MpcPlanMsg)
#: Plan statuses whose arrays are fresh (``planner.mpc.plan.MpcPlan.ok``).
PLAN_OK_STATUSES = OK_STATUSES
#: Controller modes as numbers for plotting.
MODE_CODE = {"stand": 0, "wbc": 1, "fallback": 2}
#: Drive firmware states as numbers for plotting (higher is better).
DRIVE_STATE_CODE = {"FAULT": -1, "DISABLED": 0, "READY": 1, "OPERATIONAL": 2}
# -- discrete and text -------------------------------------------------------------------
GAIT = "gait"              # /<LEG> StateChange "stance" | "swing" (wheel contact, truth)
CONTACT_SCHEDULE = "contacts"  # /{estimated,truth,planned}/<LEG> Scalars: i + 0.8 * contact
NODES = "nodes"            # /<node> StateChange (heartbeat state)
MISSION_INFO = "mission/info"      # TextDocument (markdown), static
MISSION_EVENTS = "mission/events"  # TextLog: node transitions, stop, dropped payloads

BASE_VELOCITY_CMD = f"{TS_BASE}/velocity/command"      # forward speed command (LocomotionState)
BASE_VELOCITY_REF = f"{TS_BASE}/velocity/reference"    # WBC reference, on the estimated heading
BASE_VELOCITY_EST = f"{TS_BASE}/velocity/estimate"     # EKF velocity, estimated heading frame
BASE_HEIGHT_CMD = f"{TS_BASE}/height/command"          # reserved
BASE_YAW_RATE_CMD = f"{TS_BASE}/yaw_rate/command"
BASE_YAW_RATE_REF = f"{TS_BASE}/yaw_rate/reference"
BASE_YAW_RATE_EST = f"{TS_BASE}/yaw_rate/estimate"

STANCE_RGBA = 0x2E9E4FFF
SWING_RGBA = 0xD9822BFF
NODE_STATES = ("starting", "ready", "running", "waiting", "stopping", "done", "failed")
NODE_STATE_RGBA = (0x9E9E9EFF, 0x64B5F6FF, 0x43A047FF, 0xFBC02DFF, 0x8D6E63FF, 0x1E88E5FF,
                   0xE53935FF)
STAT_KEYS = ("rate_hz", "deadline_misses", "decode_errors", "solve_ms_p50", "solve_ms_p99",
             "messages")
_LOOP_STATES = {"running", "waiting"}
_IN_CONTACT_RGBA = (46, 158, 79, 255)
_IN_AIR_RGBA = (150, 150, 150, 255)
_ESTIMATE_RGBA = (0, 170, 255, 255)      # everything the estimator believes: blue
_FORCE_RGBA = (230, 60, 200, 255)        # estimated contact force, leg in contact
_NORMAL_RGBA = (255, 200, 0, 255)
_CONTACT_EST_RGBA = (0, 120, 215, 255)   # contact schedule lanes: estimate thin, truth wide
_CONTACT_TRUTH_RGBA = (120, 120, 120, 140)
_CONTACT_PLAN_RGBA = (235, 120, 0, 255)  # planned contact lane: orange
_PLAN_BASE_RGBA = (235, 120, 0, 255)     # planned base trajectory (fresh plan)
_PLAN_COM_RGBA = (150, 60, 220, 255)     # planned CoM trajectory (fresh plan)
_PLAN_FORCE_RGBA = (235, 120, 0, 255)    # planned contact force, leg planned in contact
_PLAN_REJECTED_RGBA = (220, 30, 30, 255)  # a rejected solve's fallback plan: red
#: Ghost box of the estimated base: the URDF's base collision box (0.58 x 0.14 x 0.18 m).
BASE_BOX_HALF_M = (0.29, 0.07, 0.09)
CONTACT_LANE = 0.8  # height of a leg's contact lane (leg i: i .. i + 0.8)


@dataclass(frozen=True)
class DashboardConfig:
    """flush_s: sim time per batch; pose_hz: robot/contact sampling (sim time);
    scalar_hz: time-series sampling, 0 = every message; meshes: log the robot's meshes;
    plane_half_extent_m: drawn size of huge ground planes; arrow_horizon_s: a rolling
    arrow is as long as the wheel rolls in this time (clipped to 0.05..1 m);
    force_scale_m_per_n: drawn length of an estimated contact force [m/N];
    normal_length_m: drawn length of the estimated terrain normal [m];
    plan_hz: MPC plan drawing rate (sim time), 0 = every plan; plan_stale_s: a drawn plan
    is cleared this long after the last plan (sim time) [s], 0 = never."""

    flush_s: float = 0.25
    pose_hz: float = 50.0
    scalar_hz: float = 0.0
    meshes: bool = True
    plane_half_extent_m: float = 25.0
    arrow_horizon_s: float = 0.5
    force_scale_m_per_n: float = 0.002
    normal_length_m: float = 0.4
    plan_hz: float = 5.0
    plan_stale_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("pose_hz", "scalar_hz", "plan_hz", "plan_stale_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"DashboardConfig.{name}={getattr(self, name)}: must be >= 0")

    @staticmethod
    def from_params(params: dict[str, Any]) -> DashboardConfig:
        names = DashboardConfig.__dataclass_fields__
        return DashboardConfig(**{k: v for k, v in params.items() if k in names})


class _Sampler:
    """Keeps a sample when at least ``dt`` of sim time passed (always if dt = 0, or when
    time went back, e.g. a restarted plant)."""

    __slots__ = ("dt", "last")

    def __init__(self, dt: float) -> None:
        self.dt, self.last = dt, -math.inf

    def take(self, t: float) -> bool:
        if self.dt <= 0.0 or t >= self.last + self.dt - 1e-9 or t < self.last:
            self.last = t
            return True
        return False


class _States:
    """Transitions of one discrete signal, flushed as ``StateChange`` columns."""

    __slots__ = ("path", "t", "states", "current")

    def __init__(self, path: str) -> None:
        self.path = path
        self.t: list[float] = []
        self.states: list[str] = []
        self.current: str | None = None

    def set(self, t: float, state: str) -> bool:
        if state == self.current:
            return False
        self.current = state
        self.t.append(t)
        self.states.append(state)
        return True

    def flush(self, rec: rr.RecordingStream) -> int:
        if not self.t:
            return 0
        n = len(self.t)
        rec.send_columns(self.path, indexes=[_time(self.t)],
                         columns=rr.StateChange.columns(state=self.states))
        self.t, self.states = [], []
        return n


def _time(t: Sequence[float] | np.ndarray) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=np.float64))


@dataclass
class CoreCounters:
    messages: dict[str, int] = field(default_factory=dict)
    flushes: int = 0
    rows: int = 0

    def count(self, kind: str) -> None:
        self.messages[kind] = self.messages.get(kind, 0) + 1


class DashboardCore:
    """Turns a run's decoded messages into a Rerun recording (see module docstring).

    Args:
        rec: the recording stream to log into (its sinks are the caller's business).
        tick_s: plant tick, to stamp messages that carry ticks only (commands, drives).
        config: sampling and batching.
        visual: robot meshes (``None``: no meshes); poser: FK (``None``: no poses,
            contacts or rolling arrows).
        terrain: terrain elements (drawn, and used for the base height above ground).
    """

    def __init__(self, rec: rr.RecordingStream, tick_s: float,
                 config: DashboardConfig | None = None, *, visual: RobotVisual | None = None,
                 poser: RobotPoser | None = None, terrain: Iterable[Element] = ()) -> None:
        self.rec = rec
        self.tick_s = float(tick_s)
        self.cfg = config or DashboardConfig()
        self.visual = visual
        self.poser = poser
        self.terrain = tuple(terrain)
        self.counters = CoreCounters()
        self.latest_t = 0.0
        self._last_flush_t = 0.0
        sdt = 1.0 / self.cfg.scalar_hz if self.cfg.scalar_hz > 0 else 0.0
        self._pose_sampler = _Sampler(1.0 / self.cfg.pose_hz if self.cfg.pose_hz > 0 else 0.0)
        self._samplers: dict[str, _Sampler] = {}
        self._sdt = sdt
        self._truth: list[TruthState] = []
        self._pose: list[TruthState] = []
        self._imu: list[tuple[float, Sequence[float], Sequence[float]]] = []
        self._cmd: list[JointCommand] = []
        self._drive: dict[str, list[BusDriveOutput]] = {}
        self._stats: dict[str, tuple[list[float], list[float]]] = {}
        self._states: dict[str, _States] = {}
        self._gait = [_States(f"{GAIT}/{leg}") for leg in LEGS]
        self._last_contact: tuple[bool, ...] | None = None
        self._events: list[tuple[float, str, str]] = []
        self._declared: set[str] = set()
        # locomotion state: sampled series, sampled 3D, truth by tick to pair errors with
        self._loco: list[LocomotionState] = []
        self._loco_pose: list[LocomotionState] = []
        self._loco_pose_sampler = _Sampler(self._pose_sampler.dt)
        self._err_pending: list[LocomotionState] = []
        self._truth_by_tick: dict[int, TruthState] = {}
        self._latest_truth_tick = -1
        self._mode: str | None = None
        self._loco_styled = False
        self._stance_B = self._nominal_stance() if poser is not None else None
        # MPC plans: sampled series, sampled 3D drawing, last plan time (for clearing)
        self._plan: list[MpcPlanMsg] = []
        self._plan_3d: list[MpcPlanMsg] = []
        self._plan_sampler = _Sampler(1.0 / self.cfg.plan_hz if self.cfg.plan_hz > 0 else 0.0)
        self._plan_ok: bool | None = None
        self._plan_status: str | None = None
        self._plan_latest_t = -math.inf  # t0 of the latest plan
        self._plan_drawn = False  # a plan drawing is shown (not cleared)
        self._started = False

    # -- static content ------------------------------------------------------------------
    def start(self, mission: dict[str, Any] | None = None, run_id: str = "") -> None:
        """Log the static content: world axes, robot meshes, terrain, mission text, styles."""
        rec = self.rec
        rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if self.visual is not None and self.cfg.meshes:
            for m in self.visual.meshes:
                rec.log(f"{ROBOT}/{m.body}/{m.name}",
                        rr.Mesh3D(vertex_positions=m.vertices, triangle_indices=m.faces,
                                  vertex_normals=m.normals, vertex_colors=m.colors), static=True)
        log_terrain(rec, self.terrain, self.cfg.plane_half_extent_m)
        rec.log(BASE_TRUTH, rr.TransformAxes3D(0.3), static=True)
        for g in self._gait:
            rec.log(g.path, rr.StateConfiguration(values=["stance", "swing"],
                                                  labels=["stance", "swing"],
                                                  colors=[STANCE_RGBA, SWING_RGBA]), static=True)
        rec.log(MISSION_INFO, rr.TextDocument(mission_markdown(mission, run_id),
                                              media_type="text/markdown"), static=True)
        self._started = True

    def _nominal_stance(self) -> np.ndarray:
        """Wheel contact points (4, 3) in the base frame at the nominal stance [m]: where the
        estimated forces are drawn from (the estimate carries no contact points)."""
        desc = self.poser.desc
        self.poser.poses(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), desc.q_stand_joints)
        return self.poser.wheels()[2].copy()

    def _stance_points(self, pos: np.ndarray, R: np.ndarray) -> np.ndarray:
        """The nominal stance's contact points (k, 4, 3) in W under base poses ``pos``
        (k, 3) [m], ``R`` (k, 3, 3): where forces without contact points are drawn from."""
        return pos[:, None, :] + np.einsum("nij,lj->nli", R, self._stance_B)

    # -- helpers -------------------------------------------------------------------------
    def _take(self, stream: str, t: float) -> bool:
        s = self._samplers.get(stream)
        if s is None:
            s = self._samplers[stream] = _Sampler(self._sdt)
        return s.take(t)

    def _advance(self, t: float) -> None:
        if t > self.latest_t:
            self.latest_t = t

    def _send(self, path: str, names: Sequence[str], t: np.ndarray | rr.TimeColumn,
              values: np.ndarray, style: Callable[[], rr.SeriesLines] | None = None) -> int:
        """One series' batch. ``t``: times [s] or a prebuilt column (shared by a batch's
        series); ``style``: the series' static look, built on first use only."""
        if path not in self._declared:
            self.rec.log(path, style() if style else rr.SeriesLines(names=list(names)),
                         static=True)
            self._declared.add(path)
        tc = t if isinstance(t, rr.TimeColumn) else _time(t)
        self.rec.send_columns(path, indexes=[tc],
                              columns=rr.Scalars.columns(scalars=np.ascontiguousarray(values)))
        return len(values)

    def event(self, t: float | None, text: str, level: str = "INFO") -> None:
        """A line on the mission's event log (at sim time ``t``, default: the latest)."""
        self._events.append((self.latest_t if t is None else t, text, level))

    # -- messages ------------------------------------------------------------------------
    def on_truth(self, m: TruthState) -> None:
        self.counters.count("truth")
        t = m.sim_time_s
        self._advance(t)
        wc = tuple(m.wheel_contact)
        if wc != self._last_contact:
            for i, g in enumerate(self._gait):
                g.set(t, "stance" if wc[i] else "swing")
            self._last_contact = wc
        if self._take("truth", t):
            self._truth.append(m)
        if self.poser is not None and self._pose_sampler.take(t):
            self._pose.append(m)
        self._truth_by_tick[m.tick] = m
        if m.tick > self._latest_truth_tick:
            self._latest_truth_tick = m.tick

    def on_locomotion(self, m: LocomotionState) -> None:
        """The locomotion loop's estimate, reference and WBC status (see module docstring)."""
        self.counters.count("locomotion")
        t = m.sim_time_s
        self._advance(t)
        if m.mode != self._mode:
            level = "WARN" if m.mode == "fallback" else "INFO"
            self.event(t, f"controller mode: {self._mode or '-'} -> {m.mode} "
                          f"(qp failures {m.qp_failures})", level)
            self._mode = m.mode
        if self._take("locomotion", t):
            self._loco.append(m)
        if self._loco_pose_sampler.take(t):
            self._loco_pose.append(m)

    def on_plan(self, m: MpcPlanMsg) -> None:
        """A whole-body MPC plan (see module docstring), stamped at ``t0_s``."""
        self.counters.count("plan")
        t = m.t0_s
        self._advance(t)
        ok = m.status in PLAN_OK_STATUSES
        if ok != self._plan_ok:  # solved <-> max_iter flips are routine: not events
            if self._plan_ok is None:
                self.event(t, f"planner: first plan ({m.status})", "INFO" if ok else "WARN")
            else:
                self.event(t, f"planner: {self._plan_status} -> {m.status} "
                              f"(solve {m.solve_ms:.1f} ms)", "INFO" if ok else "WARN")
            self._plan_ok = ok
        self._plan_status = m.status
        self._plan_latest_t = t
        if self._take("plan", t):
            self._plan.append(m)
        if self._plan_sampler.take(t):
            self._plan_3d.append(m)

    def on_sensors(self, m: SensorFrame) -> None:
        self.counters.count("sensors")
        self._advance(m.sim_time_s)
        if self._take("imu", m.sim_time_s):
            self._imu.append((m.sim_time_s, m.imu_accel_mps2, m.imu_gyro_radps))

    def on_imu(self, m: ImuSample) -> None:
        self.counters.count("imu")
        self._advance(m.sim_time_s)
        if self._take("imu", m.sim_time_s):
            self._imu.append((m.sim_time_s, m.accel_mps2, m.gyro_radps))

    def on_joint_state(self, m: JointState) -> None:
        """The plant's joint state for the drive emulators equals the truth's joints: counted
        (and advancing time), not plotted twice."""
        self.counters.count("joint_state")
        self._advance(m.sim_time_s)

    def on_command(self, m: JointCommand) -> None:
        self.counters.count("command")
        if self._take("command", m.due_tick * self.tick_s):
            self._cmd.append(m)

    def on_drive(self, m: BusDriveOutput) -> None:
        self.counters.count("drive")
        if self._take(f"drive_{m.bus}", m.due_tick * self.tick_s):
            self._drive.setdefault(m.bus, []).append(m)

    def on_heartbeat(self, m: Heartbeat) -> None:
        self.counters.count("heartbeat")
        t = m.sim_time_s if m.sim_time_s > 0.0 else self.latest_t
        st = self._states.get(m.node)
        if st is None:
            st = self._states[m.node] = _States(f"{NODES}/{m.node}")
            self.rec.log(st.path, rr.StateConfiguration(values=list(NODE_STATES),
                                                        labels=list(NODE_STATES),
                                                        colors=list(NODE_STATE_RGBA)), static=True)
        before = st.current
        if st.set(t, m.state) and {before, m.state} != _LOOP_STATES:
            # running <-> waiting flips every beat in lockstep: the timeline shows it,
            # the event log would drown in it
            detail = f" ({m.detail})" if m.detail else ""
            level = "ERROR" if m.state == "failed" else "INFO"
            self.event(t, f"{m.node}: {before or '-'} -> {m.state}{detail}", level)

    def on_stats(self, node: str, stats: dict[str, Any], t: float | None = None) -> None:
        """Numbers from a node's stats (a query's reply, or the dashboard's own)."""
        self.counters.count("stats")
        t = self.latest_t if t is None else t

        def put(path: str, v: Any) -> None:
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                ts, vs = self._stats.setdefault(path, ([], []))
                ts.append(t)
                vs.append(float(v))

        for k in STAT_KEYS:
            put(f"{TS_NODES}/{node}/{k}", stats.get(k))
        by = stats.get("deadline_misses_by_producer")
        if isinstance(by, dict):
            for producer, v in by.items():
                put(f"{TS_NODES}/{producer}/deadline_misses_at_plant", v)
        bus = stats.get("can_bus")
        if isinstance(bus, dict) and isinstance(bus.get("bus"), str):
            for k in ("load_pct", "errors", "dropped"):
                put(f"{TS_CAN}/{bus['bus']}/{k}", bus.get(k))
        drives = stats.get("drives")
        if isinstance(drives, dict):
            for joint, h in drives.items():
                if not isinstance(h, dict):
                    continue
                put(f"{TS_HEALTH}/{joint}/state", DRIVE_STATE_CODE.get(str(h.get("state"))))
                errors = h.get("errors")
                put(f"{TS_HEALTH}/{joint}/errors", len(errors) if isinstance(errors, list)
                    else None)
                put(f"{TS_HEALTH}/{joint}/temperature_c", h.get("temperature_c"))
        also = stats.get("also")
        if isinstance(also, dict):  # nodes that share a loop (drive master + controller)
            for other, sub in also.items():
                if isinstance(sub, dict):
                    self.on_stats(str(other), sub, t)

    # -- batching ------------------------------------------------------------------------
    def due(self) -> bool:
        """A batch is complete: ``flush_s`` of sim time since the last flush."""
        return self.latest_t >= self._last_flush_t + self.cfg.flush_s

    def flush(self) -> int:
        """Send every buffered row; return how many rows (time points x signals) were sent."""
        if not self._started:
            self.start()
        n = 0
        if self._truth:
            n += self._flush_truth(self._truth)
            self._truth = []
        if self._pose:
            n += self._flush_poses(self._pose)
            self._pose = []
        if self._loco:
            n += self._flush_loco(self._loco)
            self._err_pending += self._loco
            self._loco = []
        if self._err_pending:
            n += self._flush_estimator_error()
        self._prune_truth_by_tick()
        if self._loco_pose:
            n += self._flush_loco_poses(self._loco_pose)
            self._loco_pose = []
        if self._plan:
            n += self._flush_plan(self._plan)
            self._plan = []
        if self._plan_3d:
            n += self._flush_plan_3d(self._plan_3d)
            self._plan_3d = []
        n += self._clear_stale_plan()
        if self._imu:
            t = _time(np.fromiter((s[0] for s in self._imu), float, len(self._imu)))
            n += self._send(f"{TS_IMU}/accel", ("ax", "ay", "az"), t, np.array([s[1] for s in self._imu]))
            n += self._send(f"{TS_IMU}/gyro", ("gx", "gy", "gz"), t, np.array([s[2] for s in self._imu]))
            self._imu = []
        if self._cmd:
            c = self._cmd
            t = _time(np.fromiter((m.due_tick for m in c), float, len(c)) * self.tick_s)
            arrs = self._rule_arrays(c)
            for i, leg in enumerate(LEGS):
                n += self._send_rule(f"{TS_COMMAND}/{leg}", t, arrs, slice(4 * i, 4 * i + 4))
            self._cmd = []
        for bus, msgs in self._drive.items():
            if msgs:
                t = _time(np.fromiter((m.due_tick for m in msgs), float, len(msgs)) * self.tick_s)
                n += self._send_rule(f"{TS_DRIVES}/{bus}", t, self._rule_arrays(msgs), slice(0, 4))
                self._drive[bus] = []
        for path, (ts, vs) in self._stats.items():
            if ts:
                n += self._send(path, (path.rsplit("/", 1)[-1],), np.asarray(ts), np.asarray(vs)[:, None])
                ts.clear()
                vs.clear()
        for g in self._gait:
            n += g.flush(self.rec)
        for st in self._states.values():
            n += st.flush(self.rec)
        if self._events:
            t, text, level = zip(*self._events, strict=True)
            self.rec.send_columns(MISSION_EVENTS, indexes=[_time(t)],
                                  columns=rr.TextLog.columns(text=list(text), level=list(level)))
            n += len(t)
            self._events = []
        self._last_flush_t = self.latest_t
        self.counters.flushes += 1
        self.counters.rows += n
        return n

    def _flush_truth(self, ms: list[TruthState]) -> int:
        k = len(ms)
        t = np.fromiter((m.sim_time_s for m in ms), float, k)
        pos = np.array([m.base_pos_m for m in ms])
        quat = np.array([m.base_quat_wxyz for m in ms])
        vel = np.array([m.base_linvel_mps for m in ms])
        omega_b = np.array([m.base_angvel_radps for m in ms])
        q = np.array([m.joint_pos_rad for m in ms])
        dq = np.array([m.joint_vel_radps for m in ms])
        tau = np.array([m.joint_tau_nm for m in ms])
        R = rot_from_wxyz_batch(quat)
        yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
        pitch = np.arcsin(np.clip(-R[:, 2, 0], -1.0, 1.0))
        roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
        cy, sy = np.cos(yaw), np.sin(yaw)
        v_h = np.stack([cy * vel[:, 0] + sy * vel[:, 1], -sy * vel[:, 0] + cy * vel[:, 1],
                        vel[:, 2]], -1)
        yaw_rate = np.einsum("nj,nj->n", R[:, 2, :], omega_b)  # (R @ w_B)_z
        if self.terrain:
            ground = np.array([height_at(self.terrain, x, y) for x, y in pos[:, :2]])
            ground[~np.isfinite(ground)] = 0.0
        else:
            ground = np.zeros(k)
        b = TS_BASE
        t = _time(t)  # one time column for the batch's series
        n = self._send(f"{b}/velocity/truth", ("vx (heading)", "vy (heading)", "vz"), t, v_h)
        n += self._send(f"{b}/yaw_rate/truth", ("yaw rate",), t, yaw_rate[:, None])
        n += self._send(f"{b}/height/truth", ("height above terrain",), t,
                        (pos[:, 2] - ground)[:, None])
        n += self._send(f"{b}/attitude", ("roll", "pitch", "yaw"), t,
                        np.degrees(np.stack([roll, pitch, yaw], -1)))
        n += self._send(f"{b}/position", ("x", "y", "z"), t, pos)
        n += self._send(f"{b}/angular_velocity", ("wx (base)", "wy (base)", "wz (base)"), t, omega_b)
        wc = np.array([m.wheel_contact for m in ms], dtype=np.float64)
        for i, leg in enumerate(LEGS):
            n += self._send(f"{CONTACT_SCHEDULE}/truth/{leg}", (f"{leg} truth",), t,
                            (i + CONTACT_LANE * wc[:, i])[:, None],
                            lambda leg=leg: _lane_style(f"{leg} truth", _CONTACT_TRUTH_RGBA, 6.0))
        for i, leg in enumerate(LEGS):
            j = 4 * i
            n += self._send(f"{TS_LEGS}/{leg}/q", LEG_JOINTS3, t, q[:, j:j + 3])
            n += self._send(f"{TS_LEGS}/{leg}/tau", LEG_JOINTS4, t, tau[:, j:j + 4])
            n += self._send(f"{TS_LEGS}/{leg}/wheel_speed", ("wheel speed",), t, dq[:, j + 3:j + 4])
        return n

    def _flush_poses(self, ms: list[TruthState]) -> int:
        poser = self.poser
        k = len(ms)
        nb = len(poser.bodies)
        T = np.empty((k, nb, 3))
        Rb = np.empty((k, nb, 3, 3))
        centers = np.empty((k, 4, 3))
        axes = np.empty((k, 4, 3))
        contacts = np.empty((k, 4, 3))
        for s, m in enumerate(ms):
            T[s], Rb[s] = poser.poses(m.base_pos_m, m.base_quat_wxyz, m.joint_pos_rad)
            centers[s], axes[s], contacts[s] = poser.wheels()
        Q = quat_xyzw_from_rot_batch(Rb)
        t = np.fromiter((m.sim_time_s for m in ms), float, k)
        idx = [_time(t)]
        rec = self.rec
        for b, body in enumerate(poser.bodies):
            rec.send_columns(f"{ROBOT}/{body}", indexes=idx,
                             columns=rr.Transform3D.columns(translation=T[:, b], quaternion=Q[:, b]))
        quat = np.array([m.base_quat_wxyz for m in ms])
        rec.send_columns(BASE_TRUTH, indexes=idx, columns=rr.Transform3D.columns(
            translation=np.array([m.base_pos_m for m in ms]), quaternion=quat[:, [1, 2, 3, 0]]))
        flags = np.array([m.wheel_contact for m in ms], dtype=bool)
        rec.send_columns(CONTACTS, indexes=idx, columns=rr.Points3D.columns(
            positions=contacts[flags].reshape(-1, 3), radii=np.full(int(flags.sum()), 0.025),
            colors=np.tile(_IN_CONTACT_RGBA, (int(flags.sum()), 1))).partition(flags.sum(1)))
        # rolling direction: the wheel centre's velocity for a positive wheel rate is
        # omega r (a x n), n the ground normal (flat ground assumed: z)
        d = np.cross(axes, np.array([0.0, 0.0, 1.0]))
        d /= np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
        speed = np.array([m.joint_vel_radps[3::4] for m in ms]) * poser.desc.wheel.radius_m
        length = np.clip(np.abs(speed) * self.cfg.arrow_horizon_s, 0.05, 1.0)
        vec = d * (np.where(speed < 0.0, -1.0, 1.0) * length)[..., None]
        col = np.where(flags[..., None], np.array(_IN_CONTACT_RGBA), np.array(_IN_AIR_RGBA))
        rec.send_columns(WHEEL_DIRECTIONS, indexes=idx, columns=rr.Arrows3D.columns(
            origins=contacts.reshape(-1, 3), vectors=vec.reshape(-1, 3),
            colors=col.reshape(-1, 4).astype(np.uint8)).partition(np.full(k, 4)))
        return k * (nb + 3)

    def _flush_loco(self, ms: list[LocomotionState]) -> int:
        k = len(ms)
        t = np.fromiter((m.sim_time_s for m in ms), float, k)
        R = rot_from_wxyz_batch(np.array([m.est_quat_wxyz for m in ms]))
        vel = np.array([m.est_linvel_mps for m in ms])
        omega_b = np.array([m.est_angvel_radps for m in ms])
        ref_v = np.array([m.ref_linvel_mps for m in ms])
        yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
        cy, sy = np.cos(yaw), np.sin(yaw)
        v_h = np.stack([cy * vel[:, 0] + sy * vel[:, 1], -sy * vel[:, 0] + cy * vel[:, 1],
                        vel[:, 2]], -1)
        ref_fwd = cy * ref_v[:, 0] + sy * ref_v[:, 1]
        t = _time(t)
        scal = np.array([(m.cmd_forward_mps, m.cmd_yaw_rate_radps, m.ref_yaw_rate_radps,
                          m.solve_ms, m.qp_failures, MODE_CODE.get(m.mode, -1)) for m in ms],
                        dtype=np.float64)
        n = self._send(BASE_VELOCITY_CMD, ("vx command",), t, scal[:, 0:1])
        n += self._send(BASE_VELOCITY_REF, ("vx reference",), t, ref_fwd[:, None])
        n += self._send(BASE_VELOCITY_EST, ("vx (estimate)", "vy (estimate)", "vz (estimate)"),
                        t, v_h)
        n += self._send(BASE_YAW_RATE_CMD, ("yaw rate command",), t, scal[:, 1:2])
        n += self._send(BASE_YAW_RATE_REF, ("yaw rate reference",), t, scal[:, 2:3])
        n += self._send(BASE_YAW_RATE_EST, ("yaw rate (estimate)",), t,
                        np.einsum("nj,nj->n", R[:, 2, :], omega_b)[:, None])
        n += self._send(f"{TS_LOCO}/solve_ms", ("WBC solve [ms]",), t, scal[:, 3:4])
        n += self._send(f"{TS_LOCO}/qp_failures", ("QP failures",), t, scal[:, 4:5])
        n += self._send(f"{TS_LOCO}/mode", ("mode (0 stand, 1 wbc, 2 fallback)",), t,
                        scal[:, 5:6], lambda: rr.SeriesLines(
                            names=["mode (0 stand, 1 wbc, 2 fallback)"],
                            interpolation_mode="StepAfter"))
        contact = np.array([m.contact for m in ms], dtype=np.float64)
        for i, leg in enumerate(LEGS):
            n += self._send(f"{CONTACT_SCHEDULE}/estimated/{leg}", (f"{leg} estimated",), t,
                            (i + CONTACT_LANE * contact[:, i])[:, None],
                            lambda leg=leg: _lane_style(f"{leg} estimated", _CONTACT_EST_RGBA,
                                                        1.5))
        return n

    def _flush_estimator_error(self) -> int:
        """|est - truth| of position and velocity for the pending samples whose truth (same
        tick) has arrived; those newer than the latest truth wait for the next flush."""
        by_tick = self._truth_by_tick
        pairs = [(m, by_tick[m.tick]) for m in self._err_pending if m.tick in by_tick]
        stale = self.latest_t - 2.0 * self.cfg.flush_s  # no truth at all: don't pile up
        self._err_pending = [m for m in self._err_pending
                             if m.tick not in by_tick and m.tick > self._latest_truth_tick
                             and m.sim_time_s >= stale]
        if not pairs:
            return 0
        k = len(pairs)
        t = _time(np.fromiter((m.sim_time_s for m, _ in pairs), float, k))
        dp = np.array([np.subtract(m.est_pos_m, g.base_pos_m) for m, g in pairs])
        dv = np.array([np.subtract(m.est_linvel_mps, g.base_linvel_mps) for m, g in pairs])
        n = self._send(f"{TS_LOCO}/estimator_error/position", ("|p_est - p_truth| [m]",), t,
                       np.linalg.norm(dp, axis=1)[:, None])
        n += self._send(f"{TS_LOCO}/estimator_error/velocity", ("|v_est - v_truth| [m/s]",), t,
                        np.linalg.norm(dv, axis=1)[:, None])
        return n

    def _prune_truth_by_tick(self) -> None:
        """Keep one batch of truth history: a LocomotionState up to ``flush_s`` late (or
        still waiting) still finds its truth."""
        if not self._truth_by_tick:
            return
        horizon = self.latest_t - self.cfg.flush_s - 1e-9
        oldest = min((m.tick for m in self._err_pending), default=None)
        self._truth_by_tick = {k: m for k, m in self._truth_by_tick.items()
                               if m.sim_time_s >= horizon or (oldest is not None and k >= oldest)}

    def _flush_loco_poses(self, ms: list[LocomotionState]) -> int:
        rec = self.rec
        if not self._loco_styled:
            rec.log(BASE_ESTIMATE, rr.TransformAxes3D(0.2), static=True)
            rec.log(BASE_ESTIMATE, rr.Boxes3D(half_sizes=[BASE_BOX_HALF_M], colors=[_ESTIMATE_RGBA],
                                              radii=0.004, fill_mode="MajorWireframe"),
                    static=True)
            rec.log(TERRAIN_NORMAL_EST, rr.Arrows3D.from_fields(colors=[_NORMAL_RGBA]),
                    static=True)
            self._loco_styled = True
        k = len(ms)
        t = np.fromiter((m.sim_time_s for m in ms), float, k)
        idx = [_time(t)]
        pos = np.array([m.est_pos_m for m in ms])
        quat = np.array([m.est_quat_wxyz for m in ms])
        quat /= np.linalg.norm(quat, axis=1, keepdims=True)
        rec.send_columns(BASE_ESTIMATE, indexes=idx, columns=rr.Transform3D.columns(
            translation=pos, quaternion=quat[:, [1, 2, 3, 0]]))
        n = k
        normal = np.array([m.terrain_normal for m in ms])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        if self._stance_B is not None:
            feet = self._stance_points(pos, rot_from_wxyz_batch(quat))  # (k, 4, 3)
            force = np.array([m.contact_force_n for m in ms]).reshape(k, 4, 3)
            flags = np.array([m.contact for m in ms], dtype=bool)
            col = np.where(flags[..., None], np.array(_FORCE_RGBA), np.array(_IN_AIR_RGBA))
            rec.send_columns(CONTACT_FORCES_EST, indexes=idx, columns=rr.Arrows3D.columns(
                origins=feet.reshape(-1, 3),
                vectors=(force * self.cfg.force_scale_m_per_n).reshape(-1, 3),
                colors=col.reshape(-1, 4).astype(np.uint8)).partition(np.full(k, 4)))
            ground = feet.mean(axis=1)
            n += k
        else:  # no kinematics: the normal starts at the base
            ground = pos
        rec.send_columns(TERRAIN_NORMAL_EST, indexes=idx, columns=rr.Arrows3D.columns(
            origins=ground, vectors=normal * self.cfg.normal_length_m))
        return n + k

    def _flush_plan(self, ms: list[MpcPlanMsg]) -> int:
        k = len(ms)
        t = _time(np.fromiter((m.t0_s for m in ms), float, k))
        scal = np.array([(m.status in PLAN_OK_STATUSES, m.solve_ms, m.iterations) for m in ms],
                        dtype=np.float64)
        n = self._send(f"{TS_PLANNER}/status_ok", ("plan ok (1) / rejected (0)",), t,
                       scal[:, 0:1], lambda: rr.SeriesLines(
                           names=["plan ok (1) / rejected (0)"], interpolation_mode="StepAfter"))
        n += self._send(f"{TS_PLANNER}/solve_ms", ("MPC solve [ms]",), t, scal[:, 1:2])
        n += self._send(f"{TS_PLANNER}/iterations", ("SQP iterations",), t, scal[:, 2:3])
        contact0 = np.array([m.contact[:4] for m in ms], dtype=np.float64)  # node 0
        for i, leg in enumerate(LEGS):
            n += self._send(f"{CONTACT_SCHEDULE}/planned/{leg}", (f"{leg} planned",), t,
                            (i + CONTACT_LANE * contact0[:, i])[:, None],
                            lambda leg=leg: _lane_style(f"{leg} planned", _CONTACT_PLAN_RGBA,
                                                        3.0))
        return n

    def _flush_plan_3d(self, ms: list[MpcPlanMsg]) -> int:
        """Each sampled plan's base and CoM line strips (one strip per time) and, with
        kinematics, its first node's contact forces from the nominal stance under the
        planned base; a rejected solve's (fallback) plan is drawn red."""
        plans = [from_message(m) for m in ms]
        k = len(plans)
        idx = [_time(np.fromiter((p.t0_s for p in plans), float, k))]
        ones = np.ones(k, dtype=np.int64)
        ok = np.array([p.ok for p in plans])
        rec = self.rec
        for path, field_, rgba, radius in ((PLAN_BASE, "base_pos_W", _PLAN_BASE_RGBA, 0.012),
                                           (PLAN_COM, "com_pos_W", _PLAN_COM_RGBA, 0.008)):
            col = np.where(ok[:, None], np.array(rgba), np.array(_PLAN_REJECTED_RGBA))
            rec.send_columns(path, indexes=idx, columns=rr.LineStrips3D.columns(
                strips=[getattr(p, field_) for p in plans], radii=np.full(k, radius),
                colors=col.astype(np.uint8)).partition(ones))
        n = 2 * k
        if self._stance_B is not None:
            pos = np.array([p.base_pos_W[0] for p in plans])
            R = rot_from_wxyz_batch(np.array([p.base_quat_xyzw[0] for p in plans])[:, [3, 0, 1, 2]])
            feet = self._stance_points(pos, R)
            force = np.array([p.forces_W[0] for p in plans])  # (k, 4, 3)
            flags = np.array([p.contact[0] for p in plans], dtype=bool)
            col = np.where(flags[..., None], np.array(_PLAN_FORCE_RGBA), np.array(_IN_AIR_RGBA))
            rec.send_columns(PLAN_FORCES, indexes=idx, columns=rr.Arrows3D.columns(
                origins=feet.reshape(-1, 3),
                vectors=(force * self.cfg.force_scale_m_per_n).reshape(-1, 3),
                colors=col.reshape(-1, 4).astype(np.uint8)).partition(np.full(k, 4)))
            n += k
        self._plan_drawn = True
        return n

    def _clear_stale_plan(self) -> int:
        """Once no plan came for ``plan_stale_s`` (planner stopped or silent), clear the
        drawing from then on: a frozen plan must not look live."""
        t_clear = self._plan_latest_t + self.cfg.plan_stale_s
        if not self._plan_drawn or self.cfg.plan_stale_s <= 0 or self.latest_t < t_clear:
            return 0
        self.rec.send_columns(PLAN, indexes=[_time([t_clear])],
                              columns=rr.Clear.columns(is_recursive=[True]))
        self._plan_drawn = False
        return 1

    @staticmethod
    def _rule_arrays(msgs: list) -> tuple[np.ndarray, ...]:
        return (np.array([m.q_des_rad for m in msgs]), np.array([m.dq_des_radps for m in msgs]),
                np.array([m.tau_ff_nm for m in msgs]), np.array([m.kp_nm_per_rad for m in msgs]),
                np.array([m.kd_nms_per_rad for m in msgs]))

    def _send_rule(self, root: str, t: rr.TimeColumn, arrs: tuple[np.ndarray, ...], j: slice) -> int:
        q_des, dq_des, tau_ff, kp, kd = (a[:, j] for a in arrs)
        n = self._send(f"{root}/q_des", LEG_JOINTS3, t, q_des[:, :3])
        n += self._send(f"{root}/wheel_speed_des", ("wheel speed des",), t, dq_des[:, 3:4])
        n += self._send(f"{root}/tau_ff", LEG_JOINTS4, t, tau_ff)
        n += self._send(f"{root}/kp", LEG_JOINTS4, t, kp)
        n += self._send(f"{root}/kd", LEG_JOINTS4, t, kd)
        return n


def _lane_style(name: str, rgba: tuple[int, int, int, int], width: float) -> rr.SeriesLines:
    """A contact-schedule lane: a step line (a contact holds until the next sample)."""
    return rr.SeriesLines(names=[name], colors=[rgba], widths=[width],
                          interpolation_mode="StepAfter")


def mission_markdown(mission: dict[str, Any] | None, run_id: str = "") -> str:
    """The mission panel's text (markdown)."""
    m = mission or {}
    plant = m.get("plant") or {}
    lines = [f"# {m.get('name', 'rollerwalk run')}", ""]
    if m.get("description"):
        lines += [str(m["description"]), ""]
    rows = [("run", run_id), ("mode", m.get("mode")), ("seed", m.get("seed")),
            ("duration", f"{m.get('duration_s')} s" if "duration_s" in m else None),
            ("actuators", m.get("actuators")),
            ("controller", (m.get("controller") or {}).get("type")),
            ("tick", f"{plant.get('tick_s')} s" if "tick_s" in plant else None)]
    lines += ["| | |", "|---|---|"] + [f"| {k} | {v} |" for k, v in rows if v not in (None, "")]
    terrain = plant.get("terrain") or []
    if terrain:
        lines += ["", "## Terrain", ""]
        for i, el in enumerate(terrain):
            if isinstance(el, dict):
                args = ", ".join(f"{k}={v}" for k, v in el.items() if k != "type")
                lines.append(f"{i}. **{el.get('type')}** {args}")
    lines += ["", "## Reading the dashboard", "",
              "* 3D: the robot posed from ground truth (`world/robot`), ground-truth base axes "
              "(`world/base/truth`), wheel contacts (green dots) and rolling directions "
              "(arrows: green in contact, grey in the air; length: distance rolled in 0.5 s).",
              "* The locomotion loop's belief (runs with the WBC only): estimated base "
              "(`world/base/estimate`, blue wireframe box and axes), estimated contact forces "
              "(magenta arrows, `force_scale_m_per_n`: 2 mm/N by default, from the nominal "
              "stance's wheel contact points under the *estimated* base, not from the true "
              "wheels) and the estimated terrain "
              "normal (yellow).",
              "* The MPC plan (runs with a planner only), a plan every 0.2 s, in the estimator's "
              "world frame: the planned base (orange) and CoM (purple) trajectories over the "
              "horizon (`world/plan`; red: a "
              "rejected solve's fallback plan) and the first node's contact forces (orange "
              "arrows, from the nominal stance under the planned base); cleared when plans stop.",
              "* Gait: per-leg wheel contact (stance / swing) from ground truth; the contact "
              "schedule plots, per leg, estimated contact (thin blue), the contact planned for "
              "the plan's first node (orange) and true contact (wide grey): leg i's lane is i "
              "(no contact) .. i + 0.8 (contact), LF = 0 ... RH = 3.",
              "* Locomotion tab: forward speed and yaw rate command vs WBC reference vs truth, "
              "estimator errors (same tick), WBC solve time, QP failures, controller mode, "
              "MPC planner status (1 ok, 0 rejected), solve time and SQP iterations.",
              "* Time series on the `sim_time` timeline (seconds of simulated time).",
              "* Events: node state changes, stop requests, dropped payloads."]
    return "\n".join(lines)
