"""The plant process shell reports an unexpected exception as "failed" (not "stopping")."""

from __future__ import annotations

import threading

import pytest

import robot_sim.node as plant_node


class _FakeIO:
    def __init__(self) -> None:
        self.stop_requested = threading.Event()
        self.beats: list[str] = []

    def __enter__(self) -> _FakeIO:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def heartbeat(self, state: str, *args: object) -> None:
        self.beats.append(state)
        if len(self.beats) >= 3:
            self.stop_requested.set()  # the launcher, having seen the failure, stops us


class _BrokenPlant:
    def __init__(self, ctx: object, io: _FakeIO) -> None:
        self.state, self.detail = "running", ""
        self.plant = type("P", (), {"tick": 7, "sim_time_s": 0.0175})()

    def run(self) -> None:
        raise TypeError("a bug in a step")


def test_unexpected_exception_is_reported_failed_then_raised(monkeypatch):
    io = _FakeIO()
    monkeypatch.setattr(plant_node, "NodeIO", lambda *a, **k: io)
    monkeypatch.setattr(plant_node, "PlantNode", _BrokenPlant)
    ctx = type("Ctx", (), {"zenoh": None, "run_id": "r", "host": "world", "node": "plant"})()
    with pytest.raises(TypeError, match="a bug"):
        plant_node.run(ctx)
    assert io.beats and set(io.beats) == {"failed"}, io.beats
