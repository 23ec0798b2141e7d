"""The time model: ticks, schedules, and the lockstep gate.

One tick is one locomotion-loop period (``tick_s``, 2.5 ms at 400 Hz). A node
with schedule (period P, latency d) runs at every tick k with k % P == 0 on the
inputs of tick k, and its output is due at tick k + d. In lockstep the plant
does not execute tick k before every output due at k has arrived; between due
ticks the last output holds (zero-order hold). In realtime nobody waits: an
output not there when its due tick executes is a deadline miss.

The pure parts (``Schedule``) carry no threads or clocks; ``DueGate`` is the
thread-safe mailbox that middleware callbacks fill and the plant loop drains.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Generic, Literal, TypeVar

from rwlink.config import positive_fields
from rwlink.errors import ConfigError

Mode = Literal["lockstep", "realtime"]
MODES: tuple[str, ...] = ("lockstep", "realtime")
T = TypeVar("T")


@dataclass(frozen=True)
class Schedule:
    """When a node runs and when its output is due, in ticks."""

    period_ticks: int = 1
    latency_ticks: int = 1

    def __post_init__(self) -> None:
        if self.period_ticks < 1:
            raise ConfigError(f"period_ticks={self.period_ticks} must be >= 1")
        positive_fields(self, "latency_ticks", allow_zero=True)

    def triggers(self, tick: int) -> bool:
        """True if the node computes at ``tick``."""
        return tick >= 0 and tick % self.period_ticks == 0

    def source_of_due(self, tick: int) -> int | None:
        """The input tick whose output is due exactly at ``tick``, or None."""
        src = tick - self.latency_ticks
        return src if self.triggers(src) else None

    def due_tick(self, source_tick: int) -> int:
        return source_tick + self.latency_ticks


class DueGate(Generic[T]):
    """Holds one producer's outputs by due tick until the consumer takes them.

    ``put`` is called from middleware threads; ``wait``/``take`` from the
    consumer loop. Outputs due at a tick already consumed are ignored (late
    duplicates after a re-send).
    """

    def __init__(self) -> None:
        self._cv = threading.Condition()
        self._pending: dict[int, T] = {}
        self._consumed_up_to = -1

    def put(self, due_tick: int, value: T) -> None:
        with self._cv:
            if due_tick <= self._consumed_up_to:
                return
            self._pending[due_tick] = value
            self._cv.notify_all()

    def has(self, due_tick: int) -> bool:
        with self._cv:
            return due_tick in self._pending

    def wait(self, due_tick: int, timeout_s: float) -> bool:
        """Block until the output due at ``due_tick`` is there, or timeout."""
        with self._cv:
            return self._cv.wait_for(lambda: due_tick in self._pending, timeout=timeout_s)

    def take_latest(self, tick: int) -> T | None:
        """Remove and return the newest output due at or before ``tick`` (older ones dropped)."""
        with self._cv:
            ready = [t for t in self._pending if t <= tick]
            if not ready:
                return None
            newest = max(ready)
            value = self._pending[newest]
            for t in ready:
                del self._pending[t]
            self._consumed_up_to = max(self._consumed_up_to, newest)
            return value
