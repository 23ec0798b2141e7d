"""The node shell (rwlink.nodes.serve) over real Zenoh, in process: a node class on its clock
publishes what it declares and acknowledges each step to the plant's clock, recovers the
clock inputs it missed from the producer's kept messages, reports a step that raises,
and serves its statistics; the pure checks of what a step may return."""

from __future__ import annotations

import json
import math
import threading
from typing import Any

import pytest
from test_node_io import Inbox, hub_session, publish_until, wait_for

from examples.roll_monitor import RollMonitor, RollMonitorConfig
from rwlink.clock import Schedule
from rwlink.codec import encode
from rwlink.errors import NodeError
from rwlink.messages import Alarm, Control, Heartbeat, LocomotionState, TickAck
from rwlink.node_context import NodeContext, Participant
from rwlink.nodes import Inputs, NodeSetup, Ports, Subscription, check_outputs, serve
from rwlink.session import NodeIO, ZenohSettings

pytestmark = pytest.mark.timeout(90)
RUN = "rshell"
PORTS = Ports(Subscription("state", "lpc/controller/state", "LocomotionState"),
              publishes={"alarm": "Alarm"}, recover=True)


def state(tick: int, roll_deg: float) -> LocomotionState:
    h = math.radians(roll_deg) / 2
    return LocomotionState(tick, tick * 0.0025, [0.0, 0.0, 0.6], [math.cos(h), math.sin(h), 0.0, 0.0],
                           [0.0] * 3, [0.0] * 3, [True] * 4, [0.0, 0.0, 137.0] * 4,
                           [0.0, 0.0, 1.0], 0.0, 0.0, [0.0] * 3, 0.0, "wbc", 0, 0.5)


def context(settings: ZenohSettings, node: str = "monitor", params: dict | None = None
            ) -> NodeContext:
    sched = Schedule(4, 1)
    return NodeContext(RUN, "/tmp", node, "operator", "lockstep", 0.0025, 10.0, 0, settings, {},
                       sched, (Participant("operator", node, "ack", "TickAck", sched),),
                       params or {})


class NodeThread:
    """``serve`` in a thread; ``stop()`` sends the run's stop and joins it."""

    def __init__(self, hub: Any, ctx: NodeContext, make: Any, ports: Ports, config: Any = None):
        self.hub, self.ctx, self.error = hub, ctx, None

        def target() -> None:
            try:
                serve(ctx, make, ports, config=config)
            except BaseException as e:  # noqa: BLE001 - handed to the test
                self.error = e

        self.thread = threading.Thread(target=target, name=f"serve-{ctx.node}")
        self.thread.start()

    def wait_alive(self) -> None:
        def alive() -> bool:
            return any(r.ok is not None for r in self.hub.liveliness().get(
                f"rw/{RUN}/operator/{self.ctx.node}/alive", timeout=0.5))
        wait_for(alive, what=f"{self.ctx.node} alive")

    def stop(self) -> None:
        while self.thread.is_alive():
            self.hub.put(f"rw/{RUN}/operator/mission/control", encode(Control("stop", "test")))
            self.thread.join(0.2)


def stats(hub: Any, node: str) -> dict:
    def q() -> dict | None:
        for r in hub.get(f"rw/{RUN}/operator/{node}/stats", timeout=2):
            if r.ok is not None:
                return json.loads(r.ok.payload.to_bytes())
        return None
    return wait_for(q, what="stats")


def test_a_user_node_publishes_its_alarm_and_acknowledges_every_step():
    with hub_session() as (hub, settings), \
            NodeIO(settings, RUN, "lpc", "controller") as loop, \
            NodeIO(settings, RUN, "operator", "listener") as ear:
        pub = loop.publisher("state", keep=16)
        alarms, acks = Inbox(), Inbox()
        ear.subscribe(f"rw/{RUN}/operator/monitor/alarm", Alarm, alarms)
        ear.subscribe(f"rw/{RUN}/operator/monitor/ack", TickAck, acks)
        node = NodeThread(hub, context(settings), RollMonitor, PORTS, RollMonitorConfig(8.0, 1.0))
        try:
            node.wait_alive()
            publish_until(lambda: pub(state(0, 0.5)), acks.snapshot, "the first ack")
            rolls = [0.5, 3.0, 8.5, 10.0, 7.5, 6.5, 2.0]  # raised at 8.5, cleared at 6.5
            for i, r in enumerate(rolls, start=1):
                pub(state(4 * i, r))
            wait_for(lambda: len({a.source_tick for a in acks.snapshot()}) == 1 + len(rolls),
                     what="every ack")
            wait_for(lambda: len(alarms.snapshot()) == 2, what="two alarms")
            assert {(a.source_tick, a.due_tick) for a in acks.snapshot()} == {
                (4 * i, 4 * i + 1) for i in range(len(rolls) + 1)}
            raised, cleared = alarms.snapshot()
            assert (raised.tick, raised.active, cleared.tick, cleared.active) == (12, True, 24, False)
            assert raised.value == pytest.approx(math.radians(8.5))
            assert raised.limit == pytest.approx(math.radians(8.0))
            s = stats(hub, "monitor")
            assert s["outputs"] == 8 and s["alarms_raised"] == 1 and s["alarm_active"] is False
            assert s["max_abs_roll_deg"] == pytest.approx(10.0)
            assert s["decode_errors"] == 0 and s["period_ticks"] == 4
        finally:
            node.stop()
        assert node.error is None


