"""CAN protocol: DBC, codec round trips and fuzzing, bus load, bus isolation, logs."""

from __future__ import annotations

import copy
import math
import random
import re
import subprocess
import sys
import time
import uuid
from pathlib import Path

import can
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from actuator_emulator.protocol import (
    BUS_KINDS,
    BUS_NAMES,
    DRIVE_NAMES,
    CanCodec,
    CanRunLog,
    EncodeError,
    FrameKind,
    joint_index,
    log_path,
    open_bus,
    open_run_bus,
    read_log,
    udp_channel,
    virtual_channel,
)
from actuator_emulator.protocol.busload import (
    bus_load_pct,
    classical_frame_bits,
    compare_designs,
    fd_frame_bits,
    per_leg_design,
)
from rwlink.errors import ConfigError, DecodeError

CODEC = CanCodec()
DBC_PATH = Path(__file__).parents[1] / "actuator_emulator" / "protocol" / "rollerwalk.dbc"


def _run_id() -> str:
    return f"test-{uuid.uuid4().hex[:12]}"


# ---- DBC and id map ----------------------------------------------------------------------------
def test_dbc_loads_from_package_and_defines_every_frame():
    names = {m.name for m in CODEC.db.messages}
    kinds = ("COMMAND", "STATE", "HEARTBEAT", "ERROR")
    expected = {"SYNC", "COMMAND_FD", "STATE_FD"} | {f"{k}_{d}" for k in kinds for d in DRIVE_NAMES}
    assert names == expected
    assert all(m.is_fd and not m.is_extended_frame for m in CODEC.db.messages)
    assert CODEC.choices("COMMAND", "mode") == {
        "DISABLE": 0, "FREEZE": 1, "TORQUE": 2, "JOINT_PD": 3, "VELOCITY": 4}


def test_per_drive_copies_are_identical():
    def layout(m):
        return [(s.name, s.start, s.length, s.is_signed, s.scale, s.offset, s.minimum, s.maximum, s.unit,
                 s.choices, s.multiplexer_ids) for s in m.signals], m.length
    for kind in ("COMMAND", "STATE", "HEARTBEAT", "ERROR"):
        ref = layout(CODEC.message(kind, 1))
        for node in (2, 3, 4):
            assert layout(CODEC.message(kind, node)) == ref, (kind, node)


def test_id_map_covers_4_buses_x_4_drives_without_collision():
    seen: dict[tuple[str, int], tuple[str, str]] = {}
    for bus in BUS_NAMES:
        seen[(bus, CODEC.frame_id("SYNC"))] = ("SYNC", "")
        for drive in DRIVE_NAMES:
            for kind in ("COMMAND", "STATE", "HEARTBEAT", "ERROR"):
                key = (bus, CODEC.frame_id(kind, drive))
                assert key not in seen, (key, seen.get(key), kind, drive)
                assert key[1] < 0x800
                seen[key] = (kind, drive)
        for kind in ("COMMAND_FD", "STATE_FD"):  # node 0: the whole leg
            key = (bus, CODEC.frame_id(kind))
            assert key not in seen, (key, seen.get(key), kind)
            seen[key] = (kind, "")
    assert len(seen) == 4 * (3 + 4 * 4)
    assert CODEC.frame_ids == frozenset(i for _, i in seen)
    from robot_model.params import JOINT_NAMES

    for bus in BUS_NAMES:
        for drive in DRIVE_NAMES:
            assert JOINT_NAMES[joint_index(bus, drive)] == f"{bus}_{drive}"


