"""The time model: Schedule (pure) and DueGate (thread-safe mailbox)."""

from __future__ import annotations

import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rwlink.clock import DueGate, Schedule
from rwlink.errors import ConfigError


def test_schedule_defaults_and_examples() -> None:
    s = Schedule()
    assert (s.period_ticks, s.latency_ticks) == (1, 1)
    assert [s.triggers(k) for k in (-1, 0, 1, 2)] == [False, True, True, True]
    assert s.source_of_due(0) is None and s.source_of_due(1) == 0 and s.due_tick(7) == 8

    s = Schedule(period_ticks=4, latency_ticks=3)
    assert [k for k in range(-8, 20) if s.triggers(k)] == [0, 4, 8, 12, 16]
    assert [k for k in range(20) if s.source_of_due(k) is not None] == [3, 7, 11, 15, 19]
    assert s.source_of_due(7) == 4 and s.source_of_due(8) is None and s.source_of_due(2) is None
    assert s.due_tick(4) == 7

    s = Schedule(period_ticks=2, latency_ticks=0)  # output due at the tick it is computed on
    assert [k for k in range(8) if s.source_of_due(k) is not None] == [0, 2, 4, 6]
    assert s.source_of_due(4) == 4 and s.due_tick(4) == 4

    s = Schedule(period_ticks=3, latency_ticks=5)  # latency longer than the period
    assert [s.source_of_due(k) for k in range(12)] == [None] * 5 + [0, None, None, 3, None,
                                                                   None, 6]


@pytest.mark.parametrize("kw, match", [
    ({"period_ticks": 0}, "period_ticks=0"),
    ({"period_ticks": -3}, "period_ticks=-3"),
    ({"latency_ticks": -1}, "latency_ticks=-1"),
])
def test_schedule_rejects_invalid(kw: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        Schedule(**kw)


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 50), st.integers(0, 60), st.integers(-200, 2000))
def test_schedule_property(period: int, latency: int, k: int) -> None:
    s = Schedule(period, latency)
    expected = k - latency >= 0 and (k - latency) % period == 0
    src = s.source_of_due(k)
    assert (src is not None) == expected
    if src is not None:
        assert src == k - latency and s.triggers(src) and s.due_tick(src) == k
    assert s.triggers(k) == (k >= 0 and k % period == 0)
    if s.triggers(k):
        assert s.source_of_due(s.due_tick(k)) == k


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 12), st.integers(0, 12))
def test_schedule_each_trigger_has_exactly_one_due_tick(period: int, latency: int) -> None:
    s = Schedule(period, latency)
    horizon = 10 * period + latency + 1
    dues = [k for k in range(horizon) if s.source_of_due(k) is not None]
    sources = [k for k in range(horizon - latency) if s.triggers(k)]
    assert dues == [s.due_tick(k) for k in sources]


def test_gate_put_has_take_latest() -> None:
    g: DueGate[str] = DueGate()
    assert not g.has(1) and g.take_latest(100) is None
    g.put(3, "c")
    g.put(1, "a")
    g.put(5, "e")
    assert g.has(1) and g.has(3) and g.has(5) and not g.has(2)
    assert g.take_latest(0) is None  # nothing due yet
    assert g.take_latest(4) == "c"  # newest at or before 4; 1 dropped with it
    assert not g.has(1) and not g.has(3) and g.has(5)
    assert g.take_latest(4) is None  # nothing left at or before 4
    # Late duplicates for consumed ticks are ignored, newer ones are kept.
    g.put(3, "c-again")
    g.put(2, "b-late")
    assert not g.has(3) and not g.has(2)
    g.put(5, "e2")  # a re-sent output for a tick not yet consumed replaces the old one
    assert g.take_latest(5) == "e2"
    assert g.take_latest(10**9) is None
    g.put(5, "x")
    assert not g.has(5)


def test_gate_take_exact_tick() -> None:
    g: DueGate[int] = DueGate()
    g.put(0, 0)
    assert g.take_latest(0) == 0
    g.put(0, 99)  # consumed: ignored
    assert g.take_latest(0) is None
    g.put(1, 1)
    assert g.take_latest(1) == 1


def test_gate_wait_times_out() -> None:
    g: DueGate[int] = DueGate()
    g.put(1, 1)
    assert g.wait(2, timeout_s=0.1) is False  # never put: the wait ends with False
    assert g.wait(1, timeout_s=0.0) is True  # already there: no wait needed


def test_gate_wait_wakes_on_put_from_another_thread() -> None:
    """The waiter returns when the output it waits for is put (not at an other tick's put,
    not at its own timeout): the producer sees it return before its hang guard, which is
    far below the waiter's timeout."""
    g: DueGate[str] = DueGate()
    started, returned = threading.Event(), threading.Event()
    seen: dict[str, bool] = {}

    def producer() -> None:
        started.wait(10.0)
        time.sleep(0.05)
        g.put(6, "wrong tick")  # wakes the waiter, which must keep waiting
        time.sleep(0.05)
        seen["returned_before_7"] = returned.is_set()
        g.put(7, "ok")
        seen["returned_after_7"] = returned.wait(20.0)  # hang guard

    th = threading.Thread(target=producer, name="gate-producer")
    th.start()
    try:
        started.set()
        assert g.wait(7, timeout_s=60.0) is True
        returned.set()
        th.join(60.0)
        assert seen == {"returned_before_7": False, "returned_after_7": True}, seen
        assert g.take_latest(7) == "ok"
    finally:
        th.join(5.0)
    assert not th.is_alive()


def test_gate_concurrent_puts_lose_nothing() -> None:
    g: DueGate[int] = DueGate()
    n = 500

    def producer(offset: int) -> None:
        for i in range(offset, n, 2):
            g.put(i, i)

    threads = [threading.Thread(target=producer, args=(o,), name=f"put-{o}") for o in (0, 1)]
    for t in threads:
        t.start()
    try:
        got = []
        for k in range(n):
            assert g.wait(k, timeout_s=2.0), k
            got.append(g.take_latest(k))
    finally:
        for t in threads:
            t.join(5.0)
    assert got == list(range(n))
