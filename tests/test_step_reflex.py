"""The blind step reflex's judgements and its step sequence (planner.step_reflex), without
a solver or a plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motion.gait import ContactScheduler, gait_by_name
from planner.step_reflex import StepReflex, StepReflexParams
from rwlink.errors import ConfigError

ALL = np.ones(4, dtype=bool)
NONE = np.zeros(4, dtype=bool)
H, N = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
#: Contact forces of a robot standing still: 120 N up on each wheel.
STANCE_F = np.tile([0.0, 0.0, 120.0], (4, 1))
FLAT = np.zeros(4)  # wheel heights [m]


def _riser(legs: list[int]) -> np.ndarray:
    """Contact forces with the given wheels pushed back by a riser (60 N of 120 N)."""
    f = STANCE_F.copy()
    f[legs, 0] = -60.0
    return f


def _rolling(stopped: list[int], speed: float = 1.0) -> np.ndarray:
    r = np.full(4, speed)
    r[stopped] = 0.0
    return r


def _drive_up_to_riser(reflex: StepReflex, t0: float = 1.0) -> float:
    """1 m/s on four wheels, then LF and RF stop at the riser; returns the time the reflex
    held them back."""
    t = t0
    for _ in range(5):  # settled on the ground, rolling with the base
        assert not reflex.held_back(t, _rolling([]), 1.0, ALL, STANCE_F, H, N).any()
        t += 0.02
    held = reflex.held_back(t, _rolling([0, 1]), 1.0, ALL, _riser([0, 1]), H, N)
    assert held.tolist() == [True, True, False, False]
    return t


def test_wheels_stopped_by_a_riser_are_held_back_and_others_are_not() -> None:
    r = StepReflex()
    t = _drive_up_to_riser(r)
    assert r.last_block_s == t and r.blocks == 2


def test_a_wheel_that_pauses_with_its_force_forward_is_not_held_back() -> None:
    """Trotting, a stance wheel may stand still for a moment with its contact force
    pointing forward (measured on flat ground): not a riser."""
    r = StepReflex()
    t = 1.0
    f = STANCE_F.copy()
    f[3, 0] = +22.0
    for _ in range(8):
        assert not r.held_back(t, _rolling([3]), 0.8, ALL, f, H, N).any()
        t += 0.02


def test_nothing_is_judged_slow_or_in_the_air_or_just_after_touch_down() -> None:
    r = StepReflex()
    assert not r.held_back(1.0, _rolling([0]), 0.3, ALL, _riser([0]), H, N).any()  # slow
    assert not r.held_back(1.02, _rolling([0]), 1.0, NONE, _riser([0]), H, N).any()  # air
    # Down again (settle_s = 0.06): the first samples after touch-down are not judged.
    assert not r.held_back(1.04, _rolling([0]), 1.0, ALL, _riser([0]), H, N).any()
    assert not r.held_back(1.06, _rolling([0]), 1.0, ALL, _riser([0]), H, N).any()
    assert r.held_back(1.10, _rolling([0]), 1.0, ALL, _riser([0]), H, N)[0]


def test_a_trot_gives_way_to_four_wheels_down_then_single_steps_once_the_base_is_slow() -> None:
    p = StepReflexParams()
    r = StepReflex(p)
    trot = ContactScheduler(gait_by_name("trot"), 0.0)
    t = 0.0  # all four down (the trot's pair swap): the hold starts at once
    sched = r.schedule(trot, t, np.array([True, False, False, False]), ALL, FLAT, 1.0)
    assert r.queue == [0] and r.leg is None and r.stepping(t)
    assert sched.horizon(t, 1.0, 0.05).all()  # no lift-off while the base is fast
    assert r.speed_cap(t) == p.slow_mps and np.allclose(r.apex(t, 0.08), 0.08)
    t += 0.3
    sched = r.schedule(sched, t, NONE, ALL, FLAT, 0.05)  # slow: LF steps, shift_s later
    assert r.leg == 0 and r.queue == []
    lift = t + p.shift_s
    assert sched.at(lift - 0.01).contact.all()
    assert sched.at(lift + 0.01).contact.tolist() == [False, True, True, True]
    assert sched.at(lift + p.step_swing_s + 0.01).contact.all()
    assert np.allclose(r.apex(t, 0.08), [p.high_apex_m, 0.08, 0.08, 0.08])


def test_an_early_touch_down_on_the_step_ends_the_swing_and_queues_the_lower_partner() -> None:
    p = StepReflexParams()
    r = StepReflex(p)
    drive = ContactScheduler(gait_by_name("drive"), 0.0)
    sched = r.schedule(drive, 0.0, np.array([True, False, False, False]), ALL, FLAT, 0.0)
    lift = 0.0 + p.shift_s
    felt_air = np.array([False, True, True, True])
    t = lift + 0.6 * p.step_swing_s  # past half the swing, down again 0.2 m higher
    up = np.array([0.2, 0.0, 0.0, 0.0])
    sched = r.schedule(sched, t - 0.1, NONE, felt_air, FLAT, 0.0)
    assert r.leg == 0
    sched = r.schedule(sched, t, NONE, ALL, up, 0.0)
    assert r.steps[-1][0] == 0 and r.steps[-1][2] == pytest.approx(0.2)
    assert sched.at(t + 0.01).contact[0]  # the swing was cut short
    assert r.leg == 1 and r.queue == []  # RF, 0.2 m lower, steps next


def test_a_step_that_did_not_rise_queues_no_partner_and_the_gait_resumes() -> None:
    p = StepReflexParams()
    r = StepReflex(p)
    trot_gait = gait_by_name("trot")
    sched = ContactScheduler(trot_gait, 0.0)
    sched = r.schedule(sched, 0.0, np.array([False, True, False, False]), ALL, FLAT, 0.0)
    t_end = p.shift_s + p.step_swing_s + 0.06
    sched = r.schedule(sched, t_end, NONE, ALL, FLAT, 0.0)  # down where it left
    assert r.leg is None and r.queue == [] and not r.stepping(t_end)
    assert sched.segment_at(t_end + 0.5).gait == trot_gait  # the trot it left
    assert r.speed_cap(t_end) is None


@pytest.mark.parametrize("bad", [
    dict(high_apex_m=0.0), dict(step_swing_s=math.nan), dict(rise_m=-0.1),
    dict(brake_weight_scale=0.0), dict(defect_iterations=-1)])
def test_params_are_validated(bad: dict) -> None:
    with pytest.raises(ConfigError):
        StepReflexParams(**bad)

