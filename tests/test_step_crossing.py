"""robot_sim.step_crossing on synthetic ground truth: the crossing of a step up is timed
from the first wheel at the riser to all four wheels up, its speed is the base's x travel
over that time, and a stop in it is the longest stand-still."""

from __future__ import annotations

import numpy as np
import pytest

from robot_sim.step_crossing import HOLD_S, REACH_MARGIN_M, STILL_AVG_S, StepCrossings

R = 0.1  # wheel radius [m]
DT = 0.0025
EDGE, H = 2.5, 0.2
# wheel centre offsets from the base (LF, RF, LH, RH), x, y [m]
OFFSETS = np.array([[0.37, 0.3], [0.37, -0.3], [-0.37, 0.3], [-0.37, -0.3]])


def _wheels(x: float, edge: float = EDGE, height: float = H) -> np.ndarray:
    """Wheel centres for the base at x: each wheel is up on the step once past its edge."""
    w = np.zeros((4, 3))
    w[:, 0] = x + OFFSETS[:, 0]
    w[:, 1] = OFFSETS[:, 1]
    w[:, 2] = R + np.where(w[:, 0] > edge, height, 0.0)
    return w


def _drive(c: StepCrossings, speeds: list[tuple[float, float]], x0: float = 0.0) -> float:
    """Drive the base along x at the given (duration s, speed m/s) legs; returns the end x."""
    t, x = 0.0, x0
    for dur, v in speeds:
        for _ in range(int(round(dur / DT))):
            t += DT
            x += v * DT
            c.update(t, np.array([x, 0.0, 0.6]), np.array([v, 0.0, 0.0]), _wheels(x))
    return x


def test_a_crossing_at_speed_is_timed_from_the_riser_to_all_four_up() -> None:
    c = StepCrossings([(EDGE, H, 3.0)], 0.0, R, DT)
    _drive(c, [(6.0, 1.0)])
    (s,) = c.summary()
    assert s["crossed"] and s["start_x_m"] == EDGE and s["height_m"] == H
    # the front wheel reaches the riser at base x = edge - r - margin - 0.37 (t = x / 1 m/s),
    # the hind wheels pass the edge at base x = edge + 0.37
    assert s["reached_s"] == pytest.approx(EDGE - R - REACH_MARGIN_M - 0.37, abs=2 * DT)
    assert s["all_up_s"] == pytest.approx(EDGE + 0.37, abs=2 * DT)
    assert s["crossing_s"] == pytest.approx(0.37 * 2 + R + REACH_MARGIN_M, abs=3 * DT)
    assert s["mean_speed_mps"] == pytest.approx(1.0, rel=1e-3)
    assert s["longest_still_s"] == 0.0


def test_a_stop_in_the_crossing_is_its_longest_stand_still() -> None:
    c = StepCrossings([(EDGE, H, 3.0)], 0.0, R, DT)
    # drive to base x 2.3 (front wheels up, hind ones not), stand 1.5 s, drive on
    _drive(c, [(2.3, 1.0), (1.5, 0.0), (3.0, 1.0)])
    (s,) = c.summary()
    assert s["crossed"]
    assert s["longest_still_s"] == pytest.approx(1.5 - STILL_AVG_S, abs=3 * DT)
    assert s["crossing_s"] == pytest.approx(0.37 * 2 + R + REACH_MARGIN_M + 1.5, abs=3 * DT)
    assert s["mean_speed_mps"] < 0.4


def test_up_must_hold_and_a_step_behind_the_start_is_not_reported() -> None:
    c = StepCrossings([(-3.0, H, 3.0), (EDGE, H, 3.0)], 0.0, R, DT)
    assert len(c.summary()) == 1  # the robot starts on the first step
    _drive(c, [(EDGE + 0.37 + 0.5 * HOLD_S, 1.0)])  # all up for only half the hold
    (s,) = c.summary()
    assert s["reached_s"] is not None and not s["crossed"]
    assert s["crossing_s"] is None and s["mean_speed_mps"] is None
    assert s["longest_still_s"] is None


def test_no_step_no_work() -> None:
    c = StepCrossings([], 0.0, R, DT)
    assert not c.active and c.summary() == []
