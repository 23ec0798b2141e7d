"""Drive master and bus emulator cores against each other, frames only (no bus, no Zenoh)."""

from __future__ import annotations

import math

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from actuator_emulator.bus_core import BusEmulator, wrap_pi
from actuator_emulator.protocol.codec import BUS_NAMES, CanCodec
from controller.drive_master import DriveMaster
from robot_model.robot import load_description

CODEC = CanCodec()
Z = np.zeros(16)
#: Every test runs with both cyclic frame layouts (one COMMAND_FD/STATE_FD per bus, or
#: SYNC + COMMAND/STATE per drive).
pytestmark = pytest.mark.parametrize("layout", ["per_leg", "per_drive"])


def _bus(bus: str = "LF", seed: int = 0, layout: str = "per_leg") -> BusEmulator:
    desc = load_description()
    j = slice(4 * BUS_NAMES.index(bus), 4 * BUS_NAMES.index(bus) + 4)
    return BusEmulator(bus, CODEC, desc.position_lower[j], desc.position_upper[j],
                       np.random.default_rng(seed), 0.0025, layout=layout)


def _exchange(master: DriveMaster, emus: dict[str, BusEmulator], counter: int) -> None:
    for b, emu in emus.items():
        emu.on_frame(master.sync_frame(counter, 0.0))
        for fr in emu.state_frames(counter, 0.0):
            master.on_frame(b, fr)


def _bring_up(master: DriveMaster, emus: dict[str, BusEmulator]) -> int:
    for n in range(1, 10):
        _exchange(master, emus, 255)
        if master.all_operational():
            return n
        for b, emu in emus.items():
            for fr in master.command_frames(b, 255, "FREEZE", Z, Z, Z, Z, Z, 0.0):
                emu.on_frame(fr)
            emu.apply_control_words_now()
    raise AssertionError(master.not_operational())


def test_bring_up_reaches_operation_enabled_in_three_polls(layout: str) -> None:
    master = DriveMaster(CODEC, layout)
    emus = {b: _bus(b, layout=layout) for b in BUS_NAMES}
    for emu in emus.values():
        emu.prepare(np.zeros(4))
    assert _bring_up(master, emus) == 3  # DISABLED -ENABLE-> READY -OPERATE-> OPERATIONAL
    assert master.not_operational() == []


def test_a_drive_that_stays_silent_is_named(layout: str) -> None:
    master = DriveMaster(CODEC, layout)
    emus = {b: _bus(b, layout=layout) for b in BUS_NAMES}
    for emu in emus.values():
        emu.prepare(np.zeros(4))
    emus.pop("RH")  # its bus is dead
    for _ in range(5):
        _exchange(master, emus, 255)
        for b, emu in emus.items():
            for fr in master.command_frames(b, 255, "FREEZE", Z, Z, Z, Z, Z, 0.0):
                emu.on_frame(fr)
            emu.apply_control_words_now()
    names = master.not_operational()
    assert names == [f"RH_{d} (UNKNOWN)" for d in ("HAA", "HFE", "KFE", "WHEEL")]


def test_command_stamps_select_what_the_drives_apply(layout: str) -> None:
    master = DriveMaster(CODEC, layout)
    emu = _bus("LF", layout=layout)
    emu.prepare(np.zeros(4))
    q = np.zeros(16)
    q[:4] = [0.1, 0.5, -0.8, 0.0]
    for counter, kp in ((7, 100.0), (8, 300.0)):
        for fr in master.command_frames("LF", counter, "JOINT_PD", q, Z, Z, np.full(16, kp),
                                        np.full(16, 2.0), 0.0):
            emu.on_frame(fr)
    assert emu.has_commands(7) and emu.has_commands(8) and not emu.has_commands(9)
    cmd7, cmd8 = emu._command(7), emu._command(8)
    assert np.allclose(cmd7.kp, 100.0, atol=0.02) and np.allclose(cmd8.kp, 300.0, atol=0.02)
    assert np.allclose(cmd8.q_des, q[:4], atol=1e-5)
    assert not emu._command(9).valid.any()  # no such command: the watchdog runs