def test_per_leg_frames_carry_the_per_drive_signals():
    """COMMAND_FD/STATE_FD hold, per drive, exactly COMMAND/STATE's signals (COMMAND_FD's
    counter once, with SYNC's sim_time_us), each block at one offset: one definition of
    every field, whichever layout carries it."""
    def sig(s, name, start):
        return (name, start, s.length, s.is_signed, s.scale, s.offset, s.minimum, s.maximum, s.unit,
                {int(k): str(v) for k, v in (s.choices or {}).items()})

    for kind, fd_kind, drop in (("COMMAND", "COMMAND_FD", {"counter"}), ("STATE", "STATE_FD", set())):
        fd = CODEC.message(fd_kind)
        assert fd.is_fd and fd.length <= 64
        by_name = {s.name: s for s in fd.signals}
        for drive in DRIVE_NAMES:
            ref = [s for s in CODEC.message(kind, drive).signals if s.name not in drop]
            offset = by_name[f"{drive}_{ref[0].name}"].start - ref[0].start
            assert [sig(by_name[f"{drive}_{s.name}"], s.name, by_name[f"{drive}_{s.name}"].start - offset)
                    for s in ref] == [sig(s, s.name, s.start) for s in ref], (fd_kind, drive)
    sync = {s.name: sig(s, s.name, s.start) for s in CODEC.message("SYNC").signals}
    fd = {s.name: sig(s, s.name, s.start) for s in CODEC.message("COMMAND_FD").signals}
    assert {k: fd[k] for k in sync} == sync
    assert CODEC.message("STATE_FD").senders == ["LEG"]


def test_per_leg_helpers_split_back_to_per_drive_fields():
    cmds = [dict(mode="JOINT_PD", control=c, q_ref=0.1 * i, dq_ref=-0.5, tau_ff=1.0 + i, kp=50.0 * i,
                 kd=0.5) for i, c in enumerate(("NONE", "ENABLE", "OPERATE", "FAULT_RESET"))]
    f = CODEC.decode(CODEC.encode_leg_command("RH", 300, 2**32 + 5, cmds, timestamp=0.5))
    assert f.kind is FrameKind.COMMAND_FD and f.node == 0 and f.fields["sim_time_us"] == 5
    for got, want in zip(CODEC.split_leg(f), cmds, strict=True):
        assert got == pytest.approx(dict(want, counter=300 % 256)), got
    with pytest.raises(EncodeError):
        CODEC.encode_leg_command("RH", 0, 0, [dict(cmds[0], bogus=1), *cmds[1:]])
    with pytest.raises(EncodeError):
        CODEC.encode_leg_command("RH", 0, 0, cmds[:3])


# ---- round trips -------------------------------------------------------------------------------
def _value_strategy(sig):
    if sig.choices:
        return st.sampled_from(sorted(str(n) for n in sig.choices.values()))
    if sig.scale == 1 and sig.offset == int(sig.offset) and not sig.is_float:
        return st.integers(int(sig.minimum), int(sig.maximum))
    return st.floats(sig.minimum, sig.maximum, allow_nan=False, allow_infinity=False)


@st.composite
def _frame_fields(draw, kind: str):
    node = 0 if kind in BUS_KINDS else draw(st.integers(1, 4))
    msg = CODEC.message(kind, node or None)
    mux_sig = next((s for s in msg.signals if s.is_multiplexer), None)
    fields = {}
    mux = None
    if mux_sig is not None:
        fields[mux_sig.name] = draw(_value_strategy(mux_sig))
        mux = CODEC.choices(kind, mux_sig.name)[fields[mux_sig.name]]
    for sig in msg.signals:
        if sig.is_multiplexer:
            continue
        if sig.multiplexer_ids is not None and mux not in sig.multiplexer_ids:
            continue
        fields[sig.name] = draw(_value_strategy(sig))
    return node, fields