def test_clock_inputs_published_before_the_node_was_up_are_recovered():
    with hub_session() as (hub, settings), \
            NodeIO(settings, RUN, "lpc", "controller") as loop, \
            NodeIO(settings, RUN, "operator", "listener") as ear:
        pub = loop.publisher("state", keep=16)
        for k in (0, 4, 8):  # nobody listens yet: gone, but kept by the producer
            pub(state(k, 0.0))
        acks = Inbox()
        ear.subscribe(f"rw/{RUN}/operator/monitor/ack", TickAck, acks)
        node = NodeThread(hub, context(settings), RollMonitor, PORTS, RollMonitorConfig())
        try:
            wait_for(lambda: {a.source_tick for a in acks.snapshot()} >= {0, 4, 8},
                     what="acks of the recovered states")
            s = stats(hub, "monitor")
            assert s["outputs"] == 3
        finally:
            node.stop()
        assert node.error is None
        # What a query gets: the kept messages after the tick it names, all of them.
        got: list[list[int]] = []
        wait_for(lambda: ear.recover_from(f"rw/{RUN}/lpc/controller/state", 0, LocomotionState,
                                          lambda ms: got.append(sorted(m.tick for m in ms)))
                 or got, what="a recovery reply")
        assert got[0] == [4, 8]


class Raises:
    """Raises in its step at tick 8."""

    def __init__(self, setup: NodeSetup) -> None:
        pass

    def step(self, inputs: Inputs) -> None:
        if inputs.tick == 8:
            raise ZeroDivisionError("the user's bug")


def test_a_step_that_raises_is_reported_failed_and_ends_the_node():
    with hub_session() as (hub, settings), \
            NodeIO(settings, RUN, "lpc", "controller") as loop, \
            NodeIO(settings, RUN, "operator", "listener") as ear:
        pub = loop.publisher("state", keep=16)
        beats = Inbox()
        ear.subscribe(f"rw/{RUN}/operator/boom/heartbeat", Heartbeat, beats)
        node = NodeThread(hub, context(settings, "boom"), Raises,
                          Ports(PORTS.clock, recover=True))
        try:
            node.wait_alive()
            for k in (0, 4, 8, 12):
                pub(state(k, 0.0))
            node.thread.join(20.0)
            assert not node.thread.is_alive()
        finally:
            node.stop()
        assert isinstance(node.error, ZeroDivisionError)
        wait_for(lambda: any(b.state == "failed" for b in beats.snapshot()), what="failed beat")
        failed = [b for b in beats.snapshot() if b.state == "failed"][-1]
        assert "ZeroDivisionError: the user's bug" in failed.detail and "tick 8" in failed.detail


def test_what_a_step_may_return():
    publishes = {"alarm": Alarm}
    a = Alarm(4, 0.01, "roll", True, 0.2, 0.1)
    assert check_outputs(None, publishes, "n") == {}
    assert check_outputs({"alarm": a}, publishes, "n") == {"alarm": a}
    with pytest.raises(NodeError, match="topic 'joint_command', which it does not publish; it "
                                         "publishes: alarm"):
        check_outputs({"joint_command": a}, publishes, "n")
    with pytest.raises(NodeError, match="a TickAck on 'alarm', declared Alarm"):
        check_outputs({"alarm": TickAck(1, 0)}, publishes, "n")
    with pytest.raises(NodeError, match="returns a mapping"):
        check_outputs(a, publishes, "n")


class FailsToBuild:
    def __init__(self, setup: NodeSetup) -> None:
        raise ValueError("no calibration file")

    def step(self, inputs: Inputs) -> None:
        return None


def test_a_node_that_cannot_be_built_is_reported_failed(monkeypatch):
    beats: list[tuple[str, str, str]] = []
    original = NodeIO.heartbeat

    def recorded(self, state, tick, sim_time_s, detail="", force=False):  # noqa: ANN001
        beats.append((self.node, state, detail))
        return original(self, state, tick, sim_time_s, detail, force)

    monkeypatch.setattr(NodeIO, "heartbeat", recorded)
    with hub_session() as (hub, settings):
        node = NodeThread(hub, context(settings, "nobuild"), FailsToBuild, PORTS)
        node.thread.join(20.0)
        assert not node.thread.is_alive() and isinstance(node.error, ValueError)
    assert beats == [("nobuild", "failed", "ValueError: no calibration file (building the node)")]
