"""NodeIO and ClockedNode over real Zenoh, in-process, on loopback only."""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
import zenoh

from rwlink.clock import Schedule
from rwlink.codec import Codec, encode
from rwlink.keys import key
from rwlink.messages import Control, Heartbeat, SensorFrame, TickAck
from rwlink.participant import ClockedNode
from rwlink.session import NodeIO, ZenohSettings, free_loopback_endpoint, open_session

pytestmark = pytest.mark.timeout(60)

#: How long a wait may take before the test calls it hung: a guard, not a speed figure
#: (far above any discovery or delivery time on a loaded machine, below the test timeout).
HANG_GUARD_S = 20.0


def wait_for(cond: Callable[[], Any], timeout_s: float = HANG_GUARD_S, poll_s: float = 0.01,
             what: str = "condition") -> Any:
    deadline = time.monotonic() + timeout_s
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} did not happen within the hang guard ({timeout_s} s)")
        time.sleep(poll_s)


@contextlib.contextmanager
def hub_session() -> Iterator[tuple[zenoh.Session, ZenohSettings]]:
    """The launcher's session on a fresh loopback port, and the settings peers join with."""
    endpoint = free_loopback_endpoint()
    assert endpoint.startswith("tcp/127.0.0.1:")
    hub = open_session(ZenohSettings(listen=(endpoint,)))
    try:
        yield hub, ZenohSettings(connect=(endpoint,))
    finally:
        hub.close()


def frame(tick: int, tick_s: float = 0.0025) -> SensorFrame:
    return SensorFrame(tick, tick * tick_s, [0.0, 0.0, 9.81], [0.0] * 3, [0.1] * 16, [0.0] * 16,
                       [0.0] * 16)


class Inbox:
    def __init__(self) -> None:
        self.items: list[Any] = []
        self._lock = threading.Lock()

    def __call__(self, msg: Any) -> None:
        with self._lock:
            self.items.append(msg)

    def snapshot(self) -> list[Any]:
        with self._lock:
            return list(self.items)


def publish_until(pub: Callable[[], None], cond: Callable[[], Any], what: str) -> None:
    """Re-publish until received: the first puts may precede route discovery."""
    def step() -> Any:
        if cond():
            return True
        pub()
        return cond()
    wait_for(step, poll_s=0.02, what=what)


def test_settings_stay_on_loopback() -> None:
    ep = free_loopback_endpoint()
    cfg = ZenohSettings(connect=(ep,)).as_dict()
    assert cfg["scouting"]["multicast"]["enabled"] is False
    assert cfg["connect"]["endpoints"] == [ep]
    assert cfg["listen"]["endpoints"] == ["tcp/127.0.0.1:0"]
    assert "listen" not in ZenohSettings(connect=(ep,), mode="client").as_dict()
    ZenohSettings(connect=(ep,)).to_config()  # accepted by Zenoh


def test_typed_pubsub_between_two_nodes() -> None:
    with hub_session() as (_hub, settings), \
            NodeIO(settings, "r1", "world", "plant") as a, \
            NodeIO(settings, "r1", "lpc", "controller") as b:
        inbox = Inbox()
        b.subscribe(a.key("sensors"), SensorFrame, inbox)
        pub = a.publisher("sensors")
        publish_until(lambda: pub(frame(1)), inbox.snapshot, "a SensorFrame at b")
        got = inbox.snapshot()[0]
        assert isinstance(got, SensorFrame) and got == frame(1)
        assert a.counters.published >= 1 and b.counters.received >= 1
        assert b.counters.decode_errors == 0
        # Full keys work for publisher() too, and heartbeats are typed messages.
        hbs = Inbox()
        b.subscribe(key("r1", "world", "plant", "heartbeat"), Heartbeat, hbs)
        publish_until(lambda: a.heartbeat("running", 3, 0.0075, force=True), hbs.snapshot,
                      "a heartbeat")
        hb = hbs.snapshot()[-1]
        assert hb.node == "plant" and hb.state == "running" and hb.tick == 3 and hb.seq >= 1


def test_heartbeat_rate_limited() -> None:
    with hub_session() as (_hub, settings), NodeIO(settings, "r1", "lpc", "n") as io:
        before = io.counters.published
        for _ in range(50):
            io.heartbeat("ready", -1, 0.0)
        assert io.counters.published - before <= 2  # 0.05 s wall period
        io.heartbeat("ready", -1, 0.0, force=True)
        assert io._hb_seq == io.counters.published - before


