"""The node interface: a pure core stepped on its clock, and the shell that wires it.

A node is a class (the built-in planner and idle node are written this way, and so is a
user's node named in a mission file)::

    class RollMonitor:
        Config = RollMonitorConfig               # optional: a frozen dataclass

        def __init__(self, setup: NodeSetup) -> None:
            self.cfg = setup.config              # the parsed Config (params of the mission)

        def step(self, inputs: Inputs) -> Mapping[str, msgspec.Struct] | None:
            state = inputs["state"]              # by subscription name
            ...
            return {"alarm": Alarm(...)}         # topic -> message; None or {}: nothing

        def summary(self) -> dict[str, Any]:     # optional: figures for report.json
            ...

``step`` is pure computation: time comes in with the inputs (``inputs.tick``,
``inputs.sim_time_s``), randomness from ``setup.rng()``; it never reads the wall clock
or does I/O. It runs at every tick k with ``k % period_ticks == 0`` on the message of
tick k of its *clock* subscription; its outputs are due at ``k + latency_ticks``
(``inputs.due_tick``). The node's other subscriptions are handed in as the newest
message received so far (None before the first): only the clock is synchronized.

The shell (:func:`serve`) wires the rest around it: a Zenoh session (``NodeIO``) with
the node's subscriptions and its declared publications only, the lockstep clock
(``ClockedNode``: in order, re-sending outputs the plant still waits for, recovering clock
inputs missed while it was restarted), heartbeats and liveliness for supervision, and
the ``stats`` queryable the report's ``nodes.<name>`` entry comes from. When the launch
makes the node a participant of the plant's clock it also acknowledges each step
(``ack``: TickAck), so that in lockstep the plant waits for it as for the built-in
nodes. A step (or the constructor) that raises is reported (heartbeat ``failed`` with
the error; the host process logs the traceback) and ends the node: supervision then acts
by its policy.

``docs/nodes.md`` lists the messages a node may read and write on each host.
"""

from __future__ import annotations

import importlib
import inspect
import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Generic, Protocol, TypeVar

import msgspec
import numpy as np

from rwlink import plugins
from rwlink.clock import Mode, Schedule
from rwlink.errors import ConfigError, NodeError
from rwlink.keys import RESERVED_TOPICS
from rwlink.messages import SCHEMA_BY_NAME, TickAck
from rwlink.node_context import NodeContext, node_rng
from rwlink.participant import ClockedNode
from rwlink.session import NodeIO

C = TypeVar("C")
#: How many recent messages a clock producer keeps for recovery (``NodeIO.publisher``).
KEEP_FOR_RECOVERY = 16


@dataclass(frozen=True)
class NodeSetup(Generic[C]):
    """What a node's core is built from: launch-time facts, no middleware.

    config: the node's parsed ``Config`` (None if it declares none). mission: the
    resolved mission as plain data. timer: a clock [s] the shell lends for profiling
    (e.g. a solve time in a message); it must never change a result.
    """

    node: str
    host: str
    mode: Mode
    tick_s: float
    schedule: Schedule
    seed: int
    config: C | None = None
    mission: Mapping[str, Any] = field(default_factory=dict)
    timer: Callable[[], float] | None = None

    def rng(self, stream: int = 0) -> np.random.Generator:
        """The node's own generator (and stream), derived from the run seed."""
        return node_rng(self.seed, self.node, stream)


@dataclass(frozen=True)
class Inputs:
    """One step's inputs: the clock message of tick ``tick`` and the newest of the others.

    messages: by subscription name; ``messages[clock]`` is the clock message, the others
    the newest received (None: none yet).
    """

    tick: int
    sim_time_s: float
    due_tick: int
    clock: str
    messages: Mapping[str, msgspec.Struct | None]

    def __getitem__(self, name: str) -> Any:
        try:
            return self.messages[name]
        except KeyError:
            raise KeyError(f"no subscription {name!r}; subscriptions: "
                           f"{', '.join(self.messages)}") from None

    @property
    def clock_message(self) -> Any:
        return self.messages[self.clock]


class NodeCore(Protocol):
    """What the shell steps (see the module doc)."""

    def step(self, inputs: Inputs) -> Mapping[str, msgspec.Struct] | None: ...