@pytest.mark.parametrize("kind", [k.value for k in FrameKind])
def test_round_trip_every_message(kind):
    msg_def = {s.name: s for s in CODEC.message(kind, 1).signals}

    @settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(_frame_fields(kind), st.sampled_from(BUS_NAMES))
    def check(node_fields, bus):
        node, fields = node_fields
        frames = [CODEC.encode(kind, node or None, fields, bus=bus, timestamp=1.25)]
        if kind == "COMMAND":
            frames = CODEC.encode_command(bus, node, fields, timestamp=1.25)
        for frame in frames:
            decoded = CODEC.decode(frame)
            assert decoded.kind == kind and decoded.node == node and decoded.timestamp == 1.25
            for name, value in fields.items():
                got = decoded.fields[name]
                if isinstance(value, str):
                    assert got == value, name
                else:
                    assert abs(got - value) <= msg_def[name].scale * (0.5 + 1e-6), (name, value, got)

    check()


@pytest.mark.parametrize("kind", ["SYNC", "COMMAND", "STATE", "HEARTBEAT", "COMMAND_FD", "STATE_FD"])
def test_compiled_layout_matches_cantools(kind):
    """The fast path gives cantools' bytes for any valid values and cantools' values for
    any payload (or both reject it)."""
    from actuator_emulator.protocol.layout import MessageLayout

    @settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(_frame_fields(kind), st.binary(min_size=64, max_size=64))
    def check(node_fields, payload):
        node, fields = node_fields
        dbc = CODEC.message(kind, node or None)
        layout = MessageLayout.compile(dbc)
        assert layout is not None
        assert layout.encode(fields) == dbc.encode(fields, scaling=True, padding=False, strict=True)
        data = payload[: dbc.length]
        ref = dbc.decode(data, decode_choices=True, scaling=True)
        try:
            got = layout.decode(data)
        except DecodeError:  # only if cantools' values violate the table or the range
            bad = [n for n, v in ref.items()
                   if (dbc.get_signal_by_name(n).choices and isinstance(v, int))
                   or (not isinstance(v, str) and not dbc.get_signal_by_name(n).choices
                       and not (dbc.get_signal_by_name(n).minimum - 1e-9 <= v
                                <= dbc.get_signal_by_name(n).maximum + 1e-9))]
            assert bad
            return
        assert got.keys() == ref.keys()
        for n, v in ref.items():
            assert got[n] == (str(v.name) if hasattr(v, "name") else v), n
            assert type(got[n]) is (str if hasattr(v, "name") else type(v)), n

    check()


def test_encode_rejects_bad_fields():
    good = dict(counter=1, mode="JOINT_PD", q_ref=0.0, dq_ref=0.0, tau_ff=0.0, kp=10.0, kd=1.0)
    CODEC.encode_command("LF", "HAA", good)
    for bad in ({"kp": 1000.5}, {"q_ref": 4 * math.pi + 0.01}, {"tau_ff": math.nan}, {"mode": "DANCE"},
                {"bogus": 1}):
        with pytest.raises(EncodeError):
            CODEC.encode_command("LF", "HAA", good | bad)
    with pytest.raises(EncodeError):
        CODEC.encode_command("LF", "HAA", {k: v for k, v in good.items() if k != "kd"})
    with pytest.raises(EncodeError):
        CODEC.encode_command("LF", 5, good)


# ---- decode robustness -------------------------------------------------------------------------
def _decode_or_decode_error(msg: can.Message) -> None:
    try:
        CODEC.decode(msg)
    except DecodeError:
        pass


_KNOWN_IDS = sorted(CODEC.frame_ids)


@settings(max_examples=3000, deadline=None)
@given(
    st.one_of(st.sampled_from(_KNOWN_IDS), st.integers(0, 0x1FFFFFFF)),
    st.binary(max_size=64),
    st.booleans(),
    st.booleans(),
    st.booleans(),
)
def test_fuzz_decode_raises_only_decode_error(arb_id, data, extended, fd, remote):
    msg = can.Message(arbitration_id=arb_id if extended else arb_id & 0x7FF, data=data,
                      is_extended_id=extended, is_fd=fd, is_remote_frame=remote and not fd, check=False)
    _decode_or_decode_error(msg)


