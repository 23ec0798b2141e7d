"""What the nodes of a mission publish and read, and who may read what.

One table of the built-in nodes' topics (:func:`builtin_topics`: key, schema, on which
ticks it is published) and of what each built-in node subscribes to
(:func:`builtin_interfaces`), from the mission's settings (ideal or emulated actuators,
the planner, the dashboard). The launch description carries every node's
subscriptions and publications (``NodeSpec.subscribes``, ``.publishes``), so that access
rules are derived from the description that starts the processes
(:func:`access_rules`): a host publishes only its own nodes' keys and reads only what
its nodes subscribe to; the robot's own PCs never read ground truth.

Keys here are below the run: ``host/node/topic`` (the wire key is
``rw/<run>/host/node/topic``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mission.config import MissionConfig
    from mission.launch import ProcessSpec
    from rwlink.node_context import Participant

#: Hosts that may read ground truth (``world/truth/**``): the simulator and the base
#: station (evaluation, dashboard, scoring). The robot's PCs (lpc, npc, apc) never do.
TRUTH_READERS: tuple[str, ...] = ("world", "operator")
TRUTH_PREFIX = "world/truth/"
#: Keys every node has (written by its shell) and reads (the run's control channel).
SUPERVISION_TOPICS: tuple[str, ...] = ("heartbeat", "alive", "stats")
CONTROL_KEY = "operator/mission/control"
#: Names the launcher gives built-in nodes (and report.json's nodes); a user node may
#: not take one.
BUILTIN_NODE_NAMES: tuple[str, ...] = (
    "plant", "truth", "drives", "drives_LF", "drives_RF", "drives_LH", "drives_RH",
    "drive_master", "estimator", "controller", "planner", "navigation", "perception",
    "mission", "dashboard", "teleop")


@dataclass(frozen=True)
class Topic:
    """A built-in publication.

    schema: its message (a name of ``rwlink.messages``). period_ticks: published at each
    tick k with k % period_ticks == 0 (None: not on the tick grid). clock: a node may be
    clocked on it: its messages carry their tick and, in lockstep, an input missed is
    got again (the plant re-sends its inputs while it waits; the loop keeps its last
    states for recovery).
    """

    key: str
    schema: str
    period_ticks: int | None
    clock: bool = False


def builtin_topics(m: MissionConfig) -> dict[str, Topic]:
    """The built-in nodes' publications in mission ``m``, by key."""
    out: list[Topic] = []
    if m.actuators == "ideal":
        out += [Topic("world/plant/sensors", "SensorFrame", 1, clock=True),
                Topic("lpc/controller/joint_command", "JointCommand", m.controller.period_ticks)]
    else:
        out += [Topic("world/plant/imu", "ImuSample", 1, clock=True),
                Topic("world/plant/joint_state", "JointState", 1, clock=True),
                Topic("world/drives/output", "JointCommand", 1)]
    out += [Topic("world/truth/state", "TruthState", 1),
            Topic("world/truth/preview", "TruthState", 8),
            Topic("world/plant/imu_preview", "ImuSample", 8),
            Topic("world/plant/command_preview", "JointCommand", 8),
            Topic("lpc/controller/state", "LocomotionState", m.controller.state_every_ticks,
                  clock=True),
            Topic("operator/teleop/cmd_vel", "VelocityCommand", None)]
    if m.planner.enabled:
        out.append(Topic("lpc/planner/plan", "MpcPlanMsg", m.planner.period_ticks))
    for i in range(m.idle_participants):
        out.append(Topic(f"lpc/idle{i}/ack", "TickAck", 1))
    return {t.key: t for t in out}


def may_read(host: str, key: str) -> bool:
    """The access rule on reads: ground truth only on the simulator and the base station."""
    return host in TRUTH_READERS or not key.startswith(TRUTH_PREFIX)


