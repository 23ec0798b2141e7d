"""Receive a bus's frames in a thread, into a queue the node's loop blocks on.

python-can's ``recv`` releases the GIL while it waits, so one reader thread per
bus lets a loop wait on several buses and on Zenoh at once, without polling.
"""

from __future__ import annotations

import logging
import queue
import threading
from typing import Any

import can

log = logging.getLogger(__name__)


class BusReader:
    """Puts ``("can", bus_name, msg)`` into ``inbox`` for every received frame.

    ``close()`` stops and joins the thread (safe twice); the bus itself belongs
    to the caller.
    """

    def __init__(self, bus_name: str, bus: can.BusABC, inbox: queue.SimpleQueue[Any]) -> None:
        self.bus_name, self.bus, self.inbox = bus_name, bus, inbox
        self._stop = threading.Event()
        self.errors = 0
        self._thread = threading.Thread(target=self._run, name=f"can-rx-{bus_name}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.bus.recv(timeout=0.05)
            except can.CanError as e:  # a broken datagram must not end the reader
                self.errors += 1
                if self.errors <= 10:
                    log.warning("bus %s: receive error: %s", self.bus_name, e)
                continue
            except Exception:
                if self._stop.is_set():
                    return
                self.errors += 1
                log.exception("bus %s: receive failed", self.bus_name)
                continue
            if msg is not None:
                self.inbox.put(("can", self.bus_name, msg))

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
