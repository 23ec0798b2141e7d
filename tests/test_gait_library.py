"""Gait library: duty factors, leg coordination, validation and name look-up."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from motion.gait import GAIT_ALIASES, GAITS, LEGS, ContactScheduler, Gait, gait_by_name, gait_names
from rwlink.errors import ConfigError

LF, RF, LH, RH = range(4)
N_CYCLES = 10
SAMPLES_PER_CYCLE = 2000


def _pattern(gait: Gait) -> np.ndarray:
    """(N, 4) contact over N_CYCLES strides, sampled from a non-zero t0."""
    dt = gait.cycle_s / SAMPLES_PER_CYCLE
    return ContactScheduler(gait, t0_s=0.123).horizon(0.123, N_CYCLES * gait.cycle_s, dt)


def _liftoff_order(contact: np.ndarray) -> list[int]:
    """Legs in the order of their lift-offs (contact True -> False)."""
    k, leg = np.nonzero(contact[:-1] & ~contact[1:])
    return [int(leg[j]) for j in np.argsort(k, kind="stable")]


@pytest.mark.parametrize("name", sorted(GAITS))
def test_contact_fraction_matches_duty_factor(name: str) -> None:
    gait = GAITS[name]
    fraction = _pattern(gait).mean(axis=0)
    np.testing.assert_allclose(fraction, gait.duty_factor, atol=0.01)


@pytest.mark.parametrize("name", sorted(GAITS))
def test_max_swing_legs_matches_sampled_pattern(name: str) -> None:
    gait = GAITS[name]
    assert (~_pattern(gait)).sum(axis=1).max() == gait.max_swing_legs


def test_drive_keeps_all_legs_in_contact() -> None:
    gait = gait_by_name("drive")
    assert gait.is_drive and gait.max_swing_legs == 0
    assert _pattern(gait).all()
    plan = ContactScheduler(gait).at(3.7)
    assert plan.contact.all() and np.isinf(plan.time_to_event_s).all()


def test_trot_moves_diagonal_pairs_together() -> None:
    c = _pattern(gait_by_name("trot"))
    np.testing.assert_array_equal(c[:, LF], c[:, RH])
    np.testing.assert_array_equal(c[:, RF], c[:, LH])
    n_swing = (~c).sum(axis=1)
    assert n_swing.max() == 2
    # Never both legs of one side in the air.
    assert not (~c[:, LF] & ~c[:, LH]).any() and not (~c[:, RF] & ~c[:, RH]).any()


def test_pace_moves_lateral_pairs_together() -> None:
    c = _pattern(gait_by_name("pace"))
    np.testing.assert_array_equal(c[:, LF], c[:, LH])
    np.testing.assert_array_equal(c[:, RF], c[:, RH])
    assert (~c).sum(axis=1).max() == 2


def test_walk_lifts_one_leg_at_a_time_in_lateral_sequence() -> None:
    c = _pattern(gait_by_name("walk"))
    assert (~c).sum(axis=1).max() == 1
    order = _liftoff_order(c)
    assert len(order) >= 8
    start = order.index(LH)
    assert order[start:start + 8] == [LH, LF, RH, RF] * 2


def test_aliases_resolve_to_library_gaits() -> None:
    assert gait_by_name("hybrid_trot") is GAITS["trot"]
    for alias, target in GAIT_ALIASES.items():
        assert gait_by_name(alias) is GAITS[target]


def test_unknown_gait_name_lists_valid_choices() -> None:
    with pytest.raises(ConfigError) as exc:
        gait_by_name("gallop")
    msg = str(exc.value)
    assert "'gallop'" in msg
    for name in gait_names():
        assert name in msg
    assert {"drive", "trot", "hybrid_trot", "walk"} <= set(gait_names())


@pytest.mark.parametrize("change", [
    {"cycle_s": 0.0},
    {"cycle_s": float("nan")},
    {"duty_factor": (0.5, 0.5, 0.5, 0.0)},
    {"duty_factor": (0.5, 0.5, 0.5, 1.2)},
    {"phase_offset": (0.0, 0.5, 0.5, 1.0)},
    {"phase_offset": (0.0, 0.5, 0.5)},
    {"name": ""},
])
def test_invalid_gait_is_rejected(change: dict) -> None:
    with pytest.raises(ConfigError):
        dataclasses.replace(GAITS["trot"], **change)


def test_gait_is_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        GAITS["trot"].cycle_s = 1.0  # type: ignore[misc]


def test_leg_order_matches_robot_description() -> None:
    from robot_model.params import LEGS as DESCRIPTION_LEGS

    assert LEGS == DESCRIPTION_LEGS
