"""Process shell of the dashboard (operator host): the run's topics in, ``recording.rrd`` out.

Not a clocked node: it takes no part in the lockstep clock and never slows the plant.
Zenoh callbacks only decode (NodeIO) and enqueue; the main loop (heartbeats) hands the
messages to :class:`~mission.dashboard.core.DashboardCore` in arrival order and flushes
a batch every ``flush_s`` of sim time. Every topic is optional: a run without some
publisher still records what there is. Malformed payloads are counted by NodeIO (and
noted on the mission event log), never logged.

Params (``NodeSpec.params``): ``viewer`` ("none" | "spawn" | "serve"), ``grpc_port``,
``web_port``, ``rrd`` (file name in the run folder, default ``recording.rrd``),
``stats_period_s`` (wall period of the nodes' stats queries; 0: never), and the
:class:`~mission.dashboard.core.DashboardConfig` fields (``flush_s``, ``pose_hz``,
``scalar_hz``, ``meshes``, ``plane_half_extent_m``, ``plan_hz``, ``plan_stale_s``).
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import zenoh

from rwlink.keys import key, truth_key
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
from rwlink.node_context import NodeContext
from rwlink.session import NodeIO

if TYPE_CHECKING:  # the heavy modules (rerun, trimesh, pinocchio) load after Zenoh is up
    import rerun as rr

    from .core import DashboardConfig, DashboardCore

log = logging.getLogger(__name__)
LOOP_S = 0.01


def topics(run: str, detail: bool = True) -> list[tuple[str, type, str]]:
    """(key, schema, kind) of everything the dashboard listens to.

    By default the plant's 50 Hz previews: ground truth (``truth/preview``), the IMU
    (``imu_preview``) and the joint rule it applies (``command_preview``: the drives'
    output through CAN, the controller's command with ideal actuators); the locomotion
    loop's state, the MPC's plans and heartbeats. Every 400 Hz topic the dashboard
    subscribes to costs its publisher one more delivery per tick, which on a 2-core
    machine shows in the run's real-time factor: ``detail`` True takes the full-rate
    topics instead. The locomotion state comes every ``state_every_ticks`` (4: 100 Hz)
    and only from the WBC (absent with the impedance controller: nothing is drawn); the
    plans (~22 kB at 50 Hz) only from a planner (absent without one).
    """
    plant = ("world", "plant")
    out = [(truth_key(run, "state" if detail else "preview"), TruthState, "truth"),
           (key(run, "lpc", "controller", "state"), LocomotionState, "locomotion"),
           (key(run, "lpc", "planner", "plan"), MpcPlanMsg, "plan")]
    if detail:
        out += [
            (key(run, *plant, "sensors"), SensorFrame, "sensors"),
            (key(run, *plant, "imu"), ImuSample, "imu"),
            (key(run, *plant, "joint_state"), JointState, "joint_state"),
            (key(run, "lpc", "controller", "joint_command"), JointCommand, "command"),
            (key(run, "world", "drives", "output"), JointCommand, "drives"),
        ]
    else:
        out += [(key(run, *plant, "imu_preview"), ImuSample, "imu"),
                (key(run, *plant, "command_preview"), JointCommand, "applied")]
    out.append((f"rw/{run}/*/*/heartbeat", Heartbeat, "heartbeat"))
    return out


class DashboardNode:
    """The loop around the core; ``run()`` returns when a stop is requested."""

    def __init__(self, ctx: NodeContext, io: NodeIO) -> None:
        self.ctx, self.io = ctx, io
        p = ctx.params
        self.cfg: DashboardConfig | None = None
        self.stats_period_s = float(p.get("stats_period_s", 2.0))
        self.rrd_path = Path(ctx.run_dir) / str(p.get("rrd", "recording.rrd"))
        self.inbox: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self.flush_ms: list[float] = []
        self.ingest_s = 0.0
        self.handled = 0
        self.t_first: float | None = None
        self.last_tick = -1
        self.rec: rr.RecordingStream | None = None
        self.url: str | None = None
        self.core: DashboardCore | None = None
        self._seen_decode_errors = 0
        self._closed = False
        for k, schema, kind in topics(ctx.run_id, bool(p.get("detail", False))):
            io.subscribe(k, schema, self._enqueue(kind))
        io.serve_stats(self.stats)  # answers from the start (the launcher asks at the end)

    def _enqueue(self, kind: str):
        put = self.inbox.put

        def cb(msg: Any) -> None:
            put((kind, msg))

        return cb

    # -- stats ------------------------------------------------------------------------
    def stats(self) -> dict[str, Any]:
        fm = np.asarray(self.flush_ms) if self.flush_ms else np.zeros(1)
        wall = time.monotonic() - self.t_first if self.t_first is not None else 0.0
        c = self.core.counters if self.core is not None else None
        return {
            "rate_hz": self.handled / wall if wall > 0 else 0.0,
            "deadline_misses": 0,
            "solve_ms_p50": float(np.percentile(fm, 50)),
            "solve_ms_p99": float(np.percentile(fm, 99)),
            "decode_errors": self.io.counters.decode_errors,
            "messages": self.handled,
            "messages_by_kind": dict(c.messages) if c else {},
            "flushes": c.flushes if c else 0,
            "rows": c.rows if c else 0,
            "ingest_us_per_message": 1e6 * self.ingest_s / self.handled if self.handled else 0.0,
            "sim_time_s": self.core.latest_t if self.core else 0.0,
            "recording": str(self.rrd_path),
            "viewer_url": self.url,
        }

    def _query_stats(self) -> None:
        own = self.ctx.node

        def on_reply(reply: zenoh.Reply) -> None:
            ok = reply.ok
            if ok is None:
                return
            node = str(ok.key_expr).split("/")[3]
            if node == own:
                return
            try:
                self.inbox.put(("stats", (node, json.loads(ok.payload.to_bytes()))))
            except ValueError:
                log.warning("unreadable stats from %s", node)

        try:
            self.io.session.get(f"rw/{self.ctx.run_id}/*/*/stats", on_reply, timeout=1.0)
        except Exception:
            log.exception("stats query failed")

    # -- loop -------------------------------------------------------------------------
    def _drain(self) -> None:
        core = self.core
        emulated = (self.ctx.mission or {}).get("actuators", "emulated") == "emulated"
        handlers = {"truth": core.on_truth, "sensors": core.on_sensors, "imu": core.on_imu,
                    "joint_state": core.on_joint_state, "command": core.on_command,
                    "drives": core.on_drive_output, "heartbeat": core.on_heartbeat,
                    "locomotion": core.on_locomotion, "plan": core.on_plan,
                    "applied": core.on_drive_output if emulated else core.on_command}
        t0 = time.perf_counter()
        n = 0
        while True:
            try:
                kind, msg = self.inbox.get_nowait()
            except queue.Empty:
                break
            if kind == "stats":
                core.on_stats(*msg)
            else:
                handlers[kind](msg)
                if kind == "truth":
                    self.last_tick = msg.tick
            n += 1
            if core.due():
                self._flush()
        if n:
            if self.t_first is None:
                self.t_first = time.monotonic()
            self.handled += n
            self.ingest_s += time.perf_counter() - t0

    def _flush(self) -> None:
        t0 = time.perf_counter()
        self.core.flush()
        dt = time.perf_counter() - t0
        self.flush_ms.append(1e3 * dt)
        self.ingest_s -= dt  # counted as flush time, not ingest time

    def _note_decode_errors(self) -> None:
        n = self.io.counters.decode_errors
        if n > self._seen_decode_errors:
            keys = ", ".join(f"{k} ({v})" for k, v in sorted(self.io.counters.by_key.items()))
            self.core.event(None, f"dashboard: {n - self._seen_decode_errors} malformed payload(s) "
                                  f"dropped; by key: {keys}", "WARN")
            self._seen_decode_errors = n

    def _load(self) -> dict[str, Any]:
        """Import the heavy modules, open the recording, load the robot meshes (seconds of
        work) before the node announces itself: the plant starts the clock only once every
        node is up, so this work never competes with the run's loops."""
        result: dict[str, Any] = {}
        p = self.ctx.params

        def work() -> None:
            try:
                from .blueprint import dashboard_blueprint
                from .core import DashboardConfig
                from .recording import DEFAULT_GRPC_PORT, open_recording

                result["cfg"] = cfg = DashboardConfig.from_params(p)
                result["rec"], result["url"] = open_recording(
                    self.rrd_path, self.ctx.run_id, blueprint=dashboard_blueprint(self.ctx.mission),
                    viewer=str(p.get("viewer", "none")),
                    grpc_port=int(p.get("grpc_port", DEFAULT_GRPC_PORT)),
                    web_port=p.get("web_port"))
            except BaseException as e:
                result["error"] = e
                return
            try:
                from .terrain import elements_from_mission

                result["terrain"] = elements_from_mission(self.ctx.mission)
            except Exception as e:  # a bad terrain must not cost the recording
                log.warning("terrain not drawn: %s", e)
            try:
                from .robot_meshes import RobotPoser, load_robot_visual

                visual = load_robot_visual() if cfg.meshes else None
                result["visual"] = visual
                result["poser"] = RobotPoser(visual.bodies if visual else None)
            except Exception:
                log.exception("robot model not available; 3D robot skipped")

        th = threading.Thread(target=work, name="dashboard-load", daemon=True)
        th.start()
        th.join()
        self.rec, self.url = result.get("rec"), result.get("url")
        if "error" in result:
            raise result["error"]
        return result

    def run(self) -> None:
        io = self.io
        try:
            loaded = self._load()
            from .core import DashboardCore

            self.cfg = loaded["cfg"]
            self.core = DashboardCore(self.rec, self.ctx.tick_s, self.cfg,
                                      visual=loaded.get("visual"), poser=loaded.get("poser"),
                                      terrain=loaded.get("terrain", ()))
            self.core.start(self.ctx.mission, self.ctx.run_id)
            t_stats = time.monotonic()
            while not io.stop_requested.is_set():
                io.heartbeat("running", self.last_tick, self.core.latest_t)
                self._drain()
                now = time.monotonic()
                if self.stats_period_s > 0 and now - t_stats >= self.stats_period_s:
                    t_stats = now
                    self._note_decode_errors()
                    self._query_stats()
                    self.core.on_stats(self.ctx.node, self.stats())
                io.stop_requested.wait(LOOP_S)
        finally:
            self.finish()

    def finish(self) -> None:
        """Last batch, then the file's footer. Safe twice."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.core is not None:
                self.io.heartbeat("stopping", self.last_tick, self.core.latest_t, force=True)
                self._drain()
                self._note_decode_errors()
                self.core.on_stats(self.ctx.node, self.stats())
                self.core.event(None, f"dashboard stopped: {self.io.stop_reason or 'stop requested'}")
                self._flush()
                log.info("dashboard: %d messages, %d flushes, recording %s", self.handled,
                         self.core.counters.flushes, self.rrd_path)
        finally:
            if self.rec is not None:
                from .recording import close_recording

                close_recording(self.rec)


def run(ctx: NodeContext) -> None:
    with NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node) as io:
        DashboardNode(ctx, io).run()
