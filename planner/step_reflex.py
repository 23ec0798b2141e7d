"""Blind step reflex of the planned gait: a wheel held back by an obstacle is stepped over.

A wheel cannot roll up a step higher than its radius (0.10 m): on a 0.20 m riser the
wheel meets the riser face at its own centre height and stops, while the base drives
on. Blind, the robot learns of the step only then. Like the kinematic leg utility of
the thesis (section 5.5.2: a leg whose measured wheel falls behind its reference is
recovered by a swing), a grounded wheel is judged *held back* when it stalls while the
base drives on (:mod:`controller.stall`: it stops rolling and the riser pushes it back).

The held-back legs then step one at a time (:class:`StepReflex` keeps the queue), in
the quasi-static order: the base waits while a leg steps, on the other three. At the
next instant with no leg mid-swing the gait gives way to all four wheels down; once
the base has slowed below ``start_below_mps`` the queued leg gets a single swing,
``step_swing_s`` long with the apex ``high_apex_m`` (the riser plus margin), the other
three wheels down (:meth:`motion.gait.ContactScheduler.single_step`). The swing
ends early when the wheel is felt down again after half of it, higher than it left
(it came down on the step). A leg that stepped up by ``rise_m`` or more while its
lateral partner (LF-RF, LH-RH) is still that much lower queues the partner too: the
partner's wheel stands at the riser's foot, and with the base waiting it is not seen
stalling. While legs step, the base waits (the speed cap, and the loop holds it); once
none is queued the gait it left resumes. The hind wheels meet the same riser about one
body length later and step the same way. Pure and deterministic: time comes in with
the inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controller.stall import StallDetector, StallParams
from motion.gait.library import Gait
from rwlink.errors import ConfigError


@dataclass(frozen=True)
class StepReflexParams:
    """stall: when a grounded wheel counts as held back (controller.stall, judged as the
    loop judges it; at the planner's rate one state stalled over its period);
    high_apex_m: the apex of a stepping swing over the ground it left [m] (the riser
    plus margin);
    step_swing_s: duration of a stepping swing [s] (a trot's 0.34 s swing is too short
    for a wheel to rise 0.25 m and then move over the edge);
    rise_m: a step that left its wheel this much [m] higher than it lifted off went up;
    a lateral partner this much lower than a leg that went up is stepped too;
    start_below_mps: a step starts only once the base has slowed below this [m/s]
    (braking from 1 m/s on three legs, the fourth stepping and one of the three pinned
    at the riser, the WBC does not slow the base below 0.55 m/s);
    shift_s: a step lifts off this long [s] after it is scheduled, all four wheels down
    meanwhile (the loop moves the base over the three that stay down);
    slow_mps: the base's reference speed cap while legs step [m/s] (< 0: no cap);
    brake_weight_scale: factor on the MPC's forward-velocity weight while the speed is
    capped (with the nominal weight the plan keeps the base's 1 m/s over its first
    interval); defect_iterations: the MPC's ``SolverSettings.defect_iterations`` with
    the reflex on."""

    stall: StallParams = field(default_factory=StallParams)
    high_apex_m: float = 0.25
    step_swing_s: float = 0.8
    rise_m: float = 0.12
    start_below_mps: float = 0.15
    shift_s: float = 0.5
    slow_mps: float = 0.0
    brake_weight_scale: float = 30.0
    defect_iterations: int = 2

    def __post_init__(self) -> None:
        if not self.brake_weight_scale > 0.0 or self.defect_iterations < 0:
            raise ConfigError("StepReflexParams: brake_weight_scale must be > 0, "
                              "defect_iterations >= 0")
        for name in ("high_apex_m", "step_swing_s", "rise_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f"StepReflexParams.{name}={v!r}: must be finite and > 0")


#: All four legs down (no lift-off) while the base waits to step.
_HOLD = Gait("step_hold", 1.0, (0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 1.0))

#: Each leg's lateral partner: LF-RF, LH-RH.
PARTNER = (1, 0, 3, 2)


class StepReflex:
    """Which grounded wheels are held back, the queue of legs to step, the step in
    progress and the swing apex per leg."""

    def __init__(self, params: StepReflexParams | None = None) -> None:
        self.params = params or StepReflexParams()
        self.last_block_s = -math.inf
        self.blocks = 0  # held-back judgements (one per leg and call)
        self.steps: list[tuple[int, float, float]] = []  # (leg, lift-off s, rise m) done
        self._stall = StallDetector(self.params.stall)
        self._t_last = -math.inf
        self.queue: list[int] = []
        self.leg: int | None = None  # stepping now
        self._t_lift = math.nan
        self._h0 = math.nan  # its wheel's height when it lifted off [m]
        self._base_gait = None

    def held_back(self, t_s: float, rolling_mps: np.ndarray, base_speed_mps: float,
                  grounded: np.ndarray, force_W: np.ndarray, heading_W: np.ndarray,
                  normal_W: np.ndarray) -> np.ndarray:
        """(4,) bool: grounded legs whose wheel is held back at sim time t_s [s]: stalled
        (controller.stall) while the base drives on.

        Args:
            rolling_mps: (4,) wheel rolling speeds (controller.stall.wheel_rolling_speed)
                [m/s].
            base_speed_mps: the base's velocity along the heading [m/s].
            grounded: (4,) bool, legs planned and felt on the ground.
            force_W, heading_W, normal_W: the estimated contact forces (4, 3) [N], the
                heading and the terrain normal (see StallDetector.update).
        """
        dt = 0.0 if not math.isfinite(self._t_last) else max(t_s - self._t_last, 0.0)
        self._t_last = float(t_s)
        out = self._stall.update(dt, rolling_mps, base_speed_mps, grounded, force_W, heading_W,
                                 normal_W)
        if out.any():
            self.last_block_s = float(t_s)
            self.blocks += int(out.sum())
        return out

    def schedule(self, sched, t_s: float, held: np.ndarray, felt: np.ndarray,  # noqa: ANN001, ANN201
                 height_m: np.ndarray, base_speed_mps: float = 0.0):
        """The contact schedule (motion.gait.ContactScheduler) at t_s [s], with the
        held-back legs (4,) bool queued and stepped one at a time.

        felt: (4,) bool, wheels the estimator feels down; height_m: (4,) each wheel's
        lowest rim point along the terrain normal [m] (any common origin);
        base_speed_mps: the base's speed along the heading [m/s] (a step starts only
        once it is below ``start_below_mps``).
        """
        p = self.params
        h = np.asarray(height_m, dtype=float)
        for leg in np.flatnonzero(held).tolist():
            if leg != self.leg and leg not in self.queue:
                self.queue.append(leg)
        if self.leg is not None:
            sched = self._end_of_step(sched, t_s, felt, h)
        if self.leg is None and self.queue and self._base_gait is None:
            g = sched.segment_at(t_s).gait
            if not g.is_drive and not g.name.startswith("step_"):
                # All four down at the next instant with no leg mid-swing while the base
                # slows down: braking on a trot's two stance legs, one of them at the
                # riser, tips the robot over.
                self._base_gait = g
                sched = sched.switch(_HOLD, t_s)
        if self.leg is None and self.queue and abs(base_speed_mps) < p.start_below_mps:
            self.leg = self.queue.pop(0)
            sched = sched.single_step(self.leg, t_s + p.shift_s, p.step_swing_s)
            self._t_lift = sched.segments[-1].start_s
            self._h0 = float(h[self.leg])
        elif self.leg is None and not self.queue and self._base_gait is not None:
            sched = sched.switch(self._base_gait, t_s)
            self._base_gait = None
        return sched

    def _end_of_step(self, sched, t_s: float, felt: np.ndarray, h: np.ndarray):  # noqa: ANN001, ANN202
        """The step in progress ended at t_s [s] if its wheel came down early on the step
        (felt, past half the swing, risen) or its swing is over: recorded, and the lateral
        partner queued if it went up and the partner is still down below."""
        p = self.params
        i = self.leg
        since = t_s - self._t_lift
        rise = float(h[i] - self._h0)
        down = bool(felt[i])
        landed_early = since > 0.5 * p.step_swing_s and down and rise > p.rise_m
        ended = since >= p.step_swing_s + 0.05 and (down or since >= p.step_swing_s + 0.3)
        if landed_early or ended:
            if since < p.step_swing_s:
                sched = sched.all_down(t_s)
            self.steps.append((i, self._t_lift, rise))
            self.leg = None
            j = PARTNER[i]
            if down and rise > p.rise_m and h[j] < h[i] - p.rise_m and j not in self.queue:
                self.queue.append(j)
        return sched

    def speed_cap(self, t_s: float) -> float | None:
        """The cap on the base's reference speed [m/s] at sim time t_s [s] (None: none)."""
        p = self.params
        if p.slow_mps >= 0.0 and self.stepping(t_s):
            return p.slow_mps
        return None

    def stepping(self, t_s: float) -> bool:  # noqa: ARG002 - the state is the queue
        """Whether legs step (one in the air or queued) at sim time t_s [s]."""
        return self.leg is not None or bool(self.queue)

    def apex(self, t_s: float, nominal_apex_m: float) -> np.ndarray:
        """(4,) swing apex per leg [m] at sim time t_s [s]: high for the stepping leg."""
        out = np.full(4, float(nominal_apex_m))
        if self.leg is not None:
            out[self.leg] = self.params.high_apex_m
        return out


__all__ = ["PARTNER", "StepReflex", "StepReflexParams"]
