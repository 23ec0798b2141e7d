"""Process shell of the drive emulators: Zenoh to the plant, CAN to the master.

One process serves the four leg buses (LF, RF, LH, RH; ``params["buses"]`` may name
fewer), each with its own :class:`BusEmulator` core, CAN bus and ``can/<bus>.log``, and
reports each bus as its own node ``drives_<bus>`` (stats and liveliness under
``rw/<run>/world/drives_<bus>/...``), the way a component container hosts nodes; what
the sixteen drives apply goes to the plant as one 16-joint ``JointCommand`` per tick
(``rw/<run>/world/drives/output``): one Zenoh delivery instead of four.
Why one process: profiling the one-process-per-bus layout showed the drive physics at
~5 % of a drive process's CPU and the rest in per-process overhead -- a Zenoh session
and its threads, two Zenoh deliveries and their wake-ups per tick, select wake-ups;
four of those on two cores cost more than the whole locomotion loop.

Per tick k (lockstep): the plant's joint state of tick k arrives; the drives wait for
the master's command of tick k-1 (stamped (k-1) mod 256; at k = 0 the bring-up command,
stamped 255) on every bus, take it, sample their state at the tick instant, integrate
over [k, k+1] and send the plant what they apply (one message for the four buses);
then the STATE(k) frames of the tick instant go out (the plant steps meanwhile, and the
locomotion loop computes tick k while the plant steps), bus by bus in BUS_NAMES order:
the master waits on the last bus's socket, one wake-up per tick and no barrier
message (likewise the drives on the master's COMMAND frames). In realtime nobody
waits: the newest command applies, the watchdog runs. Every frame on a bus is logged
with sim time to ``can/<bus>.log``.
"""

from __future__ import annotations

import logging
import time
from contextlib import ExitStack
from typing import Any

import numpy as np

from actuator_emulator.bus_core import BusEmulator, DriveGroup
from actuator_emulator.protocol.buses import mission_layout, open_mission_bus
from actuator_emulator.protocol.busload import frame_time_s
from actuator_emulator.protocol.canlog import CanRunLog
from actuator_emulator.protocol.codec import BUS_NAMES, CanCodec, FrameKind
from actuator_emulator.protocol.multiplex import Multiplexer
from robot_model.robot import load_description
from rwlink.keys import key
from rwlink.messages import JointCommand, JointState
from rwlink.node_context import NodeContext
from rwlink.participant import solve_ms_percentiles
from rwlink.session import NodeIO

log = logging.getLogger(__name__)


def bus_node_name(bus: str) -> str:
    """The node name a bus's drives report under (``drives_LF`` ...)."""
    return f"drives_{bus}"


class BusShell:
    """One bus of the drives process: its core, CAN bus, log and per-bus bookkeeping."""

    def __init__(self, bus: str, core: BusEmulator, canbus: Any, canlog: CanRunLog) -> None:
        self.bus, self.core, self.canbus, self.canlog = bus, core, canbus, canlog
        b = BUS_NAMES.index(bus)
        self.joints = slice(4 * b, 4 * b + 4)
        self.sync_answered = False
        self.bus_time_s = 0.0
        self.waits = 0
        self.step_ms: list[float] = []

    def send(self, frames: list, sim_time_s: float) -> None:
        for m in frames:
            self.canbus.send(m)
            self.account(m, sim_time_s, rx=False)

    def account(self, msg: Any, sim_time_s: float, rx: bool) -> None:
        self.canlog.write(self.bus, msg, sim_time_s, rx=rx)
        self.bus_time_s += frame_time_s(len(msg.data), fd=msg.is_fd)

    def answer_syncs(self, tick: int, sim_time_s: float) -> None:
        """Answer a SYNC only once the drives are at its tick (else the state is stale).

        SYNC 255 before tick 255 is the master's bring-up poll: always answered, since
        the drives may already wait at tick 0 while the master has yet to see them up.
        """
        core = self.core
        if not core.sim_ready:
            return
        mine = tick & 0xFF
        bring_up = 255 in core.syncs and tick < 255
        if mine in core.syncs or bring_up:
            counter = 255 if bring_up else mine
            core.syncs.discard(counter)
            if counter == mine and not bring_up and not self.sync_answered:
                self.sync_answered = True  # STATE(k) already went out with the tick
                return
            self.send(core.state_frames(counter, sim_time_s), sim_time_s)  # a re-sent SYNC

    def stats(self, tick: int, sim_time_s: float, tick_s: float,
              zenoh_decode_errors: int) -> dict[str, Any]:
        c = self.core.counters
        span = sim_time_s + tick_s
        return {
            "rate_hz": len(self.step_ms) / span if self.step_ms else None,
            "deadline_misses": 0,
            **solve_ms_percentiles(self.step_ms),
            "decode_errors": c.decode_errors + zenoh_decode_errors,
            "can_bus": {
                "bus": self.bus,
                "load_pct": 100.0 * self.bus_time_s / span if tick >= 0 else None,
                "frames": c.frames_rx + c.frames_tx,
                "errors": c.decode_errors,
                "dropped": c.dropped,
            },
            # Ticks this bus's drives waited for the master's commands (lockstep).
            "lockstep_waits": self.waits,
            "drives": self.core.health(),
        }