def test_lost_and_late_commands_are_counted_as_dropped(layout: str) -> None:
    """can.<bus>.dropped counts COMMAND frames that never took effect: lost (a drive has
    no command for the tick it is due: one frame per leg, or per drive) or late (stamped
    before the command already applied)."""
    master = DriveMaster(CODEC, layout)
    emu = _bus("LF", layout=layout)
    emu.prepare(np.zeros(4))

    def send(counter: int, keep: int = 4) -> None:
        frs = master.command_frames("LF", counter, "FREEZE", Z, Z, Z, Z, Z, 0.0)
        for fr in frs[:keep] if layout == "per_drive" else frs[:int(keep == 4)]:
            emu.on_frame(fr)

    send(10)
    emu.step(0.0, np.zeros(4), np.zeros(4), 10)
    assert emu.counters.dropped == 0
    send(11, keep=3)  # per drive: the wheel's COMMAND(11) is lost; per leg: COMMAND_FD(11)
    emu.step(0.0025, np.zeros(4), np.zeros(4), 11)
    assert emu.counters.dropped == 1
    send(9)  # stamped before what every drive applied: late
    assert emu.counters.dropped == (1 + 4 if layout == "per_drive" else 2)
    late = emu.counters.dropped
    send(12)  # the next tick is whole again
    emu.step(0.005, np.zeros(4), np.zeros(4), 12)
    assert emu.counters.dropped == late


def test_wheel_angle_unwraps_across_turns(layout: str) -> None:
    master = DriveMaster(CODEC, layout)
    emu = _bus("LF", layout=layout)
    angles = np.linspace(0.0, 6 * math.pi, 60)  # three turns, 0.32 rad per step
    for k, a in enumerate(angles):
        emu.prepare(np.zeros(4))
        emu.take_sample(np.array([0.0, 0.5, -0.8, a]), np.zeros(4))
        for fr in emu.state_frames(k, 0.0):
            master.on_frame("LF", fr)
        q, _, _ = master.joint_state()
        assert q[3] == pytest.approx(a, abs=1e-3), k
    assert wrap_pi(3 * math.pi) == pytest.approx(-math.pi)


frames = st.one_of(
    st.builds(lambda i, data, ext, fd: can.Message(arbitration_id=i if not ext else i | 0x800,
                                                   data=data, is_extended_id=ext, is_fd=fd),
              st.integers(0, 0x7FF), st.binary(max_size=64), st.booleans(), st.booleans()),
    # a protocol id with a payload of its DBC length (per-leg frames included): random fields
    st.sampled_from(sorted(CODEC.frame_ids)).flatmap(lambda i: st.builds(
        lambda data: can.Message(arbitration_id=i, data=data, is_extended_id=False, is_fd=True),
        st.binary(min_size=CODEC._by_id[i][2].length, max_size=CODEC._by_id[i][2].length))))


@pytest.mark.timeout(600)  # 3000 examples per layout, each a fresh master and bus
@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(msgs=st.lists(frames, min_size=1, max_size=8))
def test_garbage_frames_never_crash_master_or_drives(msgs: list[can.Message], layout: str) -> None:
    master, emu = DriveMaster(CODEC, layout), _bus("LF", layout=layout)
    emu.prepare(np.zeros(4))
    for m in msgs:
        master.on_frame("LF", m)
        emu.on_frame(m)
    out = emu.step(0.0, np.zeros(4), np.zeros(4), None)
    assert np.isfinite(out.kp).all() and np.isfinite(out.q_des).all()
    assert master.counters.frames_rx == emu.counters.frames_rx == len(msgs)


def test_out_of_range_and_wrong_length_frames_are_counted(layout: str) -> None:
    master, emu = DriveMaster(CODEC, layout), _bus("LF", layout=layout)
    good = CODEC.encode_state("LF", "HAA", {"counter": 1, "state": "SWITCHED_ON", "mode": "FREEZE",
                                            "q": 0.0, "dq": 0.0, "tau": 0.0,
                                            "temperature": 30.0})[0]
    short = can.Message(arbitration_id=good.arbitration_id, data=good.data[:5],
                        is_extended_id=False, is_fd=True)
    unknown = can.Message(arbitration_id=0x555, data=b"\x00" * 8, is_extended_id=False)
    for m in (short, unknown):
        master.on_frame("LF", m)
        emu.on_frame(m)
    assert master.counters.decode_errors == 2 and emu.counters.decode_errors == 2
    master.on_frame("LF", good)
    assert master.health[0].state == "SWITCHED_ON" and master.counters.decode_errors == 2
