"""What both locomotion-loop shells share: building the core from the mission, the
teleop inbox, and the LocomotionState message.

Teleop is a live human command, so its freshness is judged on the wall clock (in
the shell, never in the core); a lockstep run driven by teleop is therefore not
reproducible, while a scripted one is.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from controller.config import BUILTIN_CONTROLLERS, BUILTIN_ESTIMATORS, ControllerConfig, EstimatorConfig
from controller.locomotion_core import LocomotionCore, LocomotionOutput, StartPose2D
from controller.plugin import LoopSetup, build_controller, build_estimator
from robot_model.robot import load_description
from rwlink.clock import Schedule
from rwlink.config import from_dict
from rwlink.keys import key
from rwlink.messages import LocomotionState, MpcPlanMsg, VelocityCommand
from rwlink.participant import LoopStats
from rwlink.session import NodeIO

#: Where live velocity commands arrive (``rollerwalk teleop`` publishes there).
TELEOP_HOST, TELEOP_NODE, TELEOP_TOPIC = "operator", "teleop", "cmd_vel"


def teleop_key(run_id: str) -> str:
    return key(run_id, TELEOP_HOST, TELEOP_NODE, TELEOP_TOPIC)


def core_from_mission(mission: dict[str, Any]) -> tuple[LocomotionCore, ControllerConfig]:
    """The locomotion core a mission asks for (its controller and estimator sections, a
    user's controller or estimator built from them, its start pose), timed with
    ``time.perf_counter`` for the node statistics."""
    cfg = from_dict(ControllerConfig, mission.get("controller"), "$.controller")
    est = from_dict(EstimatorConfig, mission.get("estimator"), "$.estimator")
    start = (mission.get("plant") or {}).get("start") or {}
    pose = StartPose2D(float(start.get("x_m", 0.0)), float(start.get("y_m", 0.0)),
                       math.radians(float(start.get("yaw_deg", 0.0))))
    desc = load_description()
    tick_s = float((mission.get("plant") or {}).get("tick_s", 0.0025))
    setup = LoopSetup(desc, tick_s, int(mission.get("seed", 0)))
    user_ctl = (None if cfg.type in BUILTIN_CONTROLLERS
                else build_controller(cfg.type, cfg.params, setup))
    user_est = (None if est.type in BUILTIN_ESTIMATORS
                else build_estimator(est.type, est.params, setup))
    core = LocomotionCore(desc, cfg.gains, cfg.command, cfg.locomotion, start=pose,
                          use_wbc=cfg.type == "wbc", timer=time.perf_counter,
                          controller=user_ctl, estimator=user_est)
    return core, cfg


class TeleopInbox:
    """The newest VelocityCommand and when it came (wall clock, monotonic)."""

    def __init__(self, io: NodeIO, run_id: str, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self._lock = threading.Lock()
        self._latest: tuple[float, VelocityCommand] | None = None
        self.received = 0
        io.subscribe(teleop_key(run_id), VelocityCommand, self._on)

    def _on(self, msg: VelocityCommand) -> None:
        with self._lock:
            self._latest = (time.monotonic(), msg)
            self.received += 1

    def current(self) -> tuple[float, float] | None:
        """(forward m/s, yaw rate rad/s) if a command arrived within the timeout."""
        with self._lock:
            latest = self._latest
        if latest is None or time.monotonic() - latest[0] > self.timeout_s:
            return None
        return latest[1].forward_mps, latest[1].yaw_rate_radps


class CoreStats:
    """Per-node statistics of the core's two parts: ``estimator`` and ``controller``."""

    def __init__(self, core: LocomotionCore) -> None:
        self.core = core
        self.est, self.ctrl = LoopStats(), LoopStats()

    def add(self, sim_time_s: float) -> None:
        est_ms, ctrl_ms = self.core.last_ms
        self.est.add(sim_time_s, est_ms)
        self.ctrl.add(sim_time_s, ctrl_ms)

    def controller(self, tick_s: float) -> dict[str, Any]:
        s = self.ctrl.summary(tick_s)
        s.update(mode=self.core.mode, type=self.core.controller_type,
                 wbc_unusable_steps=self.core.unusable_steps)
        s.update(_plugin_summary(self.core.user))
        return s

    def estimator(self, tick_s: float) -> dict[str, Any]:
        s = self.est.summary(tick_s)
        e = self.core.estimator
        s.update(deadline_misses=0, decode_errors=0,
                 type=self.core.estimator_type,
                 rejected_imu_samples=int(getattr(e, "rejected_imu", 0)),
                 rejected_joint_samples=int(getattr(e, "rejected_joints", 0)))
        if self.core.estimator_type != "ekf":
            s.update(_plugin_summary(e))
        return s


def _plugin_summary(plugin: Any) -> dict[str, Any]:
    """A user controller's or estimator's own figures (its ``summary()``, if any), as
    plain data under ``plugin``."""
    summary = getattr(plugin, "summary", None)
    if not callable(summary):
        return {}
    from rwlink.nodes import plain_data

    return {"plugin": plain_data(summary())}


def plan_schedule(params: dict[str, Any]) -> Schedule | None:
    """When the planner plans and its plans fall due, from the loop node's launch
    parameters (``plan_schedule``: the launch description gives the planner's schedule
    when the mission enables it); None: no planner."""
    value = params.get("plan_schedule")
    return None if value is None else from_dict(Schedule, value, "$.params.plan_schedule")


class PlanInbox:
    """The planner's plans by due tick, for the loop.

    Lockstep: at a tick where a plan falls due (``(k - latency) % period == 0``) the loop
    waits for exactly that plan, re-publishing the state it is computed from while it
    waits (so a restarted planner catches up), which keeps runs reproducible.
    Realtime: the newest plan that has arrived, never waiting. ``schedule``: the
    planner's (:func:`plan_schedule`); None: no planner, no plans.
    """

    def __init__(self, io: NodeIO, run_id: str, schedule: Schedule | None, lockstep: bool,
                 publish_state) -> None:  # noqa: ANN001
        self.enabled = schedule is not None
        s = schedule or Schedule()
        self.period, self.latency = s.period_ticks, s.latency_ticks
        self.lockstep = lockstep
        self.publish_state = publish_state
        self._cond = threading.Condition()
        self._by_due: dict[int, MpcPlanMsg] = {}
        self._newest: MpcPlanMsg | None = None
        self._states: dict[int, LocomotionState] = {}
        self.current = None  # motion.plan.MpcPlan in use
        self._current_due = -1
        self.received = 0
        self.waits = 0
        if self.enabled:
            io.subscribe(key(run_id, "lpc", "planner", "plan"), MpcPlanMsg, self._on)

    def _on(self, msg: MpcPlanMsg) -> None:
        with self._cond:
            self.received += 1
            self._by_due[msg.due_tick] = msg
            while len(self._by_due) > 16:
                del self._by_due[min(self._by_due)]
            if self._newest is None or msg.due_tick >= self._newest.due_tick:
                self._newest = msg
            self._cond.notify_all()

    def sent_state(self, msg: LocomotionState) -> None:
        """Remember a published state (to re-publish it while its plan is awaited)."""
        if self.enabled:
            self._states[msg.tick] = msg
            while len(self._states) > 16:
                del self._states[min(self._states)]

    def due_at(self, tick: int) -> bool:
        src = tick - self.latency
        return self.enabled and src >= 0 and src % self.period == 0

    def plan_for(self, tick: int, stopping, heartbeat):  # noqa: ANN001, ANN201
        """The plan to track at ``tick`` (None: none yet); see the class doc."""
        if not self.enabled:
            return None
        msg = None
        if self.lockstep and self.due_at(tick):
            t_resend = time.monotonic() + 0.05
            with self._cond:
                while tick not in self._by_due and not stopping():
                    self.waits += 1
                    self._cond.wait(0.01)
                    heartbeat(tick)
                    if time.monotonic() > t_resend and (s := self._states.get(
                            tick - self.latency)) is not None:
                        self.publish_state(s)
                        t_resend = time.monotonic() + 0.05
                msg = self._by_due.get(tick)
        elif not self.lockstep:
            with self._cond:
                msg = self._newest
        if msg is not None and msg.due_tick != self._current_due and (
                msg.due_tick <= tick or not self.lockstep):
            from motion.plan_message import from_message

            self.current = from_message(msg)
            self._current_due = msg.due_tick
        return self.current


def state_message(out: LocomotionOutput, tick: int, sim_time_s: float, qp_failures: int,
                  solve_ms: float, q_joints=None, dq_joints=None) -> LocomotionState:  # noqa: ANN001
    """The LocomotionState of one tick's output (with the joints when the planner needs them)."""
    e = out.estimate
    ref = out.reference
    ref_v = ref.base_linvel_W.tolist() if ref is not None else [0.0, 0.0, 0.0]
    ref_w = float(ref.base_angvel_W[2]) if ref is not None else 0.0
    return LocomotionState(
        tick, sim_time_s, e.base_pos_m.tolist(), e.base_quat_wxyz.tolist(),
        e.base_linvel_mps.tolist(), e.base_angvel_radps.tolist(),
        [bool(c) for c in e.contact], e.contact_force_n.reshape(12).tolist(),
        e.terrain_normal.tolist(), float(out.command[0]), float(out.command[1]), ref_v, ref_w,
        out.mode, qp_failures, solve_ms,
        None if q_joints is None else [float(x) for x in q_joints],
        None if dq_joints is None else [float(x) for x in dq_joints])
