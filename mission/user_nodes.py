"""Nodes a mission file adds (``nodes:``), checked before anything starts.

An entry places a user's node (a class of the node interface, ``rwlink.nodes``) on a
host, with its clock, period and latency, its typed params, what it subscribes to and
what it publishes::

    nodes:
      - name: roll_monitor
        host: operator
        entry: examples.roll_monitor:RollMonitor   # or an entry point of rollerwalk.nodes
        period_ticks: 4
        latency_ticks: 1
        subscribes: {state: lpc/controller/state}  # name in Inputs -> host/node/topic
        publishes: {alarm: Alarm}                  # topic (under operator/roll_monitor) -> schema
        params: {roll_limit_deg: 8.0}

Checked in two steps. Parsing the mission (:class:`NodeEntry`, :func:`check_nodes`)
imports nothing: the host exists, the name is free, every subscription is a key some
node of this mission publishes and the host may read (never ground truth on the
robot's PCs), the clock is a topic a node can be clocked on and the period a multiple
of its own, every publication is under the node's own key and not one of its shell's.
Before the launch (:func:`preflight`) the entries are imported: the class exists and
implements the interface, its params parse into its ``Config``, custom schemas load;
the same for a user controller or estimator (``controller.type``, ``estimator.type``).
Every error names the bad value and the valid choices.

Each user node runs in a process of its own (``<host>-<name>``), takes part in the
plant's clock (its shell acknowledges each step: ``<host>/<name>/ack``), is supervised
like every node and gets its ``nodes.<name>`` entry in report.json.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from mission.topics import BUILTIN_NODE_NAMES, TRUTH_READERS, builtin_topics, may_read, readable_keys
from rwlink import plugins
from rwlink.clock import Schedule
from rwlink.errors import ConfigError
from rwlink.keys import HOSTS, RESERVED_TOPICS
from rwlink.messages import SCHEMA_BY_NAME

if TYPE_CHECKING:
    from mission.config import MissionConfig
    from mission.launch import ProcessSpec
    from rwlink.node_context import Participant

#: The launch entry of every user node: the common shell, which loads its class.
SHELL_ENTRY = "rwlink.nodes:run"
_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def _is_idle(name: str) -> bool:
    return bool(re.fullmatch(r"idle\d+", name))


@dataclass(frozen=True)
class NodeEntry:
    """One item of a mission's ``nodes:`` (see the module doc).

    name: the node's name (keys, logs, report). host: one of ``rwlink.keys.HOSTS``.
    entry: its class, ``package.module:Class`` or an entry point of ``rollerwalk.nodes``.
    period_ticks, latency_ticks: it steps at ticks k with k % period_ticks == 0 and its
    outputs are due at k + latency_ticks. subscribes: input name -> ``host/node/topic``.
    clock: the input that clocks it (default: the first). publishes: topic -> schema
    (a message of ``rwlink.messages`` or ``package.module:Class``), below its own key.
    params: its class' ``Config``.
    """

    name: str
    host: str
    entry: str
    period_ticks: int = 1
    latency_ticks: int = 1
    subscribes: dict[str, str] = field(default_factory=dict)
    clock: str | None = None
    publishes: dict[str, str] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ConfigError(f"name={self.name!r}: a node's name starts with a letter and has "
                              "letters, digits and '_'")
        if self.name in BUILTIN_NODE_NAMES or _is_idle(self.name):
            raise ConfigError(f"name={self.name!r} is a built-in node's; taken: "
                              f"{', '.join(BUILTIN_NODE_NAMES)}, idle<N>")
        if self.host not in HOSTS:
            raise ConfigError(f"host={self.host!r} is not a host; valid: {', '.join(HOSTS)}")
        plugins.check_name(self.entry, "node", "entry")
        Schedule(self.period_ticks, self.latency_ticks)  # raises naming the bad value
        if not self.subscribes:
            raise ConfigError("subscribes: a node needs at least its clock input "
                              "(e.g. {state: lpc/controller/state})")
        for name, k in self.subscribes.items():
            if not isinstance(name, str) or not _NAME.match(name):
                raise ConfigError(f"subscribes: input name {name!r}: letters, digits and '_'")
            parts = k.split("/") if isinstance(k, str) else []
            if len(parts) != 3 or not all(_CHUNK.match(p) for p in parts):
                raise ConfigError(f"subscribes.{name}={k!r}: expected host/node/topic, e.g. "
                                  "lpc/controller/state")
            if parts[0] not in HOSTS:
                raise ConfigError(f"subscribes.{name}={k!r}: no host {parts[0]!r}; valid: "
                                  f"{', '.join(HOSTS)}")
            if not may_read(self.host, k):
                raise ConfigError(f"subscribes.{name}={k!r}: a node on {self.host} may not "
                                  "read ground truth (world/truth/**); it is read on "
                                  f"{', '.join(TRUTH_READERS)} only")
        if self.clock is not None and self.clock not in self.subscribes:
            raise ConfigError(f"clock={self.clock!r} is none of its subscriptions: "
                              f"{', '.join(self.subscribes)}")
        own = f"{self.host}/{self.name}/"
        topics = {}
        for topic, schema in self.publishes.items():
            t = topic
            if isinstance(topic, str) and "/" in topic:
                if not topic.startswith(own) or topic.count("/") != 2:
                    raise ConfigError(f"publishes: {topic!r} is not this node's to write: a "
                                      f"node on {self.host} named {self.name} writes only "
                                      f"{own}<topic>")
                t = topic[len(own):]
            if not isinstance(t, str) or not _CHUNK.match(t):
                raise ConfigError(f"publishes: topic {topic!r}: letters, digits, '_', '-', '.'")
            if t in RESERVED_TOPICS:
                raise ConfigError(f"publishes: {t!r} is written by the node's shell; reserved: "
                                  f"{', '.join(RESERVED_TOPICS)}")
            if not isinstance(schema, str) or not (schema in SCHEMA_BY_NAME
                                                   or plugins.is_reference(schema)):
                raise ConfigError(f"publishes.{t}={schema!r}: not a message of rwlink.messages "
                                  f"({', '.join(sorted(SCHEMA_BY_NAME))}) nor "
                                  "package.module:Class")
            topics[t] = schema
        object.__setattr__(self, "publishes", topics)

    @property
    def schedule(self) -> Schedule:
        return Schedule(self.period_ticks, self.latency_ticks)

    @property
    def clock_input(self) -> str:
        return self.clock or next(iter(self.subscribes))

    def keys(self) -> dict[str, str]:
        """This node's publications by key (below the run)."""
        return {f"{self.host}/{self.name}/{t}": s for t, s in self.publishes.items()}


