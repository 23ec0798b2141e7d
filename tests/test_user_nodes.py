"""Mission files name user nodes (``nodes:``) and user controllers and estimators: bad input
is rejected before anything starts, naming the valid choices; a good node becomes a process
of the launch description with its subscriptions and publications, and a participant of
the plant's clock; every node's keys are in the description, and access rules derive
from it."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from mission.config import MissionConfig, builtin_missions, load_mission
from mission.launch import describe
from mission.topics import access_rules, builtin_topics, dashboard_topics
from mission.user_nodes import NodeEntry, preflight
from rwlink import plugins
from rwlink.config import from_dict
from rwlink.errors import ConfigError

MONITOR: dict[str, Any] = {
    "name": "roll_monitor", "host": "operator", "entry": "examples.roll_monitor:RollMonitor",
    "period_ticks": 4, "latency_ticks": 1, "subscribes": {"state": "lpc/controller/state"},
    "publishes": {"alarm": "Alarm"}, "params": {"roll_limit_deg": 8.0},
}


def mission(*nodes: dict[str, Any], **top: Any) -> MissionConfig:
    data = {"name": "t", "duration_s": 1.0, "dashboard": False, "nodes": list(nodes), **top}
    return from_dict(MissionConfig, data, "$")


def node(**changes: Any) -> dict[str, Any]:
    n = copy.deepcopy(MONITOR)
    n.update(changes)
    return n


def err(*nodes: dict[str, Any], **top: Any) -> str:
    with pytest.raises(ConfigError) as e:
        preflight(mission(*nodes, **top))
    return str(e.value)


def test_a_user_node_becomes_a_process_and_a_clock_participant():
    d = describe(mission(node()))
    proc = d.process("operator-roll_monitor")
    (spec,) = proc.nodes
    assert (spec.name, spec.host, spec.entry) == ("roll_monitor", "operator", "rwlink.nodes:run")
    assert spec.schedule.period_ticks == 4 and spec.schedule.latency_ticks == 1
    assert spec.params["core"] == "examples.roll_monitor:RollMonitor"
    assert spec.params["config"] == {"roll_limit_deg": 8.0}
    assert spec.params["subscribes"] == {"state": {"key": "lpc/controller/state",
                                                   "schema": "LocomotionState"}}
    assert spec.subscribes == ("lpc/controller/state",)
    assert spec.publishes == ("operator/roll_monitor/alarm", "operator/roll_monitor/ack")
    (p,) = [p for p in d.participants if p.node == "roll_monitor"]
    assert (p.host, p.topic, p.schema, p.schedule) == ("operator", "ack", "TickAck", spec.schedule)
    # the plant waits for it before the first tick, and the description survives JSON
    plant = d.process("world-plant").nodes[0]
    assert "operator/roll_monitor" in plant.params["await_nodes"]
    assert type(d).from_json(d.to_json()) == d


def test_shipped_missions_keep_their_launch_description():
    for name in sorted(builtin_missions()):
        d = describe(load_mission(name))
        assert [p.name for p in d.processes if p.name.startswith("operator-")] in (
            [], ["operator-dashboard"])
        assert all(p.node != "roll_monitor" for p in d.participants)


@pytest.mark.parametrize("name", sorted(builtin_missions()))
def test_every_node_of_a_shipped_mission_declares_its_keys(name):
    d = describe(load_mission(name))
    for p in d.processes:
        for n in p.nodes:
            assert n.publishes or n.subscribes, f"{name}: {n.name} declares no keys"


def test_access_rules_come_from_the_description():
    d = describe(mission(node(), {"name": "lpc_watch", "host": "lpc",
                                  "entry": "examples.roll_monitor:RollMonitor",
                                  "period_ticks": 4, "subscribes": {"state": "lpc/controller/state"}},
                         actuators="emulated"))
    rules = access_rules(d.processes)
    assert set(rules) == {"world", "lpc", "operator"}
    op = rules["operator"]
    assert {"operator/roll_monitor/alarm", "operator/roll_monitor/ack",
            "operator/roll_monitor/heartbeat"} <= set(op["publish"])
    assert "lpc/controller/state" in op["subscribe"]
    for host in ("lpc", "npc", "apc"):
        assert not any(k.startswith("world/truth") for k in rules.get(host, {}).get("subscribe", []))
    # a host publishes only its own nodes' keys (the plant also under world/truth)
    for host, r in rules.items():
        assert all(k.split("/")[0] == host for k in r["publish"]), (host, r["publish"])
    assert "lpc/lpc_watch/ack" in rules["lpc"]["publish"]


def test_the_dashboards_declared_keys_are_what_it_subscribes_to():
    from mission.dashboard.node import topics

    for detail in (False, True):
        assert dashboard_topics(detail) == tuple(k.removeprefix("rw/r/")
                                                 for k, _, _ in topics("r", detail))


# -- bad input, before anything starts ----------------------------------------------------


@pytest.mark.parametrize("changes, message", [
    ({"host": "xpc"}, "host='xpc' is not a host; valid: world, lpc, npc, apc, operator"),
    ({"entry": "no_such_node"}, "entry='no_such_node': no such node; valid: an entry point of "
                                "rollerwalk.nodes"),
    ({"name": "controller"}, "name='controller' is a built-in node's"),
    ({"name": "idle3"}, "is a built-in node's"),
    ({"name": "9lives"}, "starts with a letter"),
    ({"publishes": {"lpc/controller/joint_command": "JointCommand"}},
     "'lpc/controller/joint_command' is not this node's to write: a node on operator named "
     "roll_monitor writes only operator/roll_monitor/<topic>"),
    ({"publishes": {"world/truth/state": "TruthState"}}, "is not this node's to write"),
    ({"publishes": {"heartbeat": "Heartbeat"}}, "'heartbeat' is written by the node's shell"),
    ({"publishes": {"ack": "TickAck"}}, "reserved: heartbeat, alive, stats, ack"),
    ({"publishes": {"alarm": "Alrm"}}, "publishes.alarm='Alrm': not a message of rwlink.messages"),
    ({"subscribes": {}}, "a node needs at least its clock input"),
    ({"subscribes": {"state": "lpc/controller"}}, "expected host/node/topic"),
    ({"subscribes": {"state": "xpc/controller/state"}}, "no host 'xpc'"),
    ({"clock": "sensors"}, "clock='sensors' is none of its subscriptions: state"),
    ({"period_ticks": 0}, "period_ticks=0 must be >= 1"),
])
def test_a_bad_entry_is_rejected_at_parse_time(changes, message):
    with pytest.raises(ConfigError) as e:
        mission(node(**changes))
    assert message in str(e.value)
    assert "$.nodes[0]" in str(e.value)


def test_the_robot_never_reads_ground_truth():
    with pytest.raises(ConfigError, match="a node on lpc may not read ground truth"):
        mission(node(host="lpc", subscribes={"state": "lpc/controller/state",
                                             "truth": "world/truth/state"}))
    # the base station may (evaluation, scoring)
    mission(node(subscribes={"state": "lpc/controller/state", "truth": "world/truth/state"}))


def test_a_subscription_nobody_publishes_is_rejected_listing_the_readable_keys():
    with pytest.raises(ConfigError) as e:
        mission(node(host="npc", subscribes={"state": "lpc/controller/stat"}))
    msg = str(e.value)
    assert "'lpc/controller/stat': nothing in this mission publishes it; readable on npc:" in msg
    assert "lpc/controller/state" in msg and "world/truth" not in msg


def test_clocks_and_periods_are_checked_against_the_mission():
    with pytest.raises(ConfigError, match="cannot clock a node.*clocks: world/plant/sensors"):
        mission(node(subscribes={"cmd": "operator/teleop/cmd_vel"}), actuators="ideal")
    with pytest.raises(ConfigError, match="period_ticks=2 must be a multiple of its clock's "
                                          "period: lpc/controller/state comes every 4 ticks"):
        mission(node(period_ticks=2))
    # the plant's own inputs clock a node every tick
    mission(node(period_ticks=1, subscribes={"imu": "world/plant/imu"}), actuators="emulated")
    with pytest.raises(ConfigError, match="nothing in this mission publishes it"):
        mission(node(subscribes={"imu": "world/plant/imu"}), actuators="ideal")


def test_user_nodes_read_each_other_but_do_not_clock_each_other():
    watcher = {"name": "watcher", "host": "operator", "entry": "examples.roll_monitor:RollMonitor",
               "period_ticks": 4, "subscribes": {"state": "lpc/controller/state",
                                                 "alarm": "operator/roll_monitor/alarm"}}
    d = describe(mission(node(), watcher))
    spec = d.process("operator-watcher").nodes[0]
    assert spec.params["subscribes"]["alarm"] == {"key": "operator/roll_monitor/alarm",
                                                  "schema": "Alarm"}
    with pytest.raises(ConfigError, match="cannot clock a node"):
        mission(node(), {**watcher, "clock": "alarm"})
    with pytest.raises(ConfigError, match="the name 'roll_monitor' is given to more than one"):
        mission(node(), node())


def test_preflight_rejects_a_class_that_is_not_a_node_naming_it():
    assert "cannot import 'examples.nowhere'" in err(node(entry="examples.nowhere:X"))
    msg = err(node(entry="examples.roll_monitor:RollMonitorConfig"))
    assert "$.nodes[0].entry" in msg and "does not implement the node interface: no step()" in msg
    msg = err(node(entry="examples.roll_monitor:roll_rad"))
    assert "is a function, not a class" in msg
    msg = err(node(params={"roll_limit": 8.0}))
    assert "$.nodes[0].params.roll_limit: unknown key; valid keys: clear_margin_deg, roll_limit_deg" in msg
    msg = err(node(params={"roll_limit_deg": 8.0, "clear_margin_deg": 9.0}))
    assert "clear_margin_deg=9.0 must be below roll_limit_deg=8.0" in msg
    msg = err(node(publishes={"alarm": "examples.roll_monitor:RollMonitorConfig"}))
    assert "$.nodes[0].publishes.alarm" in msg and "msgspec.Struct with a tag" in msg
    # and describe() (what the launcher builds first) runs the same checks
    with pytest.raises(ConfigError, match="no step"):
        describe(mission(node(entry="examples.roll_monitor:RollMonitorConfig")))


def test_controller_and_estimator_types_name_user_classes():
    m = mission(controller={"type": "examples.joint_pd:JointPd", "params": {"kp_leg_nm_per_rad": 250}})
    preflight(m)
    with pytest.raises(ConfigError, match="no such controller; valid: impedance, wbc, an entry point "
                                          "of rollerwalk.controllers"):
        mission(controller={"type": "joint_pd"})
    with pytest.raises(ConfigError, match="params are a user controller's; type='wbc' takes none"):
        mission(controller={"type": "wbc", "params": {"kp": 1}})
    assert "$.controller.params.kp: unknown key" in err(
        controller={"type": "examples.joint_pd:JointPd", "params": {"kp": 1}})
    assert "no such estimator; valid: ekf" in str(pytest.raises(
        ConfigError, mission, estimator={"type": "kalman"}).value)
    msg = err(estimator={"type": "examples.joint_pd:JointPd"})
    assert "$.estimator.type" in msg and "no initialize()" in msg
    with pytest.raises(ConfigError, match="planner.enabled needs controller.type: wbc"):
        mission(controller={"type": "examples.joint_pd:JointPd"}, planner={"enabled": True})


def test_builtin_topics_follow_the_mission():
    ideal = builtin_topics(mission(actuators="ideal"))
    emulated = builtin_topics(mission(actuators="emulated", controller={"state_every_ticks": 8}))
    assert "world/plant/sensors" in ideal and "world/plant/imu" not in ideal
    assert "world/plant/imu" in emulated and emulated["lpc/controller/state"].period_ticks == 8
    assert not ideal["world/truth/state"].clock  # a missed truth sample is not sent again
    assert "lpc/planner/plan" in builtin_topics(mission(controller={"type": "wbc"},
                                                        planner={"enabled": True}))


def test_the_built_in_planner_is_a_node_of_the_same_interface():
    from planner.node import PORTS, PlannerNode

    plugins.check_class(PlannerNode, "node", "planner")  # step(inputs), one-argument setup
    assert PORTS.clock.key == "lpc/controller/state" and dict(PORTS.publishes) == {"plan": "MpcPlanMsg"}


def test_node_entries_parse_their_own_key_as_a_topic():
    e = from_dict(NodeEntry, node(publishes={"operator/roll_monitor/alarm": "Alarm"}))
    assert e.publishes == {"alarm": "Alarm"} and e.keys() == {"operator/roll_monitor/alarm": "Alarm"}
    assert e.clock_input == "state"


def test_a_user_node_shows_on_the_dashboards_nodes_tab(tmp_path):
    from test_dashboard import DashboardConfig, close_recording, entity_rows, make_core, rrd_chunks

    from rwlink.messages import Heartbeat

    rrd = tmp_path / "recording.rrd"
    rec, core = make_core(rrd, None, DashboardConfig(meshes=False))
    for i, st in enumerate(("ready", "running", "failed")):  # its heartbeats, as they come
        core.on_heartbeat(Heartbeat("roll_monitor", st, i + 1, 4 * i, 0.01 * i,
                                    "ZeroDivisionError" if st == "failed" else ""))
    stats = {"rate_hz": 100.0, "deadline_misses": 0, "solve_ms_p50": 0.02, "solve_ms_p99": 0.05,
             "decode_errors": 0, "outputs": 951, "type": "user", "alarms_raised": 1}
    core.on_stats("roll_monitor", stats, t=0.5)
    core.on_stats("plant", {"rate_hz": 400.0,
                            "deadline_misses_by_producer": {"roll_monitor": 3}}, t=0.5)
    core.flush()
    close_recording(rec)
    rows = {p.lstrip("/"): n for p, n in entity_rows(rrd_chunks(rrd)).items()}
    assert rows["nodes/roll_monitor"] == 3  # ready -> running -> failed on the state timeline
    for k in ("rate_hz", "solve_ms_p99", "decode_errors", "deadline_misses",
              "deadline_misses_at_plant"):  # what the nodes tab plots, one series per node
        assert rows[f"ts/nodes/{k}/roll_monitor"] == 1, k
