"""Watches a run's nodes: liveliness tokens for presence, heartbeats for staleness.

The liveliness lease alone takes seconds to expire on a hung peer; heartbeats
come from each node's main loop every 0.05 s, so a crashed or hung node is
seen within ``stale_after_s`` (default 0.3 s) plus one poll period.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import zenoh

from rwlink.codec import Codec
from rwlink.errors import DecodeError
from rwlink.messages import Heartbeat


@dataclass
class NodeStatus:
    name: str
    alive: bool = False
    ever_alive: bool = False
    last_beat_wall: float | None = None
    state: str = "starting"
    tick: int = -1
    sim_time_s: float = 0.0
    detail: str = ""


class Supervisor:
    """Thread-safe view of the nodes of one run, fed by Zenoh callbacks."""

    def __init__(self, session: zenoh.Session, run_id: str, nodes: list[str]) -> None:
        self._lock = threading.Lock()
        self.nodes = {n: NodeStatus(n) for n in nodes}
        self.decode_errors = 0
        self._codec = Codec(Heartbeat)
        prefix = f"rw/{run_id}"
        self._subs = [
            session.declare_subscriber(f"{prefix}/*/*/heartbeat", self._on_heartbeat),
            session.liveliness().declare_subscriber(f"{prefix}/*/*/alive", self._on_alive,
                                                    history=True),
        ]

    def _on_heartbeat(self, sample: zenoh.Sample) -> None:
        try:
            hb = self._codec.decode(sample.payload.to_bytes())
        except DecodeError:
            with self._lock:
                self.decode_errors += 1
            return
        with self._lock:
            st = self.nodes.get(hb.node)
            if st is None:
                return
            st.last_beat_wall = time.monotonic()
            st.state, st.tick, st.sim_time_s, st.detail = hb.state, hb.tick, hb.sim_time_s, hb.detail

    def _on_alive(self, sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr).split("/")
        if len(parts) < 5:
            return
        with self._lock:
            st = self.nodes.get(parts[3])
            if st is None:
                return
            st.alive = sample.kind == zenoh.SampleKind.PUT
            st.ever_alive = st.ever_alive or st.alive

    def snapshot(self) -> dict[str, NodeStatus]:
        with self._lock:
            return {k: NodeStatus(**vars(v)) for k, v in self.nodes.items()}

    def forget(self, node: str) -> None:
        """Stop watching a node (a dropped non-critical process)."""
        with self._lock:
            self.nodes.pop(node, None)

    def reset(self, node: str) -> None:
        """Forget a node's history (after its process was restarted)."""
        with self._lock:
            self.nodes[node] = NodeStatus(node)

    def problems(self, stale_after_s: float,
                 per_node: dict[str, float] | None = None) -> list[tuple[str, str]]:
        """(node, what) for nodes that said they failed (their last heartbeat's detail:
        the error), and nodes that were up and are now silent or gone.

        ``per_node``: staleness thresholds that override ``stale_after_s``.
        """
        now = time.monotonic()
        out = []
        per_node = per_node or {}
        with self._lock:
            for st in self.nodes.values():
                stale = per_node.get(st.name, stale_after_s)
                if st.state == "failed":
                    out.append((st.name, f"node {st.name} failed: {st.detail or 'no detail'}"))
                elif st.last_beat_wall is not None and now - st.last_beat_wall > stale:
                    out.append((st.name, f"node {st.name} is hung or gone: no heartbeat for "
                                         f"{now - st.last_beat_wall:.2f} s"))
                elif st.ever_alive and not st.alive:
                    out.append((st.name, f"node {st.name} lost its liveliness token"))
        return out

    def close(self) -> None:
        for s in self._subs:
            try:
                s.undeclare()
            except Exception:  # the session may already be closed
                pass
        self._subs.clear()
