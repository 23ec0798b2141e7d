"""Process shell of the whole-body MPC on the LPC: LocomotionState in, MpcPlanMsg out.

Clocked on the loop's published states: it plans at ticks k with k % period == 0
from the state of tick k, and its plan is due at k + latency (the loop uses it from
there; in lockstep it waits for it). The reference is integrated from the velocity
command the loop had in force at k; the contact sequence comes from the gait library
or from the kinematic leg utilities.
"""

from __future__ import annotations

import math
import time

import numpy as np

from controller.gait import ContactScheduler, gait_by_name
from controller.plan_tracking import PlanTracker, anchored_plan_frame
from controller.wbc import DriveLimits, PlanState, VelocityCommand
from mission.config import ControllerConfig, PlannerConfig
from planner.mpc import MpcParams, WholeBodyMpc, reference_from_command
from planner.mpc.plan import OK_STATUSES
from planner.plan_message import to_message
from robot_sim.description import load_description, pin_model, rot_from_wxyz
from robot_sim.description.conventions import rot_from_q_pin
from rwlink.clock import Schedule
from rwlink.config import from_dict
from rwlink.keys import key
from rwlink.messages import LocomotionState, MpcPlanMsg
from rwlink.node_context import NodeContext
from rwlink.participant import ClockedNode
from rwlink.session import NodeIO

#: The thesis' prediction-error horizon (eq. 5.8), s.
PREDICTION_HORIZON_S = 0.8


class PlannerCore:
    """The MPC with its plan frame and contact sequence source (pure; time comes in)."""

    def __init__(self, cfg: PlannerConfig, limits: DriveLimits, tick_s: float = 0.0025) -> None:
        self.cfg, self.limits, self.tick_s = cfg, limits, tick_s
        self.desc = load_description()
        self.mpc = WholeBodyMpc(MpcParams())
        self.tracker = PlanTracker(self.desc, pin_model(self.desc.wheel))
        self.scheduler: ContactScheduler | None = None
        self.generator = None
        self.speed = 0.0
        self.yaw_rate = 0.0
        self.plans = 0
        self.statuses: dict[str, int] = {}

    @property
    def rejected(self) -> int:
        """Solves whose plan was not accepted (the previous safe plan went out instead)."""
        return sum(n for s, n in self.statuses.items() if s not in OK_STATUSES)

    def _contacts(self, t_s: float, q: np.ndarray, cmd: tuple[float, float]) -> np.ndarray:
        p = self.mpc.params
        if self.cfg.gait != "generated":
            if self.scheduler is None:
                self.scheduler = ContactScheduler(gait_by_name(self.cfg.gait), t_s)
            return self.scheduler.horizon(t_s, p.horizon_s, p.dt_s)
        if self.generator is None:
            self.generator = GeneratedContacts(self.desc)
        return self.generator.sequence(t_s, q, cmd, self.mpc.N, p.dt_s)

    def plan(self, msg: LocomotionState):  # noqa: ANN201 - planner.mpc.MpcPlan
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
        ref = reference_from_command(ps, VelocityCommand(*cmd), self.mpc.model.const,
                                     self.mpc.N, p.dt_s, msg.sim_time_s, msg.terrain_normal,
                                     self.limits)
        if msg.mode == "wbc":
            contact = self._contacts(msg.sim_time_s, q, cmd)
        else:  # the loop still stands (or fell back): plan with all wheels down; the gait
            contact = np.ones((self.mpc.N, 4), dtype=bool)  # starts with the WBC
        plan = self.mpc.solve(x0, msg.sim_time_s, ref, contact, msg.terrain_normal)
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
        from robot_sim.description import pin_model

        self.desc = desc
        self.gen = GaitGenerator()
        self.model = pin_model(desc.wheel)
        self.data = self.model.createData()

    def sequence(self, t_s: float, q: np.ndarray, cmd: tuple[float, float], n: int,
                 dt_s: float) -> np.ndarray:
        import pinocchio as pin

        from planner.gait_generation import plan_frame_offsets
        from robot_sim.description import wheel_contacts_pin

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


def run(ctx: NodeContext) -> None:
    cfg = from_dict(PlannerConfig, ctx.mission.get("planner"), "$.planner")
    ctl = from_dict(ControllerConfig, ctx.mission.get("controller"), "$.controller")
    core = PlannerCore(cfg, ctl.locomotion.limits, ctx.tick_s)
    schedule = ctx.schedule or Schedule(cfg.period_ticks, cfg.latency_ticks)
    with NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node) as io:
        def step(msg: LocomotionState, due_tick: int) -> MpcPlanMsg:
            t0 = time.perf_counter()
            plan = core.plan(msg)
            return to_message(plan, due_tick, msg.tick, (time.perf_counter() - t0) * 1e3)

        node = ClockedNode(io, ctx.mode, schedule, ctx.tick_s,
                           key(ctx.run_id, "lpc", "controller", "state"), LocomotionState,
                           "plan", step)

        def stats() -> dict:
            s = node.summary()
            s.update(plans=core.plans, rejected_plans=core.rejected, statuses=core.statuses,
                     gait=cfg.gait, prediction_horizon_s=PREDICTION_HORIZON_S)
            return s

        io.serve_stats(stats)
        node.run()


__all__ = ["GeneratedContacts", "PlannerCore", "run"]
