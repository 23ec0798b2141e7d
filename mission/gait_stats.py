"""What gait the robot walked, from the wheels' true contacts (scoring, for the report).

The gait generator's sequences are aperiodic (thesis section 5.5.2): pure driving on
straight runs, one leg at a time or diagonal pairs when turning. This tallies, per
sample of the true wheel contacts (LF, RF, LH, RH), which of these the robot was in:

* ``driving``: all four wheels on the ground;
* ``one_leg``: exactly one wheel in the air;
* ``diagonal_pair``: LF + RH or RF + LH in the air (a trot);
* ``other``: two wheels of one side or end, or three or four in the air.

and counts each wheel's steps: air phases of at least ``min_air_s`` (shorter ones are
a wheel skipping over a bump, not a step).
"""

from __future__ import annotations

import numpy as np

#: Air phases shorter than this are not steps [s].
MIN_AIR_S = 0.05
LEGS = ("LF", "RF", "LH", "RH")
_DIAGONALS = ((0, 3), (1, 2))


class GaitTally:
    """Time in each gait class and steps per wheel, from contact samples dt_s apart."""

    def __init__(self, dt_s: float, min_air_s: float = MIN_AIR_S) -> None:
        if not dt_s > 0:
            raise ValueError(f"dt_s={dt_s} must be > 0")
        self.dt_s = dt_s
        self.min_air_s = min_air_s
        self.time_s = {"driving": 0.0, "one_leg": 0.0, "diagonal_pair": 0.0, "other": 0.0}
        self.steps = [0] * 4
        self._air_s = np.zeros(4)
        self._transitions = 0
        self._last: str | None = None

    def update(self, wheel_contact: np.ndarray) -> None:
        """One sample: (4,) bool, True where the wheel touches the ground."""
        down = np.asarray(wheel_contact, dtype=bool)
        up = np.flatnonzero(~down)
        if up.size == 0:
            kind = "driving"
        elif up.size == 1:
            kind = "one_leg"
        elif up.size == 2 and tuple(up) in _DIAGONALS:
            kind = "diagonal_pair"
        else:
            kind = "other"
        self.time_s[kind] += self.dt_s
        if self._last is not None and kind != self._last:
            self._transitions += 1
        self._last = kind
        for i in range(4):
            if down[i]:
                if self._air_s[i] >= self.min_air_s:
                    self.steps[i] += 1
                self._air_s[i] = 0.0
            else:
                self._air_s[i] += self.dt_s

    def summary(self) -> dict[str, object]:
        """``time_s`` per class, ``steps`` per wheel, ``class_changes`` (sample to sample)."""
        return {"time_s": dict(self.time_s), "steps": dict(zip(LEGS, self.steps, strict=True)),
                "class_changes": self._transitions}
