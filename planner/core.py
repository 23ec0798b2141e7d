"""The planner's pure core: the whole-body MPC with its plan frame and its contact
sequence source (a gait of the library, with the blind step reflex, or the kinematic
leg utilities). ``plan(LocomotionState) -> MpcPlan``; no I/O, no wall clock: time comes
in with the state. The process shell is ``planner.node``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from controller.plan_tracking import PlanTracker, anchored_plan_frame
from controller.stall import wheel_rolling_speed
from motion.gait import ContactScheduler, gait_by_name, swing_height
from motion.plan import OK_STATUSES
from motion.plan_frame import DriveLimits, PlanState, VelocityCommand
from planner.config import PlannerConfig
from planner.gait_generation import plan_frame_offsets
from planner.mpc import WholeBodyMpc, reference_from_command
from planner.step_reflex import StepReflex
from robot_model.conventions import rot_from_q_pin
from robot_model.robot import load_description, pin_model
from robot_model.so3 import rot_from_wxyz
from rwlink.messages import LocomotionState


class PlannerCore:
    """The MPC with its plan frame and contact sequence source (pure; time comes in)."""

    def __init__(self, cfg: PlannerConfig, limits: DriveLimits, tick_s: float = 0.0025) -> None:
        self.cfg, self.limits, self.tick_s = cfg, limits, tick_s
        self.desc = load_description()
        # The blind step reflex (planner.step_reflex, mission key planner.step_reflex):
        # with it the MPC may iterate on when one real-time iteration leaves a large defect.
        self.reflex = StepReflex(cfg.step_reflex_params) if cfg.step_reflex else None
        params = cfg.mpc
        if self.reflex is not None:
            params = dataclasses.replace(params, solver=dataclasses.replace(
                params.solver, defect_iterations=self.reflex.params.defect_iterations))
        self.mpc = WholeBodyMpc(params)
        self.tracker = PlanTracker(self.desc, pin_model(self.desc.wheel))
        self.scheduler: ContactScheduler | None = None
        self._ground_h = np.full(4, np.nan)  # normal height of each wheel's last ground [m]
        self._swing_elapsed = None
        self._swing_error = None
        # While the base waits for a held-back wheel, its forward velocity is tracked
        # brake_weight_scale times stiffer (with the nominal weight the plan kept the
        # 1 m/s it had over its first interval at every solve).
        self._brake_scale = np.ones(24)
        if self.reflex is not None:
            self._brake_scale[9] = self.reflex.params.brake_weight_scale
        self.generator = None
        self.speed = 0.0
        self.yaw_rate = 0.0
        self.plans = 0
        self.statuses: dict[str, int] = {}

    @property
    def rejected(self) -> int:
        """Solves whose plan was not accepted (the previous safe plan went out instead)."""
        return sum(n for s, n in self.statuses.items() if s not in OK_STATUSES)

    def _contacts(self, t_s: float, q: np.ndarray, v: np.ndarray, yaw: float, felt: np.ndarray,
                  normal: np.ndarray, cmd: tuple[float, float],
                  force: np.ndarray | None = None) -> np.ndarray:
        p = self.mpc.params
        if self.cfg.gait != "generated":
            if self.scheduler is None:
                self.scheduler = ContactScheduler(gait_by_name(self.cfg.gait), t_s)
            if self.reflex is not None:
                self._step_reflex(t_s, q, v, yaw, felt, normal, force)
            return self.scheduler.horizon(t_s, p.horizon_s, p.dt_s)
        if self.generator is None:
            self.generator = GeneratedContacts(self.desc)
        return self.generator.sequence(t_s, q, cmd, self.mpc.N, p.dt_s)

    def _step_reflex(self, t_s: float, q: np.ndarray, v: np.ndarray, yaw: float,
                     felt: np.ndarray, normal: np.ndarray, force: np.ndarray) -> None:
        """Legs whose wheel is held back (a riser) step one at a time (StepReflex.schedule);
        while stepping, the swings in progress (``_swing_state``)."""

        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        rolling = wheel_rolling_speed(v[6:], v[3:6], self.desc.wheel.radius_m)
        base_v = float(rot_from_q_pin(q) @ v[:3] @ heading)
        now = self.scheduler.at(t_s)
        grounded = np.asarray(felt, dtype=bool) & now.contact
        n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        h = heading - (heading @ n) * n
        h = h / np.linalg.norm(h)
        held = self.reflex.held_back(t_s, rolling, base_v, grounded, force, h, n)
        height = self.tracker.contact_points(q, n) @ n
        self.scheduler = self.reflex.schedule(self.scheduler, t_s, held,
                                              np.asarray(felt, dtype=bool), height, base_v)
        self._swing_state(t_s, grounded, height)

    def _swing_state(self, t_s: float, grounded: np.ndarray, h: np.ndarray) -> None:
        """Swings in progress at t_s: time since lift-off [s] and how far each wheel lies
        below its swing profile over the ground it left [m] (>= 0; NaN: not swinging);
        h (4,): the wheels' contact points along the terrain normal [m]."""
        self._ground_h = np.where(grounded, h, self._ground_h)
        plan = self.scheduler.at(t_s)
        dur = self.scheduler.segment_at(t_s).gait.swing_duration_s
        swinging = ~plan.contact
        apex = self.reflex.apex(t_s, self.mpc.params.swing_apex_m)
        if not self.reflex.stepping(t_s):  # the nominal swing profile, as before
            self._swing_elapsed = self._swing_error = None
            return
        self._swing_elapsed = np.where(swinging, plan.phase * dur, np.nan)
        want = np.array([swing_height(float(plan.phase[i]), float(dur[i]), float(apex[i])).pos_m
                         if swinging[i] else np.nan for i in range(4)])
        self._swing_error = np.where(swinging & np.isfinite(self._ground_h),
                                     np.maximum(want - (h - self._ground_h), 0.0), np.nan)

    def plan(self, msg: LocomotionState):  # noqa: ANN201 - motion.plan.MpcPlan
        w, x, y, z = msg.est_quat_wxyz
        joints = np.asarray(msg.joint_pos_rad if msg.joint_pos_rad is not None
                            else self.desc.q_stand_joints)
        dq = np.asarray(msg.joint_vel_radps if msg.joint_vel_radps is not None else np.zeros(16))
        q = np.concatenate([msg.est_pos_m, [x, y, z, w], joints])
        R = rot_from_wxyz(msg.est_quat_wxyz)
        v = np.concatenate([R.T @ np.asarray(msg.est_linvel_mps), msg.est_angvel_radps, dq])
        yaw = math.atan2(R[1, 0], R[0, 0])
        x0 = self.mpc.model.state_from_pin(q, v, yaw)
        # The plan frame starts under the estimated base at each solve (the loop drives on
        # velocity commands), on the ground under the wheels felt in contact (the EKF's
        # height drifts while trotting; the leg kinematics do not); speed and yaw rate
        # carry over, so the command's rate limits hold across solves.
        ps = PlanState(np.array([q[0], q[1], q[2] - self.desc.stand_base_height_m]), yaw,
                       self.speed, self.yaw_rate)
        ps = anchored_plan_frame(self.tracker, ps, q, np.asarray(msg.contact, dtype=bool),
                                 np.asarray(msg.terrain_normal))
        cmd = (msg.cmd_forward_mps, msg.cmd_yaw_rate_radps)
        p = self.mpc.params
        if msg.mode == "wbc":
            contact = self._contacts(msg.sim_time_s, q, v, yaw, np.asarray(msg.contact, dtype=bool),
                                     np.asarray(msg.terrain_normal), cmd,
                                     np.asarray(msg.contact_force_n, dtype=float).reshape(4, 3))
        else:  # the loop still stands (or fell back): plan with all wheels down; the gait
            contact = np.ones((self.mpc.N, 4), dtype=bool)  # starts with the WBC
        reflex = self.reflex if msg.mode == "wbc" else None
        cap = reflex.speed_cap(msg.sim_time_s) if reflex is not None else None
        if cap is not None:  # a wheel is held back: the base waits for it to step up
            ps = dataclasses.replace(ps, speed_mps=min(ps.speed_mps, cap))
            cmd = (min(cmd[0], cap), cmd[1])
        ref = reference_from_command(ps, VelocityCommand(*cmd), self.mpc.model.const,
                                     self.mpc.N, p.dt_s, msg.sim_time_s, msg.terrain_normal,
                                     self.limits)
        stepping = reflex is not None and reflex.stepping(msg.sim_time_s)
        apex = reflex.apex(msg.sim_time_s, p.swing_apex_m) if stepping else None
        plan = self.mpc.solve(x0, msg.sim_time_s, ref, contact, msg.terrain_normal,
                              swing_apex_m=apex,
                              swing_elapsed_s=self._swing_elapsed if stepping else None,
                              swing_height_error_m=self._swing_error if stepping else None,
                              state_weight_scale=self._brake_scale if cap is not None and stepping
                              else None)
        if stepping:  # the loop shapes its stepping swings from it
            plan = dataclasses.replace(plan, swing_apex_m=apex)
        # The reference's speed and yaw rate one planner period later carry over to the
        # next solve, so that the command's rate limits hold across solves.
        k = min(self.cfg.period_ticks * self.tick_s / p.dt_s, float(self.mpc.N))
        nodes = np.arange(self.mpc.N + 1)
        heading = np.stack([np.cos(ref.x[:, 2]), np.sin(ref.x[:, 2])], axis=1)  # ZYX: yaw
        self.speed = float(np.interp(k, nodes, np.sum(ref.x[:, 9:11] * heading, axis=1)))
        self.yaw_rate = float(np.interp(k, nodes, ref.x[:, 8]))
        self.plans += 1
        self.statuses[plan.status] = self.statuses.get(plan.status, 0) + 1
        return plan


