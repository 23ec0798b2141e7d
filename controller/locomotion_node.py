"""The locomotion loop on the LPC with emulated drives: CAN drive master + EKF + controller.

Per tick k: the IMU sample of tick k arrives (Zenoh, wired to this PC); the
master collects the drives' state of tick k (per_leg layout: one STATE_FD per bus,
sent at the tick unasked; per_drive: it sends SYNC(k) on the four buses and takes
sixteen STATE frames), the controller computes, and the master sends the COMMAND(k)
frames (one COMMAND_FD per bus, or four COMMAND) the drives apply over tick k+1.
In lockstep a missing STATE is asked for again (SYNC sent) and a command the
drives may have missed is re-sent while the loop idles; in realtime a STATE
missing at its deadline is a per-drive timeout and the last value holds.

Bring-up, before the clock runs: SYNC and COMMAND frames stamped 255 (tick -1)
with FREEZE setpoints and the control words that move each drive towards
OPERATION_ENABLED, until all sixteen are there; a drive that does not come up
within the timeout ends the run with its name.
"""

from __future__ import annotations

import contextlib
import logging
import time
from typing import Any

import numpy as np

from actuator_emulator.protocol.buses import mission_layout, open_mission_bus
from actuator_emulator.protocol.codec import BUS_NAMES, CanCodec
from actuator_emulator.protocol.multiplex import Multiplexer
from controller.drive_master import BringUpError, DriveMaster, joint_name
from controller.loop_shell import (
    CoreStats,
    PlanInbox,
    TeleopInbox,
    core_from_mission,
    plan_schedule,
    state_message,
)
from robot_model.robot import load_description
from rwlink.keys import key
from rwlink.messages import ImuSample
from rwlink.node_context import NodeContext
from rwlink.nodes import KEEP_FOR_RECOVERY
from rwlink.participant import LoopStats
from rwlink.session import NodeIO

log = logging.getLogger(__name__)
RESEND_AFTER_S = 0.05
#: Bring-up: how long the drives have to reach OPERATION_ENABLED once one of them has
#: answered, s; and how long the master waits for any drive to answer at all (the drives
#: process may still be starting: a fresh checkout compiles its kernels first), s.
BRINGUP_TIMEOUT_S = 10.0
BRINGUP_FIRST_ANSWER_TIMEOUT_S = 60.0
#: realtime: how long the loop waits for STATE frames after its SYNC (wall), s.
REALTIME_STATE_WAIT_S = 0.0015
BRINGUP_COUNTER = 255