def test_garbage_is_counted_never_delivered() -> None:
    with hub_session() as (hub, settings), NodeIO(settings, "r2", "lpc", "controller") as io:
        k = key("r2", "world", "plant", "sensors")
        inbox = Inbox()
        io.subscribe(k, SensorFrame, inbox)
        publish_until(lambda: hub.put(k, encode(frame(0))), inbox.snapshot, "the first frame")
        n_valid = len(inbox.snapshot())
        garbage = [b"", b"\x00", b"garbage", b"\xff" * 100, encode(TickAck(1, 0)),
                   encode(frame(5))[:-3], encode(frame(5)) + b"\x00"]
        for g in garbage:
            hub.put(k, g)
        hub.put(k, encode(frame(42)))  # valid traffic keeps flowing after the garbage
        wait_for(lambda: any(m.tick == 42 for m in inbox.snapshot()), what="frame 42")
        wait_for(lambda: io.counters.decode_errors >= len(garbage), what="decode errors")
        assert io.counters.decode_errors == len(garbage)
        assert io.counters.by_key == {k: len(garbage)}
        got = inbox.snapshot()
        assert all(isinstance(m, SensorFrame) for m in got)
        assert [m.tick for m in got[n_valid:]] == [42]
        assert not io.stop_requested.is_set()


def test_failing_callback_does_not_kill_subscription() -> None:
    with hub_session() as (hub, settings), NodeIO(settings, "r2", "lpc", "c") as io:
        k = key("r2", "world", "plant", "sensors")
        seen = Inbox()

        def cb(msg: SensorFrame) -> None:
            seen(msg)
            if msg.tick == 1:
                raise RuntimeError("handler bug")

        io.subscribe(k, SensorFrame, cb)
        publish_until(lambda: hub.put(k, encode(frame(1))), seen.snapshot, "frame 1")
        hub.put(k, encode(frame(2)))
        wait_for(lambda: any(m.tick == 2 for m in seen.snapshot()), what="frame 2")


def test_control_stop_sets_stop_requested() -> None:
    with hub_session() as (hub, settings), NodeIO(settings, "r3", "npc", "estimator") as io:
        ck = key("r3", "operator", "mission", "control")
        assert ck == "rw/r3/operator/mission/control"
        # A foreign run's stop does not concern this node.
        hub.put("rw/other/operator/mission/control", encode(Control("stop", "not you")))
        # Garbage on the control key is not a stop.
        hub.put(ck, b"stop")

        def send() -> None:
            hub.put(ck, encode(Control("stop", "operator says so")))

        publish_until(send, io.stop_requested.is_set, "stop_requested")
        assert io.stop_reason == "operator says so"
        assert io.counters.decode_errors <= 1


def test_serve_stats_answers_queries() -> None:
    with hub_session() as (hub, settings), NodeIO(settings, "r4", "apc", "planner") as io:
        calls = []

        def stats() -> dict[str, Any]:
            calls.append(1)
            return {"outputs": 12, "rate_hz": 400.0, "nested": {"x": [1, 2]}}

        io.serve_stats(stats)

        def query() -> list[tuple[str, Any]]:
            out = []
            for reply in hub.get("rw/r4/*/*/stats", timeout=2):
                assert reply.ok is not None, reply.err
                out.append((str(reply.ok.key_expr), json.loads(reply.ok.payload.to_bytes())))
            return out

        replies = wait_for(query, what="a stats reply")
        assert replies == [("rw/r4/apc/planner/stats",
                            {"outputs": 12, "rate_hz": 400.0, "nested": {"x": [1, 2]}})]
        assert replies[0][0] == io.key("stats")
        assert calls


def test_serve_stats_error_is_an_error_reply() -> None:
    with hub_session() as (hub, settings), NodeIO(settings, "r4", "apc", "planner") as io:
        io.serve_stats(lambda: {"bad": object()})

        def query() -> list[Any]:
            return list(hub.get(io.key("stats"), timeout=2))

        replies = wait_for(query, what="a stats reply")
        assert len(replies) == 1 and replies[0].ok is None and replies[0].err is not None