class GeneratedContacts:
    """Contact sequences from the kinematic leg utilities (planner.gait_generation),
    resampled onto the MPC's grid."""

    def __init__(self, desc) -> None:  # noqa: ANN001
        from planner.gait_generation import GaitGenerator
        from robot_model.robot import pin_model

        self.desc = desc
        self.gen = GaitGenerator()
        self.model = pin_model(desc.wheel)
        self.data = self.model.createData()

    def sequence(self, t_s: float, q: np.ndarray, cmd: tuple[float, float], n: int,
                 dt_s: float) -> np.ndarray:
        import pinocchio as pin

        from robot_model.robot import wheel_contacts_pin

        pin.framesForwardKinematics(self.model, self.data, q)
        R = rot_from_q_pin(q)
        yaw = math.atan2(R[1, 0], R[0, 0])
        offsets = plan_frame_offsets(wheel_contacts_pin(self.model, self.data, self.desc),
                                     q[:3], yaw)
        d = self.gen.step(t_s, offsets, np.array([cmd[0], 0.0, cmd[1]]))
        seq = d.sequence
        times = t_s + dt_s * np.arange(n)
        idx = np.clip(np.searchsorted(seq.times_s, times + 1e-9) - 1, 0, len(seq.times_s) - 1)
        return np.asarray(seq.contact, dtype=bool)[idx]


__all__ = ["GeneratedContacts", "PlannerCore"]
