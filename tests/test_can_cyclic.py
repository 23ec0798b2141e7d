"""The cyclic path (per-leg frames as value tuples) against cantools and the dict path."""

from __future__ import annotations

import math
import random

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from actuator_emulator.bus_core import BusEmulator
from actuator_emulator.protocol import BUS_NAMES, CanCodec, EncodeError, FrameKind
from actuator_emulator.protocol.cyclic import CyclicCodec
from controller.drive_master import DriveMaster
from robot_model.robot import load_description
from robot_sim.sensors import EncoderModel, EncoderParams
from rwlink.errors import DecodeError

CODEC = CanCodec()
KINDS = ("COMMAND_FD", "STATE_FD", "SYNC")
CYCLIC = {k: CyclicCodec(CODEC, k) for k in KINDS}
SETTINGS = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _edge_values(sig) -> list[float]:
    """[min|max], zero, and values half a raw step off the grid (rounding ties)."""
    lo, hi, s, o = float(sig.minimum), float(sig.maximum), float(sig.scale), float(sig.offset)
    out = [lo, hi, min(max(0.0, lo), hi)]
    for r in (round((lo - o) / s), round((hi - o) / s) - 1, 0, 1, -1, 2, -3):
        v = (r + 0.5) * s + o
        if lo <= v <= hi:
            out.append(v)
    return out


def _value(sig) -> st.SearchStrategy:
    if sig.choices:  # raw values of the table
        return st.sampled_from(sorted(int(r) for r in sig.choices))
    if sig.scale == 1 and sig.offset == int(sig.offset):
        return st.integers(int(sig.minimum), int(sig.maximum))
    return st.one_of(st.sampled_from(_edge_values(sig)),
                     st.floats(sig.minimum, sig.maximum, allow_nan=False, allow_infinity=False))


def _values(kind: str) -> st.SearchStrategy:
    return st.tuples(*(_value(s) for s in CODEC.message(kind).signals))


def _named(kind: str, values) -> dict:
    """cantools' fields for positional values: enums by name, as the dict path takes them."""
    out = {}
    for s, v in zip(CODEC.message(kind).signals, values, strict=True):
        out[s.name] = str(s.choices[v]) if s.choices else v
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_encode_is_cantools_bytes(kind: str) -> None:
    dbc, cyc = CODEC.message(kind), CYCLIC[kind]

    @SETTINGS
    @given(_values(kind))
    def check(values):
        ref = dbc.encode(_named(kind, values), scaling=True, padding=False, strict=True)
        msg = cyc.encode(values, "LF", 1.5)
        assert bytes(msg.data) == ref
        assert msg.arbitration_id == dbc.frame_id and msg.is_fd and msg.bitrate_switch
        assert not msg.is_extended_id and msg.channel == "LF" and msg.timestamp == 1.5
        # and the dict path (enums by name) gives the same frame
        assert bytes(CODEC.encode(kind, None, _named(kind, values)).data) == ref

    check()


