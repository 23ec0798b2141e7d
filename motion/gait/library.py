"""Gait pattern library: periodic contact schedules as frozen records.

A gait is a stride of ``cycle_s`` seconds. Each leg ``i`` runs on the cycle
phase ``s in [0, 1)`` shifted by its own offset: its leg phase is
``phi_i = (s - phase_offset[i]) mod 1``. The leg swings for
``phi_i in [0, 1 - duty_factor[i])`` and is in contact for the rest of the
stride, so ``phase_offset[i]`` is the cycle phase of its lift-off and
``duty_factor[i]`` the fraction of the stride it spends in contact. Driving is
the pattern with duty factor 1: no lift-off is ever scheduled (thesis, 3.4.1).

Leg order everywhere: LF, RF, LH, RH (as ``robot_model.LEGS``).

Stride durations are the time horizons ``t_f`` of Bjelonic (2021), Table 4.1,
which chapter 4 sets to one stride. Duty factors and phase offsets are not
given in the thesis; the values here are the textbook patterns and are
marked as assumptions.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from rwlink.config import positive
from rwlink.errors import ConfigError

LEGS: tuple[str, ...] = ("LF", "RF", "LH", "RH")
N_LEGS = len(LEGS)

# Phases closer than this (in strides) to an event count as the event itself:
# switch instants are computed in floating point and must land on the event.
PHASE_EPS = 1e-9


def wrap_phase(x: np.ndarray | float) -> np.ndarray:
    """Wrap phases into [0, 1), snapping values within PHASE_EPS below an integer up to it.

    Args:
        x: phase(s) [strides], any shape.

    Returns:
        Array of the same shape in [0, 1).
    """
    x = np.asarray(x, dtype=float)
    w = x - np.floor(x + PHASE_EPS)
    return np.clip(w, 0.0, np.nextafter(1.0, 0.0))


@dataclass(frozen=True)
class Gait:
    """A periodic gait pattern.

    name: library name.
    cycle_s: stride (cycle) duration [s], > 0.
    phase_offset: (4,) cycle phase in [0, 1) at which each leg lifts off (LF, RF, LH, RH).
    duty_factor: (4,) fraction of the stride each leg is in contact, in (0, 1];
        1 means the leg never lifts off.
    """

    name: str
    cycle_s: float
    phase_offset: tuple[float, float, float, float]
    duty_factor: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        if not self.name:
            raise ConfigError("Gait.name must be a non-empty string")
        positive(f"Gait {self.name!r}", "cycle_s", self.cycle_s)
        for field, lo_ok in (("phase_offset", lambda v: 0.0 <= v < 1.0),
                             ("duty_factor", lambda v: 0.0 < v <= 1.0)):
            vals = tuple(float(v) for v in getattr(self, field))
            if len(vals) != N_LEGS:
                raise ConfigError(f"Gait {self.name!r}: {field} needs {N_LEGS} values ({', '.join(LEGS)}),"
                                  f" got {len(vals)}")
            bad = [f"{leg}={v}" for leg, v in zip(LEGS, vals, strict=True) if not lo_ok(v)]
            if bad:
                rng = "[0, 1)" if field == "phase_offset" else "(0, 1]"
                raise ConfigError(f"Gait {self.name!r}: {field} must lie in {rng}: {', '.join(bad)}")
            object.__setattr__(self, field, vals)

    # --- derived timings -------------------------------------------------------------

    @property
    def swing_fraction(self) -> np.ndarray:
        """(4,) fraction of the stride each leg swings [strides]."""
        return 1.0 - np.asarray(self.duty_factor)

    @property
    def swing_duration_s(self) -> np.ndarray:
        """(4,) swing duration of each leg [s] (0 for a leg that never lifts off)."""
        return self.swing_fraction * self.cycle_s

    @property
    def stance_duration_s(self) -> np.ndarray:
        """(4,) stance duration of each leg [s] (the full stride if it never lifts off)."""
        return np.asarray(self.duty_factor) * self.cycle_s

    @property
    def is_drive(self) -> bool:
        """True if no leg ever lifts off."""
        return all(d == 1.0 for d in self.duty_factor)

    # --- pattern evaluation -----------------------------------------------------------

    def leg_phase(self, cycle_phase: np.ndarray | float) -> np.ndarray:
        """Per-leg phase within the stride, measured from lift-off.

        Args:
            cycle_phase: cycle phase(s) s [strides], shape (N,) or scalar.

        Returns:
            (N, 4) (or (4,) for a scalar) leg phases in [0, 1).
        """
        s = np.asarray(cycle_phase, dtype=float)
        return wrap_phase(s[..., None] - np.asarray(self.phase_offset))

    def contact_at(self, cycle_phase: np.ndarray | float) -> np.ndarray:
        """Planned contact flags at the given cycle phase(s).

        Args:
            cycle_phase: s [strides], shape (N,) or scalar.

        Returns:
            (N, 4) (or (4,)) bool, True = in contact. At an event instant the
            leg already has its new state (intervals are closed at the start).
        """
        return self.leg_phase(cycle_phase) >= self.swing_fraction - PHASE_EPS

    def airborne_at(self, cycle_phase: float) -> np.ndarray:
        """(4,) bool: legs strictly inside their swing (neither at lift-off nor at touch-down).

        A gait may be entered or left only where this is all False, so that
        no swing is cut short or started half-way.
        """
        phi = self.leg_phase(cycle_phase)
        return (phi > PHASE_EPS) & (phi < self.swing_fraction - PHASE_EPS)

    def event_phases(self) -> np.ndarray:
        """Sorted unique cycle phases [strides] of all lift-off and touch-down events, shape (M,)."""
        lifting = ~np.isclose(self.swing_fraction, 0.0)
        off = np.asarray(self.phase_offset)[lifting]
        ev = np.concatenate([off, wrap_phase(off + self.swing_fraction[lifting])])
        return np.unique(np.round(ev, 12))

    @property
    def max_swing_legs(self) -> int:
        """Largest number of legs swinging at the same time (exact, from the event phases)."""
        ev = self.event_phases()
        if ev.size == 0:
            return 0
        # The swing count is constant between consecutive events; sample each interval's midpoint.
        nxt = np.append(ev[1:], ev[0] + 1.0)
        mids = 0.5 * (ev + nxt)
        return int((~self.contact_at(mids)).sum(axis=1).max())


def _legs(**by_leg: float) -> tuple[float, float, float, float]:
    return tuple(by_leg[leg] for leg in LEGS)  # type: ignore[return-value]


GAITS: Mapping[str, Gait] = MappingProxyType({
    # No events: the stride only drives the phase clock (Table 4.1: t_f = 1.7 s).
    "drive": Gait("drive", 1.7, _legs(LF=0.0, RF=0.0, LH=0.0, RH=0.0), _legs(LF=1.0, RF=1.0, LH=1.0, RH=1.0)),
    # Diagonal pairs LF+RH / RF+LH; t_f = 0.85 s (Table 4.1). Duty 0.6 (assumed): 0.085 s on
    # all four wheels at each pair swap. Measured with duty 0.5 (the pairs swapping at one
    # instant): the landing pair is not felt yet when the other lifts, and the robot fell
    # within ~1 s, with or without the MPC.
    "trot": Gait("trot", 0.85, _legs(LF=0.0, RF=0.5, LH=0.5, RH=0.0), _legs(LF=0.6, RF=0.6, LH=0.6, RH=0.6)),
    # Static walk, lateral sequence LH, LF, RH, RF; t_f = 2.0 s (Table 4.1). Duty 0.8 (assumed):
    # 0.4 s swings separated by 0.1 s of four-leg support, so never more than one leg in the air.
    "walk": Gait("walk", 2.0, _legs(LF=0.25, RF=0.75, LH=0.0, RH=0.5), _legs(LF=0.8, RF=0.8, LH=0.8, RH=0.8)),
    # Lateral pairs LF+LH / RF+RH; t_f = 0.95 s (Table 4.1). Duty 0.5 (assumed).
    "pace": Gait("pace", 0.95, _legs(LF=0.0, RF=0.5, LH=0.0, RH=0.5), _legs(LF=0.5, RF=0.5, LH=0.5, RH=0.5)),
})

# The thesis's names: on a wheeled robot every stepping gait is "hybrid" (wheels roll in stance).
GAIT_ALIASES: Mapping[str, str] = MappingProxyType({
    "driving": "drive",
    "hybrid_trot": "trot",
    "hybrid_walk": "walk",
    "static_walk": "walk",
    "hybrid_pace": "pace",
})


def gait_names() -> tuple[str, ...]:
    """All accepted gait names (library names and aliases), sorted."""
    return tuple(sorted({*GAITS, *GAIT_ALIASES}))


def gait_by_name(name: str) -> Gait:
    """Look up a library gait by name or alias.

    Raises:
        ConfigError: unknown name; the message lists the valid choices.
    """
    key = GAIT_ALIASES.get(name, name)
    try:
        return GAITS[key]
    except KeyError:
        raise ConfigError(f"unknown gait {name!r}; valid choices: {', '.join(gait_names())}") from None
