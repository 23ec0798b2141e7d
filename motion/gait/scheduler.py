"""Contact scheduler: gait patterns laid out on the sim-time axis, with safe gait switches.

Pure and deterministic: every answer is a function of the sim time passed in
(never the wall clock) and of the scheduler value. A scheduler is immutable;
:meth:`ContactScheduler.switch` returns a new one.

A schedule is a sequence of :class:`GaitSegment`: from ``start_s`` on, gait
``gait`` runs with cycle phase ``s(t) = (t - t0_s) / cycle_s mod 1``. A switch
is placed only at an instant where no leg is strictly inside a swing of the
old gait, and the new gait is entered at a cycle phase where no leg is
strictly inside one of its swings. Hence every swing in the schedule is a
complete swing of its gait, and at every instant the number of legs in the
air is within the active gait's :attr:`Gait.max_swing_legs`. Among those entry
phases the one is chosen that keeps every leg on the ground for at least
``min_stance_s`` after its last touch-down; where none does (e.g. pace to
trot: one leg of the lifting diagonal has just landed) an all-contact
``transition`` segment is inserted first, just long enough.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from rwlink.config import positive
from rwlink.errors import ConfigError

from .library import N_LEGS, PHASE_EPS, Gait, wrap_phase

# All legs in contact while a switch waits for the landed legs' minimum stance.
TRANSITION = Gait("transition", 1.0, (0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 1.0))
DEFAULT_MIN_STANCE_S = 0.1
#: How long all four legs stay down after a single step (until the next switch) [s].
SINGLE_STEP_HOLD_S = 100.0


@dataclass(frozen=True)
class GaitSegment:
    """One gait on the time axis.

    start_s: sim time [s] from which this gait is active (until the next segment's start).
    gait: the pattern.
    t0_s: sim time [s] at which this gait's cycle phase is 0.
    """

    start_s: float
    gait: Gait
    t0_s: float

    def cycle_phase(self, t_s: np.ndarray | float) -> np.ndarray:
        """Cycle phase s [strides] in [0, 1) at sim time(s) t_s [s]; same shape as t_s."""
        return wrap_phase((np.asarray(t_s, dtype=float) - self.t0_s) / self.gait.cycle_s)


@dataclass(frozen=True)
class ContactPlan:
    """The planned contact state at one sim time.

    t_s: sim time [s].
    gait_name: name of the gait active at t_s.
    contact: (4,) bool, planned contact per leg (LF, RF, LH, RH).
    phase: (4,) float in [0, 1], progress through the current swing or stance.
        Swing phases are exact (swings are never cut by a switch). Stance phase is
        that of the active gait's pattern: it restarts at a switch, and is 0 for a
        leg with no lift-off in its gait (driving).
    time_to_event_s: (4,) float [s], time to the next touch-down (swinging leg) or
        lift-off (leg in contact), switches already scheduled included; inf if none
        is scheduled.
    """

    t_s: float
    gait_name: str
    contact: np.ndarray
    phase: np.ndarray
    time_to_event_s: np.ndarray

    def __post_init__(self) -> None:
        for a in (self.contact, self.phase, self.time_to_event_s):
            a.setflags(write=False)

    @property
    def n_swing(self) -> int:
        """Number of legs planned in the air."""
        return int(N_LEGS - self.contact.sum())


class ContactScheduler:
    """Immutable contact schedule built from gait segments.

    Args:
        gait: the gait active from the beginning.
        t0_s: sim time [s] at which its cycle phase is 0 (times before it are
            extrapolated periodically).
        min_stance_s: shortest stance [s] a switch may leave a leg with before its
            first lift-off in the new gait, >= 0. (Stances within a gait are the
            gait's own.)
    """

    __slots__ = ("_segments", "_starts", "_swing_fractions", "min_stance_s")

    def __init__(self, gait: Gait, t0_s: float = 0.0, *, min_stance_s: float = DEFAULT_MIN_STANCE_S) -> None:
        positive("ContactScheduler", "min_stance_s", min_stance_s, allow_zero=True)
        self.min_stance_s = float(min_stance_s)
        self._set_segments((GaitSegment(float(t0_s), gait, float(t0_s)),))

    def _set_segments(self, segments: tuple[GaitSegment, ...]) -> None:
        self._segments = segments
        self._starts = [seg.start_s for seg in segments]
        # Per segment, the gait's swing fractions as floats (a property computed per call).
        self._swing_fractions = [tuple(seg.gait.swing_fraction.tolist()) for seg in segments]

    def _with_segments(self, segments: tuple[GaitSegment, ...]) -> ContactScheduler:
        new = type(self).__new__(type(self))
        new.min_stance_s = self.min_stance_s
        new._set_segments(segments)
        return new

    @property
    def segments(self) -> tuple[GaitSegment, ...]:
        """All gait segments, in time order."""
        return self._segments

    def _index(self, t_s: float) -> int:
        # Segment starts are event instants; a time within PHASE_EPS strides before counts as at it.
        i = bisect.bisect_right(self._starts, t_s + PHASE_EPS * 1e-3) - 1
        return max(i, 0)

    def segment_at(self, t_s: float) -> GaitSegment:
        """The gait segment active at sim time t_s [s]."""
        return self._segments[self._index(t_s)]

    # --- queries ------------------------------------------------------------------------

    def at(self, t_s: float) -> ContactPlan:
        """Planned contact state at sim time t_s [s]."""
        i = self._index(t_s)
        seg = self._segments[i]
        g = seg.gait
        phi_a = g.leg_phase(seg.cycle_phase(t_s))
        sf = self._swing_fractions[i]
        phi = phi_a.tolist()
        contact = phi_a >= np.asarray(sf) - PHASE_EPS
        phase = [0.0] * N_LEGS
        tte = [math.inf] * N_LEGS
        for leg, on in enumerate(contact.tolist()):
            if not on:
                phase[leg] = phi[leg] / sf[leg]
                tte[leg] = (sf[leg] - phi[leg]) * g.cycle_s
            else:
                if sf[leg] > 0.0:
                    phase[leg] = min(max((phi[leg] - sf[leg]) / g.duty_factor[leg], 0.0), 1.0)
                tte[leg] = self._next_liftoff(i, leg, t_s) - t_s
        # Clipped as floats: np.clip on a list costs more than the whole loop above.
        return ContactPlan(float(t_s), g.name, contact,
                           np.array([min(max(v, 0.0), 1.0) for v in phase]),
                           np.array([max(v, 0.0) for v in tte]))

    def _next_liftoff(self, i: int, leg: int, t_s: float) -> float:
        """Sim time [s] of the first lift-off of a grounded leg at or after t_s, from segment i on."""
        while True:
            seg = self._segments[i]
            g = seg.gait
            nxt = self._starts[i + 1] if i + 1 < len(self._segments) else math.inf
            if self._swing_fractions[i][leg] > 0.0:
                phi = float(g.leg_phase(seg.cycle_phase(t_s))[leg])
                t_lo = t_s + wrap_phase(1.0 - phi) * g.cycle_s if phi > PHASE_EPS else t_s
                if t_lo < nxt - PHASE_EPS * g.cycle_s:
                    return float(t_lo)
            if math.isinf(nxt):
                return math.inf
            i, t_s = i + 1, nxt

    def _time_since_touchdown(self, leg: int, t_s: float) -> float:
        """Time [s] since the last touch-down of a leg at t_s (inf if it never swung).

        The leg must be grounded at t_s or exactly at its lift-off instant (the
        state at a switch instant); a leg lifting off counts its whole stance.
        """
        i = self._index(t_s)
        t = t_s
        while True:
            seg = self._segments[i]
            g = seg.gait
            sf = g.swing_fraction[leg]
            if sf > 0.0:
                phi = float(g.leg_phase(seg.cycle_phase(t))[leg])
                t_td = t - float(wrap_phase(phi - sf)) * g.cycle_s
                if t_td >= seg.start_s - PHASE_EPS * g.cycle_s or i == 0:
                    return t_s - t_td
            if i == 0:
                return math.inf
            # Grounded since this segment began: look at the end of the one before.
            i, t = i - 1, seg.start_s

    def horizon(self, t_s: float, duration_s: float, dt_s: float) -> np.ndarray:
        """Planned contact sequence over a horizon.

        Args:
            t_s: first sample time [s].
            duration_s: horizon length [s], >= 0.
            dt_s: sample period [s], > 0.

        Returns:
            (N, 4) bool at times ``t_s + k dt_s``, k = 0..N-1, N = floor(duration_s / dt_s)
            (the sample at ``t_s + duration_s`` itself is excluded).
        """
        positive("ContactScheduler.horizon", "dt_s", dt_s)
        positive("ContactScheduler.horizon", "duration_s", duration_s, allow_zero=True)
        n = int(math.floor(duration_s / dt_s + 1e-9))
        times = t_s + dt_s * np.arange(n)
        out = np.ones((n, N_LEGS), dtype=bool)
        idx = np.searchsorted(self._starts, times + PHASE_EPS * 1e-3, side="right") - 1
        idx = np.maximum(idx, 0)
        for i in np.unique(idx):
            seg = self._segments[i]
            sel = idx == i
            out[sel] = seg.gait.contact_at(seg.cycle_phase(times[sel]))
        return out

    # --- switching ----------------------------------------------------------------------

    def next_safe_switch_s(self, t_s: float) -> float:
        """Earliest sim time >= t_s [s] at which the gait active at t_s has no leg mid-swing.

        Raises:
            ConfigError: the gait never has all legs grounded (e.g. a flight phase gait).
        """
        seg = self.segment_at(t_s)
        g = seg.gait
        s = float(seg.cycle_phase(t_s))
        if not g.airborne_at(s).any():
            return float(t_s)
        delays = sorted(float(wrap_phase(e - s)) or 1.0 for e in g.event_phases())
        for d in delays:
            if not g.airborne_at(s + d).any():
                return float(t_s + d * g.cycle_s)
        raise ConfigError(f"gait {g.name!r} never has all legs on the ground; it cannot be left safely")

    def switch(self, gait: Gait, t_s: float) -> ContactScheduler:
        """Schedule a change to ``gait`` at the next safe instant at or after t_s [s].

        The switch instant is :meth:`next_safe_switch_s`; the new gait is entered at
        a cycle phase where none of its legs is mid-swing, chosen so that every leg
        keeps ``min_stance_s`` of stance before its first lift-off, else with the
        shortest ``transition`` hold (all legs in contact) that achieves it. A
        switch not yet reached at t_s is superseded. ``self`` is unchanged.

        Returns:
            The new scheduler; its last segment's ``start_s`` is the instant the new
            gait takes over (after the hold, if one was needed).

        Raises:
            ConfigError: the old gait cannot be left or the new one cannot be entered.
        """
        i = self._index(t_s)
        kept = self._segments[: i + 1]
        old = kept[-1]
        if old.gait == gait:
            return self._with_segments(kept)
        t_sw = self.next_safe_switch_s(t_s)
        pending = self._with_segments(kept)
        since_td = np.array([pending._time_since_touchdown(leg, t_sw) for leg in range(N_LEGS)])
        s_new, hold_s = _entry_phase(gait, since_td, self.min_stance_s)
        if t_sw <= old.start_s:  # switching at the instant the old one starts: replace it
            kept = kept[:-1]
        new_segments = []
        if hold_s > 0.0:
            new_segments.append(GaitSegment(t_sw, TRANSITION, t_sw))
            t_sw += hold_s
        new_segments.append(GaitSegment(t_sw, gait, t_sw - s_new * gait.cycle_s))
        return self._with_segments((*kept, *new_segments))


    def lift_early(self, leg: int, t_s: float) -> ContactScheduler:
        """Bring ``leg``'s next lift-off forward to the next safe instant at or after t_s [s].

        The active gait is re-entered at that instant (:meth:`next_safe_switch_s`: no leg
        mid-swing) at the cycle phase of ``leg``'s lift-off, so the leg and any leg that
        lifts with it in the pattern (a trot's diagonal partner) swing from there, and the
        pattern runs on from that phase. Nothing changes (``self`` is returned) when the
        leg's planned lift-off is no later than that instant, when the gait never lifts
        the leg, or when a leg would lift before it has stood ``min_stance_s`` (the legs
        that lift with ``leg`` must have had their stance).

        Args:
            leg: leg index (LF, RF, LH, RH order).
            t_s: sim time [s].
        """
        i = self._index(t_s)
        seg = self._segments[i]
        g = seg.gait
        if g.swing_fraction[leg] <= 0.0:
            return self
        t_sw = self.next_safe_switch_s(t_s)
        if self._next_liftoff(self._index(t_sw), leg, t_sw) <= t_sw + PHASE_EPS * g.cycle_s:
            return self  # it lifts off there anyway
        s_new = float(g.phase_offset[leg])
        lifting = g.contact_at(s_new - 2 * PHASE_EPS) & ~g.contact_at(s_new + 2 * PHASE_EPS)
        kept = self._segments[: i + 1]
        pending = self._with_segments(kept)
        since_td = np.array([pending._time_since_touchdown(j, t_sw) for j in range(N_LEGS)])
        if np.any(since_td[lifting] < self.min_stance_s):
            return self
        if t_sw <= kept[-1].start_s:
            kept = kept[:-1]
        return self._with_segments((*kept, GaitSegment(t_sw, g, t_sw - s_new * g.cycle_s)))


    def single_step(self, leg: int, t_s: float, swing_s: float) -> ContactScheduler:
        """One swing of ``leg`` alone, of ``swing_s`` [s], from the next safe instant at or
        after t_s [s] (:meth:`next_safe_switch_s`: no leg mid-swing); every other leg stays
        down, and after the swing all four stay down until the next switch (a blind step
        onto an obstacle: the other three wheels hold the robot while one steps).

        A switch not yet reached at t_s is superseded. ``self`` is unchanged.
        """
        if not 0 <= leg < N_LEGS:
            raise ConfigError(f"leg={leg}: must lie in [0, {N_LEGS})")
        positive("ContactScheduler", "swing_s", swing_s)
        t_sw = self.next_safe_switch_s(t_s)
        duty = [1.0] * N_LEGS
        cycle = swing_s + SINGLE_STEP_HOLD_S
        duty[leg] = SINGLE_STEP_HOLD_S / cycle
        gait = Gait("step_" + ("LF", "RF", "LH", "RH")[leg], cycle, (0.0, 0.0, 0.0, 0.0),
                    tuple(duty))
        kept = self._segments[: self._index(t_s) + 1]
        if t_sw <= kept[-1].start_s:
            kept = kept[:-1]
        return self._with_segments((*kept, GaitSegment(t_sw, gait, t_sw)))

    def all_down(self, t_s: float) -> ContactScheduler:
        """Every leg on the ground from t_s [s] on, cutting a swing in progress short (a
        stepping wheel that has come down early, on an obstacle); ``self`` is unchanged."""
        kept = self._segments[: self._index(t_s) + 1]
        if t_s <= kept[-1].start_s:
            kept = kept[:-1]
        return self._with_segments((*kept, GaitSegment(float(t_s), TRANSITION, float(t_s))))


def _entry_phase(new: Gait, since_touchdown_s: np.ndarray, min_stance_s: float) -> tuple[float, float]:
    """Entry cycle phase [strides] of ``new`` and the hold [s] needed before it.

    Args:
        new: gait to enter.
        since_touchdown_s: (4,) time [s] each leg has been grounded at the switch instant.
        min_stance_s: stance [s] each leg must have had before its first lift-off.
    """
    lifts = new.swing_fraction > 0
    best: tuple[float, float] | None = None
    for s in np.concatenate([[0.0], new.event_phases()]):
        if new.airborne_at(s).any():
            continue
        # Delay from entry to each leg's first lift-off.
        to_liftoff_s = wrap_phase(np.asarray(new.phase_offset) - s) * new.cycle_s
        short = np.where(lifts, min_stance_s - since_touchdown_s - to_liftoff_s, 0.0)
        hold_s = float(max(short.max(), 0.0))
        if best is None or (hold_s, s) < (best[1], best[0]):
            best = (float(s), hold_s)
    if best is None:
        raise ConfigError(f"gait {new.name!r} never has all legs on the ground; it cannot be entered safely")
    return best
