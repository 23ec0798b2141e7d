"""Process shell of the locomotion loop with ideal actuators: sensors in, joint commands out.

The same :class:`controller.locomotion_core.LocomotionCore` as through CAN (EKF, then
the impedance hold or the WBC), fed from the plant's SensorFrame instead of drives.
"""

from __future__ import annotations

import time

import numpy as np

from controller.loop_shell import (
    CoreStats,
    PlanInbox,
    TeleopInbox,
    core_from_mission,
    plan_schedule,
    state_message,
)
from rwlink.keys import key
from rwlink.messages import JointCommand, SensorFrame
from rwlink.node_context import NodeContext
from rwlink.nodes import KEEP_FOR_RECOVERY
from rwlink.participant import ClockedNode
from rwlink.session import NodeIO


def run(ctx: NodeContext) -> None:
    assert ctx.schedule is not None, "the controller is a clocked node"
    core, cfg = core_from_mission(ctx.mission)
    dt = ctx.tick_s * ctx.schedule.period_ticks
    parts = CoreStats(core)

    with NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node) as io:
        teleop = TeleopInbox(io, ctx.run_id, cfg.teleop_timeout_s)
        publish_state = io.publisher("state", keep=KEEP_FOR_RECOVERY)  # nodes clocked on it
        plans = PlanInbox(io, ctx.run_id, plan_schedule(ctx.params), ctx.mode == "lockstep",
                          publish_state)

        def step(msg: SensorFrame, due_tick: int) -> JointCommand:
            core.use_plan(plans.plan_for(
                msg.tick, io.stop_requested.is_set,
                lambda k: io.heartbeat("waiting", k, msg.sim_time_s, "MPC plan")))
            t0 = time.perf_counter()
            out = core.step(msg.sim_time_s, dt, np.asarray(msg.imu_accel_mps2),
                            np.asarray(msg.imu_gyro_radps), np.asarray(msg.joint_pos_rad),
                            np.asarray(msg.joint_vel_radps), np.asarray(msg.joint_tau_nm),
                            teleop.current())
            parts.add(msg.sim_time_s)
            if msg.tick % cfg.state_every_ticks == 0:
                state = state_message(out, msg.tick, msg.sim_time_s, core.unusable_steps,
                                      (time.perf_counter() - t0) * 1e3,
                                      *((msg.joint_pos_rad, msg.joint_vel_radps)
                                        if plans.enabled else ()))
                plans.sent_state(state)
                publish_state(state)
            return JointCommand(due_tick, msg.tick, out.q_des.tolist(), out.dq_des.tolist(),
                                out.tau_ff.tolist(), out.kp.tolist(), out.kd.tolist())

        node = ClockedNode(io, ctx.mode, ctx.schedule, ctx.tick_s,
                           key(ctx.run_id, "world", "plant", "sensors"), SensorFrame,
                           "joint_command", step)

        def stats() -> dict:
            s = node.summary()  # the whole step, as the clock sees it
            s.update(parts.controller(ctx.tick_s))
            s["teleop_commands"] = teleop.received
            s.update(plans_received=plans.received, plans_tracked=core.plans_tracked,
                     stale_plan_ticks=core.stale_plan_ticks, plan_waits=plans.waits)
            s["also"] = {"estimator": parts.estimator(ctx.tick_s)}
            return s

        io.serve_stats(stats)
        node.run()

