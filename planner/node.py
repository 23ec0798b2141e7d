"""Process shell of the whole-body MPC on the LPC: LocomotionState in, MpcPlanMsg out.

Clocked on the loop's published states: it plans at ticks k with k % period == 0
from the state of tick k, and its plan is due at k + latency (the loop uses it from
there; in lockstep it waits for it). The computation is ``planner.core.PlannerCore``
(the reference integrated from the velocity command the loop had in force at k, the
contact sequence from the gait library or from the kinematic leg utilities).
"""

from __future__ import annotations

import time

from controller.config import ControllerConfig
from motion.plan_message import to_message
from planner.config import PlannerConfig
from planner.core import PlannerCore
from rwlink.clock import Schedule
from rwlink.config import from_dict
from rwlink.keys import key
from rwlink.messages import LocomotionState, MpcPlanMsg
from rwlink.node_context import NodeContext
from rwlink.participant import ClockedNode
from rwlink.session import NodeIO

#: The thesis' prediction-error horizon (eq. 5.8), s.
PREDICTION_HORIZON_S = 0.8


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


__all__ = ["PREDICTION_HORIZON_S", "run"]