class LocomotionLoop:
    def __init__(self, ctx: NodeContext, io: NodeIO, buses: dict[str, Any]) -> None:
        self.ctx, self.io, self.buses = ctx, io, buses
        self.master = DriveMaster(CanCodec(), mission_layout(ctx.mission.get("can", {})))
        self.desc = load_description()
        self.core, self.cfg = core_from_mission(ctx.mission)
        self.parts = CoreStats(self.core)
        self.teleop = TeleopInbox(io, ctx.run_id, self.cfg.teleop_timeout_s)
        self.publish_state = io.publisher("state", keep=KEEP_FOR_RECOVERY)  # nodes clocked on it
        self.plans = PlanInbox(io, ctx.run_id, plan_schedule(ctx.params), ctx.mode == "lockstep",
                               self.publish_state)
        self.mux = Multiplexer(buses)
        io.subscribe(key(ctx.run_id, "world", "plant", "imu"), ImuSample, self.mux.post)
        self.stats_master = LoopStats()
        self.last_frames: list[tuple[str, Any]] = []
        self.tick = -1
        self.sim_time_s = 0.0
        self.timeouts = 0
        io.serve_stats(self.stats)

    # -- CAN ----------------------------------------------------------------------
    def _send(self, bus: str, frames: list) -> None:
        for m in frames:
            self.buses[bus].send(m)

    def _sync_all(self, counter: int) -> None:
        for b in BUS_NAMES:
            self._send(b, [self.master.sync_frame(counter, self.sim_time_s)])

    def _pump(self, timeout_s: float, wake_on_can: bool = True, wake_on: str | None = None,
              wake_on_posted: bool = True) -> list[ImuSample]:
        """Hand every CAN frame to the master; return the IMU samples that arrived."""
        samples = []
        for ev in self.mux.poll(timeout_s, wake_on_can, wake_on, wake_on_posted):
            # A flood of frames (realtime, behind the wall clock) must not silence us.
            self.io.heartbeat("running" if self.tick >= 0 else "starting", self.tick,
                              self.sim_time_s)
            if ev[0] == "can":
                self.master.on_frame(ev[1], ev[2])
            elif isinstance(ev[1], ImuSample):
                samples.append(ev[1])
        return samples

    def _defer(self, samples: list[ImuSample]) -> None:
        self.mux.deferred.extend(("msg", m) for m in samples)

    # -- bring-up -----------------------------------------------------------------
    def bring_up(self) -> None:
        q_hold = np.asarray(self.desc.q_stand_joints)
        zeros = np.zeros(16)
        t_end = time.monotonic() + BRINGUP_FIRST_ANSWER_TIMEOUT_S
        answered = False
        while not self.master.all_operational():
            if self.io.stop_requested.is_set():
                return
            if not answered and self.master_has_state().any():
                answered = True
                t_end = time.monotonic() + BRINGUP_TIMEOUT_S
            if time.monotonic() > t_end:
                wait = BRINGUP_TIMEOUT_S if answered else BRINGUP_FIRST_ANSWER_TIMEOUT_S
                raise BringUpError(f"drives did not come up within {wait:.0f} s"
                                   + ("" if answered else " (none answered)") + ": "
                                   + ", ".join(self.master.not_operational()))
            self.io.heartbeat("starting", -1, 0.0, "bringing up drives")
            q_now, _, _ = self.master.joint_state()
            # FREEZE holds where the joint is; the setpoint only matters for JOINT_PD.
            q_ref = np.where(self.master_has_state(), q_now, q_hold)
            for b in BUS_NAMES:
                self._send(b, [self.master.sync_frame(BRINGUP_COUNTER, 0.0)])
                self._send(b, self.master.command_frames(b, BRINGUP_COUNTER, "FREEZE", q_ref,
                                                         zeros, zeros, zeros, zeros, 0.0))
            t_poll = time.monotonic() + 0.02
            while time.monotonic() < t_poll and not self.master.all_operational():
                self._defer(self._pump(0.005))  # IMU samples: the clock has started
        log.info("all 16 drives OPERATION_ENABLED")

    def master_has_state(self) -> np.ndarray:
        return np.array([h.state_frames > 0 for h in self.master.health])

    # -- the cyclic loop ----------------------------------------------------------
    def run(self) -> None:
        io = self.io
        self.bring_up()
        lockstep = self.ctx.mode == "lockstep"
        last_send = time.monotonic()
        while not io.stop_requested.is_set():
            io.heartbeat("running" if self.tick >= 0 else "ready", self.tick, self.sim_time_s)
            # Between cycles only the IMU sample of the next tick matters: late frames
            # (the drives' early STATE of it) wait in the socket, not in a wake-up. In
            # lockstep the next tick needs both, and the plant's IMU sample nearly always
            # comes before the drives' STATE (the drives answer the plant's joint state):
            # one wake-up, on the last bus's STATE (the barrier, see _cycle).
            missing = self.master.missing(self.tick + 1) if lockstep and self.tick >= 0 else []
            if missing:
                got = self._pump(0.02, wake_on_can=False, wake_on=BUS_NAMES[max(missing) // 4],
                                 wake_on_posted=False)
            else:
                got = self._pump(0.02, wake_on_can=False)
            samples = sorted((m for m in got if m.tick > self.tick), key=lambda m: m.tick)
            if not samples:
                if lockstep and self.last_frames and time.monotonic() - last_send > RESEND_AFTER_S:
                    for b, frames in self.last_frames:  # the drives may have missed them
                        self._send(b, frames)
                    last_send = time.monotonic()
                continue
            if lockstep:  # every tick, in order
                self._defer(samples[1:])
                imu = samples[0]
            else:  # realtime: the newest only
                imu = samples[-1]
            if self._cycle(imu, lockstep):
                last_send = time.monotonic()

    def _cycle(self, imu: ImuSample, lockstep: bool) -> bool:
        t0 = time.perf_counter()
        k = imu.tick
        self.sim_time_s = imu.sim_time_s
        if self.master.sync_every_tick:  # per_leg: the drives report at the tick unasked
            self._sync_all(k)
        resend = time.monotonic() + RESEND_AFTER_S
        deadline = time.perf_counter() + REALTIME_STATE_WAIT_S
        while missing := self.master.missing(k):
            if self.io.stop_requested.is_set():
                return False
            if lockstep:
                # Lockstep barrier: the drives send STATE(k) bus by bus in BUS_NAMES order,
                # so the loop waits on the last bus still missing (one wake-up, not one per
                # frame, and no extra message); every bus is drained then.
                last = BUS_NAMES[max(missing) // 4]
                self._defer(self._pump(0.02, wake_on_can=False, wake_on=last))
                if time.monotonic() > resend:
                    self._sync_all(k)
                    resend = time.monotonic() + RESEND_AFTER_S
                    self.io.heartbeat("waiting", k, self.sim_time_s,
                                      "STATE from " + ", ".join(joint_name(j) for j in missing))
            else:
                self._defer(self._pump(max(deadline - time.perf_counter(), 0.0)))
                if time.perf_counter() >= deadline:
                    for j in missing:
                        self.master.health[j].timeouts += 1
                    self.timeouts += len(missing)
                    break
        t1 = time.perf_counter()
        q, dq, tau = self.master.joint_state()
        self.core.use_plan(self.plans.plan_for(
            k, self.io.stop_requested.is_set,
            lambda j: self.io.heartbeat("waiting", j, self.sim_time_s, "MPC plan")))
        out = self.core.step(imu.sim_time_s, self.ctx.tick_s, np.asarray(imu.accel_mps2),
                             np.asarray(imu.gyro_radps), q, dq, tau, self.teleop.current())
        t2 = time.perf_counter()
        self.last_frames = []
        for b in BUS_NAMES:
            frames = self.master.command_frames(b, k, "JOINT_PD", out.q_des, out.dq_des,
                                                out.tau_ff, out.kp, out.kd, self.sim_time_s)
            self._send(b, frames)
            self.last_frames.append((b, frames))
        # (The drives' barrier: COMMAND(k) of the last bus, RH, is sent last.)
        t3 = time.perf_counter()
        self.parts.add(self.sim_time_s)
        self.stats_master.add(self.sim_time_s, ((t1 - t0) + (t3 - t2)) * 1e3)
        if k % self.cfg.state_every_ticks == 0:
            state = state_message(out, k, self.sim_time_s, self.core.unusable_steps,
                                  (t2 - t1) * 1e3, *((q, dq) if self.plans.enabled else ()))
            self.plans.sent_state(state)
            self.publish_state(state)
        self.tick = k
        return True

    def stats(self) -> dict[str, Any]:
        ctrl = self.parts.controller(self.ctx.tick_s)
        ctrl["decode_errors"] = self.io.counters.decode_errors
        ctrl["teleop_commands"] = self.teleop.received
        ctrl.update(plans_received=self.plans.received, plans_tracked=self.core.plans_tracked,
                    stale_plan_ticks=self.core.stale_plan_ticks, plan_waits=self.plans.waits)
        master = self.stats_master.summary(self.ctx.tick_s)
        master.update(self.master.summary())
        master["deadline_misses"] = self.timeouts
        return {**ctrl, "also": {"drive_master": master,
                                 "estimator": self.parts.estimator(self.ctx.tick_s)}}


def run(ctx: NodeContext) -> None:
    codec = CanCodec()
    rx = frozenset().union(*(codec.ids_sent_by(n) for n in ("HAA", "HFE", "KFE", "WHEEL", "LEG")))
    with contextlib.ExitStack() as stack:
        io = stack.enter_context(NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node))
        buses = {b: stack.enter_context(open_mission_bus(ctx.mission.get("can", {}), ctx.run_id,
                                                         b, "master", rx_ids=rx))
                 for b in BUS_NAMES}
        loop = LocomotionLoop(ctx, io, buses)
        stack.callback(loop.mux.close)
        loop.run()