def _at(i: int, n: NodeEntry) -> str:
    return f"nodes[{i}] ({n.name})"


def check_nodes(m: MissionConfig) -> None:
    """The checks of the mission's user nodes that need the whole mission (module doc);
    imports nothing."""
    names = [n.name for n in m.nodes]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise ConfigError(f"nodes: the name {dup[0]!r} is given to more than one node")
    topics = builtin_topics(m)
    published = {k: s for n in m.nodes for k, s in n.keys().items()}
    for i, n in enumerate(m.nodes):
        for name, k in n.subscribes.items():
            if k not in topics and k not in published:
                raise ConfigError(f"{_at(i, n)}.subscribes.{name}={k!r}: nothing in this mission "
                                  f"publishes it; readable on {n.host}: "
                                  f"{', '.join(readable_keys(m, n.host, published))}")
        ck = n.subscribes[n.clock_input]
        topic = topics.get(ck)
        if topic is None or not topic.clock:
            clocks = [t.key for t in topics.values() if t.clock and may_read(n.host, t.key)]
            raise ConfigError(f"{_at(i, n)}.clock: {n.clock_input} ({ck}) cannot clock a node "
                              f"(its messages carry no tick, or a missed one is not got "
                              f"again); clocks: {', '.join(clocks)}")
        if n.period_ticks % topic.period_ticks:
            raise ConfigError(f"{_at(i, n)}.period_ticks={n.period_ticks} must be a multiple of "
                              f"its clock's period: {ck} comes every {topic.period_ticks} ticks")


def schema_of(m: MissionConfig, k: str) -> str:
    """The schema of a key the mission publishes (built-in or a user node's)."""
    topics = builtin_topics(m)
    if k in topics:
        return topics[k].schema
    for n in m.nodes:
        if k in n.keys():
            return n.keys()[k]
    raise ConfigError(f"nothing in mission {m.name} publishes {k!r}")


def preflight(m: MissionConfig) -> None:
    """Import and check every user class of the mission (module doc): the nodes, and a user
    controller or estimator. Raises ConfigError naming the entry and what is wrong."""
    from controller.config import BUILTIN_CONTROLLERS, BUILTIN_ESTIMATORS

    for i, n in enumerate(m.nodes):
        plugins.resolve(n.entry, "node", f"$.nodes[{i}].entry", n.params,
                        params_where=f"$.nodes[{i}].params")
        for t, s in n.publishes.items():
            if s not in SCHEMA_BY_NAME:
                from rwlink.nodes import resolve_schema

                try:
                    resolve_schema(s)
                except ConfigError as e:
                    raise ConfigError(f"$.nodes[{i}].publishes.{t}: {e}") from None
    if m.controller.type not in BUILTIN_CONTROLLERS:
        plugins.resolve(m.controller.type, "controller", "$.controller.type", m.controller.params)
    if m.estimator.type not in BUILTIN_ESTIMATORS:
        plugins.resolve(m.estimator.type, "estimator", "$.estimator.type", m.estimator.params,
                        ("initialize", "step"))


def user_processes(m: MissionConfig) -> tuple[list[ProcessSpec], list[Participant]]:
    """The processes and clock participants of the mission's user nodes (after
    :func:`preflight`)."""
    from mission.launch import NodeSpec, ProcessSpec
    from rwlink.node_context import Participant
    from rwlink.nodes import Ports, Subscription

    preflight(m)
    processes, participants = [], []
    for n in m.nodes:
        subs = {name: Subscription(name, k, schema_of(m, k)) for name, k in n.subscribes.items()}
        clock = subs.pop(n.clock_input)
        ports = Ports(clock, tuple(subs.values()), dict(n.publishes), recover=True)
        spec = NodeSpec(n.name, n.host, SHELL_ENTRY, n.schedule,
                        {"core": n.entry, "config": dict(n.params), **ports.to_params()},
                        subscribes=tuple(n.subscribes.values()),
                        publishes=(*n.keys(), f"{n.host}/{n.name}/ack"))
        processes.append(ProcessSpec(f"{n.host}-{n.name}", n.host, (spec,)))
        participants.append(Participant(n.host, n.name, "ack", "TickAck", n.schedule))
    return processes, participants


def with_nodes(m: MissionConfig, *entries: NodeEntry) -> MissionConfig:
    """``m`` with ``entries`` added to its nodes (checked as a mission file's are)."""
    return dataclasses.replace(m, nodes=(*m.nodes, *entries))


__all__ = ["NodeEntry", "SHELL_ENTRY", "check_nodes", "preflight", "schema_of", "user_processes",
           "with_nodes"]
