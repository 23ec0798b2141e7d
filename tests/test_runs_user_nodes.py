"""Launched runs with user software: the joint-space PD controller of examples/ standing
through CAN for 10 s (its digest the in-process harness's, bit for bit), and a user node
whose step raises, ending the run cleanly with its traceback in the run's log and its
name in the report."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest
from runs_helpers import finish, launch, report, run_dir, run_processes

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]  # launched runs
ROOT = Path(__file__).resolve().parents[1]


def test_the_pd_controller_keeps_the_robot_up_through_can_for_10_s(tmp_path: Path) -> None:
    from mission.harness import ClosedLoop, HarnessConfig

    mission = ROOT / "examples" / "missions" / "stand_joint_pd.yaml"
    rc, out = finish(launch(tmp_path, str(mission), "--no-dashboard"), timeout_s=400.0)
    assert rc == 0, out
    rep = report(tmp_path)
    assert rep["ok"] and rep["falls"] == 0 and rep["sim_time_s"] == pytest.approx(10.0)
    ctrl = rep["nodes"]["controller"]
    assert ctrl["type"] == "examples.joint_pd:JointPd" and ctrl["mode"] == "user"
    assert ctrl["wbc_unusable_steps"] == 0 and ctrl["plugin"]["steps"] in (4000, 4001)
    assert ctrl["rate_hz"] == pytest.approx(400.0, rel=0.01)
    assert rep["tracking"]["base_height_rmse_m"] < 0.03  # the sag of a PD without feed-forward
    assert all(rep["can"][b]["errors"] == 0 for b in ("LF", "RF", "LH", "RH"))
    # The same mission in process (drives on in-process CAN) gives the same trajectory.
    tr = ClosedLoop(HarnessConfig(mission=mission, stop_after_fall_s=None)).run()
    assert tr.digest() == rep["ground_truth_digest"]


def test_a_user_node_that_raises_ends_the_run_cleanly(tmp_path: Path) -> None:
    code = tmp_path / "code"
    code.mkdir()
    (code / "faulty_node.py").write_text(textwrap.dedent('''
        class Faulty:
            """Divides by the tick's distance to 400: fails at tick 400 (1 s)."""

            def __init__(self, setup):
                self.n = 0

            def step(self, inputs):
                self.n += 1.0 / (inputs.tick - 400)
                return None
    '''))
    mission = tmp_path / "faulty.yaml"
    mission.write_text(textwrap.dedent("""
        name: faulty_node
        duration_s: 3.0
        actuators: ideal
        dashboard: false
        plant: {terrain: [{type: flat}]}
        nodes:
          - name: faulty
            host: npc
            entry: faulty_node:Faulty
            period_ticks: 4
            subscribes: {state: lpc/controller/state}
    """))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(code), *filter(None, [os.environ.get("PYTHONPATH")])]))
    out_dir = tmp_path / "runs"
    rc, out = finish(launch(out_dir, str(mission), env=env), timeout_s=240.0)
    assert rc == 1, out
    rdir = run_dir(out_dir)
    rep = report(out_dir)
    assert rep["ok"] is False
    reason = rep["failure_reason"]
    assert reason == ("node faulty failed: ZeroDivisionError: float division by zero (in step at "
                      "tick 400)")
    assert rep["nodes"]["faulty"]["state"] == "failed"
    assert "ZeroDivisionError" in rep["nodes"]["faulty"]["error"]
    assert [f["reaction"] for f in rep["faults"]] == ["abort"]
    assert 0.9 < rep["sim_time_s"] < 3.0  # the plant waited for the node's tick-400 step
    log = (rdir / "logs" / "npc-faulty.log").read_text()
    assert "node faulty failed" in log and "Traceback (most recent call last)" in log
    assert "faulty_node.py" in log and "self.n += 1.0 / (inputs.tick - 400)" in log
    assert not run_processes(rdir)  # every process of the run is gone