@pytest.mark.parametrize("kind", KINDS)
def test_decode_is_cantools_values(kind: str) -> None:
    """Valid frames, frames with a few bits flipped, and random payloads: the same values
    and types as cantools (enums raw), or both cantools' values and the checked loop
    reject them."""
    dbc, cyc = CODEC.message(kind), CYCLIC[kind]

    @SETTINGS
    @given(_values(kind), st.lists(st.integers(0, 8 * dbc.length - 1), max_size=3),
           st.binary(min_size=dbc.length, max_size=dbc.length), st.booleans())
    def check(values, flips, noise, use_noise):
        data = bytearray(dbc.encode(_named(kind, values), scaling=True, padding=False))
        for b in flips:
            data[b // 8] ^= 1 << (b % 8)
        if use_noise:
            data = bytearray(noise)
        msg = can.Message(arbitration_id=dbc.frame_id, data=data, is_extended_id=False,
                          is_fd=True)
        ref = dbc.decode(bytes(data), decode_choices=False, scaling=True)
        valid = all(
            (v in s.choices) if s.choices else
            (s.minimum - 1e-6 * s.scale <= v <= s.maximum + 1e-6 * s.scale)
            for s, v in ((s, ref[s.name]) for s in dbc.signals))
        if not valid:
            with pytest.raises(DecodeError):
                cyc.decode(msg)
            with pytest.raises(DecodeError):
                CODEC.decode(msg)
            return
        got = cyc.decode(msg)
        want = tuple(ref[s.name] for s in dbc.signals)
        assert got == want
        assert [type(x) for x in got] == [type(x) for x in want]
        if not flips and not use_noise:  # a round trip within half a raw step
            for s, v, x in zip(dbc.signals, values, got, strict=True):
                assert abs(x - v) <= s.scale * (0.5 + 1e-6), s.name

    check()


def test_any_order_gives_the_same_frame() -> None:
    rng = random.Random(7)
    dbc = CODEC.message("STATE_FD")
    names = [s.name for s in dbc.signals]
    values = dict(zip(names, CYCLIC["STATE_FD"].decode(
        CYCLIC["STATE_FD"].encode([0 if not s.choices else 4 for s in dbc.signals])), strict=True))
    values["HFE_q"], values["WHEEL_tau"] = -1.25, 99.5
    for _ in range(5):
        order = names[:]
        rng.shuffle(order)
        cyc = CyclicCodec(CODEC, "STATE_FD", order)
        msg = cyc.encode([values[n] for n in order])
        assert bytes(msg.data) == bytes(CYCLIC["STATE_FD"].encode([values[n] for n in names]).data)
        assert dict(zip(order, cyc.decode(msg), strict=True)) == values
    with pytest.raises(ValueError):
        CyclicCodec(CODEC, "STATE_FD", names[:-1])
    with pytest.raises(ValueError):
        CyclicCodec(CODEC, "STATE", None)


def _good_command() -> list:
    cyc = CYCLIC["COMMAND_FD"]
    values = [3, 2500] + [3, 0, 0.5, -1.0, 2.0, 100.0, 1.5] * 4
    assert cyc.encode(values)  # valid
    return values


@pytest.mark.parametrize("name, bad", [
    ("HAA_q_ref", 12.566372), ("HAA_q_ref", -12.6), ("HFE_kp", 1000.01), ("KFE_kd", -1e-9),
    ("WHEEL_tau_ff", math.nan), ("HAA_dq_ref", math.inf), ("HAA_dq_ref", -math.inf),
    ("HAA_mode", 5), ("HAA_mode", 7), ("KFE_control", -1), ("HAA_mode", 2.5),
    ("counter", 256), ("counter", -1), ("sim_time_us", 2**32), ("HFE_mode", "JOINT_PD"),
    ("HFE_q_ref", "0.1"), ("HFE_q_ref", None),
])
def test_bad_values_raise_encode_error_naming_the_signal(name: str, bad) -> None:
    cyc = CYCLIC["COMMAND_FD"]
    values = _good_command()
    values[cyc.index(name)] = bad
    with pytest.raises(EncodeError, match=name):
        cyc.encode(values)


def test_wrong_number_of_values_raises_encode_error() -> None:
    cyc = CYCLIC["COMMAND_FD"]
    for values in (_good_command()[:-1], [*_good_command(), 0.0], []):
        with pytest.raises(EncodeError, match="values, expected"):
            cyc.encode(values)


def test_malformed_frames_raise_decode_error() -> None:
    cyc = CYCLIC["STATE_FD"]
    good = cyc.encode([0 if not s.choices else 4 for s in CODEC.message("STATE_FD").signals])
    data = bytes(good.data)
    state15 = bytearray(data)
    state15[1] |= 0x0F  # HAA_state raw 15: not in the value table
    q_big = bytearray(data)
    q_big[2:5] = b"\xff\xff\x7f"  # HAA_q raw 2^23 - 1: 83.9 rad, beyond 4 pi
    cases = [
        dict(data=data[:47]), dict(data=data + b"\0"), dict(data=b""),
        dict(data=data, is_extended_id=True), dict(data=bytes(state15)), dict(data=bytes(q_big)),
        dict(data=data, is_remote_frame=True), dict(data=data, is_error_frame=True),
        dict(data=data, arbitration_id=0x181),
    ]
    for kw in cases:
        msg = can.Message(**{"arbitration_id": 0x180, "is_extended_id": False, "is_fd": True,
                             "check": False, **kw})
        with pytest.raises(DecodeError):
            cyc.decode(msg)
    bogus = can.Message(arbitration_id=0x180, is_extended_id=False)
    bogus.data = None  # a malformed message object: still DecodeError
    with pytest.raises(DecodeError):
        cyc.decode(bogus)


# ---- the consumers: the cyclic path gives what the dict path gave -----------------------------
def _bus(bus: str = "LF", seed: int = 0) -> BusEmulator:
    desc = load_description()
    j = slice(4 * BUS_NAMES.index(bus), 4 * BUS_NAMES.index(bus) + 4)
    emu = BusEmulator(bus, CODEC, desc.position_lower[j], desc.position_upper[j],
                      np.random.default_rng(seed), 0.0025)
    emu.prepare(np.zeros(4))
    return emu


joint_vector = st.lists(st.one_of(
    st.floats(-200.0, 1200.0, allow_nan=False), st.sampled_from([0.0, -0.0, 50.0, 60.0, 1000.0])),
    min_size=16, max_size=16).map(np.array)


@SETTINGS
@given(joint_vector, joint_vector, joint_vector, joint_vector, joint_vector,
       st.sampled_from(BUS_NAMES), st.integers(0, 1000), st.floats(0.0, 1e4),
       st.sampled_from(["JOINT_PD", "FREEZE", "TORQUE"]),
       st.sampled_from([None, "NONE", "ENABLE", "FAULT_RESET"]))
def test_command_frames_are_the_dict_paths_bytes(q, dq, tau, kp, kd, bus, counter, t, mode,
                                                 control) -> None:
    """The master's COMMAND_FD: what encode_leg_command gives for the clamped setpoints."""
    from actuator_emulator.protocol.codec import clamp
    master = DriveMaster(CODEC)
    [msg] = master.command_frames(bus, counter, mode, q, dq, tau, kp, kd, t, control)
    j0 = 4 * BUS_NAMES.index(bus)
    drives = []
    for i in range(4):
        qi = float(q[j0 + i])
        if i == 3:
            qi = (qi + math.pi) % (2 * math.pi) - math.pi
        drives.append(dict(mode=mode, control=control or "ENABLE",
                           q_ref=clamp(qi, -4 * math.pi, 4 * math.pi),
                           dq_ref=clamp(dq[j0 + i], -60.0, 60.0),
                           tau_ff=clamp(tau[j0 + i], -100.0, 100.0),
                           kp=clamp(kp[j0 + i], 0.0, 1000.0), kd=clamp(kd[j0 + i], 0.0, 50.0)))
    ref = CODEC.encode_leg_command(bus, counter, int(round(t * 1e6)), drives, timestamp=t)
    assert bytes(msg.data) == bytes(ref.data) and msg.timestamp == t and msg.channel == bus
    # ... and the drives take what split_leg of the generic decode gives
    emu = _bus(bus)
    assert emu.on_frame(msg) is FrameKind.COMMAND_FD
    want = CODEC.split_leg(CODEC.decode(ref))
    for i in range(4):
        assert emu.latest[i] == want[i]
        assert emu.commands[i][counter % 256] == want[i]


def test_command_frames_reject_nan_and_unknown_modes() -> None:
    master = DriveMaster(CODEC)
    z = np.zeros(16)
    nan = z.copy()
    nan[5] = math.nan
    with pytest.raises(EncodeError, match="HFE_q_ref"):
        master.command_frames("RF", 0, "JOINT_PD", nan, z, z, z, z, 0.0)
    with pytest.raises(EncodeError, match="HAA_mode"):
        master.command_frames("RF", 0, "DANCE", z, z, z, z, z, 0.0)
    assert master.counters.frames_tx == 0


@SETTINGS
@given(st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4),
       st.lists(st.floats(-80.0, 80.0), min_size=4, max_size=4),
       st.lists(st.floats(-150.0, 150.0), min_size=4, max_size=4),
       st.integers(0, 255), st.integers(0, 31))
