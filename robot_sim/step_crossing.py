"""Ground-truth figures of each step up a run meets (evaluation side; never fed back).

For every ``step`` element whose riser lies ahead of where the robot starts: when the
first wheel reached the riser (its centre within a wheel radius plus ``REACH_MARGIN_M``
of the edge, along x), when all four wheels were up (every wheel centre past the edge
and higher than the wheel radius plus ``UP_FRACTION`` of the riser, for ``HOLD_S``),
the time between, the base's mean forward speed over it (its x travel over that time)
and the longest stretch it stood still (its forward speed, averaged over ``STILL_AVG_S``,
under ``STILL_MPS``). This is the figure ``step_up`` is judged by (a riser crossed at
speed or after a stop), measured without the robot's own estimates.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from robot_sim.terrain import Step

REACH_MARGIN_M = 0.02
UP_FRACTION = 0.75
HOLD_S = 1.0
STILL_AVG_S = 0.1
STILL_MPS = 0.02


@dataclass
class _Crossing:
    edge_x_m: float
    height_m: float
    half_width_m: float
    reached_s: float | None = None
    reached_x_m: float | None = None
    up_since_s: float | None = None
    up_x_m: float | None = None
    up_s: float | None = None  # all four up for HOLD_S: the crossing ended at up_since_s
    still_run_s: float = 0.0
    still_max_s: float = 0.0


class StepCrossings:
    """Accumulates, tick by tick, the crossing of each step up ahead of the start.

    Args:
        steps: (start_x_m, height_m, width_m) of each step element [m].
        start_x_m: where the base starts along x [m]; steps whose riser lies behind
            it (the robot starts on them) are not reported.
        wheel_radius_m: [m].
        tick_s: tick period [s].
    """

    def __init__(self, steps: list[tuple[float, float, float]], start_x_m: float,
                 wheel_radius_m: float, tick_s: float) -> None:
        self.r = float(wheel_radius_m)
        self.tick_s = float(tick_s)
        self._steps = [_Crossing(float(x), float(h), float(w) / 2) for x, h, w in steps
                       if float(x) > start_x_m]
        n_avg = max(int(round(STILL_AVG_S / self.tick_s)), 1)
        self._speeds: deque[float] = deque(maxlen=n_avg)

    @classmethod
    def for_terrain(cls, terrain, start_x_m: float, wheel_radius_m: float,  # noqa: ANN001
                    tick_s: float) -> StepCrossings:
        """The crossings of the ``Step`` elements of ``terrain`` (robot_sim.terrain)."""
        steps = [(e.start_x_m, e.height_m, e.width_m) for e in terrain if isinstance(e, Step)]
        return cls(steps, start_x_m, wheel_radius_m, tick_s)

    @property
    def active(self) -> bool:
        return bool(self._steps)

    def update(self, t_s: float, base_pos_m: np.ndarray, base_linvel_mps: np.ndarray,
               wheel_centres_m: np.ndarray) -> None:
        """One tick: sim time [s]; base position (3,) and velocity (3,), W; wheel centres
        (4, 3), W [m]."""
        if not self._steps:
            return
        self._speeds.append(float(base_linvel_mps[0]))
        still = (len(self._speeds) == self._speeds.maxlen
                 and sum(self._speeds) / len(self._speeds) < STILL_MPS)
        w = np.asarray(wheel_centres_m, dtype=float)
        x = float(base_pos_m[0])
        for s in self._steps:
            if s.up_s is not None:
                continue
            on_width = bool(np.all(np.abs(w[:, 1]) <= s.half_width_m))
            if s.reached_s is None:
                if on_width and float(w[:, 0].max()) >= s.edge_x_m - self.r - REACH_MARGIN_M:
                    s.reached_s, s.reached_x_m = t_s, x
                continue
            up = on_width and bool(np.all((w[:, 0] > s.edge_x_m)
                                          & (w[:, 2] > self.r + UP_FRACTION * s.height_m)))
            if not up:
                s.up_since_s = s.up_x_m = None
            elif s.up_since_s is None:
                s.up_since_s, s.up_x_m = t_s, x
            elif t_s - s.up_since_s >= HOLD_S - 1e-9:
                s.up_s = t_s
            if s.up_since_s is None:  # stood still while crossing (not once up)
                s.still_run_s = s.still_run_s + self.tick_s if still else 0.0
                s.still_max_s = max(s.still_max_s, s.still_run_s)

    def summary(self) -> list[dict[str, float | bool | None]]:
        """One entry per step up ahead of the start. Before a crossing ends (or if it
        never does), ``crossed`` is false and its time, speed and stand-still are null."""
        out = []
        for s in self._steps:
            done = s.up_s is not None
            dur = (s.up_since_s - s.reached_s) if done else None
            out.append({
                "start_x_m": s.edge_x_m, "height_m": s.height_m, "crossed": done,
                "reached_s": s.reached_s, "all_up_s": s.up_since_s if done else None,
                "crossing_s": dur,
                "mean_speed_mps": (s.up_x_m - s.reached_x_m) / dur if done and dur > 0 else None,
                "longest_still_s": s.still_max_s if done else None,
            })
        return out
