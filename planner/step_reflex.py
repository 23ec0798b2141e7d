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

The planner then brings that leg's lift-off forward (the library gait re-entered at
its lift-off phase, :meth:`controller.gait.ContactScheduler.lift_early`), and for
``high_for_s`` after the last held-back wheel every leg swings with ``high_apex_m``
instead of the nominal apex: the hind wheels meet the same riser about one body
length later. Pure and deterministic: time comes in with the inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rwlink.errors import ConfigError


@dataclass(frozen=True)
class StepReflexParams:
    """lag_m: per leg (LF, RF, LH, RH), how far a grounded wheel's contact point may fall
    behind the base during one stance before it counts as held back [m] (trotting on
    flat ground up to 1 m/s, the estimated contact points fell back by up to 0.085 m
    (front) and 0.134 m (hind) relative to the base during a stance: measured on
    step_up, seed 0, before the step);
    stall_ratio: a grounded wheel centre moving forward slower than this fraction of
    the base's forward speed is held back; 0 disables it;
    min_speed_mps: below this base forward speed nothing is judged [m/s];
    high_apex_m: the swing apex after a held-back wheel [m] (the riser plus margin);
    high_for_s: how long after the last held-back wheel every swing is high [s];
    slow_mps, slow_for_s: the base's reference speed is capped at slow_mps [m/s] until
    slow_for_s [s] after the last held-back wheel (the base waits while the held leg
    steps up instead of stretching it until the shank meets the edge); slow_mps < 0
    disables the cap;
    step_gait, step_cycle_s: while stepping, the contact schedule switches to this
    library gait with this stride [s] (0: keep the gait): a trot's 0.34 s swing is too
    short for a wheel to rise 0.25 m and move over the edge, and a slow trot stands on a
    diagonal pair for too long (measured); the walk keeps three wheels down;
    brake_weight_scale: factor on the MPC's forward-velocity weight while the speed is
    capped; defect_iterations: the MPC's ``SolverSettings.defect_iterations`` with the
    reflex on."""

    lag_m: tuple[float, float, float, float] = (0.10, 0.10, 0.16, 0.16)
    stall_ratio: float = 0.0
    min_speed_mps: float = 0.3
    high_apex_m: float = 0.25
    high_for_s: float = 2.0
    slow_mps: float = 0.0
    slow_for_s: float = 0.5
    step_cycle_s: float = 2.5
    step_gait: str = "walk"
    brake_weight_scale: float = 30.0
    defect_iterations: int = 2

    def __post_init__(self) -> None:
        lags = tuple(float(v) for v in self.lag_m)
        if len(lags) != 4 or not all(math.isfinite(v) and v > 0.0 for v in lags):
            raise ConfigError(f"StepReflexParams.lag_m={self.lag_m!r}: needs 4 finite values > 0")
        if not (math.isfinite(self.step_cycle_s) and self.step_cycle_s >= 0.0):
            raise ConfigError(f"StepReflexParams.step_cycle_s={self.step_cycle_s!r}: must be >= 0")
        if not self.brake_weight_scale > 0.0 or self.defect_iterations < 0:
            raise ConfigError("StepReflexParams: brake_weight_scale must be > 0 and "
                              "defect_iterations >= 0")
        from controller.gait import gait_by_name

        gait_by_name(self.step_gait)  # raises naming the valid choices
        for name in ("min_speed_mps", "high_apex_m", "high_for_s", "slow_for_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f"StepReflexParams.{name}={v!r}: must be finite and > 0")
        if not 0.0 <= self.stall_ratio < 1.0:
            raise ConfigError(f"StepReflexParams.stall_ratio={self.stall_ratio!r}: must lie in [0, 1)")


class StepReflex:
    """Which grounded wheels are held back, and the swing apex per leg (state: the last
    time a wheel was held back)."""

    def __init__(self, params: StepReflexParams | None = None) -> None:
        self.params = params or StepReflexParams()
        self.last_block_s = -math.inf
        self.blocks = 0  # held-back judgements (one per leg and call)
        self._front = np.full(4, np.nan)  # foremost offset along the heading this stance [m]
        self._base_gait = None

    def held_back(self, t_s: float, offsets_P: np.ndarray,
                  wheel_speed_mps: np.ndarray, base_speed_mps: float,
                  grounded: np.ndarray) -> np.ndarray:
        """(4,) bool: grounded legs whose wheel is held back at sim time t_s [s].

        Args:
            offsets_P: (4, 2+) wheel contact points minus the base position in the plan
                frame (x along the heading) [m].
            wheel_speed_mps: (4,) wheel-centre velocities along the heading [m/s].
            base_speed_mps: the base's velocity along the heading [m/s].
            grounded: (4,) bool, legs planned and felt on the ground.
        """
        p = self.params
        grounded = np.asarray(grounded, dtype=bool)
        x = np.asarray(offsets_P, dtype=float)[:, 0]
        self._front = np.where(grounded, np.fmax(self._front, x), np.nan)
        if not base_speed_mps > p.min_speed_mps:
            return np.zeros(4, dtype=bool)
        lag = self._front - x
        stalled = (np.asarray(wheel_speed_mps) < p.stall_ratio * base_speed_mps) & (p.stall_ratio > 0.0)
        out = grounded & ((lag > np.asarray(p.lag_m)) | stalled)
        if out.any():
            self.last_block_s = float(t_s)
            self.blocks += int(out.sum())
        return out

    def speed_cap(self, t_s: float) -> float | None:
        """The cap on the base's reference speed [m/s] at sim time t_s [s] (None: none)."""
        p = self.params
        if p.slow_mps < 0.0 or t_s - self.last_block_s > p.slow_for_s:
            return None
        return p.slow_mps

    def step_gait(self, gait, t_s: float):  # noqa: ANN001, ANN201 - controller.gait.Gait
        """The gait to switch to at t_s [s] (None: keep ``gait``): while stepping, the
        gait's stride stretched to ``step_cycle_s`` (longer swings: a wheel has to rise
        over the riser, then move on over it, before it comes down); the original gait
        again after."""
        import dataclasses

        p = self.params
        if gait.is_drive or p.step_cycle_s <= 0.0:
            return None
        if self._base_gait is None:
            self._base_gait = gait
        from controller.gait import gait_by_name

        walk = gait_by_name(p.step_gait)
        want = (dataclasses.replace(walk, cycle_s=p.step_cycle_s)
                if self.stepping(t_s) else self._base_gait)
        return None if want == gait else want

    def stepping(self, t_s: float) -> bool:
        """Whether sim time t_s [s] lies within ``high_for_s`` of the last held-back wheel."""
        return t_s - self.last_block_s <= self.params.high_for_s

    def apex(self, t_s: float, nominal_apex_m: float) -> np.ndarray:
        """(4,) swing apex per leg [m] at sim time t_s [s]."""
        return np.full(4, self.params.high_apex_m if self.stepping(t_s) else nominal_apex_m)


__all__ = ["StepReflex", "StepReflexParams"]
