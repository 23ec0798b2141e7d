"""An idle clocked node: takes part in the lockstep clock and does nothing else.

Used to measure what each participant costs the clock (``make bench``) and how
late outputs are counted (``idle_work_ms`` of busy work per tick). A node of the
common interface (``rwlink.nodes``) with no publication of its own: its shell
acknowledges each step to the plant.
"""

from __future__ import annotations

import time

from rwlink.node_context import NodeContext
from rwlink.nodes import Inputs, NodeSetup, Ports, Subscription, serve

PORTS = Ports(Subscription("sensors", "world/plant/sensors", "SensorFrame"))


class IdleNode:
    """Burns ``idle_work_ms`` (the mission's) of wall time per step, publishes nothing."""

    def __init__(self, setup: NodeSetup) -> None:
        self.work_s = float(setup.mission.get("idle_work_ms", 0.0)) / 1e3

    def step(self, inputs: Inputs) -> None:
        # A stand-in workload: burns wall time like a real computation would.
        t_end = time.perf_counter() + self.work_s
        while time.perf_counter() < t_end:
            pass


def run(ctx: NodeContext) -> None:
    serve(ctx, IdleNode, PORTS)
