"""The loop of a clocked node: sensors in at tick k, output due at k + d.

The same loop serves lockstep and realtime:

- lockstep: every triggering input tick is processed in order; when the plant
  re-sends an input this node already answered (its output may have been lost
  while links came up), that output is re-sent; a re-sent input it never saw
  (it was restarted) is answered late rather than never, or the clock stalls.
- realtime: only the newest input is processed; older ones are stale.

A node publishes one message per step on one topic, or (``output_topic`` a sequence)
a mapping of its topics to messages, any subset of them, per step.
In lockstep a node whose inputs come from another node (not the plant, which re-sends
its inputs while it waits) may be given ``recover``: called while no input has come
for ``RECOVER_AFTER_S`` (wall), with the tick after which an input it triggers on has
not been handled yet, to fetch inputs it may have missed (e.g. while it was restarted).
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Generic, TypeVar

import msgspec
import numpy as np

from rwlink.clock import Mode, Schedule
from rwlink.session import NodeIO

In = TypeVar("In", bound=msgspec.Struct)
#: Lockstep: how long without input (wall) before ``recover`` is asked, s.
RECOVER_AFTER_S = 0.1


def solve_ms_percentiles(solve_ms: list[float]) -> dict[str, float | None]:
    """The report's ``solve_ms_p50`` and ``solve_ms_p99`` of step times in ms (None if none)."""
    if not solve_ms:
        return {"solve_ms_p50": None, "solve_ms_p99": None}
    p50, p99 = np.percentile(np.asarray(solve_ms), (50, 99))
    return {"solve_ms_p50": float(p50), "solve_ms_p99": float(p99)}


class LoopStats:
    """Per-node figures of the report's ``nodes.<name>`` entry."""

    def __init__(self) -> None:
        self.solve_ms: list[float] = []
        self.outputs = 0
        self.first_sim_s: float | None = None
        self.last_sim_s = 0.0

    def add(self, sim_time_s: float, solve_ms: float) -> None:
        self.outputs += 1
        self.solve_ms.append(solve_ms)
        if self.first_sim_s is None:
            self.first_sim_s = sim_time_s
        self.last_sim_s = sim_time_s

    def summary(self, tick_s: float) -> dict[str, Any]:
        span = (self.last_sim_s - (self.first_sim_s or 0.0)) + tick_s
        return {
            "rate_hz": (self.outputs / span) if self.outputs else None,
            "outputs": self.outputs,
            **solve_ms_percentiles(self.solve_ms),
        }


class ClockedNode(Generic[In]):
    """Runs ``step(input) -> output`` on the node's schedule until stopped."""

    def __init__(
        self,
        io: NodeIO,
        mode: Mode,
        schedule: Schedule,
        tick_s: float,
        input_key: str,
        input_schema: type[In],
        output_topic: str | Sequence[str],
        step: Callable[[In, int], Any],
        recover: Callable[[int], None] | None = None,
    ) -> None:
        self.io, self.mode, self.schedule, self.tick_s = io, mode, schedule, tick_s
        self.step = step
        self.stats = LoopStats()
        self._inbox: queue.SimpleQueue[In] = queue.SimpleQueue()
        if isinstance(output_topic, str):
            self._publish = io.publisher(output_topic)
        else:
            pubs = {t: io.publisher(t) for t in output_topic}

            def publish_all(out: Mapping[str, msgspec.Struct]) -> None:
                for t, m in out.items():
                    pubs[t](m)

            self._publish = publish_all
        self._recover = recover if mode == "lockstep" else None
        self._handled_below = 0  # every triggering tick below it is handled
        self._handled_ahead: set[int] = set()
        self._recovered_from = 0  # set by post_recovered (another thread): read, never locked
        self._last_tick = -1
        self._answered: dict[int, msgspec.Struct] = {}  # recent outputs by input tick
        io.subscribe(input_key, input_schema, self._inbox.put)

    def summary(self) -> dict[str, Any]:
        out = self.stats.summary(self.tick_s)
        out["decode_errors"] = self.io.counters.decode_errors
        return out

    def _next_batch(self, timeout_s: float) -> list[In]:
        try:
            first = self._inbox.get(timeout=timeout_s)
        except queue.Empty:
            return []
        batch = [first]
        while True:
            try:
                batch.append(self._inbox.get_nowait())
            except queue.Empty:
                return batch

    def post_recovered(self, msgs: Sequence[In]) -> None:
        """Inputs ``recover`` fetched (any order, any thread). Older inputs than the oldest
        of them are taken to be gone for good: no later recovery asks for them again."""
        if not msgs:
            return
        oldest = min(m.tick for m in msgs)  # type: ignore[attr-defined]
        p = self.schedule.period_ticks
        self._recovered_from = max(self._recovered_from, -(-oldest // p) * p)
        for m in msgs:
            self._inbox.put(m)

    def run(self) -> None:
        io = self.io
        quiet_since = time.monotonic()
        while not io.stop_requested.is_set():
            io.heartbeat("running" if self._last_tick >= 0 else "ready", self._last_tick,
                         self.stats.last_sim_s)
            batch = self._next_batch(0.02)
            if batch:
                quiet_since = time.monotonic()
            elif self._recover is not None and time.monotonic() - quiet_since > RECOVER_AFTER_S:
                self._advance_handled(max(self._handled_below, self._recovered_from))
                self._recover(self._handled_below - 1)
                quiet_since = time.monotonic()
            if self.mode == "realtime" and batch:
                batch = [max(batch, key=lambda m: m.tick)]  # type: ignore[attr-defined]
            for msg in sorted(batch, key=lambda m: m.tick):  # type: ignore[attr-defined]
                self._handle(msg)

    def _advance_handled(self, start: int) -> None:
        self._handled_ahead = {t for t in self._handled_ahead if t >= start}
        self._handled_below = start
        while self._handled_below in self._handled_ahead:
            self._handled_ahead.discard(self._handled_below)
            self._handled_below += self.schedule.period_ticks

    def _handle(self, msg: In) -> None:
        tick: int = msg.tick  # type: ignore[attr-defined]
        if tick in self._answered:
            self._publish(self._answered[tick])  # the plant is still waiting: re-send
            return
        if not self.schedule.triggers(tick):
            return
        if tick < self._last_tick and self.mode == "realtime":
            return  # stale
        t0 = time.perf_counter()
        out = self.step(msg, self.schedule.due_tick(tick))
        solve_ms = (time.perf_counter() - t0) * 1e3
        self._publish(out)
        self._last_tick = max(self._last_tick, tick)
        self._handled_ahead.add(tick)
        self._advance_handled(self._handled_below)
        self._answered[tick] = out
        if len(self._answered) > 64:
            del self._answered[min(self._answered)]
        self.stats.add(msg.sim_time_s, solve_ms)  # type: ignore[attr-defined]
