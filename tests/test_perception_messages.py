"""The perception messages: binary float arrays inside msgspec messages, checked on decode;
bad points inside a valid scan are the consumer's to filter and count."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from rwlink.codec import Codec, encode
from rwlink.errors import DecodeError
from rwlink.messages import (
    ArtifactDetection,
    ArtifactDetections,
    ArtifactReport,
    ArtifactTrack,
    DepthScan,
    ElevationMapMsg,
    SensorFrame,
)

SCAN = Codec(DepthScan)


def _scan(points: np.ndarray, times=(0.0975, 0.1), ends=None, rays=None) -> DepthScan:
    n = len(points)
    ends = [n // 2, n] if ends is None else ends
    return DepthScan.from_arrays("lidar", 0, 40, 0.1, rays if rays is not None else n, np.array(times),
                                 np.array(ends), points)


def test_scan_round_trip_keeps_float32_points_and_slices() -> None:
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(1000, 3)).astype(np.float32)
    msg = _scan(pts)
    payload = encode(msg)
    # float32 in one blob: 12 bytes a point plus a small header, not a msgpack float each.
    assert len(payload) < 12 * 1000 + 120
    out = SCAN.decode(payload)
    assert np.array_equal(out.points(), pts)
    assert out.points().dtype == np.float32
    assert np.array_equal(out.point_slices(), np.r_[np.zeros(500), np.ones(500)])
    assert out.slice_times_s().tolist() == [0.0975, 0.1]


@pytest.mark.parametrize("mutate, match", [
    (lambda r: r.__setitem__(8, r[8][:-1]), "multiple of 12"),  # a truncated point
    (lambda r: r.__setitem__(7, r[7] + b"\0\0\0\0"), "differ in length"),
    (lambda r: r.__setitem__(6, np.array([0.1, 0.0975]).tobytes()), "non-decreasing"),
    (lambda r: r.__setitem__(6, np.array([0.0975, 0.2]).tobytes()), "not after sim_time_s"),
    (lambda r: r.__setitem__(7, np.array([3, 2], "<u4").tobytes()), "slice_end"),
    (lambda r: r.__setitem__(7, np.array([1, 2], "<u4").tobytes()), "end at 4"),
    (lambda r: r.__setitem__(5, 3), "4 points for 3 rays"),
    (lambda r: r.__setitem__(4, math.nan), "not finite"),
    (lambda r: r.__setitem__(6, b""), "no slice"),
])
def test_malformed_scan_is_a_decode_error(mutate, match: str) -> None:
    raw = msgspec.to_builtins(_scan(np.ones((4, 3))), builtin_types=(bytes,))
    mutate(raw)
    with pytest.raises(DecodeError, match=match):
        SCAN.decode(msgspec.msgpack.encode(raw))


def test_foreign_and_garbage_payloads_are_decode_errors() -> None:
    frame = SensorFrame(0, 0.0, [0.0] * 3, [0.0] * 3, [0.0] * 16, [0.0] * 16, [0.0] * 16)
    for payload in (encode(frame), b"\x93\x01\x02", b"", encode(_scan(np.ones((2, 3))))[:-3]):
        with pytest.raises(DecodeError):
            SCAN.decode(payload)
    with pytest.raises(DecodeError):
        Codec(ElevationMapMsg).decode(encode(_scan(np.ones((2, 3)))))


def test_non_finite_points_travel_and_are_filtered_by_the_consumer() -> None:
    """A scan with NaN/inf points decodes (one bad point must not cost the scan); the
    perception core drops and counts them, and those out of the sensor's range."""
    from perception.core import PerceptionCore, PerceptionInputs
    from rwlink.messages import LocomotionState

    pts = np.array([[2.0, 0.0, -0.5], [np.nan, 0.0, 0.0], [np.inf, 1.0, 0.0],
                    [0.1, 0.0, 0.0], [500.0, 0.0, 0.0], [3.0, 1.0, -0.5]], dtype=np.float32)
    scan = SCAN.decode(encode(_scan(pts, ends=[3, 6])))
    core = PerceptionCore()
    poses = tuple(LocomotionState(k, t, [0.0, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0], [0.0] * 3,
                                  [0.0] * 3, [True] * 4, [0.0] * 12, [0.0, 0.0, 1.0], 0.0, 0.0,
                                  [0.0] * 3, 0.0, "wbc", 0, 0.0)
                  for k, t in ((36, 0.09), (40, 0.1)))
    core.step(PerceptionInputs(40, 0.1, poses, (scan,)))
    c = core.counters
    assert (c.points_in, c.points_nonfinite, c.points_out_of_range) == (6, 2, 2)
    assert c.points_fused == 2 and c.scans_fused == 1


def test_detection_track_and_map_validation() -> None:
    with pytest.raises(DecodeError):  # unknown class
        Codec(ArtifactDetections).decode(msgspec.msgpack.encode(
            ["rw.ArtifactDetections/1", "camera_front", 0, 0, 0.0, [["radio", [1, 0, 0], 0.5]]]))
    with pytest.raises(DecodeError):  # score above 1
        Codec(ArtifactDetections).decode(msgspec.msgpack.encode(
            ["rw.ArtifactDetections/1", "camera_front", 0, 0, 0.0, [["drill", [1, 0, 0], 1.5]]]))
    with pytest.raises(DecodeError):  # NaN position
        Codec(ArtifactDetections).decode(msgspec.msgpack.encode(
            ["rw.ArtifactDetections/1", "camera_front", 0, 0, 0.0,
             [["drill", [1, math.nan, 0], 0.5]]]))
    good = ArtifactTrack(1, "rope", [1.0, 2.0, 0.0], [1, 0.1, 0, 0.1, 1, 0, 0, 0, 1], 0.5, 3,
                         1.0, 2.0)
    assert Codec(ArtifactReport).decode(encode(ArtifactReport(0, 0.0, [good]))).artifacts == [good]
    for cov in ([1, 0.2, 0, 0.1, 1, 0, 0, 0, 1], [-1, 0, 0, 0, 1, 0, 0, 0, 1]):
        raw = msgspec.to_builtins(ArtifactReport(0, 0.0, [good]), builtin_types=(bytes,))
        raw[3][0][3] = cov
        with pytest.raises(DecodeError, match="symmetric"):
            Codec(ArtifactReport).decode(msgspec.msgpack.encode(raw))
    m = ElevationMapMsg.from_layers(0, 0.0, "local", 0.04, (0.0, 0.0),
                                    {"elevation": np.zeros((3, 2)), "variance": np.ones((3, 2))})
    assert m.layer("variance").shape == (3, 2)
    with pytest.raises(KeyError, match="elevation, variance"):
        m.layer("slope")
    raw = msgspec.to_builtins(m, builtin_types=(bytes,))
    raw[9][1] = raw[9][1][:-4]
    with pytest.raises(DecodeError, match="expected 24"):
        Codec(ElevationMapMsg).decode(msgspec.msgpack.encode(raw))
    raw = msgspec.to_builtins(m, builtin_types=(bytes,))
    raw[8][1] = "elevation"
    with pytest.raises(DecodeError, match="unique"):
        Codec(ElevationMapMsg).decode(msgspec.msgpack.encode(raw))


def test_detection_round_trip() -> None:
    msg = ArtifactDetections("camera_rear", 4, 120, 0.3, [
        ArtifactDetection("survivor", [6.0, -1.0, 0.2], 0.7),
        ArtifactDetection("cube", [2.0, 0.5, 0.0], 0.35)])
    assert Codec(ArtifactDetections).decode(encode(msg)) == msg