def test_garbage_payloads_of_every_length_on_every_id():
    rng = random.Random(20240611)  # explicit generator: reproducible
    rejected = accepted = 0
    for _ in range(20_000):
        arb_id = rng.choice(_KNOWN_IDS)
        length = CODEC._by_id[arb_id][2].length if rng.random() < 0.7 else rng.randrange(0, 65)
        msg = can.Message(arbitration_id=arb_id, data=rng.randbytes(length), is_extended_id=False,
                          is_fd=True, check=False)
        try:
            CODEC.decode(msg)
            accepted += 1
        except DecodeError:
            rejected += 1
    assert rejected > 1000 and accepted > 1000  # both paths exercised


def test_specific_malformed_frames():
    cmd_id = CODEC.frame_id("COMMAND", "KFE")
    cases = [
        can.Message(arbitration_id=0x7FF, data=bytes(8), is_extended_id=False),  # unknown id
        can.Message(arbitration_id=cmd_id, data=bytes(8), is_extended_id=False),  # wrong DLC
        can.Message(arbitration_id=cmd_id, data=bytes(16), is_extended_id=True, is_fd=True),  # 29-bit
        can.Message(arbitration_id=CODEC.frame_id("STATE", 1), data=bytes([0, 0xFF]) + bytes(10),
                    is_extended_id=False, is_fd=True),  # state 15 / mode 15: not in value tables
        can.Message(arbitration_id=CODEC.frame_id("ERROR", 1), data=bytes([9]) + bytes(7),
                    is_extended_id=False),  # unknown multiplexer / error code
        can.Message(arbitration_id=cmd_id, data=bytes([0, 3]) + b"\xff\xff\x7f" + bytes(11),
                    is_extended_id=False, is_fd=True),  # q_ref = 83.9 rad, beyond 4 pi
        can.Message(arbitration_id=0x080, is_extended_id=False, is_error_frame=True),
    ]
    for msg in cases:
        with pytest.raises(DecodeError):
            CODEC.decode(msg)


# ---- bus load ----------------------------------------------------------------------------------
def test_frame_bit_formulas():
    assert classical_frame_bits(0) == 55 and classical_frame_bits(8) == 135
    assert fd_frame_bits(16).nominal == 34
    # 4 more bytes: 32 data bits + 8 stuff bits + the longer CRC-21 field (32 instead of 27 bits)
    assert fd_frame_bits(20).data - fd_frame_bits(16).data == 32 + 8 + (32 - 27)
    with pytest.raises(ConfigError):
        fd_frame_bits(13)


def test_chosen_fd_design_below_80_pct_at_400_hz_and_beats_classical():
    classical, fd = compare_designs(CODEC.payload_sizes(), rate_hz=400.0, heartbeat_hz=10.0)
    assert fd.fd and fd.load_pct < 80.0
    assert classical.load_pct > fd.load_pct
    # the figures quoted in the busload docstring
    assert round(classical.load_pct, 1) == 84.5 and round(fd.load_pct, 1) == 24.2
    leg = per_leg_design(CODEC.payload_sizes(), rate_hz=400.0, heartbeat_hz=10.0)
    assert leg.fd and round(leg.load_pct, 1) == 12.5 and leg.load_pct < fd.load_pct
    assert bus_load_pct({8: 1000.0}, 1_000_000) == pytest.approx(13.5)


# ---- buses -------------------------------------------------------------------------------------
def _frames_for_test():
    cmd = dict(counter=3, mode="JOINT_PD", q_ref=0.5, dq_ref=-1.0, tau_ff=2.0, kp=100.0, kd=2.0)
    return [CODEC.encode_sync(3, 7500), *CODEC.encode_command("LF", "KFE", cmd)]


def _drain(bus: can.BusABC, timeout: float) -> list[can.Message]:
    out = []
    while (m := bus.recv(timeout)) is not None:
        out.append(m)
    return out


