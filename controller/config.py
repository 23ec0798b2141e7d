"""The locomotion loop's configuration (the ``controller`` section of a mission file):
frozen, validated records, importable without the loop itself (no WBC, no Pinocchio),
so that parsing a mission does not load the node.

:class:`ControllerConfig` holds :class:`ImpedanceGains` (the joint impedance hold),
:class:`LocomotionParams` (the loop's stand, gait, reach, plan and step-hold settings)
and the scripted command (``controller.command_profile.CommandProfile``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from controller.command_profile import CommandProfile
from controller.stall import StallParams
from motion.gait import gait_by_name
from motion.plan_frame import DriveLimits
from rwlink.errors import ConfigError


@dataclass(frozen=True)
class ImpedanceGains:
    """Joint gains (the low gains a torque-controlled robot uses for holding a posture).

    kp_leg_nm_per_rad, kd_leg_nms_per_rad: HAA, HFE, KFE.
    kp_wheel_nm_per_rad, kd_wheel_nms_per_rad: wheels hold the angle they had
        when the controller started (a parking brake by impedance).
    gravity_feedforward: add the static weight-carrying torque.
    """

    kp_leg_nm_per_rad: float = 200.0
    kd_leg_nms_per_rad: float = 6.0
    kp_wheel_nm_per_rad: float = 20.0
    kd_wheel_nms_per_rad: float = 2.0
    gravity_feedforward: bool = True

    def __post_init__(self) -> None:
        for name in ("kp_leg_nm_per_rad", "kd_leg_nms_per_rad", "kp_wheel_nm_per_rad",
                     "kd_wheel_nms_per_rad"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name}={getattr(self, name)} must be >= 0")

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """kp, kd (16,) in joint order."""
        kp = np.tile([self.kp_leg_nm_per_rad] * 3 + [self.kp_wheel_nm_per_rad], 4)
        kd = np.tile([self.kd_leg_nms_per_rad] * 3 + [self.kd_wheel_nms_per_rad], 4)
        return kp, kd


@dataclass(frozen=True)
class LocomotionParams:
    """stand_s: impedance hold at start [s]; gait: contact schedule (motion.gait
    names); swing_apex_m: swing height [m]; reach_depth_m, reach_speed_mps: a leg
    planned on the ground that has lost it (a wheel over an edge) reaches down along
    the normal, to this depth below its nominal place [m] at this speed [m/s], once the
    estimator has felt no contact for lost_after_s [s] (impacts flicker the flags);
    a ground leg held by the step hold (hold_own_reference) reaches only
    held_reach_depth_m [m] below its held place;
    terrain_tau_s: the plan frame's height follows the estimated terrain plane under
    the base with this time constant [s]; 0 keeps the height the plan integrates along
    the normal, which nothing pulls back to the ground: on drive_course it drifted
    +0.07 m over the bumps (and stayed 0.2 m high after the step down) and the base
    reference then stretched the legs to the knee guard, torques at their limits;
    plan_stale_s: an MPC plan older than this [s] (from its t0) is not tracked: the loop
    falls back to driving on its own references with all wheels down;
    stumble_retreat_m: a swinging wheel that the estimator feels in contact (a wheel
    lifting off against a riser, or meeting its face in the swing) is held this far [m]
    behind where it is along the heading, instead of being pulled on into the face by
    the swing reference: measured on step_up, a front wheel lifting off against the
    riser stayed at its foot (friction on the face) while the swing reference pressed it
    forward; the height reference is kept, so it rises along the face (both only while
    the plan carries a swing apex, i.e. a step reflex is stepping);
    step_over_m: a stepping swing moves at least this far [m] along the heading beyond
    its lift-off place before it comes down (onto the step; the wheel lifts off
    stall_retreat_m behind the riser);
    stop_while_stepping: while the plan carries a swing apex the base reference is held
    where the base is along the heading (the MPC did not stop it: its plans kept the
    measured 1 m/s over their first interval, then went infeasible), braking there at
    brake_mps2 [m/s^2] (brake_hind_mps2 when a hind wheel stalled, see ``_held``);
    stall_brake: the loop itself also stops the base so, for
    stall_brake_s [s] after it feels a grounded wheel stall (controller.stall: a wheel at
    a riser; the planner's step reflex then steps it; off by default);
    hold_own_reference: while the base is held so, the loop tracks its own base and
    ground-leg references (``_held``) instead of the plan's (off by default), and once
    stopped moves the base over the three legs that stay down at shift_speed_mps [m/s],
    support_margin_m [m] inside their triangle, after the whole robot has rolled
    stall_retreat_m [m] back off the riser;
    hold_creep_mps: while held so, the base brakes to this forward speed [m/s] instead
    of a standstill and keeps creeping at it (no roll-back off the riser then; the
    support shift moves on with it; wheels felt stalled, and their lateral partners, stay
    where they stand while the base creeps over them, and the reference is never left
    behind the base); 0 (the default) stops; creep_shift_lateral_front: creeping, the
    shift over the support of a front leg's step is sideways only (not back; measured
    with ideal actuators: the base rolled back 0.04 m with it, 0.01 m without; through
    CAN the front step then fell on seed 0), a hind leg's is to the nearest point
    (sideways-only, the hind step fell);
    hold_creep_hind_mps: the creep when a hind wheel stalled (< 0, the default: the same
    hold_creep_mps; measured with the front pair on the step, the estimated speed read
    0.15 m/s below the truth);
    creep_pin_actual: creeping, a wheel pinned at the riser is held where it stands
    when the base has slowed (not where its reference, moving on with the braking base,
    has got to: into the riser), and a leg that lifted is not pinned again once down
    (it stepped; off by default);
    hold_descend_unfelt: held, a leg planned down again but not yet felt since it lifted
    keeps its held place where it is (it reaches on down from there) instead of where
    the plan's touch-down found it. On by default: without it, on steps lower than the
    0.20 m the swing was shaped for (0.10-0.125 m), the stepped front wheel was held
    0.065 m over the step and reached only held_reach_depth_m below that; it stood on
    the step unloaded, unfelt, and the robot sat down on its hind legs and fell;
    step_swing_min_apex_m: only swings whose plan apex is at least this [m] are shaped
    as stepping swings (rise first, then over the edge); the others follow the plan (0,
    the default: every swing while the plan carries an apex; with diagonal pairs, the
    planner's ``pair_diagonal``, the low hind swing of a front step need not rise first);
    max_consecutive_failures: unusable WBC steps in a row that latch the fallback;
    limits: rate limits of the command; stall: when the loop judges a grounded wheel
    stalled (controller.stall, with stall_brake)."""

    stand_s: float = 0.5
    gait: str = "drive"
    swing_apex_m: float = 0.08
    reach_depth_m: float = 0.25
    reach_speed_mps: float = 0.6
    lost_after_s: float = 0.0
    held_reach_depth_m: float = 0.05
    terrain_tau_s: float = 0.2
    plan_stale_s: float = 0.1
    stumble_retreat_m: float = 0.03
    step_over_m: float = 0.28
    stop_while_stepping: bool = True
    brake_mps2: float = 2.0
    brake_hind_mps2: float = 4.0
    stall_brake: bool = False
    stall_brake_s: float = 0.3
    hold_own_reference: bool = False
    shift_speed_mps: float = 0.3
    support_margin_m: float = 0.06
    stall_retreat_m: float = 0.08
    step_normal: bool = False
    step_hold_s: float = 20.0
    hold_creep_mps: float = 0.0
    creep_shift_lateral_front: bool = True
    hold_creep_hind_mps: float = -1.0
    creep_pin_actual: bool = False
    hold_descend_unfelt: bool = True
    step_swing_min_apex_m: float = 0.0
    max_consecutive_failures: int = 10

    limits: DriveLimits = field(default_factory=DriveLimits)
    stall: StallParams = field(default_factory=StallParams)

    def __post_init__(self) -> None:
        if not self.stand_s >= 0.0:
            raise ConfigError(f"stand_s={self.stand_s!r}: must be >= 0")
        if not (math.isfinite(self.terrain_tau_s) and self.terrain_tau_s >= 0.0):
            raise ConfigError(f"terrain_tau_s={self.terrain_tau_s!r}: must be >= 0")
        if not (math.isfinite(self.hold_creep_mps) and self.hold_creep_mps >= 0.0):
            raise ConfigError(f"hold_creep_mps={self.hold_creep_mps!r}: must be >= 0")
        if not self.max_consecutive_failures >= 1:
            raise ConfigError("max_consecutive_failures: must be >= 1")
        gait_by_name(self.gait)  # raises naming the valid choices


@dataclass(frozen=True)
class ControllerConfig:
    """The locomotion loop on the LPC: EKF + controller.

    type: ``impedance`` (joint impedance hold throughout) or ``wbc`` (the whole-body
    controller after a short impedance stand). gains: the impedance hold's gains (also
    the WBC's safe fallback). locomotion: stand time, gait, command rate limits.
    command: the scripted velocity command (keyframes); a live teleop command
    overrides it while fresh (``teleop_timeout_s``, wall time). state_every_ticks:
    how often the loop publishes its LocomotionState (evaluation, dashboard).
    """

    type: Literal["impedance", "wbc"] = "impedance"
    period_ticks: int = 1
    latency_ticks: int = 1
    gains: ImpedanceGains = field(default_factory=ImpedanceGains)
    locomotion: LocomotionParams = field(default_factory=LocomotionParams)
    command: CommandProfile = field(default_factory=CommandProfile)
    teleop_timeout_s: float = 0.5
    state_every_ticks: int = 4

    def __post_init__(self) -> None:
        if not 1 <= self.state_every_ticks <= 400:
            raise ConfigError(f"state_every_ticks={self.state_every_ticks}: must lie in [1, 400]")
        if not self.teleop_timeout_s > 0:
            raise ConfigError(f"teleop_timeout_s={self.teleop_timeout_s}: must be > 0")
