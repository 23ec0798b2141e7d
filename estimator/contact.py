"""Contact and slip detection: hysteresis on the estimated normal force and slip speed."""

from __future__ import annotations

import numpy as np

from .params import ContactDetectionParams, SlipDetectionParams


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
        f = np.asarray(normal_force_n, dtype=float)
        p = self.params
        prev = self.flags
        # A non-finite force keeps the previous flag (no evidence either way).
        on = np.where(prev, ~(f < p.off_threshold_n), f > p.on_threshold_n)
        flags = np.where(np.isfinite(f), on, prev)
        touchdown = flags & ~prev
        self.flags = flags
        return flags.copy(), touchdown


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
        v = np.asarray(slip_speed_mps, dtype=float)
        p = self.params
        on = np.where(self.flags, ~(v < p.off_mps), v > p.on_mps)
        self.flags = np.where(np.isfinite(v), on, self.flags) & np.asarray(in_contact, bool)
        return self.flags.copy()