def dashboard_topics(detail: bool) -> tuple[str, ...]:
    """What the dashboard subscribes to (``mission.dashboard.node.topics``, held to it by
    a test), below the run."""
    out = ["world/truth/state" if detail else "world/truth/preview", "lpc/controller/state",
           "lpc/planner/plan"]
    if detail:
        out += ["world/plant/sensors", "world/plant/imu", "world/plant/joint_state",
                "lpc/controller/joint_command", "world/drives/output"]
    else:
        out += ["world/plant/imu_preview", "world/plant/command_preview"]
    return (*out, "*/*/heartbeat")


def builtin_interfaces(m: MissionConfig, participants: Sequence[Participant]
                       ) -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """(subscriptions, publications) of each built-in node of mission ``m``, by node name
    (the supervision keys every node has are left out: :func:`access_rules` adds them)."""
    topics = builtin_topics(m)
    plant_inputs = tuple(k for k in topics if k.startswith("world/plant/"))
    ctrl_in = ("world/plant/sensors",) if m.actuators == "ideal" else ("world/plant/imu",)
    ctrl_in += ("operator/teleop/cmd_vel",)
    if m.planner.enabled:
        ctrl_in += ("lpc/planner/plan",)
    out: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
        "plant": (tuple(f"{p.host}/{p.node}/{p.topic}" for p in participants),
                  (*plant_inputs, "world/truth/state", "world/truth/preview")),
        "controller": (ctrl_in, tuple(k for k in topics if k.startswith("lpc/controller/"))),
        "drives": (("world/plant/joint_state",), ("world/drives/output",)),
        "planner": (("lpc/controller/state",), ("lpc/planner/plan",)),
        "dashboard": (dashboard_topics(m.dashboard_detail), ()),
    }
    for i in range(m.idle_participants):
        out[f"idle{i}"] = (("world/plant/sensors",), (f"lpc/idle{i}/ack",))
    return out


def declare_interfaces(m: MissionConfig, processes: Iterable[ProcessSpec],
                       participants: Sequence[Participant]) -> list[ProcessSpec]:
    """``processes`` with each built-in node's subscriptions and publications filled in
    (a node that declares its own keeps them)."""
    import dataclasses

    table = builtin_interfaces(m, participants)
    out = []
    for p in processes:
        nodes = tuple(n if n.subscribes or n.publishes or n.name not in table
                      else dataclasses.replace(n, subscribes=table[n.name][0],
                                               publishes=table[n.name][1])
                      for n in p.nodes)
        out.append(dataclasses.replace(p, nodes=nodes))
    return out


def access_rules(processes: Iterable[ProcessSpec]) -> dict[str, dict[str, list[str]]]:
    """Per host, the keys (below the run) its nodes may publish and subscribe to: what
    they declare, their supervision keys and the run's control channel. The input of
    deny-by-default access control between hosts (ARCHITECTURE.md section 8)."""
    rules: dict[str, dict[str, set[str]]] = {}
    for p in processes:
        for n in p.nodes:
            r = rules.setdefault(n.host, {"publish": set(), "subscribe": set()})
            r["publish"].update(n.publishes)
            r["publish"].update(f"{n.host}/{n.name}/{t}" for t in SUPERVISION_TOPICS)
            r["subscribe"].update(n.subscribes)
            r["subscribe"].add(CONTROL_KEY)
    return {h: {k: sorted(v) for k, v in r.items()} for h, r in sorted(rules.items())}


def readable_keys(m: MissionConfig, host: str, extra: Mapping[str, Any] = ()) -> list[str]:
    """Keys a node on ``host`` may subscribe to in mission ``m`` (``extra``: other
    publications, e.g. of the mission's user nodes)."""
    return sorted(k for k in (*builtin_topics(m), *extra) if may_read(host, k))


__all__ = ["BUILTIN_NODE_NAMES", "CONTROL_KEY", "SUPERVISION_TOPICS", "TRUTH_READERS", "Topic",
           "access_rules", "builtin_interfaces", "builtin_topics", "dashboard_topics",
           "declare_interfaces", "may_read", "readable_keys"]
