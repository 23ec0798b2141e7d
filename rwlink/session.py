"""Zenoh session settings and the per-node I/O shell.

Default topology, with no router: the launcher's session listens on a fresh
loopback TCP port (one per run), every node's session connects to it as a peer
and listens on an ephemeral loopback port of its own; gossip scouting then
meshes the peers directly. Multicast scouting is off, so two runs on one
machine never discover each other (no shared port, no shared group). A router
endpoint is an option (``router``), for distributed setups.
"""

from __future__ import annotations

import collections
import json
import logging
import socket
import threading
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

import msgspec
import zenoh

from rwlink.codec import Codec, encode
from rwlink.errors import DecodeError
from rwlink.keys import key
from rwlink.messages import Control, Heartbeat, NodeState

T = TypeVar("T")
log = logging.getLogger(__name__)

#: Heartbeats are rate-limited to this wall period; the supervisor's staleness
#: threshold must be several of them.
HEARTBEAT_PERIOD_S = 0.05


def free_loopback_endpoint(host: str = "127.0.0.1") -> str:
    """A loopback TCP endpoint on a port the OS just handed out."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return f"tcp/{host}:{s.getsockname()[1]}"


@dataclass(frozen=True)
class ZenohSettings:
    """How one session of a run joins the run's Zenoh network."""

    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
    mode: Literal["peer", "client"] = "peer"

    def as_dict(self) -> dict[str, Any]:
        """The settings as a Zenoh configuration (JSON5-compatible dict)."""
        cfg: dict[str, Any] = {
            "mode": self.mode,
            "connect": {"endpoints": list(self.connect)},
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": True}},
        }
        if self.mode == "peer":
            cfg["listen"] = {"endpoints": list(self.listen)}
        return cfg

    def to_config(self) -> zenoh.Config:
        return zenoh.Config.from_json5(json.dumps(self.as_dict()))

    def write(self, path: str) -> None:
        """Write a file that ``zenoh.Config.from_file`` accepts, for outside tools."""
        with open(path, "w") as f:
            json.dump(self.as_dict(), f, indent=2)
            f.write("\n")


_LIVE: weakref.WeakSet[NodeIO] = weakref.WeakSet()


def request_stop_all(reason: str) -> None:
    """Ask every open NodeIO of this process to stop (e.g. from a signal handler)."""
    for io in list(_LIVE):
        io.request_stop(reason)


def open_session(settings: ZenohSettings) -> zenoh.Session:
    return zenoh.open(settings.to_config())


@dataclass
class NodeCounters:
    decode_errors: int = 0
    published: int = 0
    received: int = 0
    by_key: dict[str, int] = field(default_factory=dict)


