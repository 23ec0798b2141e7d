"""Schemas and codec: round trips, strict validation on decode, and fuzzing.

The codec's contract: ``Codec(schema).decode`` returns a valid instance of
``schema`` or raises ``rwlink.errors.DecodeError`` -- never any other exception.
"""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rwlink.codec import Codec, encode
from rwlink.errors import DecodeError
from rwlink.messages import (
    ARTIFACT_CLASSES,
    N_JOINTS,
    SCHEMAS,
    Alarm,
    ArtifactDetection,
    ArtifactDetections,
    ArtifactReport,
    ArtifactTrack,
    BusDriveOutput,
    Control,
    DepthScan,
    ElevationMapMsg,
    Heartbeat,
    ImuSample,
    JointCommand,
    JointState,
    LocomotionState,
    MpcPlanMsg,
    SensorFrame,
    TickAck,
    TruthState,
    VelocityCommand,
)

FUZZ = settings(max_examples=2000, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
MUTATE = settings(max_examples=800, deadline=None, suppress_health_check=[HealthCheck.too_slow])
CASES = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

CODECS = {s: Codec(s) for s in SCHEMAS}

finite = st.floats(allow_nan=False, allow_infinity=False)
nonneg = st.floats(min_value=0.0, allow_nan=False, allow_infinity=False)
ticks = st.integers(min_value=0, max_value=2**63 - 1)


def vec(n: int, elem: st.SearchStrategy = finite) -> st.SearchStrategy:
    return st.lists(elem, min_size=n, max_size=n)


joints = vec(N_JOINTS)


@st.composite
def joint_commands(draw: st.DrawFn) -> JointCommand:
    source = draw(st.integers(min_value=0, max_value=2**62))
    due = source + draw(st.integers(min_value=0, max_value=1000))
    return JointCommand(due, source, draw(joints), draw(joints), draw(joints),
                        draw(vec(N_JOINTS, nonneg)), draw(vec(N_JOINTS, nonneg)))


@st.composite
def tick_acks(draw: st.DrawFn) -> TickAck:
    source = draw(st.integers(min_value=0, max_value=2**62))
    return TickAck(source + draw(st.integers(min_value=0, max_value=1000)), source)


@st.composite
def bus_outputs(draw: st.DrawFn) -> BusDriveOutput:
    source = draw(st.integers(min_value=0, max_value=2**62))
    return BusDriveOutput(source + draw(st.integers(min_value=0, max_value=1000)), source,
                          draw(st.sampled_from(["LF", "RF", "LH", "RH"])), draw(vec(4)),
                          draw(vec(4)), draw(vec(4)), draw(vec(4, nonneg)), draw(vec(4, nonneg)))


@st.composite
def mpc_plans(draw: st.DrawFn) -> MpcPlanMsg:
    n = draw(st.integers(min_value=1, max_value=4))
    arrays = {}
    for f, width, nodes in MpcPlanMsg.LAYOUT:
        size = width * (n + 1 if nodes == "n1" else n)
        arrays[f] = draw(st.lists(st.booleans() if f == "contact" else finite,
                                  min_size=size, max_size=size))
    source = draw(st.integers(min_value=0, max_value=2**62))
    return MpcPlanMsg(source + draw(st.integers(0, 100)), source, draw(finite),
                      draw(st.floats(min_value=1e-3, max_value=1.0)), n,
                      draw(st.sampled_from(["solved", "diverged", "max_iter"])),
                      draw(st.integers(0, 50)), draw(st.integers(0, 500)), **arrays,
                      max_defect=draw(finite), max_contact_vel=draw(finite),
                      solve_ms=draw(finite),
                      swing_apex_m=draw(st.sampled_from([[], [0.08] * 4, [0.25, 0.08, 0.08, 0.25]])))


def _example_plan(n: int = 2) -> MpcPlanMsg:
    arrays = {f: ([True] if f == "contact" else [0.5]) * w * (n + 1 if nodes == "n1" else n)
              for f, w, nodes in MpcPlanMsg.LAYOUT}
    return MpcPlanMsg(16, 8, 0.02, 0.05, n, "solved", 1, 12, **arrays, max_defect=1e-3,
                      max_contact_vel=1e-3, solve_ms=15.0, swing_apex_m=[0.25] * 4)


def test_plan_swing_apex_optional_and_checked() -> None:
    """The swing apex is optional on the wire (an older sender omits it) and, when sent,
    holds one finite value per leg."""
    plan = _example_plan()
    raw = _raw(plan)
    assert CODECS[MpcPlanMsg].decode(msgspec.msgpack.encode(raw[:-1])).swing_apex_m == []
    for bad in ([0.25] * 3, [0.25, 0.25, math.nan, 0.25]):
        raw[-1] = bad
        with pytest.raises(DecodeError, match="MpcPlanMsg"):
            CODECS[MpcPlanMsg].decode(msgspec.msgpack.encode(raw))


@st.composite
def depth_scans(draw: st.DrawFn) -> DepthScan:
    counts = draw(st.lists(st.integers(min_value=0, max_value=3), min_size=1, max_size=4))
    n = sum(counts)
    t0 = draw(st.floats(0.0, 1e6))
    times = np.array([t0 + 0.0025 * i for i in range(len(counts))])
    pts = np.array(draw(vec(3 * n, st.floats(-200, 200, width=32))), dtype=np.float32)
    return DepthScan.from_arrays(draw(st.sampled_from(["lidar", "depth_front"])),
                                 draw(ticks), draw(ticks), float(times[-1]) + 0.001,
                                 n + draw(st.integers(0, 5)), times, np.cumsum(counts),
                                 pts.reshape(-1, 3))


detections = st.builds(ArtifactDetection, st.sampled_from(ARTIFACT_CLASSES), vec(3),
                       st.floats(0.0, 1.0))


@st.composite
def artifact_tracks(draw: st.DrawFn) -> ArtifactTrack:
    a, b, c = (draw(st.floats(0.0, 10.0)) for _ in range(3))
    first = draw(st.floats(0.0, 1e6))
    return ArtifactTrack(draw(ticks), draw(st.sampled_from(ARTIFACT_CLASSES)), draw(vec(3)),
                         [a, 0.0, 0.0, 0.0, b, 0.0, 0.0, 0.0, c], draw(st.floats(0.0, 1.0)),
                         draw(st.integers(1, 1000)), first, first + draw(st.floats(0.0, 100.0)))


@st.composite
def elevation_maps(draw: st.DrawFn) -> ElevationMapMsg:
    rows, cols = draw(st.integers(1, 4)), draw(st.integers(1, 4))
    names = draw(st.lists(st.sampled_from(["elevation", "variance", "traversability"]),
                          min_size=1, max_size=3, unique=True))
    layers = {nm: np.array(draw(vec(rows * cols, st.floats(width=32))),
                           dtype=np.float32).reshape(rows, cols) for nm in names}
    msg = ElevationMapMsg.from_layers(draw(ticks), draw(finite),
                                      draw(st.sampled_from(["local", "global"])),
                                      draw(st.floats(1e-3, 10.0)), tuple(draw(vec(2))), layers)
    return msgspec.structs.replace(msg, rows=rows, cols=cols)


STRATEGIES: dict[type, st.SearchStrategy] = {
    SensorFrame: st.builds(SensorFrame, ticks, finite, vec(3), vec(3), joints, joints, joints),
    JointCommand: joint_commands(),
    TruthState: st.builds(TruthState, ticks, finite, vec(3), vec(4), vec(3), vec(3), joints,
                          joints, joints, st.lists(st.booleans(), min_size=4, max_size=4)),
    Heartbeat: st.builds(
        Heartbeat, st.text(min_size=1, max_size=64),
        st.sampled_from(["starting", "ready", "running", "waiting", "done", "failed",
                         "stopping"]),
        ticks, st.integers(min_value=-(2**63), max_value=2**63 - 1), finite, st.text()),
    Control: st.builds(Control, st.just("stop"), st.text()),
    TickAck: tick_acks(),
    ImuSample: st.builds(ImuSample, ticks, finite, vec(3), vec(3)),
    JointState: st.builds(JointState, ticks, finite, joints, joints),
    BusDriveOutput: bus_outputs(),
    VelocityCommand: st.builds(VelocityCommand, st.floats(-4.5, 4.5), st.floats(-1.5, 1.5)),
    LocomotionState: st.builds(
        LocomotionState, ticks, finite, vec(3), vec(4), vec(3), vec(3),
        st.lists(st.booleans(), min_size=4, max_size=4), vec(12), vec(3), finite, finite,
        vec(3), finite, st.sampled_from(["stand", "wbc", "fallback", "user"]),
        st.integers(min_value=0, max_value=2**62), finite, st.none() | joints,
        st.none() | joints),
    MpcPlanMsg: mpc_plans(),
    DepthScan: depth_scans(),
    ArtifactDetections: st.builds(ArtifactDetections, st.sampled_from(["camera_front"]), ticks,
                                  ticks, finite, st.lists(detections, max_size=3)),
    ArtifactReport: st.builds(ArtifactReport, ticks, finite, st.lists(artifact_tracks(),
                                                                      max_size=3)),
    ElevationMapMsg: elevation_maps(),
    Alarm: st.builds(Alarm, ticks, finite, st.text(min_size=1, max_size=64), st.booleans(),
                     finite, finite, st.text()),
}

any_message = st.one_of(*(STRATEGIES[s] for s in SCHEMAS))

EXAMPLES: dict[type, msgspec.Struct] = {
    SensorFrame: SensorFrame(7, 0.0175, [0.1, 0.2, 9.81], [0.0, 0.0, 0.01], [0.3] * 16,
                             [0.0] * 16, [1.5] * 16),
    JointCommand: JointCommand(8, 7, [0.3] * 16, [0.0] * 16, [0.0] * 16, [200.0] * 16,
                               [6.0] * 16),
    TruthState: TruthState(7, 0.0175, [0.0, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0], [0.0] * 3,
                           [0.0] * 3, [0.3] * 16, [0.0] * 16, [1.5] * 16,
                           [True, True, False, True]),
    Heartbeat: Heartbeat("controller", "running", 3, 7, 0.0175, "ok"),
    Control: Control("stop", "operator"),
    TickAck: TickAck(8, 7),
    ImuSample: ImuSample(7, 0.0175, [0.1, 0.2, 9.81], [0.0, 0.0, 0.01]),
    JointState: JointState(7, 0.0175, [0.3] * 16, [0.0] * 16),
    BusDriveOutput: BusDriveOutput(7, 7, "LF", [0.1] * 4, [0.0] * 4, [0.0] * 4, [3000.0] * 4,
                                   [2.0] * 4),
    VelocityCommand: VelocityCommand(1.5, 0.1),
    LocomotionState: LocomotionState(7, 0.0175, [0.0, 0.0, 0.6], [1.0, 0.0, 0.0, 0.0],
                                     [1.0, 0.0, 0.0], [0.0] * 3, [True] * 4,
                                     [0.0, 0.0, 137.0] * 4, [0.0, 0.0, 1.0], 1.0, 0.0,
                                     [1.0, 0.0, 0.0], 0.0, "wbc", 0, 0.8),
    MpcPlanMsg: _example_plan(),
    DepthScan: DepthScan.from_arrays("lidar", 3, 40, 0.1, 8, np.array([0.0975, 0.1]),
                                     np.array([2, 3]), np.array([[1.0, 0.0, -0.5]] * 3)),
    ArtifactDetections: ArtifactDetections("camera_front", 2, 80, 0.2, [
        ArtifactDetection("backpack", [3.0, 0.2, -0.1], 0.8)]),
    ArtifactReport: ArtifactReport(400, 1.0, [ArtifactTrack(
        0, "drill", [4.0, 1.0, 0.2], [0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.01], 0.9, 4, 0.2, 0.8)]),
    ElevationMapMsg: ElevationMapMsg.from_layers(
        80, 0.2, "local", 0.04, (-0.04, -0.04),
        {"elevation": np.zeros((2, 2)), "variance": np.full((2, 2), 1e-4)}),
    Alarm: Alarm(400, 1.0, "roll", True, 0.16, 0.14, "roll 9.2 deg past 8.0 deg"),
}


def test_every_schema_has_a_strategy() -> None:
    assert set(STRATEGIES) == set(SCHEMAS) == set(EXAMPLES)
    tags = [s.__struct_config__.tag for s in SCHEMAS]
    assert len(set(tags)) == len(tags), "schema tags must be unique"
    assert all(t.startswith("rw.") and "/" in t for t in tags)


@CASES
@given(any_message)
def test_round_trip(msg: msgspec.Struct) -> None:
    payload = encode(msg)
    assert isinstance(payload, bytes)
    out = CODECS[type(msg)].decode(payload)
    assert type(out) is type(msg)
    assert out == msg
    assert encode(out) == payload


@CASES
@given(any_message, st.data())
def test_foreign_message_is_rejected(msg: msgspec.Struct, data: st.DataObject) -> None:
    other = data.draw(st.sampled_from([s for s in SCHEMAS if s is not type(msg)]))
    with pytest.raises(DecodeError, match=other.__name__):
        CODECS[other].decode(encode(msg))


def _decode_contract(schema: type, payload: bytes) -> msgspec.Struct | None:
    """Decode and check the contract; return the message or None if rejected."""
    try:
        out = CODECS[schema].decode(payload)
    except DecodeError:
        return None
    # Anything accepted is a valid, re-encodable instance.
    assert type(out) is schema
    assert CODECS[schema].decode(encode(out)) == out
    return out


@FUZZ
@given(st.binary(max_size=600))
def test_fuzz_random_bytes_only_decode_error(payload: bytes) -> None:
    for schema in SCHEMAS:
        _decode_contract(schema, payload)


@MUTATE
@given(any_message, st.data())
def test_fuzz_truncated_and_extended_payloads_rejected(msg: msgspec.Struct,
                                                       data: st.DataObject) -> None:
    payload = encode(msg)
    cut = data.draw(st.integers(min_value=0, max_value=len(payload) - 1))
    extra = data.draw(st.binary(min_size=1, max_size=32))
    for schema in SCHEMAS:
        # A strict prefix of a msgpack object is always incomplete.
        with pytest.raises(DecodeError):
            CODECS[schema].decode(payload[:cut])
        # Trailing bytes are never silently ignored.
        with pytest.raises(DecodeError):
            CODECS[schema].decode(payload + extra)


@MUTATE
@given(any_message, st.data())
def test_fuzz_byte_flips_only_decode_error(msg: msgspec.Struct, data: st.DataObject) -> None:
    payload = bytearray(encode(msg))
    n = data.draw(st.integers(min_value=1, max_value=4))
    for _ in range(n):
        i = data.draw(st.integers(min_value=0, max_value=len(payload) - 1))
        payload[i] = data.draw(st.integers(min_value=0, max_value=255))
    for schema in SCHEMAS:
        _decode_contract(schema, bytes(payload))


def test_fuzz_numpy_mutations_only_decode_error() -> None:
    """Many more mutated payloads, cheaply: insertions, deletions, flips, splices."""
    rng = np.random.default_rng(20240611)
    msgs = list(EXAMPLES.values())
    payloads = [encode(m) for m in msgs]
    accepted = 0
    for _ in range(4000):
        p = bytearray(payloads[rng.integers(len(payloads))])
        op = rng.integers(4)
        i = int(rng.integers(len(p)))
        if op == 0:
            p[i] ^= 1 << int(rng.integers(8))
        elif op == 1:
            del p[i:i + int(rng.integers(1, 4))]
        elif op == 2:
            p[i:i] = rng.integers(0, 256, size=int(rng.integers(1, 4)), dtype=np.uint8).tobytes()
        else:
            other = payloads[rng.integers(len(payloads))]
            p = p[:i] + other[int(rng.integers(len(other))):]
        for schema in SCHEMAS:
            accepted += _decode_contract(schema, bytes(p)) is not None
    # Most mutations must be caught (a flipped mantissa bit can legitimately survive).
    assert accepted < 0.5 * 4000


def _raw(msg: msgspec.Struct) -> list:
    """The msgpack array of a message: [tag, field0, field1, ...]."""
    raw = msgspec.to_builtins(msg)
    assert isinstance(raw, list) and raw[0] == msg.__struct_config__.tag
    return raw


def _float_fields(schema: type) -> list[tuple[int, str, bool]]:
    """(array index, name, is_list) of every float-valued field of a schema."""
    out = []
    for i, f in enumerate(msgspec.structs.fields(schema), start=1):
        t = msgspec.inspect.type_info(f.type)
        if isinstance(t, msgspec.inspect.FloatType):
            out.append((i, f.name, False))
        elif isinstance(t, msgspec.inspect.ListType) and isinstance(t.item_type,
                                                                    msgspec.inspect.FloatType):
            out.append((i, f.name, True))
    return out


def test_float_fields_found() -> None:
    assert [n for _, n, _ in _float_fields(SensorFrame)] == [
        "sim_time_s", "imu_accel_mps2", "imu_gyro_radps", "joint_pos_rad", "joint_vel_radps",
        "joint_tau_nm"]
    assert [n for _, n, _ in _float_fields(Heartbeat)] == ["sim_time_s"]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("schema", [s for s in SCHEMAS if _float_fields(s)],
                         ids=lambda s: s.__name__)
def test_non_finite_float_rejected(schema: type, bad: float) -> None:
    good = EXAMPLES[schema]
    assert CODECS[schema].decode(encode(good)) == good
    for idx, _name, is_list in _float_fields(schema):
        raw = _raw(good)
        if is_list:
            raw[idx] = list(raw[idx])
            raw[idx][len(raw[idx]) // 2] = bad
        else:
            raw[idx] = bad
        with pytest.raises(DecodeError, match=schema.__name__):
            CODECS[schema].decode(msgspec.msgpack.encode(raw))


def _list_fields(schema: type) -> list[tuple[int, str, int]]:
    out = []
    for i, f in enumerate(msgspec.structs.fields(schema), start=1):
        t = msgspec.inspect.type_info(f.type)
        if isinstance(t, msgspec.inspect.ListType):
            assert t.min_length == t.max_length
            out.append((i, f.name, t.min_length))
    return out


@pytest.mark.parametrize("schema", [SensorFrame, JointCommand, TruthState],
                         ids=lambda s: s.__name__)
def test_wrong_array_length_rejected(schema: type) -> None:
    good = EXAMPLES[schema]
    fields = _list_fields(schema)
    assert {n for _, _, n in fields} <= {3, 4, N_JOINTS}
    for idx, _name, n in fields:
        for length in (0, n - 1, n + 1):
            raw = _raw(good)
            item = raw[idx][0]
            raw[idx] = [item] * length
            # The error locates the field by its array index ($[i]).
            with pytest.raises(DecodeError, match=rf"\$\[{idx}\]"):
                CODECS[schema].decode(msgspec.msgpack.encode(raw))


def test_missing_and_extra_fields_rejected() -> None:
    raw = _raw(TickAck(3, 2))
    with pytest.raises(DecodeError):
        CODECS[TickAck].decode(msgspec.msgpack.encode(raw[:-1]))
    # Extra trailing array elements are ignored by msgspec (forward compatibility of
    # array-like structs); an incompatible change must bump the tag's version instead.
    assert CODECS[TickAck].decode(msgspec.msgpack.encode([*raw, 5])) == TickAck(3, 2)
    with pytest.raises(DecodeError):  # untagged
        CODECS[TickAck].decode(msgspec.msgpack.encode(raw[1:]))
    with pytest.raises(DecodeError):  # a future version of the same schema
        CODECS[TickAck].decode(msgspec.msgpack.encode(["rw.TickAck/2", *raw[1:]]))


@pytest.mark.parametrize("field", ["kp_nm_per_rad", "kd_nms_per_rad"])
def test_negative_gains_rejected(field: str) -> None:
    cmd = JointCommand(5, 4, [0.0] * 16, [0.0] * 16, [0.0] * 16, [10.0] * 16, [1.0] * 16)
    idx = [f.name for f in msgspec.structs.fields(JointCommand)].index(field) + 1
    for bad in (-1e-9, -1.0):
        raw = _raw(cmd)
        raw[idx] = [10.0] * 15 + [bad]
        with pytest.raises(DecodeError, match="gains"):
            CODECS[JointCommand].decode(msgspec.msgpack.encode(raw))
    raw = _raw(cmd)
    raw[idx] = [0.0] * 16  # zero gains are fine (pure feed-forward)
    assert CODECS[JointCommand].decode(msgspec.msgpack.encode(raw)).due_tick == 5


def test_due_before_source_and_negative_tick_rejected() -> None:
    with pytest.raises(DecodeError, match="precedes"):
        CODECS[JointCommand].decode(msgspec.msgpack.encode(
            ["rw.JointCommand/1", 3, 4] + [[0.0] * 16] * 5))
    raw = _raw(SensorFrame(0, 0.0, [0.0] * 3, [0.0] * 3, [0.0] * 16, [0.0] * 16, [0.0] * 16))
    raw[1] = -1
    with pytest.raises(DecodeError):
        CODECS[SensorFrame].decode(msgspec.msgpack.encode(raw))


def test_enums_and_names_checked() -> None:
    with pytest.raises(DecodeError):
        CODECS[Control].decode(msgspec.msgpack.encode(["rw.Control/1", "halt", ""]))
    with pytest.raises(DecodeError):
        CODECS[Heartbeat].decode(msgspec.msgpack.encode(
            ["rw.Heartbeat/1", "n", "sleeping", 0, 0, 0.0, ""]))
    for name in ("", "x" * 65):
        with pytest.raises(DecodeError):
            CODECS[Heartbeat].decode(msgspec.msgpack.encode(
                ["rw.Heartbeat/1", name, "ready", 0, 0, 0.0, ""]))
    # Defaults of trailing fields may be omitted by a producer.
    assert CODECS[Control].decode(msgspec.msgpack.encode(["rw.Control/1", "stop"])) == Control(
        "stop")


def test_sensor_frame_is_compact() -> None:
    rng = np.random.default_rng(7)
    frame = SensorFrame(
        2**40, 1e6, rng.normal(size=3).tolist(), rng.normal(size=3).tolist(),
        rng.normal(size=16).tolist(), rng.normal(size=16).tolist(), rng.normal(size=16).tolist())
    size = len(encode(frame))
    assert size < 700, size
    # array(8) + fixstr tag + uint64 tick + 55 float64 (9 bytes each) + 2 fixarray(3)
    # + 3 array16(16) headers: no per-field names, no padding.
    assert size == 1 + (1 + 16) + 9 + 55 * 9 + 2 * 1 + 3 * 3 == 533, size
    print(f"SensorFrame encoded size: {size} bytes")
    assert CODECS[SensorFrame].decode(encode(frame)) == frame
