"""An idle clocked node: takes part in the lockstep clock and does nothing else.

Used to measure what each participant costs the clock (``make bench``) and how
late outputs are counted (``idle_work_ms`` of busy work per tick).
"""

from __future__ import annotations

import time

from rwlink.keys import key
from rwlink.messages import SensorFrame, TickAck
from rwlink.node_context import NodeContext
from rwlink.participant import ClockedNode
from rwlink.session import NodeIO


def run(ctx: NodeContext) -> None:
    assert ctx.schedule is not None
    work_s = float(ctx.mission.get("idle_work_ms", 0.0)) / 1e3

    def step(msg: SensorFrame, due: int) -> TickAck:
        # A stand-in workload: burns wall time like a real computation would.
        t_end = time.perf_counter() + work_s
        while time.perf_counter() < t_end:
            pass
        return TickAck(due, msg.tick)

    with NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node) as io:
        node = ClockedNode(io, ctx.mode, ctx.schedule, ctx.tick_s,
                           key(ctx.run_id, "world", "plant", "sensors"), SensorFrame, "ack", step)
        io.serve_stats(node.summary)
        node.run()
