"""Process shell of the impedance controller: sensors in, joint commands out."""

from __future__ import annotations

import numpy as np

from controller.impedance import ImpedanceController, ImpedanceGains
from robot_sim.description import load_description
from rwlink.config import from_dict
from rwlink.keys import key
from rwlink.messages import JointCommand, SensorFrame
from rwlink.node_context import NodeContext
from rwlink.participant import ClockedNode
from rwlink.session import NodeIO


def run(ctx: NodeContext) -> None:
    assert ctx.schedule is not None, "the controller is a clocked node"
    gains = from_dict(ImpedanceGains, ctx.mission.get("controller", {}).get("gains"),
                      "$.controller.gains")
    core = ImpedanceController(load_description(), gains)

    def step(msg: SensorFrame, due_tick: int) -> JointCommand:
        out = core.step(np.asarray(msg.joint_pos_rad))
        return JointCommand(due_tick, msg.tick, out.q_des.tolist(), out.dq_des.tolist(),
                            out.tau_ff.tolist(), out.kp.tolist(), out.kd.tolist())

    with NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node) as io:
        node = ClockedNode(io, ctx.mode, ctx.schedule, ctx.tick_s,
                           key(ctx.run_id, "world", "plant", "sensors"), SensorFrame,
                           "joint_command", step)
        io.serve_stats(node.summary)
        node.run()
