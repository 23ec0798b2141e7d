"""Contact scheduler: consistency of its queries and safety of gait switches."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from motion.gait import GAITS, ContactScheduler, Gait
from rwlink.errors import ConfigError

LF, RF, LH, RH = range(4)
DT = 1e-3  # [s] sampling of the checked horizons


def _active_gaits(sched: ContactScheduler, times: np.ndarray) -> list[Gait]:
    return [sched.segment_at(float(t)).gait for t in times]


def _swing_runs(col: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) sample indices of each complete swing run (contact False) inside the column."""
    d = np.diff(col.astype(int))
    starts = np.nonzero(d == -1)[0] + 1
    ends = np.nonzero(d == 1)[0] + 1
    ends = ends[ends > starts[0]] if starts.size else ends
    return list(zip(starts, ends, strict=False))


def _check_schedule(sched: ContactScheduler, t_begin: float, t_end: float) -> None:
    """Physics of a switched schedule, sampled every DT."""
    c = sched.horizon(t_begin, t_end - t_begin, DT)
    times = t_begin + DT * np.arange(len(c))
    gaits = _active_gaits(sched, times)
    n_swing = (~c).sum(axis=1)
    limit = np.array([g.max_swing_legs for g in gaits])
    bad = np.nonzero(n_swing > limit)[0]
    assert bad.size == 0, f"{n_swing[bad[0]]} legs in swing at t={times[bad[0]]:.4f} ({gaits[bad[0]].name})"
    for k, g in enumerate(gaits):
        if g.name in ("drive", "trot", "walk", "transition"):  # none lifts both legs of one side
            assert not (~c[k, LF] & ~c[k, LH]) and not (~c[k, RF] & ~c[k, RH]), f"t={times[k]:.4f}"
    # Every swing is a whole swing of the gait it belongs to: none cut short or begun half-way.
    for leg in range(4):
        for i0, i1 in _swing_runs(c[:, leg]):
            expected = gaits[i0].swing_duration_s[leg]
            assert abs((i1 - i0) * DT - expected) <= 1.5 * DT, (
                f"leg {leg}: swing of {(i1 - i0) * DT:.4f} s at t={times[i0]:.4f}, {gaits[i0].name} "
                f"swings {expected:.4f} s")
        # No leg lifts off again sooner than the scheduler's minimum stance after landing.
        col = c[:, leg]
        d = np.diff(col.astype(int))
        landings, liftoffs = np.nonzero(d == 1)[0] + 1, np.nonzero(d == -1)[0] + 1
        for i0 in landings:
            later = liftoffs[liftoffs > i0]
            if later.size:
                stance = (later[0] - i0) * DT
                assert stance >= sched.min_stance_s - 1.5 * DT, (
                    f"leg {leg}: stance of {stance:.4f} s from t={times[i0]:.4f}")


def test_at_agrees_with_horizon_and_its_event_times() -> None:
    rng = np.random.default_rng(7)
    sched = ContactScheduler(GAITS["walk"], 0.3).switch(GAITS["trot"], 2.9).switch(GAITS["drive"], 5.1)
    for t in rng.uniform(0.0, 8.0, 200):
        plan = sched.at(float(t))
        np.testing.assert_array_equal(plan.contact, sched.horizon(float(t), DT, DT)[0])
        g = sched.segment_at(float(t)).gait
        assert ((0.0 <= plan.phase) & (plan.phase <= 1.0)).all()
        for leg in np.nonzero(np.isfinite(plan.time_to_event_s))[0]:
            t_ev = t + plan.time_to_event_s[leg]
            before = sched.horizon(t_ev - 2e-6, 1e-6, 1e-6)[0, leg]
            after = sched.horizon(t_ev + 1e-6, 1e-6, 1e-6)[0, leg]
            assert before == plan.contact[leg] and after != plan.contact[leg], f"t={t}, leg {leg}"
        swinging = ~plan.contact
        np.testing.assert_allclose(
            plan.phase[swinging] * g.swing_duration_s[swinging] + plan.time_to_event_s[swinging],
            g.swing_duration_s[swinging], atol=1e-9)
    assert np.isinf(sched.at(6.0).time_to_event_s).all()  # driving: no lift-off ahead


