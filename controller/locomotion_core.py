"""The 400 Hz locomotion loop's computation, shared by both actuator paths.

Per tick: the EKF (``estimator``) turns the IMU sample and the drives' joint states
into a base state; the velocity command in force (the mission's script, or a fresh
teleop command) advances the plan frame; the contact scheduler says which legs are
on the ground; the hierarchical WBC turns that into joint torques, sent as
feed-forward with low joint gains. While a tracked MPC plan steps a leg (the
planner's step reflex), ``controller.step_hold`` shapes its reference: the base held,
the swing raised over the riser. Pure: no clock, no I/O; the process shells
(``node.py`` for ideal actuators, ``locomotion_node.py`` through CAN) feed it.

Modes: ``stand`` for the first ``stand_s`` (the joint impedance hold while the
filter settles), then ``wbc``; a WBC step that is not usable (failed, invalid
input, infeasible priority 1) is replaced by the impedance hold for that tick, and
``max_consecutive_failures`` in a row latch ``fallback`` for the rest of the run.

A user's controller (``controller.plugin``) takes the place of all of this after the
estimator, from the first tick (mode ``user``), with the impedance hold as its safe path
the same way; a user's estimator takes the EKF's place.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controller.command_profile import CommandProfile
from controller.config import ImpedanceGains, LocomotionParams
from controller.impedance import ImpedanceController
from controller.plugin import Controller, ControllerInputs, usable_command
from controller.safety import SafetyParams, SafetyPolicy
from controller.step_hold import StepHold
from controller.wbc import StanceGeometry, WbcInput, WbcParams, WholeBodyController, drive_reference
from controller.wbc.dynamics import cross_rows
from controller.wbc.references import WbcReference
from estimator import EstimatorOutput, StateEstimator
from estimator.imu_watchdog import ImuWatchdog
from estimator.params import EstimatorParams
from motion.gait import ContactScheduler, gait_by_name, swing_height
from motion.plan_frame import PlanState, VelocityCommand
from robot_model.robot import RobotDescription, pin_model
from robot_model.so3 import rot_from_wxyz

#: WBC statuses whose torques may be sent (see WbcCommand): "infeasible" torques are
#: the best effort clipped to the limits, which beats switching controllers mid-motion
#: (on the 0.20 m step down, falling back to the impedance hold makes the robot fall).
USABLE = ("ok", "degraded", "infeasible")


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
        controller: a user's controller in place of the impedance hold and the WBC
            (``controller.plugin``; ``use_wbc`` is then ignored).
        estimator: a user's estimator in place of the EKF (the EKF's interface).
    """

    def __init__(self, desc: RobotDescription, gains: ImpedanceGains,
                 profile: CommandProfile | None = None,
                 params: LocomotionParams | None = None, wbc: WbcParams | None = None,
                 start: StartPose2D | None = None, use_wbc: bool = True,
                 timer: Callable[[], float] | None = None, controller: Controller | None = None,
                 estimator=None) -> None:  # noqa: ANN001 - the EKF's interface
        self.desc = desc
        self.params = params or LocomotionParams()
        self.profile = profile or CommandProfile()
        self.start = start or StartPose2D()
        self.user = controller
        self.use_wbc = use_wbc and controller is None
        self.hold = ImpedanceController(desc, gains)
        if estimator is None:
            est_params = None
            if self.params.step_normal:  # the filter holds its normal across a whole step-up
                est_params = EstimatorParams.from_imu()
                est_params = dataclasses.replace(est_params, terrain=dataclasses.replace(
                    est_params.terrain, step_timeout_s=self.params.step_hold_s))
            estimator = StateEstimator(est_params, desc=desc)
        self.estimator = estimator
        #: What runs, for the statistics: "wbc", "impedance" or the user class' reference;
        #: "ekf" or the user estimator's.
        self.controller_type = (_reference(controller) if controller is not None
                                else "wbc" if self.use_wbc else "impedance")
        self.estimator_type = ("ekf" if isinstance(estimator, StateEstimator)
                               else _reference(estimator))
        self.wbc = WholeBodyController(wbc, desc) if self.use_wbc else None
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
        self._step_n: np.ndarray | None = None  # terrain normal held across a step, W
        self.step_hold = StepHold(self.params, self.geometry, desc.wheel.radius_m)
        self.timer = timer
        self.last_ms = (0.0, 0.0)
        self.safety = SafetyPolicy(SafetyParams())
        self.imu_watchdog = ImuWatchdog()

    @property
    def stalls(self) -> int:
        """Ticks on which a grounded wheel was judged stalled (stall_brake)."""
        return self.step_hold.stalls

    def use_plan(self, plan) -> None:  # noqa: ANN001 - motion.plan.MpcPlan | None
        """The newest whole-body MPC plan (None: drive on the loop's own references)."""
        if plan is not None and self._tracker is None:
            from controller.plan_tracking import PlanTracker

            self._tracker = PlanTracker(self.desc, pin_model(self.desc.wheel))
            self.step_hold.tracker = self._tracker
        if plan is not None and plan is not self._mpc_plan:
            self.plans_tracked += 1
        self._mpc_plan = plan

    def step(self, t_s: float, dt_s: float, accel: np.ndarray | None, gyro: np.ndarray | None,
             q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
             teleop: tuple[float, float] | None = None, master=None) -> LocomotionOutput:  # noqa: ANN001
        """One tick. accel, gyro (3,) IMU frame (None/NaN: dropped sample); q, dq, tau (16,)
        from the drives; teleop: a fresh live command (forward m/s, yaw rate rad/s);
        master: the drive master (controller.drive_master.DriveMaster) whose health the
        safety policy watches (None: ideal actuators)."""
        q = np.asarray(q, dtype=float)
        clock = self.timer or (lambda: 0.0)
        t0 = clock()
        imu = self.imu_watchdog.update(accel, gyro)
        self.safety.observe(t_s, master, imu)
        if imu is not None and self._initialized:  # the filter is not fed a bad IMU
            accel = gyro = None
        if not self._initialized:
            s = self.start
            est = self.estimator.initialize(q, accel, (s.x_m, s.y_m), s.yaw_rad, 0.0, t_s)
            self._initialized = True
        else:
            est = self.estimator.step(t_s, dt_s, accel, gyro, q, dq, tau)
        t1 = clock()
        if self.params.step_normal:
            # Straddling a step: the terrain normal from before it. The plane through both
            # levels' contact points is tilted (20 deg with a front wheel on a 0.20 m step),
            # and a base that follows it pitches and rolls off the step. Held until the
            # plane is back within 3 deg of it: stepping up leg by leg takes longer than
            # the estimator's own step_timeout_s.
            if est.step_normal is not None and self._step_n is None:  # the first one: a
                self._step_n = est.step_normal  # later step's is taken on the tilted plane
            if self._step_n is not None:
                if est.step_normal is None and float(est.terrain_normal @ self._step_n) > _COS_3DEG:
                    self._step_n = None
                else:
                    est = dataclasses.replace(est, terrain_normal=self._step_n)
        try:
            if self.user is not None:
                return self._user_control(t_s, dt_s, q, dq, tau, est, teleop)
            return self._control(t_s, dt_s, q, dq, est, teleop)
        finally:
            self.last_ms = ((t1 - t0) * 1e3, (clock() - t1) * 1e3)

    def _control(self, t_s: float, dt_s: float, q: np.ndarray, dq: np.ndarray,
                 est: EstimatorOutput, teleop: tuple[float, float] | None) -> LocomotionOutput:
        command = teleop if teleop is not None else self.profile.at(t_s)
        reaction = self.safety.reaction
        if reaction in ("stop", "safe_stop"):
            command = (0.0, 0.0)
            if reaction == "safe_stop" and (
                    self.mode == "safe_hold" or not self.use_wbc
                    or float(np.linalg.norm(est.base_linvel_mps[:2]))
                    < self.safety.params.hold_below_mps):
                return self._safe_hold(q, est, command)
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
        held = np.zeros(4, dtype=bool)  # ground legs the step hold holds (see below)
        if mpc is not None and 0.0 <= t_s - mpc.t0_s <= self.params.plan_stale_s:
            own = ref
            ref, planned = self._tracker.reference(mpc, t_s, normal, qp, vp, est.contact)
            ref = self.step_hold.apply(own, ref, planned, mpc, t_s, dt_s, dq, est, qp, vp, normal)
            held = self.step_hold.held_ground
        else:
            if mpc is not None:
                self.stale_plan_ticks += 1  # drive on the loop's own references meanwhile
            ref = self._ground_under_base(ref, qp, vp)
        # A leg planned on the ground that the estimator feels in the air (a wheel over
        # an edge) is treated as swinging: no rolling constraint, no force asked of it.
        contact = planned & np.asarray(est.contact, dtype=bool)
        # A held ground leg (step_hold) felt in the air reaches only held_reach_depth_m
        # below its held place: it stood there on the ground, no edge it went over. (A
        # hind wheel unloaded as the robot rolls back off the riser flickers; driven
        # reach_depth_m into the ground, it kicks the base up and all four wheels leave
        # the ground.)
        depth = np.where(held, self.params.held_reach_depth_m, self.params.reach_depth_m)
        ref = self._with_reach(ref, planned & ~contact, normal, depth)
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

    def _user_control(self, t_s: float, dt_s: float, q: np.ndarray, dq: np.ndarray,
                      tau: np.ndarray, est: EstimatorOutput,
                      teleop: tuple[float, float] | None) -> LocomotionOutput:
        command = teleop if teleop is not None else self.profile.at(t_s)
        # The safety policy stands above any controller: a user's one included.
        reaction = self.safety.reaction
        if reaction in ("stop", "safe_stop"):
            command = (0.0, 0.0)
            if reaction == "safe_stop":
                return self._safe_hold(q, est, command)
        if self.mode == "fallback":
            return self._hold(q, est, command, "fallback")
        out = usable_command(self.user.step(ControllerInputs(
            t_s, dt_s, est, q, np.asarray(dq, dtype=float), np.asarray(tau, dtype=float),
            command)))
        if out is None:
            self.unusable_steps += 1
            self.consecutive_failures += 1
            if self.consecutive_failures >= self.params.max_consecutive_failures:
                self.mode = "fallback"
            return self._hold(q, est, command, "fallback")
        self.consecutive_failures = 0
        self.mode = "user"
        return LocomotionOutput(out.q_des, out.dq_des, out.tau_ff, out.kp, out.kd, "user", est,
                                command, None, np.ones(4, dtype=bool), "")

    def _hold(self, q: np.ndarray, est: EstimatorOutput, command: tuple[float, float],
              mode: str) -> LocomotionOutput:
        o = self.hold.step(q)
        return LocomotionOutput(o.q_des, o.dq_des, o.tau_ff, o.kp, o.kd, mode, est, command,
                                None, np.ones(4, dtype=bool), "")

    def _safe_hold(self, q: np.ndarray, est: EstimatorOutput,
                   command: tuple[float, float]) -> LocomotionOutput:
        """The safe stop's hold: the legs' posture held, the wheels damped (kp 0, never
        locked)."""
        self.mode = "safe_hold"
        o = self.hold.step(q)
        kp, kd, q_des = o.kp.copy(), o.kd.copy(), o.q_des.copy()
        kp[3::4] = 0.0
        kd[3::4] = self.safety.params.wheel_damping_nms
        q_des[3::4] = q[3::4]
        dq_des = np.zeros_like(o.dq_des)
        return LocomotionOutput(q_des, dq_des, o.tau_ff, kp, kd, "safe_hold", est, command,
                                None, np.ones(4, dtype=bool), "")

    def _with_reach(self, ref: WbcReference, lost: np.ndarray, normal: np.ndarray,
                    depth_m: np.ndarray) -> WbcReference:
        """Legs that lost the ground they were planned on reach for it (blind step down),
        each to its depth_m (4,) [m] below its reference."""
        if not lost.any():
            return ref
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        p = self.params
        pos, vel, acc = ref.wheel_pos_W.copy(), ref.wheel_vel_W.copy(), ref.wheel_acc_W.copy()
        pos[lost] -= depth_m[lost, None] * n
        vel[lost] -= p.reach_speed_mps * n
        acc[lost] = 0.0
        return dataclasses.replace(ref, wheel_pos_W=pos, wheel_vel_W=vel, wheel_acc_W=acc)

    def _ground_under_base(self, ref: WbcReference, qp: np.ndarray,
                           vp: np.ndarray) -> WbcReference:
        """Ground legs' rolling-direction references at their nominal place under the
        actual base (leg posture), not under the plan: the base tracks the plan; a
        wheel held back (an unseen bump, rolling drag at 4 m/s) is then pushed on by its
        leg instead of the leg stretching until its knee straightens (under the plan,
        the front knees stood at -18 deg instead of -48 deg at 4 m/s through CAN)."""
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


def _reference(obj: object) -> str:
    cls = type(obj)
    return f"{cls.__module__}:{cls.__qualname__}"


def _follow_terrain(plan: PlanState, terrain_height_m: float, rate: float) -> PlanState:
    """The plan frame's height relaxed towards the terrain height under the base [m] by
    the fraction ``rate`` (dt / tau, at most 1) of the gap: first order."""
    pos = plan.pos_W.copy()
    pos[2] += min(rate, 1.0) * (float(terrain_height_m) - pos[2])
    return dataclasses.replace(plan, pos_W=pos)
