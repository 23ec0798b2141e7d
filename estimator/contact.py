"""Contact and slip detection: hysteresis on the estimated normal force and slip speed."""

from __future__ import annotations

import math

import numpy as np

from .params import ContactDetectionParams, SlipDetectionParams


def _hysteresis(value: float, was_on: bool, on: float, off: float) -> bool:
    """Flag after ``value``: on above ``on``, off below ``off``, else unchanged; a
    non-finite value keeps the flag (no evidence either way)."""
    if not math.isfinite(value):
        return was_on
    return not value < off if was_on else value > on


def _floats(values) -> list[float]:
    """A 1-D array or sequence of numbers as a list of Python floats."""
    if isinstance(values, np.ndarray) and values.dtype == np.float64:
        return values.tolist()
    return np.asarray(values, dtype=float).tolist()


class ContactDetector:
    """Per-leg contact flags with on/off thresholds [N] on the normal force.

    Args:
        params: thresholds.
        initial: (4,) bool, the flags before the first update (a standing robot: all True).
    """

    def __init__(self, params: ContactDetectionParams, initial: np.ndarray | None = None):
        self.params = params
        self.flags = np.ones(4, dtype=bool) if initial is None else np.array(initial, bool)

    def update(self, normal_force_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Update from the normal forces (4,) [N] (positive: the ground pushes).

        Returns:
            (flags (4,) bool, touchdown (4,) bool: legs that just made contact).
        """
        prev = self.flags.tolist()
        flags = self.update_list(_floats(normal_force_n))
        touchdown = np.array([now and not was for now, was in zip(flags, prev, strict=True)],
                             dtype=bool)
        return self.flags.copy(), touchdown

    def update_list(self, normal_force_n: list[float]) -> list[bool]:
        """:meth:`update` on Python floats (4) [N], returning the flags as Python bools
        (four legs: cheaper than numpy's per-call cost)."""
        p = self.params
        flags = [_hysteresis(f, was, p.on_threshold_n, p.off_threshold_n)
                 for f, was in zip(normal_force_n, self.flags.tolist(), strict=True)]
        self.flags = np.array(flags, dtype=bool)
        return flags


class SlipDetector:
    """Per-leg slip flags with on/off thresholds [m/s] on the slip speed.

    The slip speed is the tangential speed of the wheel's material point at the contact,
    ``|J_c v|`` less its component along the terrain normal (zero when rolling without
    slip; the normal component is estimation error, not slip); a spinning or skidding
    wheel's contact point does not follow the rolling model, so the filter must not use
    it.

    Args:
        params: thresholds.
    """

    def __init__(self, params: SlipDetectionParams) -> None:
        self.params = params
        self.flags = np.zeros(4, dtype=bool)

    def update(self, slip_speed_mps: np.ndarray, in_contact: np.ndarray) -> np.ndarray:
        """Update from the slip speeds (4,) [m/s] of the legs in contact (4,) bool;
        legs in the air are not slipping. Returns the flags (4,) bool."""
        self.update_list(_floats(slip_speed_mps), np.asarray(in_contact, dtype=bool).tolist())
        return self.flags.copy()

    def update_list(self, slip_speed_mps: list[float], in_contact: list[bool]) -> list[bool]:
        """:meth:`update` on Python floats and bools (4 each), returning the flags as
        Python bools (four legs: cheaper than numpy's per-call cost)."""
        p = self.params
        flags = [_hysteresis(v, was, p.on_mps, p.off_mps) and c
                 for v, was, c in zip(slip_speed_mps, self.flags.tolist(), in_contact,
                                      strict=True)]
        self.flags = np.array(flags, dtype=bool)
        return flags