class DrivesNode:
    """The drives of ``buses`` in one loop (one Zenoh session, one thread)."""

    def __init__(self, ctx: NodeContext, io: NodeIO, canbuses: dict[str, Any],
                 canlog: CanRunLog) -> None:
        self.ctx, self.io = ctx, io
        desc = load_description()
        codec = CanCodec()
        self.layout = mission_layout(ctx.mission.get("can", {}))
        self.shells: dict[str, BusShell] = {}
        self._decls: list[Any] = []
        self._announced = False
        for bus, canbus in canbuses.items():
            b = BUS_NAMES.index(bus)
            j = slice(4 * b, 4 * b + 4)
            core = BusEmulator(bus, codec, desc.position_lower[j], desc.position_upper[j],
                               ctx.rng(b), ctx.tick_s, layout=self.layout)
            self.shells[bus] = BusShell(bus, core, canbus, canlog)
        # The drives of every bus step as one SEA bank and one wheel bank (DriveGroup):
        # per-bank call overhead, not the per-drive arithmetic, was most of the step.
        self.group = DriveGroup([sh.core for sh in self.shells.values()])
        self.joints = np.concatenate([np.arange(16)[sh.joints] for sh in self.shells.values()])
        self._identity = bool((self.joints == np.arange(len(self.joints))).all())
        self.publish = io.publisher("output")
        self.answered: dict[int, JointCommand] = {}
        self.mux = Multiplexer(dict(canbuses))
        io.subscribe(key(ctx.run_id, "world", "plant", "joint_state"), JointState, self.mux.post)
        # Lockstep barrier: the master sends its COMMAND frames of a tick bus by bus in
        # BUS_NAMES order, so the drives wait on the last bus still missing its command
        # (one wake-up per tick; no wake-up per frame, no extra message).
        self.order = [b for b in BUS_NAMES if b in self.shells]
        self.tick = -1  # last tick advanced
        self.sim_time_s = 0.0
        for bus, sh in self.shells.items():
            io.serve_stats(lambda sh=sh: sh.stats(self.tick, self.sim_time_s, ctx.tick_s,
                                                  io.counters.decode_errors),
                           node=bus_node_name(bus))

    def _announce(self) -> None:
        """Liveliness of each bus node (the plant waits for its participants' tokens);
        declared from the loop, after the subscriptions, as NodeIO.heartbeat does."""
        if self._announced:
            return
        self._announced = True
        for bus in self.shells:
            self._decls.append(self.io.session.liveliness().declare_token(
                key(self.ctx.run_id, self.ctx.host, bus_node_name(bus), "alive")))

    def close(self) -> None:
        """Undeclare the per-bus tokens, release the pipe (safe twice; the statistics
        queryables go with the NodeIO)."""
        decls, self._decls = self._decls, []
        for d in reversed(decls):
            try:
                d.undeclare()
            except Exception:  # already gone with the session
                pass
        self.mux.close()

    # -- CAN ----------------------------------------------------------------------
    def _on_can(self, bus: str, msg: Any) -> None:
        sh = self.shells[bus]
        sh.account(msg, self.sim_time_s, rx=True)
        kind = sh.core.on_frame(msg)
        if kind in (FrameKind.COMMAND, FrameKind.COMMAND_FD) and self.tick < 0:
            # Bring-up runs before the clock: state transitions need no physics.
            sh.core.apply_control_words_now()
        sh.answer_syncs(self.tick, self.sim_time_s)

    # -- the loop -----------------------------------------------------------------
    def run(self) -> None:
        io = self.io
        lockstep = self.ctx.mode == "lockstep"
        while not io.stop_requested.is_set():
            io.heartbeat("running" if self.tick >= 0 else "ready", self.tick, self.sim_time_s)
            self._announce()
            states: list[JointState] = []
            # Once the clock runs, the next joint state starts the next step; the frames
            # that arrive meanwhile (SYNC, COMMAND) are read then, without a wake-up each.
            # In lockstep the master's COMMAND frames for the next step are taken when the
            # last bus's is there (the barrier: one wake-up), while the plant steps, so
            # that decoding them is off the plant <-> drives round trip.
            last = None
            if lockstep and self.tick >= 0:
                last = next((b for b in reversed(self.order)
                             if not self.shells[b].core.has_commands(self.tick & 0xFF)), None)
            for ev in self.mux.poll(0.02, wake_on_can=self.tick < 0, wake_on=last):
                # A flood of frames (realtime, behind the wall clock) must not silence us.
                io.heartbeat("running" if self.tick >= 0 else "ready", self.tick,
                             self.sim_time_s)
                if ev[0] == "can":
                    self._on_can(ev[1], ev[2])
                elif ev[1].tick <= self.tick:
                    if ev[1].tick in self.answered:  # the plant is still waiting
                        self.publish(self.answered[ev[1].tick])
                else:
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
        q, dq = np.asarray(js.q_rad), np.asarray(js.dq_radps)
        shells = self.shells.values()
        qg, dqg = q[self.joints], dq[self.joints]
        self.group.prepare(qg)
        self.sim_time_s = t = js.sim_time_s
        counter = (js.tick - 1) & 0xFF
        if lockstep and not self._await_commands(counter, js.tick):
            return
        self.tick = js.tick
        c = counter if lockstep else None
        # Sample at the tick (the SYNC instant), integrate, send the plant what the drives
        # apply, then encode and send STATE(k) (of the tick instant: firmware held before
        # the integration), bus by bus: the plant steps while STATE is encoded, and the
        # loop, which computes tick k from STATE(k) while the plant steps, still has its
        # COMMAND(k) in before the next tick needs it. A re-sent SYNC(k) is answered from
        # the same STATE. A bus's step time is its share of the group's drive step plus
        # its own frames.
        t0 = time.perf_counter()
        self.group.begin_tick(t, qg, dqg, c)
        for sh in shells:
            sh.core.hold_firmware()
        out = self.group.finish_tick()
        share_ms = (time.perf_counter() - t0) * 1e3 / len(self.shells)
        # One message for every bus served here: the plant's clock waits for all of them
        # anyway, and a delivery per bus would cost both ends a wake-up each.
        if len(self.shells) == len(BUS_NAMES):
            cols = []
            for f in (out.q_des, out.dq_des, out.tau_ff, out.kp, out.kd):
                if self._identity:
                    cols.append(f.tolist())
                    continue
                a = np.empty(16)
                a[self.joints] = f  # group order -> joint order
                cols.append(a.tolist())
            msg = JointCommand(js.tick, js.tick, *cols)
            self.publish(msg)
            self.answered[js.tick] = msg
            if len(self.answered) > 64:
                del self.answered[min(self.answered)]
        for sh in shells:
            t0 = time.perf_counter()
            frames = sh.core.state_frames(self.tick & 0xFF, t)
            sh.step_ms.append((time.perf_counter() - t0) * 1e3 + share_ms)
            # per_drive: the master's SYNC(k) of every tick finds STATE(k) sent already;
            # per_leg has no such SYNC: any SYNC(k) re-requests a lost STATE_FD(k).
            sh.sync_answered = self.layout == "per_leg"
            sh.send(frames, t)
        for sh in shells:
            sh.answer_syncs(self.tick, t)

    def _await_commands(self, counter: int, tick: int) -> bool:
        """Lockstep: wait for every bus's four commands stamped ``counter`` (False: stopping)."""
        io = self.io
        first = True
        while not all(sh.core.has_commands(counter)
                      and (tick > 0 or sh.core.all_operational())
                      for sh in self.shells.values()):
            if io.stop_requested.is_set():
                return False
            if first:
                for sh in self.shells.values():
                    if not sh.core.has_commands(counter):
                        sh.waits += 1
                first = False
            io.heartbeat("waiting", tick, self.sim_time_s, f"commands {counter}")
            later = []
            # Woken by the last bus's COMMAND (the barrier, see __init__) or a joint state;
            # every bus is drained then.
            last = next((b for b in reversed(self.order)
                         if not self.shells[b].core.has_commands(counter)), None)
            for ev in self.mux.poll(0.02, wake_on_can=False, wake_on=last):
                if ev[0] == "can":
                    self._on_can(ev[1], ev[2])
                else:
                    later.append(ev)  # a later joint state: for after this tick
            self.mux.deferred.extend(later)
        return True


def run(ctx: NodeContext) -> None:
    codec = CanCodec()
    buses = list(ctx.params.get("buses") or [ctx.params["bus"]])
    with ExitStack() as stack:
        io = stack.enter_context(NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node))
        canbuses = {b: stack.enter_context(open_mission_bus(
            ctx.mission.get("can", {}), ctx.run_id, b, "drive",
            rx_ids=codec.ids_sent_by("MASTER"))) for b in buses}
        canlog = stack.enter_context(CanRunLog(ctx.run_dir, buses))
        node = DrivesNode(ctx, io, canbuses, canlog)
        stack.callback(node.close)
        node.run()
