"""The shipped examples, in process: the joint-space PD controller in the loop (through the
in-process drives on CAN) and the roll monitor node, each from its mission file; a user
controller's unusable command falls back to the impedance hold; a user estimator takes
the EKF's place; entry points name both; a user node changes nothing it does not drive,
and a run with one is bit-identical twice."""

from __future__ import annotations

import dataclasses
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from examples.joint_pd import JointPd, JointPdConfig
from examples.roll_monitor import RollMonitor, RollMonitorConfig, roll_rad
from mission.config import load_mission
from mission.harness import ClosedLoop, HarnessConfig, Trajectory
from mission.user_nodes import NodeEntry, with_nodes
from robot_model.so3 import rot_from_wxyz
from rwlink.clock import Schedule
from rwlink.config import from_dict
from rwlink.messages import LocomotionState
from rwlink.nodes import Inputs, NodeSetup

ROOT = Path(__file__).resolve().parents[1]
PD_MISSION = ROOT / "examples" / "missions" / "stand_joint_pd.yaml"
MONITOR_MISSION = ROOT / "examples" / "missions" / "side_ramp_roll_monitor.yaml"


def tilt_deg(tr: Trajectory) -> np.ndarray:
    """Angle between the base z axis and the world z axis per row [deg]."""
    _, x, y, _ = tr.base_quat_wxyz.T
    return np.degrees(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))


def run(mission, **kw) -> tuple[ClosedLoop, Trajectory]:  # noqa: ANN001
    loop = ClosedLoop(HarnessConfig(mission=mission, stop_after_fall_s=None, **kw))
    return loop, loop.run()


# -- the PD controller --------------------------------------------------------------------


def test_the_pd_controller_holds_the_stance_posture_with_its_gains():
    from controller.plugin import ControllerInputs, LoopSetup
    from robot_model.robot import load_description

    desc = load_description()
    pd = JointPd(LoopSetup(desc, 0.0025, 0, JointPdConfig(kp_leg_nm_per_rad=250.0)))
    q0 = np.asarray(desc.q_stand_joints, dtype=float) + 0.01
    out = pd.step(ControllerInputs(0.0, 0.0025, None, q0, np.zeros(16), np.zeros(16), (0.0, 0.0)))
    legs = np.ones(16, dtype=bool)
    legs[3::4] = False
    assert np.allclose(out.q_des[legs], np.asarray(desc.q_stand_joints)[legs])
    assert np.allclose(out.q_des[3::4], q0[3::4])  # the wheels hold where they were
    assert np.allclose(out.kp[legs], 250.0) and np.allclose(out.kp[3::4], 20.0)
    assert not out.tau_ff.any() and not out.dq_des.any()
    later = pd.step(ControllerInputs(1.0, 0.0025, None, q0 + 0.3, np.zeros(16), np.zeros(16),
                                     (0.0, 0.0)))
    assert np.allclose(later.q_des[3::4], q0[3::4])


def test_the_pd_controller_stands_through_can_and_is_bit_identical_twice():
    loop_a, a = run(PD_MISSION, duration_s=1.5)
    assert loop_a.mission.actuators == "emulated" and loop_a.drives is not None
    core = loop_a.core
    assert core.controller_type == "examples.joint_pd:JointPd" and core.mode == "user"
    assert core.unusable_steps == 0 and core.user.steps == a.ticks
    assert a.falls == 0 and tilt_deg(a).max() < 1.0
    h = a.base_pos_m[:, 2]
    assert 0.55 < h.min() and h.max() < 0.65  # stands (stance height 0.62 m), sagging a bit
    _, b = run(PD_MISSION, duration_s=1.5)
    assert np.array_equal(a.base_pos_m, b.base_pos_m)
    assert np.array_equal(a.base_quat_wxyz, b.base_quat_wxyz)
    assert a.digest() == b.digest()


class _Scripted:
    """A user controller whose command is NaN on the ticks it is told to."""

    bad_ticks: set[int] = set()

    def __init__(self, setup) -> None:  # noqa: ANN001
        self.pd = JointPd(dataclasses.replace(setup, config=JointPdConfig()))
        self.k = 0

    def step(self, inputs):  # noqa: ANN001, ANN201
        out = self.pd.step(inputs)
        self.k += 1
        if self.k - 1 in self.bad_ticks:
            return dataclasses.replace(out, tau_ff=np.full(16, np.nan))
        return out