def test_virtual_round_trip_and_run_isolation():
    run_a, run_b = _run_id(), _run_id()
    assert virtual_channel(run_a, "LF") != virtual_channel(run_b, "LF")
    with (open_run_bus("virtual", run_a, "LF") as tx, open_run_bus("virtual", run_a, "LF") as rx,
          open_run_bus("virtual", run_b, "LF") as other, open_run_bus("virtual", run_a, "RF") as rf):
        sent = _frames_for_test()
        for f in sent:
            tx.send(f)
        got = _drain(rx, 0.2)
        assert [CODEC.decode(m) for m in got] == [CODEC.decode(m) for m in sent]
        assert _drain(tx, 0.05) == [] and _drain(other, 0.05) == [] and _drain(rf, 0.05) == []


def test_rx_id_filter_and_safe_double_shutdown():
    run = _run_id()
    with (open_run_bus("virtual", run, "LH") as tx,
          open_run_bus("virtual", run, "LH", rx_ids={CODEC.frame_id("SYNC")}) as rx):
        for f in _frames_for_test():
            tx.send(f)
        got = _drain(rx, 0.1)
        assert [m.arbitration_id for m in got] == [CODEC.frame_id("SYNC")]
        tx.shutdown()  # the context manager shuts it down again
    with pytest.raises(ConfigError):
        with open_bus("pcan", "x", True):  # type: ignore[arg-type]
            pass


def test_udp_channels_are_distinct_and_interface_local():
    chans = {(r, b): udp_channel(r, b) for r in ("run-1", "run-2") for b in BUS_NAMES}
    assert len({c.group for c in chans.values()}) == 8
    assert len({c.port for c in chans.values()}) == 8  # these two run ids hash to different blocks
    for r in ("run-1", "run-2"):
        assert len({chans[(r, b)].port for b in BUS_NAMES}) == 4
    for c in chans.values():
        assert c.group.startswith("ff11:") and 20000 <= c.port < 32000
    with pytest.raises(ConfigError):  # a routable (site-local) group is refused
        with open_bus("udp_multicast", "ff15::1", True, port=20000):
            pass


def test_udp_multicast_round_trip_no_echo_and_run_isolation():
    run_a, run_b = _run_id(), _run_id()
    try:
        cm = open_run_bus("udp_multicast", run_a, "LF")
        tx = cm.__enter__()
    except ConfigError as exc:
        pytest.skip(f"udp_multicast cannot open here: {exc}")
    try:
        with (open_run_bus("udp_multicast", run_a, "LF") as rx,
              open_run_bus("udp_multicast", run_b, "LF") as other):
            sent = _frames_for_test()
            for f in sent:
                tx.send(f)
            got = _drain(rx, 0.5)
            assert sorted((m.arbitration_id, bytes(m.data)) for m in got) == sorted(
                (m.arbitration_id, bytes(m.data)) for m in sent)
            assert all(m.is_fd and m.bitrate_switch for m in got)
            assert _drain(tx, 0.1) == []  # own frames looped back by the kernel are dropped
            assert _drain(other, 0.1) == []  # another run, another group and port
    finally:
        cm.__exit__(None, None, None)


# ---- logs --------------------------------------------------------------------------------------
def _log_some(run_dir: Path) -> dict[str, list[can.Message]]:
    written: dict[str, list[can.Message]] = {b: [] for b in ("LF", "RF")}
    with CanRunLog(run_dir, buses=("LF", "RF")) as logger:
        for tick in range(20):
            t = tick / 400.0
            state = dict(counter=tick, state="OPERATION_ENABLED", mode="JOINT_PD", q=0.1 * tick,
                         dq=-0.5, tau=3.0, temperature=41)
            frames = [CODEC.encode_sync(tick, round(t * 1e6)), *CODEC.encode_state("LF", "HFE", state)]
            for bus in written:
                for f in frames:
                    logger.write(bus, f, t, rx=f.arbitration_id != 0x080)
                    written[bus].append((f, t))
    return written