def resolve_schema(name: str) -> type[msgspec.Struct]:
    """A message schema by name: one of ``rwlink.messages`` (e.g. ``LocomotionState``) or
    ``package.module:Class``, a tagged, frozen msgspec Struct encoded as an array."""
    if name in SCHEMA_BY_NAME:
        return SCHEMA_BY_NAME[name]
    module, sep, attr = name.partition(":")
    if not sep:
        raise ConfigError(f"schema {name!r}: not a message of rwlink.messages ("
                          f"{', '.join(sorted(SCHEMA_BY_NAME))}) nor package.module:Class")
    try:
        obj = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as e:
        raise ConfigError(f"schema {name!r}: cannot load it ({e})") from None
    cfg = getattr(obj, "__struct_config__", None)
    if not (inspect.isclass(obj) and issubclass(obj, msgspec.Struct) and cfg is not None
            and cfg.tag is not None and cfg.array_like and cfg.frozen):
        raise ConfigError(f"schema {name!r}: a message is a msgspec.Struct with a tag, "
                          "array_like=True and frozen=True (a payload of another schema must "
                          "fail to decode, not be misread)")
    return obj


def is_clock_schema(schema: type) -> bool:
    """A schema a node can be clocked on: it carries ``tick`` and ``sim_time_s``."""
    fields = getattr(schema, "__struct_fields__", ())
    return "tick" in fields and "sim_time_s" in fields


@dataclass(frozen=True)
class Subscription:
    """One input: its name in ``Inputs``, its key below the run (``host/node/topic``) and
    its schema (a name for :func:`resolve_schema`)."""

    name: str
    key: str
    schema: str


@dataclass(frozen=True)
class Ports:
    """A node's wiring: its clock, its other subscriptions and its publications (topic ->
    schema name, below its own key). recover: fetch clock inputs missed (lockstep) from
    their producer, which keeps its last ``KEEP_FOR_RECOVERY`` messages."""

    clock: Subscription
    others: tuple[Subscription, ...] = ()
    publishes: Mapping[str, str] = field(default_factory=dict)
    recover: bool = False

    def to_params(self) -> dict[str, Any]:
        """The form the launch description carries in a node's params."""
        return {"clock": self.clock.name,
                "subscribes": {s.name: {"key": s.key, "schema": s.schema}
                               for s in (self.clock, *self.others)},
                "publishes": dict(self.publishes), "recover": self.recover}

    @staticmethod
    def from_params(params: Mapping[str, Any]) -> Ports:
        subs = [Subscription(n, v["key"], v["schema"]) for n, v in params["subscribes"].items()]
        clock = next(s for s in subs if s.name == params["clock"])
        return Ports(clock, tuple(s for s in subs if s is not clock),
                     dict(params.get("publishes") or {}), bool(params.get("recover", False)))