def test_liveliness_token_appears_and_disappears() -> None:
    with hub_session() as (hub, settings):
        io = NodeIO(settings, "r5", "lpc", "controller")
        try:
            alive = "rw/r5/lpc/controller/alive"
            assert io.key("alive") == alive

            def tokens() -> list[str]:
                return [str(r.ok.key_expr) for r in
                        hub.liveliness().get("rw/r5/**", timeout=1) if r.ok is not None]

            # Presence comes with the first heartbeat, i.e. from the node's main loop
            # once its subscriptions exist, not with the session.
            time.sleep(0.3)
            assert tokens() == []
            io.heartbeat("ready", -1, 0.0)
            assert wait_for(tokens, what="the liveliness token") == [alive]
        finally:
            io.close()
        io.close()  # twice is safe
        wait_for(lambda: not tokens(), what="the token to vanish")


def test_close_twice_and_context_manager() -> None:
    with hub_session() as (_hub, settings):
        io = NodeIO(settings, "r6", "lpc", "n")
        with io:
            pass
        io.close()
        io.close()
        assert io._closed


def test_two_hubs_are_isolated() -> None:
    """Two runs use the same key names on two different hub endpoints: no crosstalk."""
    with hub_session() as (hub1, s1), hub_session() as (hub2, s2):
        assert s1.connect != s2.connect
        with NodeIO(s1, "same", "world", "plant") as p1, \
                NodeIO(s1, "same", "lpc", "controller") as c1, \
                NodeIO(s2, "same", "world", "plant") as p2, \
                NodeIO(s2, "same", "lpc", "controller") as c2:
            k = p1.key("sensors")
            assert k == p2.key("sensors")
            in1, in2 = Inbox(), Inbox()
            c1.subscribe(k, SensorFrame, in1)
            c2.subscribe(k, SensorFrame, in2)
            pub1, pub2 = p1.publisher("sensors"), p2.publisher("sensors")
            publish_until(lambda: pub1(frame(1)), in1.snapshot, "run 1 traffic")
            publish_until(lambda: pub2(frame(2)), in2.snapshot, "run 2 traffic")
            for _ in range(5):
                pub1(frame(1))
                pub2(frame(2))
            hub1.put(k, encode(frame(11)))
            hub2.put(k, encode(frame(22)))
            wait_for(lambda: any(m.tick == 11 for m in in1.snapshot()), what="hub1 put")
            wait_for(lambda: any(m.tick == 22 for m in in2.snapshot()), what="hub2 put")
            time.sleep(0.1)  # give any crosstalk a chance to show up
            assert {m.tick for m in in1.snapshot()} == {1, 11}
            assert {m.tick for m in in2.snapshot()} == {2, 22}
            # Liveliness does not leak across either.
            for io in (p1, c1, p2, c2):
                io.heartbeat("ready", -1, 0.0)
            time.sleep(0.3)
            toks = [str(r.ok.key_expr) for r in hub1.liveliness().get("rw/**", timeout=1)
                    if r.ok is not None]
            assert sorted(toks) == ["rw/same/lpc/controller/alive", "rw/same/world/plant/alive"]
            # A stop on one run does not stop the other.
            ck = key("same", "operator", "mission", "control")
            publish_until(lambda: hub1.put(ck, encode(Control("stop"))),
                          lambda: p1.stop_requested.is_set() and c1.stop_requested.is_set(),
                          "run 1 stopped")
            time.sleep(0.1)
            assert not p2.stop_requested.is_set() and not c2.stop_requested.is_set()


# -- ClockedNode ---------------------------------------------------------------------------


