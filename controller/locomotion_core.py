"""The 400 Hz locomotion loop's computation, shared by both actuator paths.

Per tick: the EKF (``estimator``) turns the IMU sample and the drives' joint states
into a base state; the velocity command in force (the mission's script, or a fresh
teleop command) advances the plan frame; the contact scheduler says which legs are
on the ground; the hierarchical WBC turns that into joint torques, sent as
feed-forward with low joint gains. Pure: no clock, no I/O; the process shells
(``node.py`` for ideal actuators, ``locomotion_node.py`` through CAN) feed it.

Modes: ``stand`` for the first ``stand_s`` (the joint impedance hold while the
filter settles), then ``wbc``; a WBC step that is not usable (failed, invalid
input, infeasible priority 1) is replaced by the impedance hold for that tick, and
``max_consecutive_failures`` in a row latch ``fallback`` for the rest of the run.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from controller.command_profile import CommandProfile
from controller.gait import ContactScheduler, gait_by_name, swing_height
from controller.impedance import ImpedanceController, ImpedanceGains
from controller.wbc import (
    DriveLimits,
    PlanState,
    StanceGeometry,
    VelocityCommand,
    WbcInput,
    WbcParams,
    WholeBodyController,
    drive_reference,
)
from controller.wbc.dynamics import cross_rows
from controller.wbc.references import WbcReference
from estimator import EstimatorOutput, StateEstimator
from estimator.params import EstimatorParams
from robot_sim.description import RobotDescription, pin_model, rot_from_wxyz
from rwlink.errors import ConfigError

#: WBC statuses whose torques may be sent (see WbcCommand): "infeasible" torques are
#: the best effort clipped to the limits, which beats switching controllers mid-motion
#: (measured: on the 0.20 m step down, falling back on it made the robot fall).
USABLE = ("ok", "degraded", "infeasible")


@dataclass(frozen=True)
class LocomotionParams:
    """stand_s: impedance hold at start [s]; gait: contact schedule (controller.gait
    names); swing_apex_m: swing height [m]; reach_depth_m, reach_speed_mps: a leg
    planned on the ground that has lost it (a wheel over an edge) reaches down along
    the normal, to this depth below its nominal place [m] at this speed [m/s], once the
    estimator has felt no contact for lost_after_s [s] (impacts flicker the flags);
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
    max_consecutive_failures: unusable WBC steps in a row that latch the fallback;
    limits: rate limits of the command."""

    stand_s: float = 0.5
    gait: str = "drive"
    swing_apex_m: float = 0.08
    reach_depth_m: float = 0.25
    reach_speed_mps: float = 0.6
    lost_after_s: float = 0.0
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
    max_consecutive_failures: int = 10

    limits: DriveLimits = field(default_factory=DriveLimits)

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
class StartPose2D:
    """Where the operator says the robot starts: x, y [m], yaw [rad] (the EKF's origin)."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0


@dataclass(frozen=True, eq=False)
class LocomotionOutput:
    """One tick's joint command (16,) each and what the loop believed and wanted."""

    q_des: np.ndarray
    dq_des: np.ndarray
    tau_ff: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    mode: str
    estimate: EstimatorOutput
    command: tuple[float, float]  # (forward m/s, yaw rate rad/s) in force
    reference: WbcReference | None
    contact_plan: np.ndarray  # (4,) bool
    wbc_status: str


def pin_state(est: EstimatorOutput, q_joints: np.ndarray,
              dq_joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio (q (23,), v (22,)) from an estimate and the joint states (16,)."""
    w, x, y, z = est.base_quat_wxyz.tolist()
    q = np.concatenate([est.base_pos_m, (x, y, z, w), q_joints])
    R = rot_from_wxyz(est.base_quat_wxyz)
    v = np.concatenate([R.T @ est.base_linvel_mps, est.base_angvel_radps, dq_joints])
    return q, v


class LocomotionCore:
    """Estimator + plan + contact schedule + WBC, with the impedance hold as the safe path.

    Args:
        desc: robot description.
        gains: joint gains of the impedance hold (stand and fallback).
        profile: the mission's scripted velocity command.
        params: loop parameters; wbc: WBC parameters; start: the EKF's initial pose.
        use_wbc: False keeps the impedance hold throughout (the ``impedance`` controller).
        timer: a clock in seconds the shell lends for profiling (e.g. time.perf_counter);
            with it, ``last_ms`` holds (estimator ms, controller ms) of the last step.
            It never changes a result.
    """

    def __init__(self, desc: RobotDescription, gains: ImpedanceGains,
                 profile: CommandProfile | None = None,
                 params: LocomotionParams | None = None, wbc: WbcParams | None = None,
                 start: StartPose2D | None = None, use_wbc: bool = True,
                 timer: Callable[[], float] | None = None) -> None:
        self.desc = desc
        self.params = params or LocomotionParams()
        self.profile = profile or CommandProfile()
        self.start = start or StartPose2D()
        self.use_wbc = use_wbc
        self.hold = ImpedanceController(desc, gains)
        est_params = None
        if self.params.step_normal:  # the filter holds its normal across a whole step-up
            est_params = EstimatorParams.from_imu()
            est_params = dataclasses.replace(est_params, terrain=dataclasses.replace(
                est_params.terrain, step_timeout_s=self.params.step_hold_s))
        self.estimator = StateEstimator(est_params, desc=desc)
        self.wbc = WholeBodyController(wbc, desc) if use_wbc else None
        self.geometry = StanceGeometry.from_description(desc, pin_model(desc.wheel))
        self.plan: PlanState | None = None
        self.scheduler: ContactScheduler | None = None
        self.mode = "stand"
        self.consecutive_failures = 0
        self.unusable_steps = 0
        self._initialized = False
        self._mpc_plan = None
        self._tracker = None
        self.plans_tracked = 0
        self.stale_plan_ticks = 0
        self._no_contact_s = np.zeros(4)
        self._was_planned = np.ones(4, dtype=bool)
        self._lift_t = np.full(4, np.nan)  # lift-off sim time of each swing [s]
        self._lift_p = np.zeros((4, 3))  # wheel centre at lift-off, W [m]
        self._advanced = np.zeros(4, dtype=bool)  # stepping swing over the edge
        self._hold_pos: np.ndarray | None = None  # where the base waits while legs step, W [m]
        self._hold_v = 0.0  # its speed along the heading while it brakes [m/s]
        self._brake_a = 0.0  # its deceleration [m/s^2]
        self._shift_to: np.ndarray | None = None  # (2,) where the base waits for a step, W
        self._shift_leg: int | None = None
        self._stalled_legs = np.zeros(4, dtype=bool)  # felt stalled since the hold began
        self._backed_m = 0.0  # how far the held robot has rolled back off the riser [m]
        self._pinned = np.zeros(4, dtype=bool)  # held ground legs the creeping base leaves
        self._pin_off = np.zeros((4, 3))  # their contact points' offset from the base's, W [m]
        self._step_n: np.ndarray | None = None  # terrain normal held across a step, W
        self._hold_cp: np.ndarray | None = None  # (4, 3) held contact points, W [m]
        self._hold_from = np.zeros(3)
        self._brake_until_s = -math.inf  # a wheel stalled: the base stops until then [s]
        self.stalls = 0  # ticks on which a grounded wheel was judged stalled
        self._stall = None
        if self.params.stall_brake:
            from controller.stall import StallDetector

            self._stall = StallDetector()
        self.timer = timer
        self.last_ms = (0.0, 0.0)

    def use_plan(self, plan) -> None:  # noqa: ANN001 - planner.mpc.MpcPlan | None
        """The newest whole-body MPC plan (None: drive on the loop's own references)."""
        if plan is not None and self._tracker is None:
            from controller.plan_tracking import PlanTracker

            self._tracker = PlanTracker(self.desc, pin_model(self.desc.wheel))
        if plan is not None and plan is not self._mpc_plan:
            self.plans_tracked += 1
        self._mpc_plan = plan

    def step(self, t_s: float, dt_s: float, accel: np.ndarray | None, gyro: np.ndarray | None,
             q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
             teleop: tuple[float, float] | None = None) -> LocomotionOutput:
        """One tick. accel, gyro (3,) IMU frame (None/NaN: dropped sample); q, dq, tau (16,)
        from the drives; teleop: a fresh live command (forward m/s, yaw rate rad/s)."""
        q = np.asarray(q, dtype=float)
        clock = self.timer or (lambda: 0.0)
        t0 = clock()
        if not self._initialized:
            s = self.start
            est = self.estimator.initialize(q, accel, (s.x_m, s.y_m), s.yaw_rad, 0.0, t_s)
            self._initialized = True
        else:
            est = self.estimator.step(t_s, dt_s, accel, gyro, q, dq, tau)
        t1 = clock()
        if self.params.step_normal:
            # Straddling a step: the terrain normal from before it (the plane through both
            # levels' contact points is tilted: measured after a front wheel stepped onto
            # 0.20 m, 20 deg, and the robot pitched after it and rolled off the step). Held
            # until the plane is back within 3 deg of it (the estimator lets go after
            # step_timeout_s: stepping up leg by leg took longer, and at 8.4 s the plane's
            # 11 deg pitched the robot over).
            if est.step_normal is not None and self._step_n is None:  # the first one: a
                self._step_n = est.step_normal  # later step's is taken on the tilted plane
            if self._step_n is not None:
                if est.step_normal is None and float(est.terrain_normal @ self._step_n) > _COS_3DEG:
                    self._step_n = None
                else:
                    est = dataclasses.replace(est, terrain_normal=self._step_n)
        try:
            return self._control(t_s, dt_s, q, dq, est, teleop)
        finally:
            self.last_ms = ((t1 - t0) * 1e3, (clock() - t1) * 1e3)

    def _control(self, t_s: float, dt_s: float, q: np.ndarray, dq: np.ndarray,
                 est: EstimatorOutput, teleop: tuple[float, float] | None) -> LocomotionOutput:
        command = teleop if teleop is not None else self.profile.at(t_s)
        if not self.use_wbc or self.mode == "fallback" or t_s < self.params.stand_s:
            return self._hold(q, est, command, "fallback" if self.mode == "fallback" else "stand")
        qp, vp = pin_state(est, q, np.asarray(dq, dtype=float))
        if self.plan is None:  # the plan frame starts under the estimated base
            self.plan = PlanState.from_base(qp, self.geometry.base_height_m)
            self.scheduler = ContactScheduler(gait_by_name(self.params.gait), t_s)
        normal = est.terrain_normal
        if self.params.terrain_tau_s > 0.0:
            self.plan = _follow_terrain(self.plan, est.terrain_height_m,
                                        dt_s / self.params.terrain_tau_s)
        self.plan, ref = drive_reference(self.plan, VelocityCommand(*command), self.params.limits,
                                         self.geometry, dt_s, normal)
        plan = self.scheduler.at(t_s)
        ref = self._with_swing(ref, plan, normal)
        planned = np.asarray(plan.contact)
        mpc = self._mpc_plan
        if mpc is not None and 0.0 <= t_s - mpc.t0_s <= self.params.plan_stale_s:
            own = ref
            ref, planned = self._tracker.reference(mpc, t_s, normal, qp, vp, est.contact)
            stepping = getattr(mpc, "swing_apex_m", None) is not None  # (a step reflex)
            if self.params.stall_brake and self._stalled(t_s, dt_s, dq, est, qp, planned, normal,
                                                         _time_to_liftoff(mpc, t_s)):
                self._brake_until_s = t_s + self.params.stall_brake_s
            if self.params.stop_while_stepping and (stepping or t_s < self._brake_until_s):
                if self.params.hold_own_reference:
                    ref = self._held(own, ref, planned, qp, vp, normal, dt_s, mpc, t_s)
                else:
                    ref = self._stopped_along_heading(ref, qp, vp, normal, dt_s)
            else:
                self._hold_pos = self._hold_cp = self._shift_to = self._shift_leg = None
                self._stalled_legs[:] = False
                self._backed_m = 0.0
                self._pinned[:] = False
                self._pin_off[:] = 0.0
            if stepping:
                felt_now = np.asarray(est.contact, dtype=bool)
                ref = self._with_stumble(ref, ~planned & felt_now & ~self._advanced, qp, normal)
            ref = self._with_step_swing(ref, mpc, t_s, planned,
                                        np.asarray(est.contact, dtype=bool), qp, normal)
        else:
            if mpc is not None:
                self.stale_plan_ticks += 1  # drive on the loop's own references meanwhile
            ref = self._ground_under_base(ref, qp, vp)
        # A leg planned on the ground that the estimator feels in the air (a wheel over
        # an edge) is treated as swinging: no rolling constraint, no force asked of it.
        felt = np.asarray(est.contact)
        self._no_contact_s = np.where(felt, 0.0, self._no_contact_s + dt_s)
        contact = planned & (self._no_contact_s <= self.params.lost_after_s)
        ref = self._with_reach(ref, planned & ~contact, normal)
        cmd = self.wbc.step(WbcInput(qp, vp, contact, normal, ref))
        if cmd.status not in USABLE:
            self.unusable_steps += 1
            self.consecutive_failures += 1
            if self.consecutive_failures >= self.params.max_consecutive_failures:
                self.mode = "fallback"
            out = self._hold(q, est, command, "fallback")
            return dataclasses.replace(out, reference=ref, contact_plan=contact,
                                       wbc_status=cmd.status)
        self.consecutive_failures = 0
        self.mode = "wbc"
        return LocomotionOutput(cmd.q_des, cmd.dq_des, cmd.tau_ff, cmd.kp, cmd.kd, "wbc", est,
                                command, ref, contact, cmd.status)

    def _hold(self, q: np.ndarray, est: EstimatorOutput, command: tuple[float, float],
              mode: str) -> LocomotionOutput:
        o = self.hold.step(q)
        return LocomotionOutput(o.q_des, o.dq_des, o.tau_ff, o.kp, o.kd, mode, est, command,
                                None, np.ones(4, dtype=bool), "")

    def _with_reach(self, ref: WbcReference, lost: np.ndarray,
                    normal: np.ndarray) -> WbcReference:
        """Legs that lost the ground they were planned on reach for it (blind step down)."""
        if not lost.any():
            return ref
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        p = self.params
        pos, vel, acc = ref.wheel_pos_W.copy(), ref.wheel_vel_W.copy(), ref.wheel_acc_W.copy()
        pos[lost] -= p.reach_depth_m * n
        vel[lost] -= p.reach_speed_mps * n
        acc[lost] = 0.0
        return dataclasses.replace(ref, wheel_pos_W=pos, wheel_vel_W=vel, wheel_acc_W=acc)

    def _stalled(self, t_s: float, dt_s: float, dq: np.ndarray, est: EstimatorOutput,
                 qp: np.ndarray, planned: np.ndarray, normal: np.ndarray,
                 to_liftoff_s: np.ndarray) -> bool:
        """Whether a wheel planned and felt on the ground has stalled (controller.stall)."""
        from controller.stall import wheel_rolling_speed

        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        R = rot_from_wxyz(np.array([qp[6], qp[3], qp[4], qp[5]]))
        h = R[:, 0] - (R[:, 0] @ n) * n
        h /= np.linalg.norm(h)
        rolling = wheel_rolling_speed(dq, est.base_angvel_radps, self.desc.wheel.radius_m)
        grounded = np.asarray(planned, dtype=bool) & np.asarray(est.contact, dtype=bool)
        stalled = self._stall.update(dt_s, rolling, float(est.base_linvel_mps @ h), grounded,
                                     est.contact_force_n, h, n, to_liftoff_s)
        self.stalls += int(stalled.any())
        self._stalled_legs |= stalled
        return bool(stalled.any())

    def _held(self, own: WbcReference, plan: WbcReference, planned: np.ndarray, qp: np.ndarray,
              vp: np.ndarray, normal: np.ndarray, dt_s: float, mpc, t_s: float) -> WbcReference:  # noqa: ANN001
        """While the base stops for a step (hold_own_reference): the loop's own base
        reference (height and attitude over the estimated terrain, not the plan's: measured
        on step_up with the front wheels stopped at the riser, the plan's base rose at up to
        6.9 m/s^2 and the robot left the ground), brought to a stop along the heading as in
        ``_stopped_along_heading``; the ground legs' contact points held where they are,
        moving with the base as it brakes; swing references from the plan; no planned
        contact forces."""
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        R = rot_from_wxyz(np.array([qp[6], qp[3], qp[4], qp[5]]))
        h = R[:, 0] - (R[:, 0] @ n) * n
        h /= np.linalg.norm(h)
        if self._hold_pos is None:
            self._hold_pos, self._hold_v = qp[:3].copy(), max(float((R @ np.asarray(vp[:3])) @ h), 0.0)
            # A hind wheel stopped by the riser (the front pair up already): the front
            # wheels carry the braking, harder (measured through CAN at 2 m/s^2, the base
            # ran 0.27 m on and a hind shank met the edge); a front one: gentler (at 3 m/s^2
            # through CAN the hind wheels were unloaded, slipped and the robot fell).
            self._brake_a = (self.params.brake_hind_mps2 if self._stalled_legs[2:].any()
                             else self.params.brake_mps2)
        creep = self.params.hold_creep_mps
        a = self._brake_a if self._hold_v > creep else 0.0
        self._hold_v = max(self._hold_v - self._brake_a * dt_s, min(creep, self._hold_v))
        self._hold_pos = self._hold_pos + self._hold_v * dt_s * h
        slowed = self._hold_v <= creep
        if creep > 0.0 and slowed:
            # Creeping: a wheel at the riser (felt stalled, or its lateral partner) stays
            # where it stands; the base moves on over it (while braking the held contact
            # points move on with the base: the riser's push on them helps to stop it).
            for leg in np.flatnonzero(self._stalled_legs).tolist():
                self._pinned[leg] = self._pinned[PARTNER_LEG[leg]] = True
            self._pinned &= np.asarray(planned, dtype=bool)
            self._pin_off[~self._pinned] = 0.0
            # The reference is never left behind the base (it would pull it back: measured,
            # braking at 4 m/s^2 the base ran 0.04 m past it and then rolled back at
            # -0.17 m/s).
            ahead = max(float((qp[:3] - self._hold_pos) @ h), 0.0)
            self._hold_pos = self._hold_pos + ahead * h
            self._pin_off[self._pinned] -= (self._hold_v * dt_s + ahead) * h
            if self._shift_to is not None:
                self._shift_to = self._shift_to + (self._hold_v * dt_s * h)[:2]
        shift_v = np.zeros(3)
        backing = creep == 0.0 and self._hold_v == 0.0 and self._backed_m < self.params.stall_retreat_m
        if backing:  # (no roll-back while creeping)
            # Stopped: first the whole robot rolls back off the riser (measured: a hind wheel
            # pressed against it, the body pitched up by the front pair on the step, the
            # hind shank leant over the edge and met it, a fall).
            step = min(self.params.stall_retreat_m - self._backed_m,
                       self.params.shift_speed_mps * dt_s)
            self._backed_m += step
            shift_v = -h * (step / dt_s)
            self._hold_pos = self._hold_pos + shift_v * dt_s
        elif slowed and self._hold_cp is not None:
            # Stopped: the base moves over the support of the three legs that stay down
            # while the fourth steps (measured: held centred, the CoM lay outside the
            # triangle of the other three when a front wheel lifted, and the robot
            # tipped towards it).
            leg = _next_step_leg(mpc, t_s)
            if leg != self._shift_leg:  # chosen once per step, from where the base stands
                self._shift_leg = leg
                held_cp = self._hold_cp + (self._hold_pos - self._hold_from) + self._pin_off
                if leg is not None:
                    # From where the base stands with the stepping leg at its nominal place
                    # along the heading (measured: a hind wheel at the riser with the base
                    # 0.12 m ahead of that, the shank leant over the edge and met it).
                    lead = (held_cp[leg] - self._hold_pos) @ h - self.geometry.contact_offsets_P[leg, 0]
                    if creep > 0.0:  # creeping: not back
                        lead = max(lead, 0.0)
                    start = (self._hold_pos + lead * h)[:2]
                sideways = (creep > 0.0 and leg is not None and leg < 2
                            and self.params.creep_shift_lateral_front)
                self._shift_to = None if leg is None else _support_centre(
                    leg, held_cp, start, self.params.support_margin_m,
                    lateral_W=np.cross(n, h)[:2] if sideways else None)
            target = self._shift_to
            if target is not None:
                d = target - self._hold_pos[:2]
                dist = float(np.linalg.norm(d))
                if dist > 1e-4:
                    step = min(dist, self.params.shift_speed_mps * dt_s)
                    shift_v[:2] = d / dist * (step / dt_s)
                    self._hold_pos = self._hold_pos + shift_v * dt_s
                    self._hold_from = self._hold_from + shift_v * dt_s  # feet stay

        def along(v: np.ndarray, x: float) -> np.ndarray:
            return (v - (v @ h)[..., None] * h if v.ndim > 1 else v - (v @ h) * h) + x * h

        # The base waits where it stopped, at the height it had: the loop's own plan runs on
        # with the command (measured: along a heading 10 deg off the base's it pulled the
        # reference 0.2 m sideways), and its height follows the plane, which rises as a
        # front wheel steps up.
        base = self._hold_pos
        cp = cp_now = self._tracker.contact_points(qp, n)
        # Each ground leg's contact point is held where it was when the hold began (or
        # where the leg came down), moving with the base as it brakes: measured, a
        # reference that followed the legs let the hind wheels roll 0.35 m under the body.
        if self._hold_cp is None:
            self._hold_cp, self._hold_from = cp.copy(), self._hold_pos.copy()
        air = ~np.asarray(planned, dtype=bool)
        self._hold_cp[air] = cp[air] - (self._hold_pos - self._hold_from)
        cp = self._hold_cp + (self._hold_pos - self._hold_from) + self._pin_off
        zero = np.zeros((4, 3))
        cp_vel, cp_acc = along(zero, self._hold_v), along(zero, -a)
        cp_vel[self._pinned] = 0.0
        # A ground leg that bounces off (felt in the air for a moment, see _with_reach) is
        # a swing leg to the WBC and tracks its wheel reference: that is its own held
        # place, not the plan's (measured through CAN, seed 2: LF, just landed on the step
        # 0.19 m past the edge, bounced while the base shifted; tracking the plan's wheel,
        # at the riser under the one terrain plane, pulled it back 0.2 m in 0.1 s and off
        # the edge, and the robot rolled over when RF lifted).
        g = np.asarray(planned, dtype=bool)
        wheel_pos, wheel_vel = plan.wheel_pos_W.copy(), plan.wheel_vel_W.copy()
        wheel_acc = plan.wheel_acc_W.copy()
        wheel_pos[g] = self._tracker.wheel_centres(qp)[g] + (cp - cp_now)[g]
        wheel_vel[g], wheel_acc[g] = cp_vel[g], cp_acc[g]
        return dataclasses.replace(
            own, base_pos_W=base, base_linvel_W=self._hold_v * h + shift_v, base_linacc_W=-a * h,
            wheel_pos_W=wheel_pos, wheel_vel_W=wheel_vel, wheel_acc_W=wheel_acc,
            contact_pos_W=cp, contact_vel_W=cp_vel, contact_acc_W=cp_acc, contact_force_W=None)

    def _stopped_along_heading(self, ref: WbcReference, qp: np.ndarray, vp: np.ndarray,
                               normal: np.ndarray, dt_s: float) -> WbcReference:
        """The plan brought to a stop along the heading (in the terrain plane): from where
        the base is when the legs begin to step, at its speed then, braking at
        ``brake_mps2`` to a standstill that is then held (measured: a reference that
        followed the base let the legs pressed against the riser push it back, to
        -0.77 m/s; one latched where the base was when it still drove at 1 m/s made the
        WBC brake infeasibly): base, wheel and contact references translated by the plan's
        lead over that stop,
        with no velocity or acceleration along the heading (the ground legs would
        otherwise roll on with the plan while the base stands: measured, a front wheel
        rolled 0.14 m ahead on the step); across the heading and along the normal the
        plan is kept."""
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        R = rot_from_wxyz(np.array([qp[6], qp[3], qp[4], qp[5]]))
        h = R[:, 0] - (R[:, 0] @ n) * n
        h /= np.linalg.norm(h)
        if self._hold_pos is None:
            R_v = R @ np.asarray(vp[:3])
            self._hold_pos, self._hold_v = qp[:3].copy(), max(float(R_v @ h), 0.0)
        a = self.params.brake_mps2 if self._hold_v > 0.0 else 0.0
        self._hold_v = max(self._hold_v - self.params.brake_mps2 * dt_s, 0.0)
        self._hold_pos = self._hold_pos + self._hold_v * dt_s * h
        shift = ((self._hold_pos - ref.base_pos_W) @ h) * h

        def still(v: np.ndarray, along: float) -> np.ndarray:
            return (v - (v @ h)[..., None] * h if v.ndim > 1 else v - (v @ h) * h) + along * h

        v, dv = self._hold_v, -a
        return dataclasses.replace(
            ref, base_pos_W=ref.base_pos_W + shift, base_linvel_W=still(ref.base_linvel_W, v),
            base_linacc_W=still(ref.base_linacc_W, dv), wheel_pos_W=ref.wheel_pos_W + shift,
            wheel_vel_W=still(ref.wheel_vel_W, v), wheel_acc_W=still(ref.wheel_acc_W, dv),
            contact_pos_W=ref.contact_pos_W + shift, contact_vel_W=still(ref.contact_vel_W, v),
            contact_acc_W=still(ref.contact_acc_W, dv))

    def _with_stumble(self, ref: WbcReference, stumbling: np.ndarray, qp: np.ndarray,
                      normal: np.ndarray) -> WbcReference:
        """Swinging wheels felt in contact: their reference along the heading (in the
        terrain plane) is set ``stumble_retreat_m`` behind the wheel's actual place, with
        no velocity along it; lateral and normal references are kept."""
        if not stumbling.any():
            return ref
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        R = rot_from_wxyz(np.array([qp[6], qp[3], qp[4], qp[5]]))
        h = R[:, 0] - (R[:, 0] @ n) * n
        h /= np.linalg.norm(h)
        actual = self._tracker.wheel_centres(qp)
        pos, vel, acc = ref.wheel_pos_W.copy(), ref.wheel_vel_W.copy(), ref.wheel_acc_W.copy()
        for i in np.flatnonzero(stumbling):
            pos[i] += ((actual[i] - pos[i]) @ h - self.params.stumble_retreat_m) * h
            vel[i] -= (vel[i] @ h) * h
            acc[i] -= (acc[i] @ h) * h
        return dataclasses.replace(ref, wheel_pos_W=pos, wheel_vel_W=vel, wheel_acc_W=acc)

    def _with_step_swing(self, ref: WbcReference, mpc, t_s: float, planned: np.ndarray,  # noqa: ANN001
                         felt: np.ndarray, qp: np.ndarray, normal: np.ndarray) -> WbcReference:
        """Stepping swings (the plan asks for more than the MPC's nominal apex: a wheel was
        held back by a step): rise first, move on only once the wheel is up.

        Along the normal the wheel centre is asked for at least ``apex`` over where it
        lifted off, reached in the first 40 % of the swing and held to 70 %; along the
        heading it stays ``stumble_retreat_m`` behind its lift-off place until it has
        risen to 60 % of the apex, and moves to the plan's reference by 90 %; sideways it
        stays where it lifted off (measured: the MPC's plan raised the wheel by swinging
        the leg out, 0.3 m sideways, HAA at 24 deg, and the wheel rose only 0.16 m). A
        wheel felt in contact late in the swing (it came down on the step) is held where
        it is."""
        lifting = ~planned & self._was_planned
        self._was_planned = planned.copy()
        apex = getattr(mpc, "swing_apex_m", None)
        actual = self._tracker.wheel_centres(qp) if (lifting.any() or apex is not None) else None
        for i in np.flatnonzero(lifting):
            self._lift_t[i], self._lift_p[i], self._advanced[i] = t_s, actual[i], False
        if apex is None:
            return ref
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        R = rot_from_wxyz(np.array([qp[6], qp[3], qp[4], qp[5]]))
        h = R[:, 0] - (R[:, 0] @ n) * n
        h /= np.linalg.norm(h)
        pos, vel, acc = ref.wheel_pos_W.copy(), ref.wheel_vel_W.copy(), ref.wheel_acc_W.copy()
        k = np.arange(mpc.contact.shape[0])
        lat = np.cross(n, h)
        for i in np.flatnonzero(~planned & np.isfinite(self._lift_t)):
            later = (mpc.t0_s + k * mpc.dt_s > t_s) & mpc.contact[:, i]
            t_td = mpc.t0_s + k[later][0] * mpc.dt_s if later.any() else t_s + mpc.dt_s
            dur = max(t_td - self._lift_t[i], 0.2)
            s = min(max((t_s - self._lift_t[i]) / dur, 0.0), 1.0)
            a = float(apex[i])
            p0 = self._lift_p[i]
            up = (actual[i] - p0) @ n
            x_hold = p0 @ h - self.params.stumble_retreat_m
            x_plan = max(pos[i] @ h, p0 @ h + self.params.step_over_m)
            self._advanced[i] |= bool(actual[i] @ h >= x_plan - 0.03 and up >= 0.7 * a) or s > 0.95
            if self._advanced[i] and felt[i]:  # down (early, on the step): stay there
                pos[i] = actual[i] - 0.01 * n
                vel[i] = 0.0
                acc[i] = 0.0
                continue
            if self._advanced[i]:  # over the edge: come down as the plan says
                continue
            advance = _smooth((up / max(a, 1e-6) - 0.7) / 0.25)
            z = max(pos[i] @ n, p0 @ n + a * _smooth(s / 0.35))
            x = x_hold + advance * (x_plan - x_hold)
            pos[i] += (z - pos[i] @ n) * n + (x - pos[i] @ h) * h + (p0 - pos[i]) @ lat * lat
            vel[i] -= (vel[i] @ n) * n + (1.0 - advance) * (vel[i] @ h) * h + (vel[i] @ lat) * lat
            acc[i] -= (acc[i] @ n) * n + (acc[i] @ h) * h + (acc[i] @ lat) * lat
        return dataclasses.replace(ref, wheel_pos_W=pos, wheel_vel_W=vel, wheel_acc_W=acc)

    def _ground_under_base(self, ref: WbcReference, qp: np.ndarray,
                           vp: np.ndarray) -> WbcReference:
        """Ground legs' rolling-direction references at their nominal place under the
        actual base (leg posture), not under the plan: the base tracks the plan; a
        wheel held back (an unseen bump, rolling drag at 4 m/s) is then pushed on by its
        leg instead of the leg stretching until its knee straightens (measured on
        drive_flat through CAN: front knees at -18 deg instead of -48 deg at 4 m/s)."""
        R = rot_from_wxyz(np.array([qp[6], qp[3], qp[4], qp[5]]))
        r = self.geometry.contact_offsets_P @ R.T  # (4, 3) W
        omega_W, v_W = R @ vp[3:6], R @ vp[:3]
        vel = v_W + cross_rows(omega_W, r)
        return dataclasses.replace(ref, contact_pos_W=qp[:3] + r, contact_vel_W=vel)

    def _with_swing(self, ref: WbcReference, plan, normal: np.ndarray) -> WbcReference:
        """Swing legs: the wheel-centre reference lifted along the normal by the profile."""
        swing = ~np.asarray(plan.contact)
        if not swing.any():
            return ref
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        gait = self.scheduler.segment_at(plan.t_s).gait
        pos, vel, acc = ref.wheel_pos_W.copy(), ref.wheel_vel_W.copy(), ref.wheel_acc_W.copy()
        for i in np.nonzero(swing)[0]:
            s = swing_height(float(plan.phase[i]), float(gait.swing_duration_s[i]),
                             self.params.swing_apex_m)
            pos[i] += s.pos_m * n
            vel[i] += s.vel_mps * n
            acc[i] += s.acc_mps2 * n
        return dataclasses.replace(ref, wheel_pos_W=pos, wheel_vel_W=vel, wheel_acc_W=acc)


_COS_3DEG = math.cos(math.radians(3.0))


#: Each leg's lateral partner: LF-RF, LH-RH.
PARTNER_LEG = (1, 0, 3, 2)


def _next_step_leg(mpc, t_s: float) -> int | None:  # noqa: ANN001 - planner.mpc.MpcPlan
    """The one leg an MPC plan lifts from t_s on, in its horizon (None: none or several)."""
    c = np.asarray(mpc.contact, dtype=bool)
    times = mpc.t0_s + mpc.dt_s * np.arange(c.shape[0])
    ahead = times >= t_s - mpc.dt_s
    lifting = [i for i in range(4) if (~c[ahead, i]).any()]
    return lifting[0] if len(lifting) == 1 else None


def _support_centre(leg: int, contact_W: np.ndarray, base_xy: np.ndarray,
                    margin_m: float, lateral_W: np.ndarray | None = None) -> np.ndarray:
    """(2,) where the base should stand [m] while ``leg`` steps: the point nearest to
    ``base_xy`` (2,) [m] that lies ``margin_m`` inside the triangle of the three legs
    that stay down (or 0.8 of the inradius, if the triangle is smaller). contact_W:
    (4, 3) contact points, W. lateral_W: (2,) if given, the point is sought on the line
    through ``base_xy`` along it first (no move along the heading: a creeping base is
    not sent back), the nearest one otherwise."""
    tri = [np.asarray(contact_W)[j, :2] for j in range(4) if j != leg]
    a, b, d = tri
    la, lb, ld = np.linalg.norm(b - d), np.linalg.norm(a - d), np.linalg.norm(a - b)
    inc = (la * a + lb * b + ld * d) / (la + lb + ld)

    def inside(p: np.ndarray) -> float:  # distance to the nearest edge, < 0 outside
        out = np.inf
        for u, w in ((a, b), (b, d), (d, a)):
            e = w - u
            nrm = np.array([-e[1], e[0]]) / np.linalg.norm(e)
            if nrm @ (inc - u) < 0.0:
                nrm = -nrm
            out = min(out, float(nrm @ (p - u)))
        return out

    want = min(margin_m, 0.8 * inside(inc))
    base_xy = np.asarray(base_xy, dtype=float)
    if inside(base_xy) >= want:
        return base_xy
    if lateral_W is not None:
        lat = np.asarray(lateral_W, dtype=float) / np.linalg.norm(lateral_W)
        for off in sorted(np.linspace(-0.3, 0.3, 241), key=abs):
            if inside(base_xy + off * lat) >= want:
                return base_xy + off * lat
    # The nearest point of the triangle shrunk by ``want``: on one of its edges or at one
    # of its corners (each the start projected onto an edge's inward-shifted line).
    best, best_d = inc, float(np.linalg.norm(inc - base_xy))
    for u, w in ((a, b), (b, d), (d, a)):
        e = w - u
        nrm = np.array([-e[1], e[0]]) / np.linalg.norm(e)
        if nrm @ (inc - u) < 0.0:
            nrm = -nrm
        u2 = u + want * nrm
        t = float((base_xy - u2) @ e / (e @ e))
        for q in (u2 + min(max(t, 0.0), 1.0) * e, u2 + t * e):
            if inside(q) >= want - 1e-9 and np.linalg.norm(q - base_xy) < best_d:
                best, best_d = q, float(np.linalg.norm(q - base_xy))
    for lam in np.linspace(0.0, 1.0, 41):  # the corners of the shrunk triangle, roughly
        q = inc + lam * (np.array([a, b, d]) - inc)
        for qq in q:
            if inside(qq) >= want - 1e-9 and np.linalg.norm(qq - base_xy) < best_d:
                best, best_d = qq, float(np.linalg.norm(qq - base_xy))
    return best


def _time_to_liftoff(mpc, t_s: float) -> np.ndarray:  # noqa: ANN001 - planner.mpc.MpcPlan
    """(4,) time [s] from t_s to each leg's next planned lift-off in an MPC plan (inf: none
    in its horizon; 0 for a leg planned in the air)."""
    c = np.asarray(mpc.contact, dtype=bool)
    times = mpc.t0_s + mpc.dt_s * np.arange(c.shape[0])
    out = np.full(4, np.inf)
    for i in range(4):
        up = np.flatnonzero(~c[:, i] & (times > t_s - mpc.dt_s))
        if up.size:
            out[i] = max(float(times[up[0]] - t_s), 0.0)
    return out


def _smooth(x: float) -> float:
    """Smoothstep of x clipped to [0, 1]: 0 -> 0, 1 -> 1, zero slope at both ends."""
    x = min(max(float(x), 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def _follow_terrain(plan: PlanState, terrain_height_m: float, rate: float) -> PlanState:
    """The plan frame's height relaxed towards the terrain height under the base [m] by
    the fraction ``rate`` (dt / tau, at most 1) of the gap: first order."""
    pos = plan.pos_W.copy()
    pos[2] += min(rate, 1.0) * (float(terrain_height_m) - pos[2])
    return dataclasses.replace(plan, pos_W=pos)
