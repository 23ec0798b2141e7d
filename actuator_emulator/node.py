"""Process shell of one bus's drive emulators: Zenoh to the plant, CAN to the master.

Per tick k (lockstep): the plant's joint state of tick k arrives; the drives
wait for the master's command of tick k-1 (stamped (k-1) mod 256; at k = 0 the
bring-up command, stamped 255), advance over [k, k+1] and send the plant what
they apply; the master's SYNC(k) is answered with the drives' STATE at tick k.
In realtime nobody waits: the newest command applies, the watchdog runs.
Every frame on the bus is logged with sim time to ``can/<bus>.log``.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np

from actuator_emulator.bus_core import BusEmulator
from actuator_emulator.protocol.buses import open_mission_bus
from actuator_emulator.protocol.busload import frame_time_s
from actuator_emulator.protocol.canlog import CanRunLog
from actuator_emulator.protocol.codec import BUS_NAMES, CanCodec, FrameKind
from actuator_emulator.protocol.multiplex import Multiplexer
from robot_sim.description import load_description
from rwlink.keys import key
from rwlink.messages import BusDriveOutput, JointState, TickAck
from rwlink.node_context import NodeContext
from rwlink.participant import solve_ms_percentiles
from rwlink.session import NodeIO

log = logging.getLogger(__name__)


class DriveBusNode:
    def __init__(self, ctx: NodeContext, io: NodeIO, canbus: Any, canlog: CanRunLog) -> None:
        self.ctx, self.io, self.canbus, self.canlog = ctx, io, canbus, canlog
        self.bus: str = ctx.params["bus"]
        b = BUS_NAMES.index(self.bus)
        self.joints = np.arange(4 * b, 4 * b + 4)
        desc = load_description()
        self.codec = CanCodec()
        self.core = BusEmulator(self.bus, self.codec, desc.position_lower[self.joints],
                                desc.position_upper[self.joints], ctx.rng(0), ctx.tick_s)
        self.mux = Multiplexer({self.bus: canbus})
        io.subscribe(key(ctx.run_id, "world", "plant", "joint_state"), JointState, self.mux.post)
        # Lockstep barrier: the master announces on Zenoh that its COMMAND frames of a
        # tick are out, so the drives wait for one wake-up instead of one per frame.
        master_host, _, master_node = str(ctx.params.get("master", "lpc/controller")).partition("/")
        io.subscribe(key(ctx.run_id, master_host, master_node, "commands_sent"), TickAck,
                     self.mux.post)
        self.publish = io.publisher("output")
        self.tick = -1  # last tick advanced
        self.sim_time_s = 0.0
        self.answered: dict[int, BusDriveOutput] = {}
        self._sync_answered = False
        self.bus_time_s = 0.0
        self.waits = 0
        self.step_ms: list[float] = []
        io.serve_stats(self.stats)

    # -- CAN ----------------------------------------------------------------------
    def _send(self, frames: list) -> None:
        for m in frames:
            self.canbus.send(m)
            self._account(m, rx=False)

    def _account(self, msg: Any, rx: bool) -> None:
        self.canlog.write(self.bus, msg, self.sim_time_s, rx=rx)
        self.bus_time_s += frame_time_s(len(msg.data), fd=msg.is_fd)

    def _on_can(self, msg: Any) -> None:
        self._account(msg, rx=True)
        kind = self.core.on_frame(msg)
        if kind is FrameKind.COMMAND and self.tick < 0:
            # Bring-up runs before the clock: state transitions need no physics.
            self.core.apply_control_words_now()
        self._answer_syncs()

    def _answer_syncs(self) -> None:
        """Answer a SYNC only once the drives are at its tick (else the state is stale).

        SYNC 255 before tick 255 is the master's bring-up poll: always answered, since
        the drives may already wait at tick 0 while the master has yet to see them up.
        """
        if not self.core.sim_ready:
            return
        mine = self.tick & 0xFF
        bring_up = 255 in self.core.syncs and self.tick < 255
        if mine in self.core.syncs or bring_up:
            counter = 255 if bring_up else mine
            self.core.syncs.discard(counter)
            if counter == mine and not bring_up and not self._sync_answered:
                self._sync_answered = True  # STATE(k) already went out with the tick
                return
            self._send(self.core.state_frames(counter, self.sim_time_s))  # a re-sent SYNC

    # -- the loop -----------------------------------------------------------------
    def run(self) -> None:
        io = self.io
        lockstep = self.ctx.mode == "lockstep"
        while not io.stop_requested.is_set():
            io.heartbeat("running" if self.tick >= 0 else "ready", self.tick, self.sim_time_s)
            states: list[JointState] = []
            # Once the clock runs, the next joint state starts the next step; the frames
            # that arrive meanwhile (SYNC, COMMAND) are read then, without a wake-up each.
            for ev in self.mux.poll(0.02, wake_on_can=self.tick < 0):
                # A flood of frames (realtime, behind the wall clock) must not silence us.
                io.heartbeat("running" if self.tick >= 0 else "ready", self.tick,
                             self.sim_time_s)
                if ev[0] == "can":
                    self._on_can(ev[2])
                elif isinstance(ev[1], TickAck):
                    continue  # a wake-up only; the frames themselves are what count
                elif ev[1].tick in self.answered:
                    self.publish(self.answered[ev[1].tick])  # the plant is still waiting
                elif ev[1].tick > self.tick:
                    states.append(ev[1])
            if not states:
                continue
            states.sort(key=lambda m: m.tick)
            if lockstep:  # one tick at a time, in order; the rest after it
                self.mux.deferred.extend(("msg", m) for m in states[1:])
                self._advance(states[0], lockstep)
            else:  # realtime: only the newest joint state counts
                self._advance(states[-1], lockstep)

    def _advance(self, js: JointState, lockstep: bool) -> None:
        q = np.asarray(js.q_rad)[self.joints]
        dq = np.asarray(js.dq_radps)[self.joints]
        self.core.prepare(q)
        self.sim_time_s = js.sim_time_s
        counter = (js.tick - 1) & 0xFF
        if lockstep and not self._await_commands(counter, js.tick):
            return
        t0 = time.perf_counter()
        out = self.core.step(js.sim_time_s, q, dq, counter if lockstep else None)
        self.step_ms.append((time.perf_counter() - t0) * 1e3)
        msg = BusDriveOutput(js.tick, js.tick, self.bus, out.q_des.tolist(), out.dq_des.tolist(),
                             out.tau_ff.tolist(), out.kp.tolist(), out.kd.tolist())
        self.publish(msg)
        self.answered[js.tick] = msg
        if len(self.answered) > 64:
            del self.answered[min(self.answered)]
        self.tick = js.tick
        # The drives sample at the tick (the SYNC instant) and transmit right away, so
        # the master's SYNC(k) finds STATE(k) already on the bus instead of costing a
        # round trip; a SYNC(k) repeated because STATE(k) got lost is answered again.
        self._sync_answered = False
        self._send(self.core.state_frames(self.tick & 0xFF, self.sim_time_s))
        self._answer_syncs()

    def _await_commands(self, counter: int, tick: int) -> bool:
        """Lockstep: wait for the four commands stamped ``counter`` (False: stopping)."""
        io = self.io
        first = True
        while not (self.core.has_commands(counter)
                   and (tick > 0 or self.core.all_operational())):
            if io.stop_requested.is_set():
                return False
            if first:
                self.waits += 1
                first = False
            io.heartbeat("waiting", tick, self.sim_time_s, f"commands {counter}")
            later = []
            # Woken by the master's barrier (or a joint state); CAN is drained then.
            for ev in self.mux.poll(0.02, wake_on_can=False):
                if ev[0] == "can":
                    self._on_can(ev[2])
                elif isinstance(ev[1], TickAck):
                    continue
                else:
                    later.append(ev)  # a later joint state: for after this tick
            self.mux.deferred.extend(later)
        return True

    def stats(self) -> dict[str, Any]:
        c = self.core.counters
        span = self.sim_time_s + self.ctx.tick_s
        return {
            "rate_hz": len(self.step_ms) / span if self.step_ms else None,
            "deadline_misses": 0,
            **solve_ms_percentiles(self.step_ms),
            "decode_errors": c.decode_errors + self.io.counters.decode_errors,
            "can_bus": {
                "bus": self.bus,
                "load_pct": 100.0 * self.bus_time_s / span if self.tick >= 0 else None,
                "frames": c.frames_rx + c.frames_tx,
                "errors": c.decode_errors,
                "dropped": self.waits,
            },
            "drives": self.core.health(),
        }


def run(ctx: NodeContext) -> None:
    codec = CanCodec()
    with NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node) as io, \
            open_mission_bus(ctx.mission.get("can", {}), ctx.run_id, ctx.params["bus"],
                             "drive", rx_ids=codec.ids_sent_by("MASTER")) as canbus, \
            CanRunLog(ctx.run_dir, [ctx.params["bus"]]) as canlog:
        node = DriveBusNode(ctx, io, canbus, canlog)
        try:
            node.run()
        finally:
            node.mux.close()