@pytest.mark.slow  # python-can's player and cantools' CLI as child processes
def test_log_round_trip_player_and_cantools(tmp_path: Path):
    written = _log_some(tmp_path)
    for bus, frames in written.items():
        back = list(read_log(log_path(tmp_path, bus)))
        assert len(back) == len(frames)
        for m, (f, t) in zip(back, frames, strict=True):
            assert (m.arbitration_id, bytes(m.data), m.is_fd, m.bitrate_switch, m.is_extended_id) == (
                f.arbitration_id, bytes(f.data), f.is_fd, f.bitrate_switch, False)
            assert m.timestamp == pytest.approx(t, abs=1e-9) and m.channel == bus
            assert CODEC.decode(m).fields == CODEC.decode(f).fields

    path = log_path(tmp_path, "LF")
    play = subprocess.run([sys.executable, "-m", "can.player", "-i", "virtual", "-c", "replay",
                           "--ignore-timestamps", str(path)], capture_output=True, text=True, timeout=20)
    assert play.returncode == 0, play.stderr

    dec = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line", str(DBC_PATH)],
                         input=path.read_text(), capture_output=True, text=True, timeout=20)
    assert dec.returncode == 0, dec.stderr
    lines = dec.stdout.splitlines()
    assert len(lines) == len(written["LF"])
    states = [ln for ln in lines if "STATE_HFE(counter: 19," in ln]
    assert len(states) == 1 and "state: OPERATION_ENABLED" in states[0] and "tau: 3.0 Nm" in states[0]
    q = re.search(r" q: ([-+.\de]+) rad", states[0])
    assert q is not None and float(q.group(1)) == pytest.approx(1.9, abs=1e-5)
    assert sum("SYNC(" in ln and "sim_time_us: 2500 us" in ln for ln in lines) == 1


def test_split_bus_fast_path_speaks_python_cans_udp_format():
    """The split buses' own send/drain exchange frames with plain python-can buses."""
    from can.interfaces.udp_multicast import UdpMulticastBus

    run = _run_id()
    m2d = udp_channel(run, "LF", "m2d")
    with (open_run_bus("udp_multicast", run, "LF", side="master") as master,
          open_run_bus("udp_multicast", run, "LF", side="drive",
                       rx_ids=CODEC.ids_sent_by("MASTER")) as drive,
          UdpMulticastBus(channel=m2d.group, port=m2d.port, hop_limit=0, fd=True) as plain):
        time.sleep(0.1)
        sent = [*CODEC.encode_command("LF", "KFE", dict(counter=7, mode="JOINT_PD", q_ref=0.3,
                                                          dq_ref=0.0, tau_ff=1.5, kp=80.0,
                                                          kd=2.0)),
                CODEC.encode_sync(7, 17500)]
        for f in sent:
            master.send(f)
        master.send(CODEC.encode_state("LF", "HAA", dict(
            counter=7, state="FAULT", mode="FREEZE", q=0.0, dq=0.0, tau=0.0,
            temperature=30.0))[0])  # not a master id: the drive side filters it out
        time.sleep(0.05)
        got = drive.drain()
        assert [(m.arbitration_id, bytes(m.data)) for m in got] == [
            (f.arbitration_id, bytes(f.data)) for f in sent]
        assert all(m.is_fd and m.bitrate_switch for m in got)
        heard = [plain.recv(0.5) for _ in range(3)]  # python-can's own reader agrees
        assert [bytes(m.data) for m in heard[:2]] == [bytes(f.data) for f in sent]
        plain.send(sent[1])  # and python-can's own writer reaches the drive side
        time.sleep(0.05)
        assert [bytes(m.data) for m in drive.drain()] == [bytes(sent[1].data)]