def test_an_unusable_user_command_is_replaced_by_the_impedance_hold_then_latched(monkeypatch):
    monkeypatch.setattr(_Scripted, "bad_ticks", {10, 11, 20, 21, 22, 23, 24})
    m = load_mission("stand", sets=(f"controller.type={__name__}:_Scripted",
                                    "controller.locomotion.max_consecutive_failures=5"))
    loop = ClosedLoop(HarnessConfig(mission=m, actuators="ideal", duration_s=0.2))
    modes = [loop.step().output.mode for _ in range(40)]
    assert modes[:10] == ["user"] * 10
    assert modes[10:12] == ["fallback"] * 2 and modes[12:20] == ["user"] * 8  # one tick each
    assert modes[20:] == ["fallback"] * 20  # five in a row latch the hold
    assert loop.core.unusable_steps == 7 and loop.core.user.k == 25  # not asked again
    hold = loop.core.hold.step(np.zeros(16))
    assert np.allclose(loop.step().output.kp, hold.kp)


# -- a user estimator and entry points -----------------------------------------------------


class EkfCopy:
    """A user estimator that is the built-in EKF behind the plugin interface."""

    def __init__(self, setup) -> None:  # noqa: ANN001
        from estimator import StateEstimator

        self.ekf = StateEstimator(desc=setup.desc)
        self.calls = 0

    def initialize(self, *args, **kw):  # noqa: ANN002, ANN003, ANN201
        return self.ekf.initialize(*args, **kw)

    def step(self, *args):  # noqa: ANN002, ANN201
        self.calls += 1
        return self.ekf.step(*args)


def test_a_user_estimator_takes_the_ekfs_place():
    m = load_mission("stand", sets=(f"estimator.type={__name__}:EkfCopy",))
    loop_u, user = run(m, actuators="ideal", duration_s=0.5)
    assert loop_u.core.estimator_type == f"{__name__}:EkfCopy"
    assert loop_u.core.estimator.calls == user.ticks - 1  # the first tick initializes
    _, ekf = run("stand", actuators="ideal", duration_s=0.5)
    assert np.array_equal(user.base_pos_m, ekf.base_pos_m)


