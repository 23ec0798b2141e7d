"""Wait on CAN buses and on Zenoh deliveries in one call, from the node's own thread.

A node loop in a lockstep chain waits many times per 2.5 ms tick. Handing every
frame from a reader thread through a queue costs a thread wake-up and a GIL
hand-over per frame; selecting on the buses' sockets directly (python-can
exposes ``fileno()``) and on a self-pipe that Zenoh callbacks write to keeps the
whole exchange in one thread.
"""

from __future__ import annotations

import collections
import os
import select
from collections.abc import Iterator
from typing import Any

import can


class Multiplexer:
    """Events from ``buses`` (``("can", bus_name, msg)``) and from ``post`` (``("msg", x)``).

    ``post`` is thread-safe (Zenoh callbacks); everything else runs on the owner's
    thread. ``close()`` releases the pipe (safe twice).
    """

    def __init__(self, buses: dict[str, can.BusABC]) -> None:
        self.buses = buses
        self._by_fd = {bus.fileno(): (name, bus) for name, bus in buses.items()}
        self._fd_of = {name: fd for fd, (name, _) in self._by_fd.items()}
        self._fds = list(self._by_fd)
        self._r, self._w = os.pipe()
        os.set_blocking(self._r, False)
        os.set_blocking(self._w, False)
        self._posted: collections.deque[Any] = collections.deque()
        self.deferred: collections.deque[Any] = collections.deque()  # events for later
        self._closed = False

    def post(self, item: Any) -> None:
        """From any thread: queue ``("msg", item)`` and wake the owner."""
        self._posted.append(item)  # deque.append is atomic
        try:
            os.write(self._w, b"\0")
        except (BlockingIOError, OSError):
            pass  # the pipe is full (the owner is awake anyway) or closed

    def _drain_pipe(self) -> None:
        try:
            while os.read(self._r, 4096):
                pass
        except (BlockingIOError, OSError):
            pass

    def poll(self, timeout_s: float, wake_on_can: bool = True,
             wake_on: str | None = None, wake_on_posted: bool = True) -> Iterator[Any]:
        """Events available now, or within ``timeout_s`` (deferred ones first).

        ``wake_on_can=False`` blocks on Zenoh deliveries only and then drains the CAN
        sockets without blocking: frames that are not needed yet queue in the kernel
        instead of waking this process once per frame. On two cores every such wake-up
        preempts the sender in the middle of its ``sendto``; a lockstep tick carries 36
        frames, and waking per frame made the CAN path several times slower.

        ``wake_on`` (with ``wake_on_can=False``): also wake when the bus of that name has a
        frame, then drain every bus. A peer that sends one frame per bus in a fixed bus
        order (the lockstep cyclic exchange) has sent the others when the last bus's
        frame is there: waiting on that bus alone is the barrier, one wake-up per tick
        and no extra message.

        ``wake_on_posted=False`` (with ``wake_on``): wake on that bus only; what was posted
        meanwhile is returned all the same (for a loop that needs both a Zenoh delivery
        and the bus's frames, the delivery nearly always first: one wake-up, not two).
        """
        while self.deferred:
            yield self.deferred.popleft()
        if self._posted:
            ready, _, _ = select.select(self._fds, [], [], 0.0)
        elif wake_on_can:
            ready, _, _ = select.select([self._r, *self._fds], [], [], max(timeout_s, 0.0))
        else:
            wait = [self._r] if wake_on is None else [self._r, self._fd_of[wake_on]]
            if not wake_on_posted and wake_on is not None:
                wait = wait[1:]
            got, _, _ = select.select(wait, [], [], max(timeout_s, 0.0))
            ready = ([self._r] if self._r in got or (self._posted and not wake_on_posted) else [])
            ready += select.select(self._fds, [], [], 0.0)[0]
        for fd in ready:
            if fd == self._r:
                self._drain_pipe()
                continue
            name, bus = self._by_fd[fd]
            drain = getattr(bus, "drain", None)  # a bus's batch read (buses._SplitUdpBus)
            if drain is not None:
                for msg in drain():
                    yield ("can", name, msg)
                continue
            while (msg := bus.recv(timeout=0.0)) is not None:
                yield ("can", name, msg)
        while self._posted:
            yield ("msg", self._posted.popleft())

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        os.close(self._r)
        os.close(self._w)
