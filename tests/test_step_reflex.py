"""The blind step reflex's judgements (planner.step_reflex), without a solver or a plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.gait import gait_by_name
from planner.step_reflex import StepReflex, StepReflexParams
from rwlink.errors import ConfigError

NOMINAL = np.array([[0.37, 0.3], [0.37, -0.3], [-0.41, 0.3], [-0.41, -0.3]])  # [m], P frame
ALL = np.ones(4, dtype=bool)


def _feed(reflex: StepReflex, t_s: float, offsets: np.ndarray, speed: float = 1.0,
          grounded: np.ndarray = ALL) -> np.ndarray:
    return reflex.held_back(t_s, offsets, np.full(4, speed), speed, grounded)


def test_a_wheel_that_falls_behind_the_base_is_held_back() -> None:
    """LF stops at a riser while the base drives on at 1 m/s: held back once it has
    fallen 0.10 m behind since the stance began (not at 0.08 m, the flat-ground spread)."""
    r = StepReflex()
    assert not _feed(r, 0.0, NOMINAL).any()
    for k, lag in enumerate((0.04, 0.08)):
        off = NOMINAL.copy()
        off[0, 0] -= lag
        assert not _feed(r, 0.02 * (k + 1), off).any()
    off = NOMINAL.copy()
    off[0, 0] -= 0.11
    held = _feed(r, 0.06, off)
    assert held.tolist() == [True, False, False, False]
    assert r.last_block_s == 0.06 and r.stepping(0.06) and r.speed_cap(0.06) == 0.0


def test_hind_wheels_have_a_wider_margin_and_a_new_stance_restarts_the_lag() -> None:
    r = StepReflex()
    _feed(r, 0.0, NOMINAL)
    off = NOMINAL.copy()
    off[2, 0] -= 0.13  # within the hind margin (0.16 m)
    assert not _feed(r, 0.02, off).any()
    swinging = np.array([True, True, False, True])
    _feed(r, 0.04, off, grounded=swinging)  # LH in the air: its stance memory is dropped
    off[2, 0] -= 0.10  # it touched down further back: a new stance, a new reference
    assert not _feed(r, 0.06, off).any()
    off[2, 0] -= 0.17
    assert _feed(r, 0.08, off)[2]


def test_nothing_is_judged_at_low_speed_or_in_the_air() -> None:
    r = StepReflex()
    _feed(r, 0.0, NOMINAL, speed=0.1)
    off = NOMINAL - np.array([0.3, 0.0])
    assert not _feed(r, 0.02, off, speed=0.1).any()
    assert not _feed(r, 0.04, off, grounded=np.zeros(4, bool)).any()
    assert r.blocks == 0 and not r.stepping(0.04) and r.speed_cap(0.04) is None


def test_apex_speed_cap_and_step_gait_windows() -> None:
    p = StepReflexParams()
    r = StepReflex(p)
    trot = gait_by_name("trot")
    assert np.allclose(r.apex(0.0, 0.08), 0.08) and r.step_gait(trot, 0.0) is None
    _feed(r, 1.0, NOMINAL)
    off = NOMINAL.copy()
    off[1, 0] -= 0.2
    _feed(r, 1.02, off)
    assert np.allclose(r.apex(1.02 + p.high_for_s, 0.08), p.high_apex_m)
    assert np.allclose(r.apex(1.03 + p.high_for_s, 0.08), 0.08)
    assert r.speed_cap(1.02 + p.slow_for_s) == p.slow_mps
    assert r.speed_cap(1.03 + p.slow_for_s) is None
    walk = r.step_gait(trot, 1.02)
    assert walk.name == "walk" and walk.cycle_s == p.step_cycle_s
    assert r.step_gait(walk, 1.5) is None  # already walking
    assert r.step_gait(walk, 1.03 + p.high_for_s) == trot  # back to the gait it left
    assert r.step_gait(gait_by_name("drive"), 1.02) is None


@pytest.mark.parametrize("bad", [
    dict(lag_m=(0.1, 0.1, 0.1)), dict(lag_m=(0.1, 0.1, 0.1, -0.1)), dict(stall_ratio=1.0),
    dict(high_apex_m=0.0), dict(slow_for_s=math.nan), dict(step_cycle_s=-1.0),
    dict(step_gait="hop"), dict(brake_weight_scale=0.0), dict(defect_iterations=-1)])
def test_params_are_validated(bad: dict) -> None:
    with pytest.raises(ConfigError):
        StepReflexParams(**bad)