@pytest.fixture
def installed_examples(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A distribution declaring the examples as entry points, as a pip-installed package of
    a user's would."""
    info = tmp_path / "rw_examples-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: rw-examples\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent(f"""
        [rollerwalk.controllers]
        joint_pd = examples.joint_pd:JointPd

        [rollerwalk.estimators]
        ekf_copy = {__name__}:EkfCopy

        [rollerwalk.nodes]
        roll_monitor = examples.roll_monitor:RollMonitor
    """))
    monkeypatch.syspath_prepend(str(tmp_path))


def test_entry_point_names_select_the_examples(installed_examples):
    m = load_mission(PD_MISSION, sets=("controller.type=joint_pd", "estimator.type=ekf_copy"))
    m = with_nodes(m, from_dict(NodeEntry, {
        "name": "roll_monitor", "host": "operator", "entry": "roll_monitor", "period_ticks": 4,
        "subscribes": {"state": "lpc/controller/state"}, "publishes": {"alarm": "Alarm"}}))
    loop, by_name = run(m, duration_s=0.25)
    assert loop.core.controller_type == "examples.joint_pd:JointPd"
    assert loop.core.estimator_type == f"{__name__}:EkfCopy"
    assert isinstance(loop.nodes.core("roll_monitor"), RollMonitor)
    _, by_reference = run(PD_MISSION, duration_s=0.25)
    assert by_name.digest() == by_reference.digest()


# -- the roll monitor ------------------------------------------------------------------------


def state(tick: int, roll_deg: float, pitch_deg: float = 0.0) -> LocomotionState:
    r, p = math.radians(roll_deg) / 2, math.radians(pitch_deg) / 2
    qr = np.array([math.cos(r), math.sin(r), 0.0, 0.0])
    qp = np.array([math.cos(p), 0.0, math.sin(p), 0.0])
    w1, x1, y1, z1 = qp
    w2, x2, y2, z2 = qr  # q = qp * qr: roll first, then pitch (ZYX)
    q = [w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
         w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2]
    return LocomotionState(tick, tick * 0.0025, [0.0, 0.0, 0.6], q, [0.0] * 3, [0.0] * 3,
                           [True] * 4, [0.0] * 12, [0.0, 0.0, 1.0], 0.0, 0.0, [0.0] * 3, 0.0,
                           "wbc", 0, 0.5)


def test_roll_is_the_zyx_roll_of_the_orientation():
    for roll, pitch in ((5.0, 0.0), (-12.0, 7.0), (30.0, -20.0)):
        q = state(0, roll, pitch).est_quat_wxyz
        assert math.degrees(roll_rad(q)) == pytest.approx(roll, abs=1e-9)
        R = rot_from_wxyz(np.asarray(q))
        assert math.degrees(math.atan2(R[2, 1], R[2, 2])) == pytest.approx(roll, abs=1e-9)


def test_the_monitor_raises_past_the_limit_and_clears_below_it_with_hysteresis():
    mon = RollMonitor(NodeSetup("m", "operator", "lockstep", 0.0025, Schedule(4, 1), 0,
                                RollMonitorConfig(roll_limit_deg=8.0, clear_margin_deg=1.0)))
    rolls = [0.0, 7.9, -8.2, 12.0, 7.5, 7.2, 6.9, 8.1, -9.0, 0.0]
    verdicts = []
    for i, r in enumerate(rolls):
        out = mon.step(Inputs(4 * i, 0.01 * i, 4 * i + 1, "state", {"state": state(4 * i, r, 3.0)}))
        verdicts.append(None if not out else out["alarm"].active)
    assert verdicts == [None, None, True, None, None, None, False, True, None, False]
    s = mon.summary()
    assert s["alarms_raised"] == 2 and s["max_abs_roll_deg"] == pytest.approx(12.0)
    assert s["first_raised_s"] == pytest.approx(0.02)


def test_a_user_node_changes_nothing_it_does_not_drive():
    m = load_mission(MONITOR_MISSION)
    plain = dataclasses.replace(m, nodes=())
    loop, with_monitor = run(m, duration_s=0.5)
    _, without = run(plain, duration_s=0.5)
    assert np.array_equal(with_monitor.base_pos_m, without.base_pos_m)
    assert loop.nodes.core("roll_monitor").summary()["max_abs_roll_deg"] < 1.0
    assert loop.nodes.outputs["roll_monitor"] == []  # flat ground: no alarm


def test_the_harness_digest_is_the_plants():
    from robot_sim.metrics import TruthMetrics

    _, tr = run("stand", actuators="ideal", duration_s=0.3)
    metrics = TruthMetrics(50.0, tr.tick_s)
    for r in range(tr.ticks):  # the plant's tick r + 1
        metrics.update(r + 1, tr.base_pos_m[r], tr.base_quat_wxyz[r], tr.base_linvel_mps[r],
                       np.zeros(16), np.zeros(16), None, False)
    assert tr.digest() == metrics.digest


@pytest.mark.slow  # a 9.5 s closed loop with the WBC
def test_the_monitor_mission_raises_and_clears_its_alarm_on_the_side_ramp():
    loop, tr = run(MONITOR_MISSION)
    assert tr.falls == 0
    alarms = [(k * tr.tick_s, m) for k, topic, m in loop.nodes.outputs["roll_monitor"]]
    assert [m.active for _, m in alarms] == [True, False]
    (t_up, up), (t_down, down) = alarms
    assert 3.5 < t_up < 5.5 and 5.5 < t_down < 7.5
    assert abs(up.value) > math.radians(8.0) > abs(down.value)
    summary = loop.nodes.core("roll_monitor").summary()
    assert 8.5 < summary["max_abs_roll_deg"] < 14.0
    # the estimate's roll the monitor saw is the true one within a degree
    _, x, y, _ = tr.base_quat_wxyz.T
    w = tr.base_quat_wxyz[:, 0]
    z = tr.base_quat_wxyz[:, 3]
    true_roll = np.degrees(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))
    assert abs(np.abs(true_roll).max() - summary["max_abs_roll_deg"]) < 1.0


def test_the_examples_load_nothing_of_the_plant_and_parsing_their_missions_loads_them_not():
    """The PD controller runs in the LPC's loop and the monitor on the operator host: like
    the onboard packages, they load no MuJoCo; a mission naming them is parsed without
    importing them (they are imported once, before the launch)."""
    import json
    import os
    import subprocess
    import sys

    def fresh(code: str) -> list[str]:
        out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                             text=True, timeout=110, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout.strip().splitlines()[-1])

    assert fresh(f"""
import json, sys
from mission.config import load_mission
for name in ("stand_joint_pd", "side_ramp_roll_monitor"):
    load_mission("{ROOT}/examples/missions/" + name + ".yaml")
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in ("examples", "pinocchio"))))
""") == []
    assert fresh("""
import json, sys
import examples.joint_pd, examples.roll_monitor
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in ("mujoco", "robot_sim"))))
""") == []


def test_the_loops_statistics_name_the_user_controller_and_carry_its_summary():
    from controller.loop_shell import CoreStats

    loop = ClosedLoop(HarnessConfig(mission=PD_MISSION, actuators="ideal", duration_s=0.05))
    stats = CoreStats(loop.core)
    for _ in range(3):
        loop.step()
        stats.add(0.0)
    ctrl, est = stats.controller(0.0025), stats.estimator(0.0025)
    assert (ctrl["type"], ctrl["mode"], ctrl["plugin"]) == ("examples.joint_pd:JointPd", "user",
                                                            {"steps": 3})
    assert est["type"] == "ekf" and "plugin" not in est
