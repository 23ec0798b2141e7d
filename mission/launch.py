"""Launch descriptions: which node runs in which process on which host.

Like a ROS 2 launch file with component containers: a process hosts one or
more nodes; each node is a library entry point ``module:function`` taking a
``NodeContext``. The description is data, written to the run folder
(``launch.json``) and read back by each process.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from mission.config import MissionConfig
from mission.topics import declare_interfaces
from mission.user_nodes import user_processes
from rwlink.clock import Schedule
from rwlink.config import from_dict, to_dict
from rwlink.errors import ConfigError
from rwlink.keys import HOSTS
from rwlink.node_context import Participant

VIEWERS = ("none", "spawn", "serve", "web")
#: The plant node with the locomotion evaluation attached (mission.evaluation).
PLANT_ENTRY = "mission.evaluation:run_plant"
#: ``--viewer web``: the dashboard serves the live recording to Rerun's web viewer here.
WEB_VIEWER_PORT = 9090
WEB_VIEWER_URL = (f"http://127.0.0.1:{WEB_VIEWER_PORT}/"
                  "?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy")


@dataclass(frozen=True)
class NodeSpec:
    """One node: its process entry, clock and launch parameters, and the keys (below the
    run, ``host/node/topic``; wildcards allowed) it subscribes to and publishes, from
    which access rules derive (``mission.topics.access_rules``)."""

    name: str
    host: str
    entry: str  # "package.module:function"
    schedule: Schedule | None = None
    params: dict[str, Any] = field(default_factory=dict)
    subscribes: tuple[str, ...] = ()
    publishes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.host not in HOSTS:
            raise ConfigError(f"node {self.name}: host={self.host!r}; valid: {', '.join(HOSTS)}")


@dataclass(frozen=True)
class ProcessSpec:
    name: str
    host: str
    nodes: tuple[NodeSpec, ...]
    restartable: bool = True
    critical: bool = True  # False: its failure is recorded, the run goes on (dashboard)
    stale_after_s: float | None = None  # overrides the mission's (e.g. a slow flush)


@dataclass(frozen=True)
class LaunchDescription:
    processes: tuple[ProcessSpec, ...]
    participants: tuple[Participant, ...]

    def node_names(self) -> list[str]:
        return [n.name for p in self.processes for n in p.nodes]

    def process(self, name: str) -> ProcessSpec:
        for p in self.processes:
            if p.name == name:
                return p
        raise ConfigError(f"no process {name!r}; valid: {', '.join(p.name for p in self.processes)}")

    def to_json(self) -> str:
        return json.dumps(to_dict(self), indent=2)

    @staticmethod
    def from_json(text: str) -> LaunchDescription:
        return from_dict(LaunchDescription, json.loads(text))


def describe(m: MissionConfig, viewer: str = "none") -> LaunchDescription:
    """The launch description of a mission. ``viewer``: none | spawn | serve | web
    (dashboard)."""
    ctrl_sched = Schedule(m.controller.period_ticks, m.controller.latency_ticks)
    plan_sched = Schedule(m.planner.period_ticks, m.planner.latency_ticks)
    # The loop learns the planner's schedule from its launch parameters (it does not
    # parse the planner's section: its config type lives with the planner).
    loop_params = {"plan_schedule": to_dict(plan_sched)} if m.planner.enabled else {}
    processes = [ProcessSpec("world-plant", "world",
                             (NodeSpec("plant", "world", PLANT_ENTRY),),
                             restartable=False)]
    if m.actuators == "ideal":
        processes.append(ProcessSpec(
            "lpc-locomotion", "lpc",
            (NodeSpec("controller", "lpc", "controller.node:run", ctrl_sched, loop_params),)))
        participants = [Participant("lpc", "controller", "joint_command", "JointCommand",
                                    ctrl_sched, role="command")]
    else:
        # The drives answer the plant within the tick (latency 0) with the command the
        # locomotion loop sent over CAN one tick earlier; the loop itself is clocked by
        # the IMU sample and the drives' STATE frames, not by the plant. One process
        # serves the four buses (a node per bus in the report and on the plant's clock:
        # drives_LF ... drives_RH): per-process overhead, not the drive physics, was what
        # a process per bus cost (see actuator_emulator.node). The plant's clock waits for
        # one 16-joint output per tick (world/drives/output), not four per-bus ones: each
        # Zenoh delivery costs both ends a wake-up.
        buses = ("LF", "RF", "LH", "RH")
        processes.append(ProcessSpec(
            "world-drives", "world",
            (NodeSpec("drives", "world", "actuator_emulator.node:run", Schedule(1, 0),
                      {"buses": list(buses), "master": "lpc/controller"}),),
            restartable=False))
        participants = [Participant("world", "drives", "output", "JointCommand", Schedule(1, 0),
                                    role="command")]
        processes.append(ProcessSpec(
            "lpc-locomotion", "lpc",
            (NodeSpec("controller", "lpc", "controller.locomotion_node:run",
                      params={"drives": "world/drives", **loop_params}),),
            restartable=False))
    if m.planner.enabled:  # the loop waits for its plans (lockstep): no clock participant
        processes.append(ProcessSpec(
            "lpc-planner", "lpc",
            (NodeSpec("planner", "lpc", "planner.node:run", plan_sched),)))
    for i in range(m.idle_participants):
        name = f"idle{i}"
        processes.append(ProcessSpec(f"lpc-{name}", "lpc",
                                     (NodeSpec(name, "lpc", "rwlink.idle:run", Schedule(1, 1)),)))
        participants.append(Participant("lpc", name, "ack", "TickAck", Schedule(1, 1)))
    if m.dashboard:
        processes.append(ProcessSpec(
            "operator-dashboard", "operator",
            (NodeSpec("dashboard", "operator", "mission.dashboard.node:run",
                      # Decimated (signals 50 Hz, poses 25 Hz sim time) and flushed once
                      # per sim second: what keeps the dashboard's cost small on 2 cores.
                      params={"viewer": "serve" if viewer == "web" else viewer,
                              **({"web_port": WEB_VIEWER_PORT} if viewer == "web" else {}),
                              "flush_s": 1.0, "pose_hz": 25.0,
                              "scalar_hz": 50.0, "stats_period_s": 2.0,
                              "detail": m.dashboard_detail}),),
            restartable=False, critical=False, stale_after_s=2.0))  # a restart would
        # overwrite recording.rrd; its loop may pause for a flush, which must not count
        # as hung the way a stalled control loop would.
    user, user_participants = user_processes(m)  # the mission file's nodes, checked
    processes += user
    participants += user_participants
    # The plant starts the clock once every other node is up (non-critical ones: with a
    # time limit, so that one failing at start-up cannot hold the run).
    def others(critical: bool) -> list[str]:
        return [f"{n.host}/{n.name}" for p in processes if p.critical == critical
                for n in p.nodes if n.name != "plant"]

    processes[0] = ProcessSpec(
        processes[0].name, processes[0].host,
        (NodeSpec("plant", "world", PLANT_ENTRY,
                  params={"await_nodes": others(True), "await_optional": others(False),
                          "optional_timeout_s": 30.0}),),
        restartable=False)
    if viewer not in VIEWERS:
        raise ConfigError(f"viewer={viewer!r}; valid: {', '.join(VIEWERS)}")
    return LaunchDescription(tuple(declare_interfaces(m, processes, participants)),
                             tuple(participants))
