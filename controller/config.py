"""The locomotion loop's configuration (the ``controller`` section of a mission file):
frozen, validated records, importable without the loop itself (no WBC, no Pinocchio),
so that parsing a mission does not load the node.

:class:`ControllerConfig` holds :class:`ImpedanceGains` (the joint impedance hold),
:class:`LocomotionParams` (the loop's stand, gait, reach, plan and step-hold settings)
and the scripted command (``controller.command_profile.CommandProfile``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controller.command_profile import CommandProfile
from controller.stall import StallParams
from motion.gait import gait_by_name
from motion.plan_frame import DriveLimits
from rwlink import plugins
from rwlink.config import positive_fields
from rwlink.errors import ConfigError

#: The built-in choices of ``controller.type`` and ``estimator.type``; any other value
#: names a user's class (``controller.plugin``).
BUILTIN_CONTROLLERS: tuple[str, ...] = ("impedance", "wbc")
BUILTIN_ESTIMATORS: tuple[str, ...] = ("ekf",)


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
        positive_fields(self, "kp_leg_nm_per_rad", "kd_leg_nms_per_rad", "kp_wheel_nm_per_rad",
                        "kd_wheel_nms_per_rad", allow_zero=True)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """kp, kd (16,) in joint order."""
        kp = np.tile([self.kp_leg_nm_per_rad] * 3 + [self.kp_wheel_nm_per_rad], 4)
        kd = np.tile([self.kd_leg_nms_per_rad] * 3 + [self.kd_wheel_nms_per_rad], 4)
        return kp, kd


@dataclass(frozen=True)
class LocomotionParams:
    """stand_s: impedance hold at start [s]; gait: contact schedule (motion.gait
    names); swing_apex_m: swing height [m];
    reach_depth_m, reach_speed_mps: a leg planned on the ground that the estimator feels
    in the air (a wheel over an edge) reaches down along the normal, to this depth below
    its nominal place [m] at this speed [m/s]; a ground leg held by the step hold
    (hold_own_reference) reaches only held_reach_depth_m [m] below its held place: it
    stood on the ground there a tick ago, and a bounce that sent it reach_depth_m into
    the ground kicks the base up;
    terrain_tau_s: the plan frame's height follows the estimated terrain plane under
    the base with this time constant [s]; 0 keeps the height the plan integrates along
    the normal, which nothing pulls back to the ground: over bumps it drifts up (and
    stays high after a step down), and the base reference then stretches the legs to
    the knee guard, torques at their limits;
    plan_stale_s: an MPC plan older than this [s] (from its t0) is not tracked: the loop
    falls back to driving on its own references with all wheels down;
    stumble_retreat_m: a swinging wheel that the estimator feels in contact (a wheel
    lifting off against a riser, or meeting its face in the swing) is held this far [m]
    behind where it is along the heading, instead of being pulled on into the face by
    the swing reference (friction on the face would keep it at the riser's foot); the
    height reference is kept, so it rises along the face (both only while the plan
    carries a swing apex, i.e. a step reflex is stepping);
    step_over_m: a stepping swing moves at least this far [m] along the heading beyond
    its lift-off place before it comes down (onto the step; the wheel lifts off
    stall_retreat_m behind the riser);
    brake_mps2, brake_hind_mps2: while the plan carries a swing apex, or for a moment
    after a stall (stall_brake), the base reference is brought to a standstill along the
    heading (the MPC alone does not stop the base: its plans keep the 1 m/s over their
    first interval, then go infeasible), braking at brake_mps2 [m/s^2], or at
    brake_hind_mps2 when a hind wheel stalled (see ``controller.step_hold``);
    stall_brake: the loop itself also stops the base so, for stall_brake_s [s] after it
    feels a grounded wheel stall (controller.stall: a wheel at a riser; the planner's
    step reflex then steps it; off by default, on in ``step_up``);
    hold_own_reference: while the base is held so, the loop tracks its own base and
    ground-leg references (``StepHold.held``) instead of the plan's (off by default, on
    in ``step_up``), and once stopped moves the base over the three legs that stay down
    at shift_speed_mps [m/s], support_margin_m [m] inside their triangle, after the
    whole robot has rolled stall_retreat_m [m] back off the riser;
    step_normal: while the robot straddles a step, the terrain normal from before it is
    held (the estimator's ``step_normal``, its timeout raised to step_hold_s [s]; off by
    default, on in ``step_up``);
    max_consecutive_failures: unusable WBC steps in a row that latch the fallback;
    limits: rate limits of the command; stall: when the loop judges a grounded wheel
    stalled (controller.stall, with stall_brake)."""

    stand_s: float = 0.5
    gait: str = "drive"
    swing_apex_m: float = 0.08
    reach_depth_m: float = 0.25
    reach_speed_mps: float = 0.6
    held_reach_depth_m: float = 0.05
    terrain_tau_s: float = 0.2
    plan_stale_s: float = 0.1
    stumble_retreat_m: float = 0.03
    step_over_m: float = 0.28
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
    max_consecutive_failures: int = 10

    limits: DriveLimits = field(default_factory=DriveLimits)
    stall: StallParams = field(default_factory=StallParams)

    def __post_init__(self) -> None:
        positive_fields(self, "stand_s", "terrain_tau_s", allow_zero=True)
        if not self.max_consecutive_failures >= 1:
            raise ConfigError("max_consecutive_failures: must be >= 1")
        gait_by_name(self.gait)  # raises naming the valid choices


@dataclass(frozen=True)
class ControllerConfig:
    """The locomotion loop on the LPC: EKF + controller.

    type: ``impedance`` (joint impedance hold throughout), ``wbc`` (the whole-body
    controller after a short impedance stand), or a user's controller that replaces
    them in the loop: ``package.module:Class`` or an entry point of
    ``rollerwalk.controllers`` (``controller.plugin``); params: its ``Config``'s
    values (a user controller only). gains: the impedance hold's gains (also the WBC's
    and a user controller's safe fallback). locomotion: stand time, gait, command rate limits.
    command: the scripted velocity command (keyframes); a live teleop command
    overrides it while fresh (``teleop_timeout_s``, wall time). state_every_ticks:
    how often the loop publishes its LocomotionState (evaluation, dashboard).
    """

    type: str = "impedance"
    params: dict[str, Any] = field(default_factory=dict)
    period_ticks: int = 1
    latency_ticks: int = 1
    gains: ImpedanceGains = field(default_factory=ImpedanceGains)
    locomotion: LocomotionParams = field(default_factory=LocomotionParams)
    command: CommandProfile = field(default_factory=CommandProfile)
    teleop_timeout_s: float = 0.5
    state_every_ticks: int = 4

    def __post_init__(self) -> None:
        plugins.check_name(self.type, "controller", "type", BUILTIN_CONTROLLERS)
        if self.params and self.type in BUILTIN_CONTROLLERS:
            raise ConfigError(f"params are a user controller's; type={self.type!r} takes "
                              "none (its settings are gains and locomotion)")
        if not 1 <= self.state_every_ticks <= 400:
            raise ConfigError(f"state_every_ticks={self.state_every_ticks}: must lie in [1, 400]")
        positive_fields(self, "teleop_timeout_s")


@dataclass(frozen=True)
class EstimatorConfig:
    """The loop's state estimator (the ``estimator`` section of a mission file).

    type: ``ekf`` (the built-in filter, ``estimator.StateEstimator``) or a user's
    estimator in its place: ``package.module:Class`` or an entry point of
    ``rollerwalk.estimators`` (``controller.plugin``). params: its ``Config``'s values
    (a user estimator only).
    """

    type: str = "ekf"
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        plugins.check_name(self.type, "estimator", "type", BUILTIN_ESTIMATORS)
        if self.params and self.type in BUILTIN_ESTIMATORS:
            raise ConfigError(f"params are a user estimator's; type={self.type!r} takes none")