def plain_data(v: Any) -> Any:
    """JSON-ready data (numpy scalars and arrays to Python; NaN to None)."""
    if isinstance(v, Mapping):
        return {str(k): plain_data(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [plain_data(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def check_outputs(out: Any, publishes: Mapping[str, type], node: str) -> dict[str, Any]:
    """``step``'s return value as {topic: message}; a NodeError if it is not a mapping of
    declared topics to messages of their declared schemas."""
    if out is None:
        return {}
    if not isinstance(out, Mapping):
        raise NodeError(f"node {node}: step returned {type(out).__name__}; it returns a "
                        "mapping of its topics to messages, or None")
    for topic, msg in out.items():
        if topic not in publishes:
            raise NodeError(f"node {node}: step returned topic {topic!r}, which it does not "
                            f"publish; it publishes: {', '.join(publishes) or 'nothing'}")
        if not isinstance(msg, publishes[topic]):
            raise NodeError(f"node {node}: step returned a {type(msg).__name__} on {topic!r}, "
                            f"declared {publishes[topic].__name__}")
    return dict(out)


def serve(ctx: NodeContext, make: Callable[[NodeSetup[Any]], NodeCore], ports: Ports, *,
          config: Any = None, schedule: Schedule | None = None,
          describe: Mapping[str, Any] | None = None) -> None:
    """Run a node core (``make(setup)``) on ``ports`` until the run stops (module doc).

    schedule: the node's, if the launch gives none (``ctx.schedule`` wins). describe:
    extra fields of its stats (e.g. which class it is).
    """
    schedule = ctx.schedule or schedule
    if schedule is None:
        raise ConfigError(f"node {ctx.node}: a clocked node needs a schedule")
    reserved = sorted(set(ports.publishes) & set(RESERVED_TOPICS))
    if reserved:
        raise ConfigError(f"node {ctx.node}: publishes {', '.join(reserved)}, which its shell "
                          f"writes; reserved: {', '.join(RESERVED_TOPICS)}")
    clock_key = f"rw/{ctx.run_id}/{ports.clock.key}"
    clock_schema = resolve_schema(ports.clock.schema)
    publishes = {t: resolve_schema(s) for t, s in ports.publishes.items()}
    ack = any(p.host == ctx.host and p.node == ctx.node and p.topic == "ack"
              for p in ctx.participants)
    with NodeIO(ctx.zenoh, ctx.run_id, ctx.host, ctx.node) as io:
        setup = NodeSetup(ctx.node, ctx.host, ctx.mode, ctx.tick_s, schedule, ctx.seed, config,
                          ctx.mission, time.perf_counter)
        try:
            core = make(setup)
        except Exception as e:
            io.heartbeat("failed", -1, 0.0, f"{type(e).__name__}: {e} (building the node)",
                         force=True)
            raise
        lock = threading.Lock()
        latest: dict[str, msgspec.Struct | None] = {s.name: None for s in ports.others}

        def keep(name: str) -> Callable[[msgspec.Struct], None]:
            def on(msg: msgspec.Struct) -> None:
                with lock:
                    latest[name] = msg
            return on

        for s in ports.others:
            io.subscribe(f"rw/{ctx.run_id}/{s.key}", resolve_schema(s.schema), keep(s.name))

        def step(msg: Any, due_tick: int) -> dict[str, Any]:
            with lock:
                messages = {ports.clock.name: msg, **latest}
            inputs = Inputs(msg.tick, msg.sim_time_s, due_tick, ports.clock.name, messages)
            try:
                out = check_outputs(core.step(inputs), publishes, ctx.node)
            except Exception as e:
                io.heartbeat("failed", msg.tick, msg.sim_time_s,
                             f"{type(e).__name__}: {e} (in step at tick {msg.tick})", force=True)
                raise
            if ack:
                out["ack"] = TickAck(due_tick, msg.tick)
            return out

        def recover(after_tick: int) -> None:
            io.recover_from(clock_key, after_tick, clock_schema, node.post_recovered)

        node = ClockedNode(io, ctx.mode, schedule, ctx.tick_s, clock_key, clock_schema,
                           [*publishes, *(["ack"] if ack else [])], step,
                           recover if ports.recover else None)

        def stats() -> dict[str, Any]:
            s = node.summary()
            s.update(host=ctx.host, period_ticks=schedule.period_ticks,
                     latency_ticks=schedule.latency_ticks, **(describe or {}))
            summary = getattr(core, "summary", None)
            if callable(summary):
                s.update(plain_data(summary()))
            return s

        io.serve_stats(stats)
        node.run()


def run(ctx: NodeContext) -> None:
    """A node named in a mission file (``nodes:``): ``ctx.params`` carry its class
    (``core``: a reference or an entry point of ``rollerwalk.nodes``), its ``config``
    and its :class:`Ports` (``Ports.to_params``)."""
    p = ctx.params
    cls, cfg = plugins.resolve(p["core"], "node", f"node {ctx.node}: core", p.get("config"),
                               params_where=f"node {ctx.node}: params")
    serve(ctx, cls, Ports.from_params(p), config=cfg,
          describe={"type": "user", "core": p["core"]})


__all__ = ["KEEP_FOR_RECOVERY", "Inputs", "NodeCore", "NodeSetup", "Ports", "plain_data",
           "Subscription", "check_outputs", "is_clock_schema", "resolve_schema", "run", "serve"]
