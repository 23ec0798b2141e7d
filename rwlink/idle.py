"""An idle clocked node: takes part in the lockstep clock and does nothing else.

Used to measure what each participant costs the clock (``make bench``).
"""

from __future__ import annotations

from rwlink.keys import key
from rwlink.messages import SensorFrame, TickAck
from rwlink.node_context import NodeContext
from rwlink.participant import ClockedNode
from rwlink.session import NodeIO


def run(ctx: NodeContext) -> None:
    assert ctx.schedule is not None
    with NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node) as io:
        node = ClockedNode(io, ctx.mode, ctx.schedule, ctx.tick_s,
                           key(ctx.run_id, "world", "plant", "sensors"), SensorFrame, "ack",
                           lambda msg, due: TickAck(due, msg.tick))
        io.serve_stats(node.summary)
        node.run()