def test_state_fd_is_the_dict_paths_frame(q, dq, tau, counter, errors) -> None:
    """A drive's STATE_FD decodes, by the generic codec, to the values the STATE rows (the
    per-drive frames) carry; the master reads the same from either."""
    emu = _bus("RH", seed=3)
    twin = _bus("RH", seed=3)
    twin.layout = "per_drive"
    for e in (emu, twin):
        e.sea.fw.errors[:] = errors
        e.take_sample(np.array(q), np.array(dq))
        e.torque_nm = np.array(tau)
    [fd] = emu.state_frames(counter, 0.25)
    per_drive = twin.state_frames(counter, 0.25)
    got = CODEC.split_leg(CODEC.decode(fd))
    for i, m in enumerate(per_drive):
        assert got[i] == dict(CODEC.decode(m).fields), i
    fast, slow = DriveMaster(CODEC), DriveMaster(CODEC, "per_drive")
    fast.on_frame("RH", fd)
    for m in per_drive:
        slow.on_frame("RH", m)
    assert [vars(h) for h in fast.health] == [vars(h) for h in slow.health]
    for a, b in zip(fast.joint_state(), slow.joint_state(), strict=True):
        np.testing.assert_array_equal(a, b)


def test_malformed_cyclic_frames_are_counted_and_change_nothing() -> None:
    master, emu = DriveMaster(CODEC), _bus("LF")
    [fd] = emu.state_frames(7, 0.0)
    master.on_frame("LF", fd)
    [cmd] = master.command_frames("LF", 7, "JOINT_PD", np.zeros(16), np.zeros(16),
                                  np.zeros(16), np.zeros(16), np.zeros(16), 0.0)
    emu.on_frame(cmd)
    before = ([vars(h).copy() for h in master.health], master.joint_state(),
              [dict(c) for c in emu.commands], list(emu.latest))
    bad = []
    for good in (fd, cmd):
        data = bytes(good.data)
        bad += [can.Message(arbitration_id=good.arbitration_id, data=data[:-1],
                            is_extended_id=False, is_fd=True),
                can.Message(arbitration_id=good.arbitration_id, data=data, is_extended_id=True,
                            is_fd=True),
                can.Message(arbitration_id=good.arbitration_id, data=b"\xff" * len(data),
                            is_extended_id=False, is_fd=True)]
    for m in bad:
        master.on_frame("LF", m)
        emu.on_frame(m)
    assert master.counters.decode_errors == emu.counters.decode_errors == len(bad)
    after = ([vars(h) for h in master.health], master.joint_state(),
             [dict(c) for c in emu.commands], list(emu.latest))
    assert before[0] == after[0] and before[2:] == after[2:]
    for a, b in zip(before[1], after[1], strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("params", [EncoderParams(), EncoderParams(1e-4, 1e-3, 0.05),
                                    EncoderParams(0.0, 0.0, 0.0)])
def test_encoder_measure_is_the_two_draw_formula(params: EncoderParams) -> None:
    """One draw of 2n is the two draws of n it replaced, to the bit."""
    enc, rng = EncoderModel(params, np.random.default_rng(11)), np.random.default_rng(11)
    src = np.random.default_rng(1)
    for _ in range(50):
        q, dq = src.uniform(-10, 10, 4), src.uniform(-50, 50, 4)
        want_q = q + params.position_noise_std_rad * rng.standard_normal(4)
        if params.position_resolution_rad > 0.0:
            res = params.position_resolution_rad
            want_q = np.round(want_q / res) * res
        want_dq = dq + params.velocity_noise_std_radps * rng.standard_normal(4)
        got_q, got_dq = enc.measure(q, dq)
        assert got_q.tobytes() == want_q.tobytes() and got_dq.tobytes() == want_dq.tobytes()


@pytest.mark.parametrize("params", [EncoderParams(), EncoderParams(1e-4, 1e-3, 0.05),
                                    EncoderParams(0.0, 0.0, 0.0), EncoderParams(1e-6, 0.0, 0.0)])
def test_encoder_measure_floats_is_measure(params: EncoderParams) -> None:
    """The floats path the drives use gives measure's numbers and draws, to the bit
    (rounding ties, huge and non-finite values included)."""
    a, b = EncoderModel(params, np.random.default_rng(4)), EncoderModel(params, np.random.default_rng(4))
    src = np.random.default_rng(2)
    res = params.position_resolution_rad or 1.0
    special = [np.array([0.5 * res, 1.5 * res, -2.5 * res, -0.0]),
               np.array([1e308, -1e308, math.inf, -math.inf]), np.array([math.nan, 0.0, 1.0, -1.0])]
    for k in range(60):
        q = special[k] if k < len(special) else src.uniform(-20, 20, 4)
        dq = src.uniform(-50, 50, 4)
        with np.errstate(over="ignore"):  # 1e308 / res: inf on purpose
            want = a.measure(q, dq)
        got = b.measure_floats(q, dq)
        for w, g in zip(want, got, strict=True):
            assert isinstance(g, list) and all(type(x) is float for x in g)
            assert w.tobytes() == np.array(g).tobytes(), (q, w, g)
    with pytest.raises(ValueError):
        b.measure_floats(np.zeros(4), np.zeros(3))
    with pytest.raises(ValueError):
        b.measure_floats(np.zeros((2, 2)), np.zeros((2, 2)))
