"""Stalled wheels (controller.stall): judged from the joint rates and the contact forces."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.stall import StallDetector, StallParams, wheel_rolling_speed
from rwlink.errors import ConfigError

H, N = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
ALL = np.ones(4, dtype=bool)
UP = np.tile([0.0, 0.0, 120.0], (4, 1))  # [N]
DT = 0.0025


def test_rolling_speed_is_the_spin_about_the_axle_times_the_radius() -> None:
    """A wheel spinning at 10 rad/s relative to a still shank rolls at 1 m/s (r = 0.1 m);
    the shank's own pitch (HFE + KFE rates and the base's pitch rate) adds to the spin,
    the HAA rate does not (it turns the axle, not about it)."""
    dq = np.zeros(16)
    dq[3] = 10.0  # LF wheel
    dq[4 + 1], dq[4 + 2] = 2.0, -1.0  # RF HFE, KFE
    dq[8 + 0] = 5.0  # LH HAA
    r = wheel_rolling_speed(dq, np.array([0.0, 0.5, 0.0]), 0.1)
    assert np.allclose(r, [1.05, 0.15, 0.05, 0.05])


def _run(det: StallDetector, seconds: float, rolling, base: float, force=UP,
         grounded=ALL) -> np.ndarray:
    out = np.zeros(4, dtype=bool)
    for _ in range(int(round(seconds / DT))):
        out = det.update(DT, np.asarray(rolling, dtype=float), base, grounded, force, H, N)
    return out


def test_a_wheel_stopped_and_pushed_back_while_the_base_drives_on_stalls() -> None:
    p = StallParams()
    det = StallDetector(p)
    assert not _run(det, 0.2, [1.0] * 4, 1.0).any()  # rolling with the base
    pushed = UP.copy()
    pushed[0, 0] = -50.0  # the riser's push on LF: 0.42 of its normal force
    assert not _run(det, p.persist_s - DT, [0.0, 1.0, 1.0, 1.0], 1.0, pushed).any()
    assert _run(det, 2 * DT, [0.0, 1.0, 1.0, 1.0], 1.0, pushed).tolist() == [True, False, False, False]


@pytest.mark.parametrize("case", ["force_forward", "slow_base", "in_the_air", "rolling"])
def test_what_is_not_a_stall(case: str) -> None:
    det = StallDetector()
    f = UP.copy()
    f[0, 0] = -50.0
    rolling, base, grounded = [0.0, 1.0, 1.0, 1.0], 1.0, ALL
    if case == "force_forward":  # a trot's stance wheel pausing, pushing forward
        f[0, 0] = +22.0
    elif case == "slow_base":
        base = 0.5
    elif case == "in_the_air":
        grounded = np.array([False, True, True, True])
    else:
        rolling = [0.2, 1.0, 1.0, 1.0]  # rolling at 0.2 of the base speed
    assert not _run(det, 0.5, rolling, base, f, grounded).any()


def test_a_wheel_is_judged_only_after_settling_on_the_ground() -> None:
    """Touch-down transients: a wheel just down is not judged for settle_s; a moment in
    the air starts that over."""
    p = StallParams()
    det = StallDetector(p)
    f = UP.copy()
    f[0, 0] = -50.0
    stopped = np.array([0.0, 1.0, 1.0, 1.0])
    assert not _run(det, p.settle_s - DT, stopped, 1.0, f).any()  # just down
    assert _run(det, p.persist_s + 2 * DT, stopped, 1.0, f)[0]  # settled, then stalled
    air = np.array([False, True, True, True])
    assert not _run(det, DT, stopped, 1.0, f, grounded=air).any()
    assert not _run(det, p.settle_s - DT, stopped, 1.0, f).any()  # down again: settling


@pytest.mark.parametrize("bad", [dict(ratio=0.0), dict(ratio=1.0), dict(push_back=-0.1),
                                 dict(persist_s=math.nan), dict(settle_s=-1.0)])
def test_params_are_validated(bad: dict) -> None:
    with pytest.raises(ConfigError):
        StallParams(**bad)
