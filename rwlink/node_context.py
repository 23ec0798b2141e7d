"""What a node receives from the launcher: everything it needs, nothing global."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rwlink.clock import Mode, Schedule
from rwlink.session import ZenohSettings


@dataclass(frozen=True)
class Participant:
    """A clocked output the plant must have before executing its due tick."""

    host: str
    node: str
    topic: str
    schema: str  # a name of rwlink.messages.SCHEMA_BY_NAME
    schedule: Schedule
    role: str = "ack"  # "command": its payload actuates the plant


@dataclass(frozen=True)
class NodeContext:
    """Launch-time facts of one node.

    ``mission`` is the resolved mission configuration as plain data; each node
    parses the part it owns with ``rwlink.config.from_dict``.
    """

    run_id: str
    run_dir: str
    node: str
    host: str
    mode: Mode
    tick_s: float
    duration_s: float
    seed: int
    zenoh: ZenohSettings
    mission: dict[str, Any]
    schedule: Schedule | None = None
    participants: tuple[Participant, ...] = field(default_factory=tuple)
    params: dict[str, Any] = field(default_factory=dict)

    def rng(self, stream: int = 0) -> np.random.Generator:
        """A generator of its own for this node (and stream), derived from the run seed."""
        return node_rng(self.seed, self.node, stream)


def node_rng(seed: int, node: str, stream: int = 0) -> np.random.Generator:
    """The generator node ``node`` (and stream) of a run with ``seed`` gets: the first 8
    bytes of the node's name salt the seed, so that every node draws its own numbers
    (and an in-process run draws the same ones as a launched run)."""
    salt = int.from_bytes(node.encode()[:8].ljust(8, b"\0"), "little")
    return np.random.default_rng([seed, salt, stream])
