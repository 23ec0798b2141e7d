"""Blind step reflex of the planned gait: a wheel held back by an obstacle is stepped over.

A wheel cannot roll up a step higher than its radius (0.10 m): on a 0.20 m riser the
wheel meets the riser face at its own centre height and stops, while the base drives
on. Blind, the robot learns of the step only then. Like the kinematic leg utility of
the thesis (section 5.5.2: a leg whose measured wheel falls behind its reference is
recovered by a swing), a grounded wheel is judged *held back* when, with the base
driving forward,

* its contact point has fallen ``lag_m`` or more behind the base (along the heading)
  since the leg was grounded: relative to the foremost place, relative to the base, it
  has had in this stance (a wheel rolling with the base keeps its place), or
* its centre moves forward at less than ``stall_ratio`` of the base's forward speed
  (0 disables this test: the wheel-centre velocities from the estimate are noisy).

The held-back legs then step one at a time (:class:`StepReflex` keeps the queue): at
the next instant with no leg mid-swing the gait gives way to a single swing of that
leg, ``step_swing_s`` long with the apex ``high_apex_m`` (the riser plus margin), the
other three wheels down (:meth:`controller.gait.ContactScheduler.single_step`); the
swing ends early when the wheel is felt down again after half of it, higher than it
left (it came down on the step: touch-down on early contact). A leg that stepped up
by ``rise_m`` or more while its lateral partner (LF-RF, LH-RH) is still that much
lower queues the partner too (the partner's wheel stands at the riser's foot, and
with the base waiting it is not seen falling behind); a step that did not rise is
tried again, up to ``retries`` times. While legs step, the base waits (the speed cap,
and the loop holds it); once none is queued the gait it left resumes. The hind wheels
meet the same riser about one body length later and step the same way. Pure and
deterministic: time comes in with the inputs.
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
    """stall: when a grounded wheel counts as held back (controller.stall, as the loop
    judges it; at the planner's rate one state stalled over its period; the wheel-contact
    lag behind the base tried first gave false alarms on the hind legs while
    accelerating);
    high_apex_m: the apex of a stepping swing over the ground it left [m] (the riser
    plus margin);
    step_swing_s: duration of a stepping swing [s] (a trot's 0.34 s swing is too short
    for a wheel to rise 0.25 m and then move over the edge: measured);
    rise_m: a step that left its wheel this much [m] higher than it lifted off went up
    (else it is tried again); a lateral partner this much lower than a leg that went up
    is stepped too;
    retries: how often a step that did not rise is tried again;
    start_below_mps: a step starts only once the base has slowed below this [m/s]
    (measured: braking from 1 m/s on three legs, the fourth stepping and one of the
    three pinned at the riser, the WBC did not slow the base below 0.55 m/s);
    shift_s: a step lifts off this long [s] after it is scheduled, all four wheels down
    meanwhile (the loop moves the base over the three that stay down);
    slow_mps: the base's reference speed cap while legs step [m/s] (< 0: no cap);
    brake_weight_scale: factor on the MPC's forward-velocity weight while the speed is
    capped; defect_iterations: the MPC's ``SolverSettings.defect_iterations`` with the
    reflex on;
    pair_diagonal: a queued leg steps together with its diagonal partner (LF-RH, RF-LH),
    the two others down, as in a trot, instead of alone on three (off by default: the
    quasi-static order); the partner swings at ``pair_apex_m`` [m] (0: the MPC's nominal
    apex). With it the base need not stop and shift over a triangle (the support line of
    a diagonal pair passes under the base), so the loop may creep at speed
    (``controller.locomotion.hold_creep_mps``); between_mps: once both front legs have
    stepped up, and until both hind legs have, the base's reference speed is capped at
    this [m/s] (< 0, the default: no cap; the hind wheels meet the riser one body length
    on, and braking from 1 m/s there took the base past their budget; set the stall's
    ``min_speed_mps`` below it); pair_wait_s: a pair lifts once all four wheels are felt
    down, or this long [s] after the last pair ended; pair_first_only: only the first
    leg of a lateral pair steps with its diagonal partner, the second alone; pair_hind:
    hind legs step in pairs too (else alone: with the front pair up and the hind wheels
    held at the riser the base is ahead of them, inside the triangle of the other three);
    anticipate_hind_m: once both front legs have stepped up, a grounded hind wheel whose
    contact point comes within this [m] (along the heading) of where the first front
    wheel stalled is stepped before it meets the riser (< 0, the default: hind wheels
    step when they stall; measured, the hind wheels stalled 0.1 s after they met the
    riser, and the second waited at it for the first's whole swing); after_up_s: pairs,
    for this long [s] after all four legs have stepped up no leg is stepped (0: none)."""

    stall: StallParams = field(default_factory=StallParams)
    high_apex_m: float = 0.25
    step_swing_s: float = 0.8
    rise_m: float = 0.12
    retries: int = 0
    start_below_mps: float = 0.15
    shift_s: float = 0.5
    slow_mps: float = 0.0
    brake_weight_scale: float = 30.0
    defect_iterations: int = 2
    pair_diagonal: bool = False
    pair_apex_m: float = 0.0
    between_mps: float = -1.0
    pair_wait_s: float = 0.15
    pair_first_only: bool = False
    pair_hind: bool = True
    anticipate_hind_m: float = -1.0
    after_up_s: float = 0.0

    def __post_init__(self) -> None:
        if not self.brake_weight_scale > 0.0 or self.defect_iterations < 0 or self.retries < 0:
            raise ConfigError("StepReflexParams: brake_weight_scale must be > 0, "
                              "defect_iterations and retries >= 0")
        for name in ("high_apex_m", "step_swing_s", "rise_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f"StepReflexParams.{name}={v!r}: must be finite and > 0")


#: All four legs down (no lift-off) while the base waits to step.
_HOLD = Gait("step_hold", 1.0, (0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0, 1.0))

#: Each leg's lateral partner: LF-RF, LH-RH.
PARTNER = (1, 0, 3, 2)

#: Each leg's diagonal partner: LF-RH, RF-LH.
DIAGONAL = (3, 2, 1, 0)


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
        self.pair: int | None = None  # its diagonal partner swinging with it (pair_diagonal)
        self._t_lift = math.nan
        self._t_end = -math.inf  # when the last step ended [s]
        self._stage_from = 0  # pairs: steps before this index belong to a riser left behind
        self._all_up_s = -math.inf  # pairs: when all four were last up [s]
        self._h_low = np.full(4, np.inf)  # the lowest each wheel has been [m]
        self._h0 = math.nan  # its wheel's height when it lifted off [m]
        self._tries = np.zeros(4, dtype=int)
        self._base_gait = None
        self._front_stall: int | None = None  # the first front leg felt stalled
        self._riser_s: float | None = None  # its contact point along the heading then [m]

    def held_back(self, t_s: float, rolling_mps: np.ndarray, base_speed_mps: float,
                  grounded: np.ndarray, force_W: np.ndarray, heading_W: np.ndarray,
                  normal_W: np.ndarray, to_liftoff_s: np.ndarray | None = None) -> np.ndarray:
        """(4,) bool: grounded legs whose wheel is held back at sim time t_s [s]: stalled
        (controller.stall) while the base drives on.

        Args:
            rolling_mps: (4,) wheel rolling speeds (controller.stall.wheel_rolling_speed)
                [m/s].
            base_speed_mps: the base's velocity along the heading [m/s].
            grounded: (4,) bool, legs planned and felt on the ground.
            force_W, heading_W, normal_W: the estimated contact forces (4, 3) [N], the
                heading and the terrain normal (see StallDetector.update).
            to_liftoff_s: (4,) time to each leg's next planned lift-off [s].
        """
        dt = 0.0 if not math.isfinite(self._t_last) else max(t_s - self._t_last, 0.0)
        self._t_last = float(t_s)
        out = self._stall.update(dt, rolling_mps, base_speed_mps, grounded, force_W, heading_W,
                                 normal_W, to_liftoff_s)
        if out[:2].any() and self._front_stall is None:
            self._front_stall = int(np.flatnonzero(out[:2])[0])
        if out.any():
            self.last_block_s = float(t_s)
            self.blocks += int(out.sum())
        return out

    def riser_ahead(self, held: np.ndarray, grounded: np.ndarray,
                    along_m: np.ndarray) -> np.ndarray:
        """(4,) bool: hind legs due to step before their wheels meet the riser the front
        wheels stalled at (``anticipate_hind_m``). held: (4,) bool, this call's held-back
        legs (the first front one fixes the riser's place); grounded: (4,) bool;
        along_m: (4,) the contact points along the heading [m] (any common origin)."""
        out = np.zeros(4, dtype=bool)
        if self._riser_s is None:
            if self._front_stall is not None and held[self._front_stall]:
                self._riser_s = float(along_m[self._front_stall])
            return out
        if not self.between_stages() or self.leg is not None:
            return out
        up = self.legs_up()
        near = along_m >= self._riser_s - self.params.anticipate_hind_m
        for leg in (2, 3):
            if grounded[leg] and near[leg] and leg not in up and leg not in self.queue:
                out[leg] = True
                break  # one at a time: the other follows by the rise rule, or stalls
        return out

    def schedule(self, sched, t_s: float, held: np.ndarray, felt: np.ndarray,  # noqa: ANN001, ANN201
                 height_m: np.ndarray, base_speed_mps: float = 0.0):
        """The contact schedule (controller.gait.ContactScheduler) at t_s [s], with the
        held-back legs (4,) bool queued and stepped one at a time.

        felt: (4,) bool, wheels the estimator feels down; height_m: (4,) each wheel's
        lowest rim point along the terrain normal [m] (any common origin);
        base_speed_mps: the base's speed along the heading [m/s] (a step starts only
        once it is below ``start_below_mps``).
        """
        p = self.params
        h = np.asarray(height_m, dtype=float)
        self._h_low = np.fmin(self._h_low, h)
        if p.pair_diagonal:
            # A leg up on the step is not stepped again until all four are up (measured: LF,
            # held in place on the step while the base crept on, was judged stalled).
            up = self.legs_up(self._stage_from)
            if len(up) == 4:
                self._stage_from, up = len(self.steps), set()
                self._all_up_s = float(t_s)
            held = np.asarray(held, dtype=bool) & ~np.isin(np.arange(4), list(up))
            if t_s - self._all_up_s < p.after_up_s:
                # All four just up: nothing is stepped for a while (measured: RH, judged
                # stalled again and again on the step, stepped four more times).
                held = np.zeros(4, dtype=bool)
        for leg in np.flatnonzero(held).tolist():
            if leg != self.leg and leg not in self.queue:
                self.queue.append(leg)
        if self.leg is not None:
            i = self.leg
            since = t_s - self._t_lift
            rise = float(h[i] - self._h0)
            if p.pair_diagonal:
                # Pairs: the rise over the lowest the wheel has been (measured: RH, pushed
                # 0.1 m up the riser face before it lifted, rose 0.11 m from there and was
                # taken for not up, and stepped again and again on the step).
                rise = float(h[i] - min(self._h0, self._h_low[i]))
            # A diagonal pair's swing ends early only with both wheels down (measured: LF
            # came down on the step early, the next pair lifted while RH was still 6 cm up,
            # and the robot stood on LF alone).
            down = bool(felt[i]) and (self.pair is None or bool(felt[self.pair])
                                      or since >= p.step_swing_s)
            landed_early = since > 0.5 * p.step_swing_s and down and rise > p.rise_m
            ended = since >= p.step_swing_s + 0.05 and (down or since >= p.step_swing_s + 0.3)
            if landed_early or ended:
                if since < p.step_swing_s:
                    sched = sched.all_down(t_s)
                self.steps.append((i, self._t_lift, rise))
                self._t_end = float(t_s)
                self.leg = self.pair = None
                j = PARTNER[i]
                if down and rise > p.rise_m:
                    if h[j] < h[i] - p.rise_m and j not in self.queue:
                        self.queue.append(j)
                elif self._tries[i] < p.retries:
                    self._tries[i] += 1
                    self.queue.insert(0, i)
        if self.leg is None and self.queue and self._base_gait is None:
            g = sched.segment_at(t_s).gait
            if not g.is_drive and not g.name.startswith("step_"):
                # All four down at the next instant with no leg mid-swing while the base
                # slows down (measured: trotting on, the base braked on two legs, one of
                # them at the riser, and fell).
                self._base_gait = g
                sched = sched.switch(_HOLD, t_s)
        # Pairs: the next one lifts once all four wheels are felt down, or pair_wait_s after
        # the last pair ended (measured, seed 2: RH stood down unloaded, never felt, while
        # RF waited at the riser until its shank met the edge).
        all_felt = (not p.pair_diagonal or bool(np.all(felt))
                    or t_s - self._t_end >= p.pair_wait_s)
        if self.leg is None and self.queue and abs(base_speed_mps) < p.start_below_mps \
                and all_felt:
            self.leg = self.queue.pop(0)
            # pair_first_only: the second leg of a lateral pair steps alone, on three (its
            # partner, just up, then stands on the step instead of balancing on two).
            first = PARTNER[self.leg] not in self.legs_up()
            self.pair = (DIAGONAL[self.leg] if p.pair_diagonal
                         and (first or not p.pair_first_only)
                         and (self.leg < 2 or p.pair_hind) else None)
            sched = sched.single_step(self.leg, t_s + p.shift_s, p.step_swing_s,
                                      () if self.pair is None else (self.pair,))
            self._t_lift = sched.segments[-1].start_s
            self._h0 = float(h[self.leg])
        elif self.leg is None and not self.queue and self._base_gait is not None:
            sched = sched.switch(self._base_gait, t_s)
            self._base_gait = None
        return sched

    def speed_cap(self, t_s: float) -> float | None:
        """The cap on the base's reference speed [m/s] at sim time t_s [s] (None: none)."""
        p = self.params
        if p.slow_mps >= 0.0 and self.stepping(t_s):
            return p.slow_mps
        if p.between_mps >= 0.0 and self.between_stages():
            return p.between_mps
        return None

    def legs_up(self, since: int = 0) -> set[int]:
        """The legs whose steps from ``self.steps[since]`` on went up (rose > rise_m)."""
        return {leg for leg, _, rise in self.steps[since:] if rise > self.params.rise_m}

    def between_stages(self) -> bool:
        """Whether both front legs have stepped up and not yet both hind legs."""
        up = self.legs_up()
        return {0, 1} <= up and not {2, 3} <= up

    def stepping(self, t_s: float) -> bool:  # noqa: ARG002 - the state is the queue
        """Whether legs step (one in the air or queued) at sim time t_s [s]."""
        return self.leg is not None or bool(self.queue)

    def apex(self, t_s: float, nominal_apex_m: float) -> np.ndarray:
        """(4,) swing apex per leg [m] at sim time t_s [s]: high for the stepping leg."""
        out = np.full(4, float(nominal_apex_m))
        if self.pair is not None and self.params.pair_apex_m > 0.0:
            out[self.pair] = self.params.pair_apex_m
        if self.leg is not None:
            out[self.leg] = self.params.high_apex_m
        return out


__all__ = ["DIAGONAL", "PARTNER", "StepReflex", "StepReflexParams"]
