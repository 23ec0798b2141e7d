"""The gait tally: time per gait class and steps per wheel from contact samples."""

from __future__ import annotations

import numpy as np
import pytest

from mission.gait_stats import GaitTally

DT = 0.01
DOWN = np.ones(4, bool)


def _run(tally: GaitTally, contact: np.ndarray, seconds: float) -> None:
    for _ in range(int(round(seconds / DT))):
        tally.update(contact)


def test_driving_then_trot_then_one_leg():
    g = GaitTally(DT)
    _run(g, DOWN, 1.0)
    for _ in range(3):  # three trot cycles: LF+RH up 0.3 s, RF+LH up 0.3 s
        _run(g, np.array([False, True, True, False]), 0.3)
        _run(g, np.array([True, False, False, True]), 0.3)
    _run(g, DOWN, 0.2)
    _run(g, np.array([True, True, False, True]), 0.4)  # LH alone
    _run(g, DOWN, 0.5)
    s = g.summary()
    assert s["time_s"]["driving"] == pytest.approx(1.7)
    assert s["time_s"]["diagonal_pair"] == pytest.approx(1.8)
    assert s["time_s"]["one_leg"] == pytest.approx(0.4)
    assert s["time_s"]["other"] == 0.0
    assert s["steps"] == {"LF": 3, "RF": 3, "LH": 4, "RH": 3}


def test_a_short_hop_over_a_bump_is_no_step_and_a_side_pair_is_other():
    g = GaitTally(DT)
    _run(g, DOWN, 0.2)
    _run(g, np.array([False, True, True, True]), 0.03)  # 30 ms in the air: a bump
    _run(g, DOWN, 0.2)
    _run(g, np.array([False, True, False, True]), 0.2)  # LF + LH: one side
    _run(g, DOWN, 0.1)
    s = g.summary()
    assert s["steps"] == {"LF": 1, "RF": 0, "LH": 1, "RH": 0}
    assert s["time_s"]["other"] == pytest.approx(0.2)
    assert s["time_s"]["one_leg"] == pytest.approx(0.03)
    with pytest.raises(ValueError):
        GaitTally(0.0)
