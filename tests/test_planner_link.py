"""The planner's link to the loop: the plan on the wire, the loop's plan inbox, config."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from controller.loop_shell import PlanInbox
from mission.config import load_mission, replace
from motion.plan_message import from_message, to_message
from robot_model.robot import load_description
from rwlink.clock import Schedule
from rwlink.codec import Codec, encode
from rwlink.errors import ConfigError, DecodeError
from rwlink.messages import LocomotionState, MpcPlanMsg


@pytest.fixture
def plan(solved_plan):  # noqa: ANN001, ANN201 - the shared solve (conftest)
    return solved_plan


def test_plan_round_trip_is_exact(plan):
    msg = Codec(MpcPlanMsg).decode(encode(to_message(plan, 16, 8, 12.5)))
    back = from_message(msg)
    for f in ("x", "u", "contact", "forces_W", "base_pos_W", "base_quat_xyzw", "com_pos_W",
              "joint_pos", "joint_vel", "contact_vel_W"):
        np.testing.assert_array_equal(getattr(back, f), getattr(plan, f), err_msg=f)
    assert (back.t0_s, back.dt_s, back.status) == (plan.t0_s, plan.dt_s, plan.status)


def test_a_plan_with_wrong_array_lengths_is_rejected(plan):
    msg = to_message(plan, 16, 8, 1.0)
    raw = list(msgspec_array(msg))
    i = MpcPlanMsg.__struct_fields__.index("forces_W") + 1  # +1: the tag
    raw[i] = raw[i][:-3]
    with pytest.raises(DecodeError, match="forces_W"):
        Codec(MpcPlanMsg).decode(encode_raw(raw))


def msgspec_array(msg):
    import msgspec

    return msgspec.msgpack.decode(encode(msg))


def encode_raw(raw):
    import msgspec

    return msgspec.msgpack.encode(raw)


class FakeIO:
    def __init__(self) -> None:
        self.callbacks = {}

    def subscribe(self, key, schema, cb) -> None:  # noqa: ANN001
        self.callbacks[key] = cb


def _state(tick: int) -> LocomotionState:
    return LocomotionState(tick, tick * 0.0025, [0.0] * 3, [1.0, 0, 0, 0], [0.0] * 3, [0.0] * 3,
                           [True] * 4, [0.0] * 12, [0, 0, 1.0], 0.0, 0.0, [0.0] * 3, 0.0,
                           "wbc", 0, 0.1)


def _inbox(lockstep: bool, republished: list):
    io = FakeIO()
    inbox = PlanInbox(io, "run", Schedule(8, 8), lockstep, republished.append)
    (cb,) = io.callbacks.values()
    return inbox, cb


def test_lockstep_waits_for_the_plan_due_and_republishes_its_state(plan):
    republished: list = []
    inbox, deliver = _inbox(True, republished)
    assert not inbox.due_at(7) and inbox.due_at(8) and inbox.due_at(16) and not inbox.due_at(12)
    assert inbox.plan_for(3, lambda: False, lambda k: None) is None  # nothing due yet
    inbox.sent_state(_state(0))
    threading.Timer(0.2, deliver, (to_message(plan, 8, 0, 1.0),)).start()
    beats = []
    got = inbox.plan_for(8, lambda: False, beats.append)
    assert got is not None and inbox.waits > 0  # it waited for the plan, which then came
    assert republished and republished[0].tick == 0  # the planner's input, sent again
    assert beats and all(b == 8 for b in beats)  # the loop stays visibly alive
    assert inbox.plan_for(9, lambda: False, lambda k: None) is got  # held between plans


def test_lockstep_wait_ends_when_stopping():
    inbox, _ = _inbox(True, [])
    assert inbox.plan_for(8, lambda: True, lambda k: None) is None


def test_realtime_takes_the_newest_plan_without_waiting(plan):
    inbox, deliver = _inbox(False, [])
    beats = []
    assert inbox.plan_for(8, lambda: False, beats.append) is None
    assert inbox.waits == 0 and beats == []  # nothing there: no wait
    deliver(to_message(plan, 24, 16, 1.0))
    deliver(to_message(plan, 16, 8, 1.0))  # late and older: not taken over the newer
    assert inbox.plan_for(9, lambda: False, lambda k: None) is not None
    assert inbox._current_due == 24


def test_planner_config_is_checked_before_anything_starts():
    m = load_mission("hybrid_trot")
    assert m.planner.enabled and m.planner.gait == "trot"
    with pytest.raises(ConfigError, match="controller.type"):
        replace(m, controller=replace(m.controller, type="impedance"))
    with pytest.raises(ConfigError, match="multiple"):
        replace(m, planner=replace(m.planner, period_ticks=6))
    with pytest.raises(ConfigError, match="gait"):
        replace(m.planner, gait="gallop")


def test_a_stale_plan_is_not_tracked(plan):
    from controller.config import ImpedanceGains, LocomotionParams
    from controller.locomotion_core import LocomotionCore
    from robot_sim.config import PlantConfig
    from robot_sim.plant import JointTargets, Plant

    plant = Plant(PlantConfig(), np.random.default_rng(0))
    core = LocomotionCore(load_description(), ImpedanceGains(), params=LocomotionParams(stand_s=0.05))
    core.use_plan(plan)  # t0 = 0 s; stale after plan_stale_s = 0.1 s
    for k in range(200):
        s = plant.sense()
        o = core.step(k * 0.0025, 0.0025, s.imu_accel_mps2, s.imu_gyro_radps, s.joint_pos_rad,
                      s.joint_vel_radps, s.joint_tau_nm)
        plant.step(JointTargets(o.q_des, o.dq_des, o.tau_ff, o.kp, o.kd))
    # ticks 20..40 (0.05-0.1 s) track it; from 0.1 s on the loop drives on its own
    assert core.stale_plan_ticks == 200 - 41
    assert o.mode == "wbc" and o.contact_plan.all()  # all wheels down
    assert not plant.fallen(plant.truth())


def test_the_loop_gets_the_planners_schedule_from_the_launch():
    from controller.loop_shell import plan_schedule
    from mission.launch import LaunchDescription, describe

    m = load_mission("hybrid_trot")
    m = replace(m, planner=replace(m.planner, period_ticks=16, latency_ticks=4))
    for actuators in ("ideal", "emulated"):
        launch = LaunchDescription.from_json(describe(replace(m, actuators=actuators)).to_json())
        nodes = {n.name: n for p in launch.processes for n in p.nodes}
        assert plan_schedule(nodes["controller"].params) == nodes["planner"].schedule == Schedule(16, 4)
    launch = describe(replace(m, planner=replace(m.planner, enabled=False)))
    nodes = {n.name: n for p in launch.processes for n in p.nodes}
    assert "planner" not in nodes and plan_schedule(nodes["controller"].params) is None