def test_log_lines_are_python_cans_own(tmp_path: Path):
    frames = [CODEC.encode_sync(3, 7500), *CODEC.encode_command("RF", "WHEEL", dict(
        counter=3, mode="VELOCITY", q_ref=0.0, dq_ref=5.0, tau_ff=0.0, kp=0.0, kd=1.0)),
        can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False),
        can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=True)]
    stamps = [0.0025, 0.005, 0.0075, 0.001]  # the last one backwards: clamped, as python-can
    with CanRunLog(tmp_path / "a", buses=("RF",)) as logger:
        for i, (f, t) in enumerate(zip(frames, stamps, strict=True)):
            logger.write("RF", f, t, rx=bool(i % 2))
    ref = tmp_path / "ref.log"
    writer = can.CanutilsLogWriter(ref, channel="RF")
    for i, (f, t) in enumerate(zip(frames, stamps, strict=True)):
        g = copy.copy(f)
        g.timestamp, g.channel, g.is_rx = t, "RF", bool(i % 2)
        writer.on_message_received(g)
    writer.stop()
    assert log_path(tmp_path / "a", "RF").read_text() == ref.read_text()


# ---- waiting on buses and Zenoh deliveries (Multiplexer) -----------------------------------------
def test_multiplexer_wakes_on_the_last_bus_and_drains_every_bus():
    """The lockstep barrier: waiting on the last bus of the send order alone returns the
    frames of every bus and what was posted meanwhile (without waking on it)."""
    import threading
    import time
    from contextlib import ExitStack

    from actuator_emulator.protocol.multiplex import Multiplexer

    run = _run_id()
    buses = ("LF", "RH")
    with ExitStack() as stack:
        try:
            tx = {b: stack.enter_context(open_run_bus("udp_multicast", run, b, side="master"))
                  for b in buses}
            rx = {b: stack.enter_context(open_run_bus("udp_multicast", run, b, side="drive"))
                  for b in buses}
        except ConfigError as exc:
            pytest.skip(f"udp_multicast cannot open here: {exc}")
        mux = Multiplexer(rx)
        stack.callback(mux.close)
        frame = _frames_for_test()[0]
        time.sleep(0.2)  # a socket that has just joined its group can miss the first datagram

        # The owner waits far longer than the sender's hang guard: the sender sees the poll
        # return before it, i.e. woken by RH (not by its timeout), and what it returns
        # holds the frames sent after the delivery (not woken by the delivery).
        returned = threading.Event()
        seen: dict[str, bool] = {}

        def later() -> None:  # while the owner waits: a Zenoh delivery, then the frames
            time.sleep(0.05)
            mux.post("imu")
            time.sleep(0.05)
            seen["returned_before_frames"] = returned.is_set()
            for b in buses:
                tx[b].send(frame)
            seen["returned_after_frames"] = returned.wait(20.0)

        sender = threading.Thread(target=later)
        sender.start()
        got = list(mux.poll(60.0, wake_on_can=False, wake_on="RH", wake_on_posted=False))
        returned.set()
        sender.join()
        assert seen == {"returned_before_frames": False, "returned_after_frames": True}, seen
        assert sorted(e[1] for e in got if e[0] == "can") == ["LF", "RH"]
        assert [e[1] for e in got if e[0] == "msg"] == ["imu"]
        # The first bus's frame alone does not end the wait: a poll that already has it
        # returns with RH's frame, sent after the poll began.
        tx["LF"].send(frame)
        time.sleep(0.2)  # the LF frame is in the socket before the poll starts
        sender = threading.Thread(target=lambda: (time.sleep(0.1), tx["RH"].send(frame)))
        sender.start()
        got = list(mux.poll(60.0, wake_on_can=False, wake_on="RH", wake_on_posted=False))
        sender.join()
        assert sorted(e[1] for e in got if e[0] == "can") == ["LF", "RH"]
        # At the timeout, what the other buses hold is drained all the same.
        tx["LF"].send(frame)
        time.sleep(0.2)
        got = list(mux.poll(0.1, wake_on_can=False, wake_on="RH", wake_on_posted=False))
        assert [(e[0], e[1]) for e in got] == [("can", "LF")]
