"""Progress on a terminal (rich, live) or as plain lines when not a TTY."""

from __future__ import annotations

import sys
import time
from typing import Any

from rich.console import Console
from rich.live import Live
from rich.table import Table


class Progress:
    """Shows sim time, real-time factor, the plant state and each node's state."""

    def __init__(self, mission: str, duration_s: float, enabled: bool = True) -> None:
        self.mission, self.duration_s, self.enabled = mission, duration_s, enabled
        self.tty = sys.stdout.isatty()
        self._live: Live | None = None
        self._last_line = 0.0
        self._last = (0.0, time.monotonic())
        self._rtf = 0.0

    def __enter__(self) -> Progress:
        if self.enabled and self.tty:
            self._live = Live(console=Console(), refresh_per_second=4, transient=True)
            self._live.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.__exit__(None, None, None)
            self._live = None

    def update(self, sim_s: float, state: str, nodes: dict[str, Any], wall_s: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        s0, w0 = self._last
        if now - w0 >= 0.5:
            self._rtf = (sim_s - s0) / (now - w0)
            self._last = (sim_s, now)
        if self._live is not None:
            t = Table(title=f"rollerwalk · {self.mission}", show_header=True)
            for col in ("sim time", "RTF", "plant", "wall"):
                t.add_column(col)
            t.add_row(f"{sim_s:6.2f} / {self.duration_s:.1f} s", f"{self._rtf:4.2f}", state,
                      f"{wall_s:5.1f} s")
            t.add_row("nodes", " ".join(f"{n}:{s.state}" for n, s in nodes.items()), "", "")
            self._live.update(t)
        elif now - self._last_line >= 1.0:
            self._last_line = now
            print(f"[{self.mission}] sim {sim_s:6.2f}/{self.duration_s:.1f} s  "
                  f"rtf {self._rtf:4.2f}  plant {state}  wall {wall_s:5.1f} s", flush=True)