def test_clocked_node_lockstep() -> None:
    run = "cn"
    with hub_session() as (hub, settings), NodeIO(settings, run, "lpc", "idle") as io:
        in_key = key(run, "world", "plant", "sensors")
        out_key = io.key("ack")
        steps: list[tuple[int, int]] = []

        def step(msg: SensorFrame, due: int) -> TickAck:
            steps.append((msg.tick, due))
            return TickAck(due, msg.tick)

        node = ClockedNode(io, "lockstep", Schedule(period_ticks=2, latency_ticks=3), 0.0025,
                           in_key, SensorFrame, "ack", step)
        codec = Codec(TickAck)
        outs: list[TickAck] = []
        lock = threading.Lock()

        def on_out(sample: zenoh.Sample) -> None:
            with lock:
                outs.append(codec.decode(sample.payload.to_bytes()))

        def got() -> list[TickAck]:
            with lock:
                return list(outs)

        sub = hub.declare_subscriber(out_key, on_out)
        th = threading.Thread(target=node.run, name="clocked-node")
        th.start()
        try:
            # Tick 0 (re-sent until the links are up: re-sends re-publish the same output).
            publish_until(lambda: hub.put(in_key, encode(frame(0))), got, "output of tick 0")
            wait_for(lambda: len(steps) == 1, what="one step")
            for k in range(1, 9):
                hub.put(in_key, encode(frame(k)))
            wait_for(lambda: len(steps) == 5, what="steps of ticks 0..8")
            time.sleep(0.05)
            assert steps == [(k, k + 3) for k in (0, 2, 4, 6, 8)]  # only triggering ticks
            wait_for(lambda: got() and got()[-1].source_tick == 8, what="output of tick 8")
            first = got()
            assert all(o.due_tick == o.source_tick + 3 for o in first)
            assert sorted({o.source_tick for o in first}) == [0, 2, 4, 6, 8]
            assert [o.source_tick for o in first if o.source_tick > 0] == [2, 4, 6, 8]
            # The plant re-sends tick 8 (its output was lost): the same output again, no step.
            n = len(first)
            hub.put(in_key, encode(frame(8)))
            wait_for(lambda: len(got()) > n, what="the re-sent output")
            assert got()[n] == TickAck(11, 8)
            # An older answered tick re-sent (a restarted plant): its own output again, no
            # step; a non-triggering tick: nothing; the next triggering tick: a step.
            hub.put(in_key, encode(frame(4)))
            hub.put(in_key, encode(frame(9)))
            hub.put(in_key, encode(frame(10)))
            wait_for(lambda: got()[-1].source_tick == 10, what="output of tick 10")
            assert got()[n:] == [TickAck(11, 8), TickAck(7, 4), TickAck(13, 10)]
            assert len(steps) == 6
            # A triggering tick never seen (skipped) is answered late rather than never.
            hub.put(in_key, encode(frame(14)))
            hub.put(in_key, encode(frame(12)))
            wait_for(lambda: len(steps) == 8, what="steps of ticks 14 and 12")
            assert sorted(steps[-2:]) == [(12, 15), (14, 17)]  # order depends on batching
            wait_for(lambda: {12, 14} <= {o.source_tick for o in got()}, what="outputs 12, 14")
            assert all(o.due_tick == o.source_tick + 3 for o in got())
            # Garbage on the input key is counted, not stepped on.
            hub.put(in_key, b"\x93junk")
            wait_for(lambda: io.counters.decode_errors == 1, what="a decode error")
            s = node.summary()
            assert s["outputs"] == 8 and s["decode_errors"] == 1
            assert s["solve_ms_p50"] is not None and s["solve_ms_p50"] >= 0.0
            # Stop from the operator ends the loop.
            ck = key(run, "operator", "mission", "control")
            hub.put(ck, encode(Control("stop", "test done")))
            th.join(HANG_GUARD_S)
            assert not th.is_alive(), "ClockedNode.run did not return after stop"
            assert io.stop_reason == "test done"
        finally:
            io.request_stop("teardown")
            th.join(5.0)
            sub.undeclare()


def test_clocked_node_realtime_takes_newest() -> None:
    run = "rt"
    with hub_session() as (_hub, settings), NodeIO(settings, run, "lpc", "idle") as io:
        steps: list[int] = []
        node = ClockedNode(io, "realtime", Schedule(1, 1), 0.0025,
                           key(run, "world", "plant", "sensors"), SensorFrame, "ack",
                           lambda m, due: (steps.append(m.tick), TickAck(due, m.tick))[1])
        # Queue a burst before the loop runs: only the newest is processed.
        for k in (3, 1, 7, 5):
            node._inbox.put(frame(k))
        th = threading.Thread(target=node.run, name="clocked-node-rt")
        th.start()
        try:
            wait_for(lambda: steps, what="a step")
            time.sleep(0.05)
            assert steps == [7]
            node._inbox.put(frame(5))  # older than the newest handled: stale
            node._inbox.put(frame(8))
            wait_for(lambda: len(steps) == 2, what="a second step")
            time.sleep(0.05)
            assert steps == [7, 8]
        finally:
            io.request_stop("done")
            th.join(5.0)
        assert not th.is_alive()
