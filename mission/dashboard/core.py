"""The dashboard's pure core: decoded messages in, batched Rerun columns out.

No Zenoh, no threads, no wall clock: the process shell (:mod:`.node`) feeds messages in
order of arrival from one thread and calls :meth:`DashboardCore.flush` when
:meth:`DashboardCore.due` says a batch is complete. Everything is stamped on the
``sim_time`` timeline (a duration: seconds of simulated time).

Messages are only kept (references) when they arrive; a flush turns each buffer into
arrays once and sends every signal with one ``send_columns``. The work is split by source:

* :mod:`.truth` — ground truth: base and leg series, true contact lanes, gait diagram,
  the posed robot (FK at ``pose_hz``), wheel contacts and rolling directions;
* :mod:`.locomotion` — the locomotion loop's state: command, reference, estimate, WBC
  status, estimated contact lanes, estimator errors; the estimated base, forces, normal;
* :mod:`.plan` — the MPC's plans: status series, planned lanes, planned trajectories;
* :mod:`.actuation` — the IMU and the joint commands / drive outputs;
* :mod:`.health` — heartbeats, node / CAN / drive statistics, the event log.

Entity paths are in :mod:`.paths`; the blueprint (:mod:`.blueprint`) is laid out on them.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import rerun as rr

from robot_sim.terrain import Element
from rwlink.messages import (
    Heartbeat,
    ImuSample,
    JointCommand,
    JointState,
    LocomotionState,
    MpcPlanMsg,
    SensorFrame,
    TruthState,
)

from . import paths as p
from .actuation import ActuationLog
from .columns import CoreCounters, Out
from .health import HealthLog
from .locomotion import LocomotionLog
from .mission_text import mission_markdown
from .plan import PlanLog
from .robot_meshes import RobotPoser, RobotVisual
from .terrain import log_terrain
from .truth import TruthLog

__all__ = ["DashboardConfig", "DashboardCore"]


@dataclass(frozen=True)
class DashboardConfig:
    """flush_s: sim time per batch; pose_hz: robot/contact sampling (sim time);
    scalar_hz: time-series sampling, 0 = every message; meshes: log the robot's meshes;
    plane_half_extent_m: drawn size of huge ground planes; arrow_horizon_s: a rolling
    arrow is as long as the wheel rolls in this time (clipped to 0.05..1 m);
    force_scale_m_per_n: drawn length of an estimated contact force [m/N];
    normal_length_m: drawn length of the estimated terrain normal [m];
    plan_hz: MPC plan drawing rate (sim time), 0 = every plan; plan_stale_s: a drawn plan
    is cleared this long after the last plan (sim time) [s], 0 = never; trail_hz: points
    per second of the drawn base paths (truth, estimate)."""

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
    trail_hz: float = 10.0

    def __post_init__(self) -> None:
        for name in ("pose_hz", "scalar_hz", "plan_hz", "plan_stale_s", "trail_hz"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"DashboardConfig.{name}={getattr(self, name)}: must be >= 0")

    @staticmethod
    def from_params(params: dict[str, Any]) -> DashboardConfig:
        names = DashboardConfig.__dataclass_fields__
        return DashboardConfig(**{k: v for k, v in params.items() if k in names})


def _period(hz: float) -> float:
    return 1.0 / hz if hz > 0 else 0.0


class DashboardCore:
    """Turns a run's decoded messages into a Rerun recording (see module docstring).

    Args:
        rec: the recording stream to log into (its sinks are the caller's business).
        tick_s: plant tick, to stamp messages that carry ticks only (commands, drives).
        config: sampling and batching.
        visual: robot meshes (``None``: no meshes); poser: FK (``None``: no poses,
            contacts, rolling arrows or force arrows).
        terrain: terrain elements (drawn, and used for the base height above ground).
    """

    def __init__(self, rec: rr.RecordingStream, tick_s: float,
                 config: DashboardConfig | None = None, *, visual: RobotVisual | None = None,
                 poser: RobotPoser | None = None, terrain: Iterable[Element] = ()) -> None:
        self.rec = rec
        self.tick_s = float(tick_s)
        self.cfg = cfg = config or DashboardConfig()
        self.visual = visual
        self.terrain = tuple(terrain)
        self.counters = CoreCounters()
        self.latest_t = 0.0
        self._last_flush_t = 0.0
        self._started = False
        out = self.out = Out(rec)
        sdt, pdt = _period(cfg.scalar_hz), _period(cfg.pose_hz)
        stance_B = poser.nominal_stance_B() if poser is not None else None
        self.health = HealthLog(out)
        tdt = _period(cfg.trail_hz)
        self.truth = TruthLog(out, sdt, pdt, poser, self.terrain, cfg.arrow_horizon_s, tdt)
        self.locomotion = LocomotionLog(out, sdt, pdt, cfg.flush_s, stance_B,
                                        cfg.force_scale_m_per_n, cfg.normal_length_m,
                                        self.health.event, tdt)
        self.plan = PlanLog(out, sdt, _period(cfg.plan_hz), cfg.plan_stale_s, stance_B,
                            cfg.force_scale_m_per_n, self.health.event)
        self.actuation = ActuationLog(out, self.tick_s, sdt)

    # -- static content ------------------------------------------------------------------
    def start(self, mission: dict[str, Any] | None = None, run_id: str = "") -> None:
        """Log the static content: world axes, robot meshes, terrain, mission text, styles."""
        rec = self.rec
        rec.log(p.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if self.visual is not None and self.cfg.meshes:
            for m in self.visual.meshes:
                rec.log(f"{p.ROBOT}/{m.body}/{m.name}",
                        rr.Mesh3D(vertex_positions=m.vertices, triangle_indices=m.faces,
                                  vertex_normals=m.normals, vertex_colors=m.colors), static=True)
        log_terrain(rec, self.terrain, self.cfg.plane_half_extent_m)
        self.truth.start()
        rec.log(p.MISSION_INFO, rr.TextDocument(mission_markdown(mission, run_id),
                                                media_type="text/markdown"), static=True)
        self._started = True

    # -- messages ------------------------------------------------------------------------
    def _advance(self, t: float) -> None:
        if t > self.latest_t:
            self.latest_t = t

    def event(self, t: float | None, text: str, level: str = "INFO") -> None:
        """A line on the mission's event log (at sim time ``t``, default: the latest)."""
        self.health.event(self.latest_t if t is None else t, text, level)

    def on_truth(self, m: TruthState) -> None:
        self.counters.count("truth")
        self._advance(m.sim_time_s)
        self.truth.on_truth(m)
        self.locomotion.on_truth(m)

    def on_locomotion(self, m: LocomotionState) -> None:
        """The locomotion loop's estimate, reference and WBC status."""
        self.counters.count("locomotion")
        self._advance(m.sim_time_s)
        self.locomotion.on_locomotion(m)

    def on_plan(self, m: MpcPlanMsg) -> None:
        """A whole-body MPC plan, stamped at ``t0_s``."""
        self.counters.count("plan")
        self._advance(m.t0_s)
        self.plan.on_plan(m)

    def on_sensors(self, m: SensorFrame) -> None:
        self.counters.count("sensors")
        self._advance(m.sim_time_s)
        self.actuation.on_sensors(m)

    def on_imu(self, m: ImuSample) -> None:
        self.counters.count("imu")
        self._advance(m.sim_time_s)
        self.actuation.on_imu(m)

    def on_joint_state(self, m: JointState) -> None:
        """The plant's joint state for the drive emulators equals the truth's joints: counted
        (and advancing time), not plotted twice."""
        self.counters.count("joint_state")
        self._advance(m.sim_time_s)

    def on_command(self, m: JointCommand) -> None:
        self.counters.count("command")
        self.actuation.on_command(m)

    def on_drive_output(self, m: JointCommand) -> None:
        """The drives' 16-joint output through CAN (plotted per leg, i.e. per bus)."""
        self.counters.count("drives")
        self.actuation.on_drive_output(m)

    def on_heartbeat(self, m: Heartbeat) -> None:
        self.counters.count("heartbeat")
        self.health.on_heartbeat(m, self.latest_t)

    def on_stats(self, node: str, stats: dict[str, Any], t: float | None = None) -> None:
        """Numbers from a node's stats (a query's reply, or the dashboard's own)."""
        self.counters.count("stats")
        self.health.on_stats(node, stats, self.latest_t if t is None else t)

    # -- batching ------------------------------------------------------------------------
    def due(self) -> bool:
        """A batch is complete: ``flush_s`` of sim time since the last flush."""
        return self.latest_t >= self._last_flush_t + self.cfg.flush_s

    def flush(self) -> int:
        """Send every buffered row; return how many rows (time points x signals) were sent."""
        if not self._started:
            self.start()
        n = self.truth.flush()
        n += self.locomotion.flush(self.latest_t)
        n += self.plan.flush(self.latest_t)
        n += self.actuation.flush()
        n += self.health.flush()
        self._last_flush_t = self.latest_t
        self.counters.flushes += 1
        self.counters.rows += n
        return n
