"""The run's health: heartbeats -> node state timelines and the event log; the nodes' stats
(queried every few seconds of wall time) -> rate, deadline misses, decode errors and solve
times per node; per CAN bus its load, malformed frames and late commands, and its drives'
worst state, active errors and hottest winding.

Node states are logged on transitions only; stats are stamped at the latest sim time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import rerun as rr

from rwlink.messages import Heartbeat

from . import paths as p
from .columns import Out, States, time_column

_LOOP_STATES = {"running", "waiting"}


class HealthLog:
    def __init__(self, out: Out) -> None:
        self.out = out
        self._stats: dict[str, tuple[list[float], list[float]]] = {}
        self._states: dict[str, States] = {}
        self._events: list[tuple[float, str, str]] = []

    def event(self, t: float, text: str, level: str = "INFO") -> None:
        """A line on the mission's event log at sim time ``t``."""
        self._events.append((t, text, level))

    def on_heartbeat(self, m: Heartbeat, latest_t: float) -> None:
        t = m.sim_time_s if m.sim_time_s > 0.0 else latest_t
        st = self._states.get(m.node)
        if st is None:
            st = self._states[m.node] = States(f"{p.NODES}/{m.node}")
            self.out.rec.log(st.path, rr.StateConfiguration(
                values=list(p.NODE_STATES), labels=list(p.NODE_STATES),
                colors=list(p.NODE_STATE_RGBA)), static=True)
        before = st.current
        if st.set(t, m.state) and {before, m.state} != _LOOP_STATES:
            # running <-> waiting flips every beat in lockstep: the timeline shows it,
            # the event log would drown in it
            detail = f" ({m.detail})" if m.detail else ""
            level = "ERROR" if m.state == "failed" else "INFO"
            self.event(t, f"{m.node}: {before or '-'} -> {m.state}{detail}", level)

    def on_stats(self, node: str, stats: dict[str, Any], t: float) -> None:
        """Numbers from a node's stats (a query's reply, or the dashboard's own)."""

        def put(path: str, v: Any) -> None:
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                ts, vs = self._stats.setdefault(path, ([], []))
                ts.append(t)
                vs.append(float(v))

        for k in p.STAT_KEYS:
            put(f"{p.TS_NODES}/{k}/{node}", stats.get(k))
        by = stats.get("deadline_misses_by_producer")
        if isinstance(by, dict):
            for producer, v in by.items():
                put(f"{p.TS_NODES}/deadline_misses_at_plant/{producer}", v)
        bus = stats.get("can_bus")
        if isinstance(bus, dict) and isinstance(bus.get("bus"), str):
            name = bus["bus"]
            for k in ("load_pct", "errors", "dropped"):
                put(f"{p.TS_CAN}/{k}/{name}", bus.get(k))
            # the drives as the emulator sees them (the drive master reports its own view,
            # from their STATE frames, under "also")
            drives = stats.get("drives")
            if isinstance(drives, dict) and drives:
                for k, v in _bus_health(drives).items():
                    put(f"{p.TS_HEALTH}/{k}/{name}", v)
        also = stats.get("also")
        if isinstance(also, dict):  # nodes that share a loop (drive master + controller)
            for other, sub in also.items():
                if isinstance(sub, dict):
                    self.on_stats(str(other), sub, t)

    def flush(self) -> int:
        n = 0
        for path, (ts, vs) in self._stats.items():
            if ts:
                n += self.out.series(path, (path.rsplit("/", 1)[-1],), np.asarray(ts),
                                     np.asarray(vs)[:, None], self._style(path))
                ts.clear()
                vs.clear()
        for st in self._states.values():
            n += st.flush(self.out.rec)
        if self._events:
            t, text, level = zip(*self._events, strict=True)
            self.out.rec.send_columns(p.MISSION_EVENTS, indexes=[time_column(t)],
                                      columns=rr.TextLog.columns(text=list(text), level=list(level)))
            n += len(t)
            self._events = []
        return n

    @staticmethod
    def _style(path: str):  # noqa: ANN205 (a SeriesLines factory)
        """A bus's series in its leg's colour; a node's in the default palette."""
        name = path.rsplit("/", 1)[-1]
        if name in p.LEGS:
            return lambda: rr.SeriesLines(names=[name], colors=[p.LEG_RGBA[name]])
        return None


def _bus_health(drives: dict[str, Any]) -> dict[str, float | None]:
    """One bus's drives in three numbers: the worst state (``DRIVE_STATE_CODE``; None if
    one is unknown), the active errors, the hottest winding [degC]."""
    states = [p.DRIVE_STATE_CODE.get(str(h.get("state"))) for h in drives.values()
              if isinstance(h, dict)]
    errors = [len(h["errors"]) for h in drives.values()
              if isinstance(h, dict) and isinstance(h.get("errors"), list)]
    temps = [h["temperature_c"] for h in drives.values() if isinstance(h, dict)
             and isinstance(h.get("temperature_c"), (int, float))]
    return {"state": None if not states or None in states else min(states),
            "errors": sum(errors) if errors else None,
            "temperature_c": max(temps) if temps else None}