def test_horizon_shape_and_validation() -> None:
    sched = ContactScheduler(GAITS["trot"])
    assert sched.horizon(0.0, 0.85, 0.01).shape == (85, 4)
    assert sched.horizon(0.0, 0.0, 0.01).shape == (0, 4)
    with pytest.raises(ConfigError):
        sched.horizon(0.0, 1.0, 0.0)


#: The scheduler's switching rules, checked on a trot whose pairs swap at one instant
#: (duty 0.5: swings of exactly half the 0.85 s stride, 0.425 s), the hardest case.
TROT50 = dataclasses.replace(GAITS["trot"], name="trot50", duty_factor=(0.5, 0.5, 0.5, 0.5))


def test_trot_switch_waits_for_the_end_of_the_swing() -> None:
    trot = GAITS["trot"]
    sched = ContactScheduler(trot, t0_s=0.0)
    t_end = float(trot.swing_duration_s[LF])  # LF and RH swing first, over [0, t_end]
    t_cmd = 0.5 * t_end  # LF and RH mid-swing
    new = sched.switch(GAITS["drive"], t_cmd)
    assert new.segments[-1].start_s == pytest.approx(t_end, abs=1e-12)
    assert sched.segments[-1].gait is trot  # the original is unchanged
    assert not new.at(0.98 * t_end).contact[[LF, RH]].any()
    assert new.at(t_end).contact.all()


def test_switch_from_drive_is_immediate_and_starts_at_a_liftoff() -> None:
    sched = ContactScheduler(GAITS["drive"]).switch(GAITS["trot"], 1.234)
    seg = sched.segments[-1]
    assert seg.start_s == 1.234
    plan = sched.at(1.234)
    assert plan.n_swing == 2 and (plan.phase[~plan.contact] == 0.0).all()  # lifting off now


def test_pending_switch_is_superseded() -> None:
    trot = GAITS["trot"]
    sched = ContactScheduler(trot).switch(GAITS["drive"], 0.1)  # effective at the touch-down
    sched = sched.switch(GAITS["walk"], 0.2)
    assert [s.gait.name for s in sched.segments] == ["trot", "walk"]
    _check_schedule(sched, 0.0, 6.0)


def test_switch_to_the_same_gait_keeps_the_phase() -> None:
    sched = ContactScheduler(GAITS["trot"], 0.1)
    assert sched.switch(GAITS["trot"], 0.7).segments == sched.segments


def test_trot_to_faster_trot_continues_the_pair_alternation() -> None:
    fast = dataclasses.replace(TROT50, name="fast_trot", cycle_s=0.6)
    sched = ContactScheduler(TROT50, 0.0).switch(fast, 0.3)
    t_sw = sched.segments[-1].start_s
    assert t_sw == pytest.approx(0.425)
    # LF/RH just landed at t_sw: the other pair must be the one lifting off.
    plan = sched.at(t_sw)
    np.testing.assert_array_equal(plan.contact, [True, False, False, True])
    _check_schedule(sched, 0.0, 3.0)


@pytest.mark.parametrize("seed", range(6))
def test_random_drive_trot_drive_switches_stay_within_the_gait_limits(seed: int) -> None:
    rng = np.random.default_rng(seed)
    sched = ContactScheduler(GAITS["drive"], t0_s=float(rng.uniform(-1.0, 1.0)))
    t = 0.0
    for k in range(8):
        t += float(rng.uniform(0.05, 1.5))
        target = GAITS["trot"] if k % 2 == 0 else GAITS["drive"]
        old = sched.segment_at(t).gait
        sched = sched.switch(target, t)
        last = sched.segments[-1]
        assert last.gait is target
        if old is target:  # a pending switch away from it was cancelled
            assert last.start_s <= t
            continue
        t_sw = last.start_s
        assert t <= t_sw <= t + old.cycle_s
        if target.is_drive:
            assert sched.horizon(t_sw, 0.5, DT).all()
    _check_schedule(sched, 0.0, t + 2.0)