class NodeIO:
    """A node's Zenoh shell: typed publish/subscribe, heartbeats, liveliness,
    a stats queryable and the run's control channel. ``close()`` is safe twice.

    Received payloads are decoded in Zenoh's callback threads; a malformed or
    foreign payload is counted in ``counters.decode_errors`` and logged with
    its key, never handed to the node.
    """

    def __init__(self, settings: ZenohSettings, run: str, host: str, node: str) -> None:
        self.run, self.host, self.node = run, host, node
        self.counters = NodeCounters()
        self._lock = threading.Lock()
        self._closed = False
        self._decls: list[Any] = []
        self._hb_seq = 0
        self._hb_last = 0.0
        self.stop_requested = threading.Event()
        self.stop_reason = ""
        self.session = open_session(settings)
        _LIVE.add(self)
        try:
            self._hb_pub = self.publisher("heartbeat")
            self.subscribe(key(run, "operator", "mission", "control"), Control, self._on_control)
            self._token: Any = None  # declared at the first heartbeat, see heartbeat()
        except BaseException:
            self.close()
            raise

    # -- keys ----------------------------------------------------------------
    def key(self, topic: str) -> str:
        return key(self.run, self.host, self.node, topic)

    # -- publish / subscribe -------------------------------------------------
    def publisher(self, topic_or_key: str, keep: int = 0) -> Callable[[msgspec.Struct], None]:
        """A function publishing a message on this node's topic (or a full key).

        ``keep``: the last ``keep`` messages (which carry a ``tick``) are kept and served
        to queries on the same key, ``<key>?after=<tick>`` giving those of later ticks, so
        that a node clocked on them recovers inputs it missed (``recover_from``).
        """
        k = topic_or_key if topic_or_key.startswith("rw/") else self.key(topic_or_key)
        pub = self.session.declare_publisher(
            k, express=True, congestion_control=zenoh.CongestionControl.BLOCK
        )
        self._decls.append(pub)
        kept: collections.deque[tuple[int, bytes]] = collections.deque(maxlen=max(keep, 1))
        lock = threading.Lock()

        def put(msg: msgspec.Struct) -> None:
            payload = encode(msg)
            if keep:
                with lock:
                    kept.append((msg.tick, payload))  # type: ignore[attr-defined]
            pub.put(payload)
            self.counters.published += 1

        if keep:
            def on_query(query: zenoh.Query) -> None:
                try:
                    try:
                        after = int(query.parameters.get("after") or -1)
                    except ValueError:
                        after = -1
                    with lock:
                        items = [p for t, p in kept if t > after]
                    for payload in items:
                        query.reply(k, payload)
                finally:
                    query.drop()  # see serve_stats

            self._decls.append(self.session.declare_queryable(k, on_query))
        return put

    def recover_from(self, k: str, after_tick: int, schema: type[T],
                     callback: Callable[[list[T]], None], timeout_s: float = 0.5) -> None:
        """Ask the publisher of ``k`` (one with ``keep``) for the messages it kept of ticks
        after ``after_tick``; ``callback`` gets them, decoded, in one list, from a Zenoh
        thread (malformed ones counted in ``decode_errors`` and dropped)."""
        codec = Codec(schema)
        got: list[T] = []

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is None:
                return
            try:
                got.append(codec.decode(reply.ok.payload.to_bytes()))
            except DecodeError as e:
                self._count_decode_error(k, e)

        def on_done() -> None:
            if got:
                callback(got)

        try:
            # Every kept message, not the newest per key (the default consolidation).
            self.session.get(f"{k}?after={after_tick}", zenoh.handlers.Callback(on_reply, on_done),
                             consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout_s)
        except Exception:  # the session is closing
            log.debug("%s: recovery query on %s failed", self.node, k, exc_info=True)

    def subscribe(self, k: str, schema: type[T], callback: Callable[[T], None]) -> None:
        codec = Codec(schema)

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                msg = codec.decode(sample.payload.to_bytes())
            except DecodeError as e:
                self._count_decode_error(str(sample.key_expr), e)
                return
            self.counters.received += 1
            try:
                callback(msg)
            except Exception:  # a bad callback must not kill Zenoh's thread
                log.exception("%s: handler for %s failed", self.node, k)

        self._decls.append(self.session.declare_subscriber(k, on_sample))

    def _count_decode_error(self, k: str, err: Exception) -> None:
        with self._lock:
            self.counters.decode_errors += 1
            n = self.counters.by_key[k] = self.counters.by_key.get(k, 0) + 1
        if n <= 10 or n % 1000 == 0:  # bounded log volume under a flood
            log.warning("%s: dropped malformed payload #%d on %s: %s", self.node, n, k, err)

    # -- supervision -----------------------------------------------------------
    def heartbeat(
        self, state: NodeState, tick: int, sim_time_s: float, detail: str = "",
        force: bool = False,
    ) -> None:
        """Publish a heartbeat, at most every HEARTBEAT_PERIOD_S of wall time.

        Call from the node's main loop (including inside waits), never from a
        helper thread: silence must mean the loop is stuck.
        """
        if self._token is None:
            # Presence is announced from the main loop, i.e. after the node has declared
            # its subscriptions: whoever waits for the token can then publish to it.
            self._token = self.session.liveliness().declare_token(self.key("alive"))
            self._decls.append(self._token)
        now = time.monotonic()
        if not force and now - self._hb_last < HEARTBEAT_PERIOD_S:
            return
        self._hb_last = now
        self._hb_seq += 1
        self._hb_pub(Heartbeat(self.node, state, self._hb_seq, tick, sim_time_s, detail))

    def serve_stats(self, stats: Callable[[], dict[str, Any]], node: str | None = None) -> None:
        """Answer ``<node>/stats`` queries with ``stats()`` as JSON; ``node``: another node
        of this process on the same host (default: this one)."""
        k = key(self.run, self.host, node, "stats") if node else self.key("stats")

        def on_query(query: zenoh.Query) -> None:
            try:
                try:
                    body = json.dumps(stats()).encode()
                except Exception as e:  # never let a stats bug kill the queryable
                    log.exception("stats failed")
                    query.reply_err(str(e).encode())
                    return
                query.reply(k, body)
            finally:
                # Finalize the query now: a logged traceback keeps this frame (and the
                # query) alive, and the querier would wait out its whole timeout.
                query.drop()

        self._decls.append(self.session.declare_queryable(k, on_query))

    def _on_control(self, msg: Control) -> None:
        if msg.command == "stop":
            self.stop_reason = msg.reason
            self.stop_requested.set()

    # -- lifetime --------------------------------------------------------------
    def request_stop(self, reason: str) -> None:
        self.stop_reason = self.stop_reason or reason
        self.stop_requested.set()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        _LIVE.discard(self)
        for d in reversed(self._decls):
            try:
                d.undeclare()
            except Exception:  # already gone with the session
                pass
        self._decls.clear()
        self.session.close()

    def __enter__(self) -> NodeIO:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
