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
    dict(brake_weight_scale=0.0), dict(defect_iterations=-1), dict(retries=-1)])
def test_params_are_validated(bad: dict) -> None:
    with pytest.raises(ConfigError):
        StepReflexParams(**bad)


# --- diagonal pairs (pair_diagonal and its switches; off by default) ---

LF, RF, LH, RH = range(4)


def _pairs(**kw) -> StepReflexParams:  # noqa: ANN003
    return StepReflexParams(pair_diagonal=True, shift_s=0.0, step_swing_s=0.4,
                            start_below_mps=0.25, **kw)


def test_a_diagonal_pair_lifts_together_and_only_the_held_leg_swings_high() -> None:
    p = _pairs(pair_apex_m=0.05)
    r = StepReflex(p)
    drive = ContactScheduler(gait_by_name("drive"), 0.0)
    sched = r.schedule(drive, 0.0, np.array([True, True, False, False]), ALL, FLAT, 0.2)
    assert r.leg == LF and r.pair == RH and r.queue == [RF]
    assert sched.at(0.01).contact.tolist() == [False, True, True, False]
    assert np.allclose(r.apex(0.01, 0.08), [p.high_apex_m, 0.08, 0.08, 0.05])
    # LF down on the step early while RH is still in the air: the pair has not ended.
    up = np.array([0.2, 0.0, 0.0, 0.0])
    sched = r.schedule(sched, 0.3, NONE, np.array([True, True, True, False]), up, 0.2)
    assert r.leg == LF
    # Both down: it ends; RF (0.2 m lower) steps next, with LH.
    sched = r.schedule(sched, 0.32, NONE, ALL, up, 0.2)
    assert r.steps[-1][0] == LF and r.leg == RF and r.pair == LH


def test_the_next_pair_waits_for_all_four_felt_or_pair_wait_s() -> None:
    p = _pairs(pair_wait_s=0.15)
    r = StepReflex(p)
    drive = ContactScheduler(gait_by_name("drive"), 0.0)
    sched = r.schedule(drive, 0.0, np.array([True, False, False, False]), ALL, FLAT, 0.2)
    up = np.array([0.2, 0.0, 0.0, 0.0])
    rh_unfelt = np.array([True, True, True, False])
    # Past its swing, LF down: the pair ends although RH is not felt; RF waits.
    sched = r.schedule(sched, 0.45, NONE, rh_unfelt, up, 0.2)
    assert r.leg is None and r.queue == [RF]
    sched = r.schedule(sched, 0.55, NONE, rh_unfelt, up, 0.2)
    assert r.leg is None
    sched = r.schedule(sched, 0.61, NONE, rh_unfelt, up, 0.2)
    assert r.leg == RF


def test_pair_first_only_steps_the_second_front_leg_alone_and_pair_hind_off_the_hinds() -> None:
    r = StepReflex(_pairs(pair_first_only=True, pair_hind=False))
    drive = ContactScheduler(gait_by_name("drive"), 0.0)
    sched = r.schedule(drive, 0.0, np.array([True, False, False, False]), ALL, FLAT, 0.2)
    assert r.pair == RH
    up = np.array([0.2, 0.0, 0.0, 0.0])
    sched = r.schedule(sched, 0.45, NONE, ALL, up, 0.2)
    assert r.leg == RF and r.pair is None
    assert sched.at(0.5).contact.tolist() == [True, False, True, True]
    up = np.array([0.2, 0.2, 0.0, 0.0])
    sched = r.schedule(sched, 0.95, NONE, ALL, up, 0.2)
    assert r.leg is None and not r.stepping(0.95)
    sched = r.schedule(sched, 1.5, np.array([False, False, True, False]), ALL, up, 0.2)
    assert r.leg == LH and r.pair is None


def test_between_the_stages_the_speed_is_capped_and_hind_wheels_near_the_riser_step() -> None:
    p = _pairs(between_mps=0.5, anticipate_hind_m=0.2)
    r = StepReflex(p)
    t = _drive_up_to_riser(r)
    along = np.array([2.40, 2.40, 1.68, 1.68])  # contact points along the heading [m]
    held = np.array([True, True, False, False])
    assert not r.riser_ahead(held, ALL, along).any()  # the front stall fixes the riser
    assert not r.between_stages() and r.speed_cap(t) is None
    r.steps += [(LF, 0.0, 0.2), (RF, 0.5, 0.2)]  # both front legs stepped up
    assert r.between_stages() and r.speed_cap(t) == 0.5
    assert not r.riser_ahead(NONE, ALL, np.array([3.0, 3.0, 2.15, 2.15])).any()
    near = r.riser_ahead(NONE, ALL, np.array([3.0, 3.0, 2.22, 2.22]))
    assert near.tolist() == [False, False, True, False]  # one at a time
    r.steps += [(LH, 1.0, 0.2), (RH, 1.5, 0.2)]
    assert not r.between_stages() and r.speed_cap(t) is None


def test_the_pair_switches_are_off_by_default() -> None:
    p = StepReflexParams()
    assert not p.pair_diagonal and p.between_mps < 0.0 and p.anticipate_hind_m < 0.0
    r = StepReflex(p)
    drive = ContactScheduler(gait_by_name("drive"), 0.0)
    r.schedule(drive, 0.0, np.array([True, False, False, False]), ALL, FLAT, 0.0)
    assert r.leg == LF and r.pair is None


def test_pairs_measure_a_rise_from_the_lowest_the_wheel_has_been_and_rest_after_all_up() -> None:
    """A wheel pushed up the riser face before it lifted still counts as up once on the
    step (the rise from the lowest it has been); once all four are up nothing is stepped
    for after_up_s."""
    p = _pairs(after_up_s=1.0)
    r = StepReflex(p)
    drive = ContactScheduler(gait_by_name("drive"), 0.0)
    sched = r.schedule(drive, 0.0, NONE, ALL, FLAT, 0.2)  # all four seen on the ground
    r.steps += [(LF, 0.0, 0.2), (RF, 0.5, 0.2), (LH, 1.0, 0.2)]
    face = np.array([0.2, 0.2, 0.2, 0.1])  # RH 0.1 m up the face
    sched = r.schedule(sched, 2.0, np.array([False, False, False, True]), ALL, face, 0.2)
    assert r.leg == RH
    on_top = np.array([0.2, 0.2, 0.2, 0.2])  # 0.1 m above where it lifted, 0.2 m above ground
    sched = r.schedule(sched, 2.45, NONE, ALL, on_top, 0.2)
    assert r.leg is None and r.steps[-1][0] == RH and r.steps[-1][2] == pytest.approx(0.2)
    sched = r.schedule(sched, 2.5, np.array([False, False, False, True]), ALL, on_top, 0.2)
    assert r.leg is None and r.queue == []  # all four up: resting
    sched = r.schedule(sched, 3.6, np.array([True, False, False, False]), ALL, on_top, 0.2)
    assert r.leg == LF  # a new riser, after the rest
