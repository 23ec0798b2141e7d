"""Falls as events: when, where and why the robot fell, each fall counted once.

A fall starts at the first tick the plant judges fallen (``Plant.fall_cause``: the base
tilted past the limit, or a body other than a wheel on the ground) and lasts until the
robot is up again: not fallen for ``up_after_s`` in a row. A body that touches the
ground, lifts and touches again while the robot lies there is one fall, not many.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

Cause = Literal["tilt", "body_contact"]
#: How long [s] the robot must be up (not fallen) before a new fall counts.
UP_AFTER_S = 0.5


@dataclass(frozen=True)
class FallEvent:
    """One fall: its start [s] sim time, the base position there (3,) W [m], its cause,
    and when the robot was up again (None: it was not, by the run's end)."""

    t_s: float
    base_pos_m: tuple[float, float, float]
    cause: Cause
    up_at_s: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"t_s": self.t_s, "base_pos_m": list(self.base_pos_m), "cause": self.cause,
                "up_at_s": self.up_at_s}


class FallTracker:
    """Falls from the per-tick fall judgement (see the module doc)."""

    def __init__(self, up_after_s: float = UP_AFTER_S) -> None:
        self.up_after_s = up_after_s
        self.events: list[FallEvent] = []
        self._down = False
        self._up_since: float | None = None

    @property
    def falls(self) -> int:
        return len(self.events)

    @property
    def down(self) -> bool:
        """The robot is in a fall (fallen, or not yet up again for up_after_s)."""
        return self._down

    def update(self, t_s: float, base_pos_m: np.ndarray, cause: Cause | None) -> bool:
        """One tick at ``t_s`` [s]: the base position (3,) W [m] and the fall cause (None:
        not fallen). True where a new fall starts."""
        if cause is not None:
            self._up_since = None
            if not self._down:
                self._down = True
                p = tuple(float(x) for x in np.asarray(base_pos_m, float)[:3])
                self.events.append(FallEvent(float(t_s), p, cause))  # type: ignore[arg-type]
                return True
            return False
        if self._down:
            if self._up_since is None:
                self._up_since = float(t_s)
            if t_s - self._up_since >= self.up_after_s - 1e-12:
                self._down = False
                e = self.events[-1]
                self.events[-1] = FallEvent(e.t_s, e.base_pos_m, e.cause, self._up_since)
        return False

    def summary(self) -> list[dict[str, Any]]:
        return [e.as_dict() for e in self.events]