@pytest.mark.parametrize("seed", range(4))
def test_random_switches_between_all_gaits_stay_within_the_gait_limits(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    names = sorted(GAITS)
    sched = ContactScheduler(GAITS[str(rng.choice(names))], t0_s=0.0)
    t = 0.0
    for _ in range(10):
        t += float(rng.uniform(0.01, 1.2))
        sched = sched.switch(GAITS[str(rng.choice(names))], t)
    _check_schedule(sched, 0.0, t + 2.5)


def test_pace_to_trot_holds_the_just_landed_leg_for_the_minimum_stance() -> None:
    pace = GAITS["pace"]
    # Commanded mid-swing of the left pair: the switch waits for its touch-down at s = 0.5.
    sched = ContactScheduler(pace, 0.0).switch(TROT50, 0.2)
    t_land = 0.5 * pace.cycle_s
    assert [s.gait.name for s in sched.segments] == ["pace", "transition", "trot50"]
    assert sched.segments[1].start_s == pytest.approx(t_land)
    assert sched.segments[2].start_s == pytest.approx(t_land + sched.min_stance_s)
    assert sched.at(t_land + 0.5 * sched.min_stance_s).contact.all()
    _check_schedule(sched, 0.0, 3.0)
    # Without a minimum stance the trot starts at the touch-down instant.
    direct = ContactScheduler(pace, 0.0, min_stance_s=0.0).switch(TROT50, 0.2)
    assert [s.gait.name for s in direct.segments] == ["pace", "trot50"]


def test_quick_drive_trot_drive_trot_lifts_the_rested_pair_first() -> None:
    sched = ContactScheduler(GAITS["drive"]).switch(TROT50, 0.0)
    sched = sched.switch(GAITS["drive"], 0.1)  # LF/RH land at 0.425, RF/LH never lift
    sched = sched.switch(TROT50, 0.43)  # 5 ms after that landing
    plan = sched.at(0.43)
    np.testing.assert_array_equal(plan.contact, [True, False, False, True])
    assert plan.time_to_event_s[[LF, RH]].min() >= sched.min_stance_s
    _check_schedule(sched, 0.0, 3.0)


def test_quick_switch_with_no_rested_pair_holds_for_the_minimum_stance() -> None:
    sched = ContactScheduler(GAITS["drive"]).switch(TROT50, 0.0)
    sched = sched.switch(GAITS["drive"], 0.1)  # LF/RH land at 0.425
    # Either lateral pair of the pace contains LF or RH, which landed 5 ms ago.
    sched = sched.switch(GAITS["pace"], 0.43)
    assert [s.gait.name for s in sched.segments][-2:] == ["transition", "pace"]
    assert sched.segments[-2].start_s == 0.43
    assert sched.segments[-1].start_s == pytest.approx(0.425 + sched.min_stance_s)
    _check_schedule(sched, 0.0, 3.0)


def test_min_stance_is_validated() -> None:
    with pytest.raises(ConfigError):
        ContactScheduler(GAITS["trot"], min_stance_s=-0.1)


def test_gait_without_all_legs_grounded_cannot_be_switched() -> None:
    running = Gait("running_trot", 0.64, (0.0, 0.5, 0.5, 0.0), (0.4, 0.4, 0.4, 0.4))
    with pytest.raises(ConfigError, match="running_trot"):
        ContactScheduler(GAITS["drive"]).switch(running, 0.3)
    with pytest.raises(ConfigError, match="running_trot"):
        ContactScheduler(running).switch(GAITS["drive"], 0.3)


# --- lift_early (the blind step reflex: a held-back wheel steps at the next safe instant) ---


def _first_liftoff(sched: ContactScheduler, leg: int, t_s: float) -> float:
    """Sim time [s] of the first sample at or after t_s with the leg in the air."""
    c = sched.horizon(t_s, 2.0, DT)[:, leg]
    k = int(np.argmax(~c))
    assert not c[k], "no lift-off within 2 s"
    return t_s + k * DT


def test_lift_early_moves_the_leg_and_its_diagonal_to_the_next_safe_instant() -> None:
    trot = GAITS["trot"]  # LF+RH swing [0, 0.34), RF+LH [0.425, 0.765) of 0.85 s
    sched = ContactScheduler(trot, 0.0)
    t = 0.5  # RF+LH mid-swing, LF planned to lift only at 0.85
    assert sched.at(t).contact[LF]
    early = sched.lift_early(LF, t)
    t_safe = sched.next_safe_switch_s(t)
    assert t_safe == pytest.approx(0.765)
    assert _first_liftoff(early, LF, t) == pytest.approx(t_safe, abs=2 * DT)
    assert _first_liftoff(early, RH, t) == pytest.approx(t_safe, abs=2 * DT)
    # the landed pair stays down through the new swing; the schedule stays a trot
    c = early.horizon(t_safe + 0.01, 0.3, 0.01)
    assert c[:, RF].all() and c[:, LH].all() and not c[:, LF].any() and not c[:, RH].any()
    _check_schedule(early, 0.0, 3.0)
    # before t nothing changed
    assert np.array_equal(early.horizon(0.0, t, DT), sched.horizon(0.0, t, DT))


def test_lift_early_leaves_a_schedule_that_already_lifts_the_leg_then() -> None:
    trot = GAITS["trot"]
    sched = ContactScheduler(trot, 0.0)
    assert sched.lift_early(RF, 0.425) is sched  # RF lifts off right then anyway
    # four-leg support: the lift-off comes forward to now (5 ms before the pattern's)
    assert _first_liftoff(sched.lift_early(RF, 0.42), RF, 0.42) == pytest.approx(0.42, abs=2 * DT)
    # LF mid-swing: the next safe instant is its own touch-down, and a leg that has just
    # landed has not had its minimum stance ...
    assert sched.lift_early(LF, 0.1) is sched
    drive = ContactScheduler(GAITS["drive"], 0.0)
    assert drive.lift_early(LF, 0.3) is drive  # ... a gait that never lifts it: nothing


def test_lift_early_respects_the_minimum_stance_of_the_lifting_legs() -> None:
    trot = GAITS["trot"]
    sched = ContactScheduler(trot, 0.0, min_stance_s=0.2)
    # at 0.345 LF+RH have just landed (0.34): at the safe instant 0.345 they have stood
    # 5 ms, less than 0.2 s: no change
    assert sched.lift_early(LF, 0.345) is sched


# --- single_step / all_down (the blind step reflex: one leg steps while three stand) ---


def test_single_step_swings_one_leg_from_the_next_safe_instant_then_holds_all_down() -> None:
    sched = ContactScheduler(GAITS["trot"], 0.0)
    t = 0.1  # LF and RH mid-swing: the step waits for them to land
    t_safe = sched.next_safe_switch_s(t)
    step = sched.single_step(RF, t, 0.8)
    assert step.segments[-1].start_s == pytest.approx(t_safe)
    assert not step.at(t_safe - 0.01).contact[LF]  # the trot's swing is not cut
    for s in (0.01, 0.4, 0.79):
        c = step.at(t_safe + s).contact
        assert c.tolist() == [True, False, True, True]
    assert step.at(t_safe + 0.81).contact.all() and step.at(t_safe + 50.0).contact.all()
    assert step.segment_at(t_safe).gait.swing_duration_s[RF] == pytest.approx(0.8)


def test_all_down_cuts_a_swing_short() -> None:
    sched = ContactScheduler(GAITS["drive"], 0.0).single_step(LF, 1.0, 0.8)
    assert not sched.at(1.3).contact[LF]
    down = sched.all_down(1.3)
    assert down.at(1.3).contact.all() and down.at(1.5).contact.all()
    assert not sched.at(1.5).contact[LF]  # self is unchanged


@pytest.mark.parametrize("bad", [dict(leg=4, swing_s=0.5), dict(leg=0, swing_s=0.0),
                                 dict(leg=0, swing_s=math.nan)])
def test_single_step_arguments_are_checked(bad: dict) -> None:
    with pytest.raises(ConfigError):
        ContactScheduler(GAITS["drive"], 0.0).single_step(bad["leg"], 0.0, bad["swing_s"])

