"""Process shell of the whole-body MPC on the LPC: LocomotionState in, MpcPlanMsg out.

The planner is a node of the common interface (``rwlink.nodes``): :class:`PlannerNode`
is its core, stepped by the same shell as any node named in a mission file. It is
clocked on the loop's published states: it plans at ticks k with k % period == 0 from
the state of tick k, and its plan is due at k + latency (the loop uses it from there;
in lockstep it waits for it). The computation is ``planner.core.PlannerCore`` (the
reference integrated from the velocity command the loop had in force at k, the
contact sequence from the gait library or from the kinematic leg utilities).
"""

from __future__ import annotations

from typing import Any

from controller.config import ControllerConfig
from motion.plan_message import to_message
from planner.config import PlannerConfig
from planner.core import PlannerCore
from rwlink.clock import Schedule
from rwlink.config import from_dict
from rwlink.messages import MpcPlanMsg
from rwlink.node_context import NodeContext
from rwlink.nodes import Inputs, NodeSetup, Ports, Subscription, serve

#: The thesis' prediction-error horizon (eq. 5.8), s.
PREDICTION_HORIZON_S = 0.8
#: The planner's wiring: the loop's states in, plans out.
PORTS = Ports(Subscription("state", "lpc/controller/state", "LocomotionState"),
              publishes={"plan": "MpcPlanMsg"})


class PlannerNode:
    """The planner's node core: ``step`` plans from the clock's LocomotionState and
    returns the plan due at ``inputs.due_tick``. ``setup.config``: the PlannerConfig (the
    mission's ``planner`` section); the command's rate limits come from the loop's section
    (``controller.locomotion.limits``), which the plan frame shares."""

    Config = PlannerConfig

    def __init__(self, setup: NodeSetup[PlannerConfig]) -> None:
        self.cfg = setup.config or PlannerConfig()
        ctl = from_dict(ControllerConfig, setup.mission.get("controller"), "$.controller")
        self.core = PlannerCore(self.cfg, ctl.locomotion.limits, setup.tick_s)
        self.timer = setup.timer

    def step(self, inputs: Inputs) -> dict[str, MpcPlanMsg]:
        t0 = self.timer() if self.timer is not None else 0.0
        plan = self.core.plan(inputs.clock_message)
        solve_ms = (self.timer() - t0) * 1e3 if self.timer is not None else 0.0
        return {"plan": to_message(plan, inputs.due_tick, inputs.tick, solve_ms)}

    def summary(self) -> dict[str, Any]:
        c = self.core
        return {"plans": c.plans, "rejected_plans": c.rejected, "statuses": dict(c.statuses),
                "gait": self.cfg.gait, "prediction_horizon_s": PREDICTION_HORIZON_S}


def run(ctx: NodeContext) -> None:
    cfg = from_dict(PlannerConfig, ctx.mission.get("planner"), "$.planner")
    serve(ctx, PlannerNode, PORTS, config=cfg,
          schedule=Schedule(cfg.period_ticks, cfg.latency_ticks))


__all__ = ["PORTS", "PREDICTION_HORIZON_S", "PlannerNode", "run"]
