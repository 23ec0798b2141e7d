"""Falls as events: each with its time, place and cause, counted once until the robot is
up again; the plant's judgement names the cause."""

from __future__ import annotations

import numpy as np
import pytest

from robot_sim.falls import UP_AFTER_S, FallTracker
from robot_sim.metrics import TruthMetrics


def test_a_flickering_body_contact_is_one_fall_and_up_again_ends_it():
    f = FallTracker()
    dt = 0.0025
    t = 0.0
    pos = np.array([1.0, 2.0, 0.3])
    starts = []
    # down at 1.0 s, flickering for 1 s (contact every other tick), then up for good
    for k in range(2000):
        t = k * dt
        cause = None
        if 1.0 <= t < 2.0 and k % 2 == 0:
            cause = "body_contact"
        if f.update(t, pos, cause):
            starts.append(t)
    assert starts == [pytest.approx(1.0)]
    assert f.falls == 1 and not f.down
    e = f.events[0]
    assert e.cause == "body_contact" and e.base_pos_m == (1.0, 2.0, 0.3)
    assert e.up_at_s == pytest.approx(2.0, abs=dt)
    # a second fall after being up counts again
    f.update(10.0, pos, "tilt")
    assert f.falls == 2 and f.events[1].cause == "tilt" and f.events[1].up_at_s is None


def test_up_again_needs_the_full_time():
    f = FallTracker(up_after_s=UP_AFTER_S)
    f.update(0.0, np.zeros(3), "tilt")
    f.update(0.1, np.zeros(3), None)
    f.update(0.1 + UP_AFTER_S * 0.9, np.zeros(3), None)
    assert f.down
    f.update(0.1 + UP_AFTER_S, np.zeros(3), None)
    assert not f.down and f.falls == 1


def test_plant_metrics_report_fall_events():
    m = TruthMetrics(50.0, 0.0025)
    z = np.zeros(16)
    q = np.array([1.0, 0, 0, 0])
    for k in range(1, 400):
        cause = "tilt" if 100 <= k < 120 else None
        m.update(k, np.array([0.1 * k, 0, 0.4]), q, np.zeros(3), z, z, None, cause)
    s = m.summary()
    assert s["falls"] == 1
    (e,) = s["fall_events"]
    assert e["cause"] == "tilt" and e["t_s"] == pytest.approx(100 * 0.0025)
    assert e["base_pos_m"][0] == pytest.approx(10.0)
    assert e["up_at_s"] == pytest.approx(120 * 0.0025)


def test_the_plant_names_the_cause():
    from robot_sim.config import PlantConfig
    from robot_sim.plant import Plant

    p = Plant(PlantConfig(), np.random.default_rng(0))
    t = p.truth()
    assert p.fall_cause(t) is None
    tilted = type(t)(**{**vars(t), "base_quat_wxyz": np.array([np.cos(0.6), np.sin(0.6), 0, 0])})
    assert p.fall_cause(tilted) == "tilt"
    p.tick = 1000  # after the grace time
    touching = type(t)(**{**vars(t), "body_contact": True})
    assert p.fall_cause(touching) == "body_contact" and p.fallen(touching)
