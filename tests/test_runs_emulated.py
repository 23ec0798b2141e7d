"""End-to-end runs through the drive emulators and the four CAN buses (udp_multicast)."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest
from runs_helpers import finish, launch, report, run_dir, wait_running

from actuator_emulator.protocol.buses import open_run_bus
from actuator_emulator.protocol.codec import BUS_NAMES

pytestmark = pytest.mark.timeout(300)
DBC = Path(__file__).resolve().parents[1] / "actuator_emulator" / "protocol" / "rollerwalk.dbc"


def test_stand_through_can_two_runs_at_once(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    pa = launch(a, "stand", "--duration", "1.5", "--seed", "3")
    pb = launch(b, "stand", "--duration", "1.5", "--seed", "3")
    (ra, oa), (rb, ob) = finish(pa, 240), finish(pb, 240)
    assert ra == 0, oa
    assert rb == 0, ob
    rep_a, rep_b = report(a), report(b)
    # Lockstep through CAN is deterministic too, and the runs' buses stay apart.
    assert rep_a["ground_truth_digest"] == rep_b["ground_truth_digest"]
    for rep in (rep_a, rep_b):
        assert rep["ok"] and rep["falls"] == 0
        assert rep["tracking"]["base_height_rmse_m"] < 0.02
        for bus in BUS_NAMES:
            c = rep["can"][bus]
            assert 0 < c["load_pct"] < 80, c
            assert c["errors"] == 0 and c["frames"] > 600 * 9, c
            d = rep["nodes"][f"drives_{bus}"]
            assert d["rate_hz"] == pytest.approx(400.0, rel=0.01) and d["decode_errors"] == 0
        m = rep["nodes"]["drive_master"]
        assert m["decode_errors"] == 0 and m["outputs"] == 601, {k: m[k] for k in m if k != "drives"}
        assert all(v["state"] == "OPERATION_ENABLED" for v in m["drives"].values())


def test_can_log_replays_with_python_can_and_decodes_with_cantools(tmp_path: Path) -> None:
    rc, out = finish(launch(tmp_path, "stand", "--duration", "0.5"), 240)
    assert rc == 0, out
    log = run_dir(tmp_path) / "can" / "LF.log"
    frames = list(can.LogReader(str(log)))
    assert len(frames) > 200 * 9
    assert frames[-1].timestamp == pytest.approx(0.5, abs=0.01)  # sim time, not wall time
    player = subprocess.run([sys.executable, "-m", "can.player", "-i", "virtual", "-c", "replay",
                             "--ignore-timestamps", str(log)], capture_output=True, timeout=120)
    assert player.returncode == 0, player.stderr
    decoded = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line",
                              str(DBC)], stdin=log.open("rb"), capture_output=True, timeout=120)
    text = decoded.stdout.decode()
    assert decoded.returncode == 0, decoded.stderr
    for name in ("SYNC(", "COMMAND_HAA(", "STATE_WHEEL(", "OPERATION_ENABLED", "JOINT_PD"):
        assert name in text, name


def test_garbage_frames_on_a_bus_are_counted_and_the_run_goes_on(tmp_path: Path) -> None:
    proc = launch(tmp_path, "stand", "--duration", "4")
    rdir = wait_running(tmp_path, proc, 120)
    run_id = json.loads((rdir / "context.json").read_text())["run_id"]
    with open_run_bus("udp_multicast", run_id, "LF", side="master") as bus:  # a rogue master
        time.sleep(0.3)
        for i in range(20):  # a COMMAND id with a payload of the wrong length
            bus.send(can.Message(arbitration_id=0x201, data=bytes([i] * 5), is_extended_id=False,
                                 is_fd=True))
            time.sleep(0.005)
    rc, out = finish(proc, 240)
    assert rc == 0, out
    rep = report(tmp_path)
    assert rep["can"]["LF"]["errors"] >= 15, rep["can"]["LF"]  # udp may drop a few
    assert rep["can"]["RF"]["errors"] == 0
    assert rep["falls"] == 0


def test_realtime_through_can_keeps_standing(tmp_path: Path) -> None:
    path = tmp_path / "rt.yaml"
    # A saturated machine (seven processes on two cores): supervision is not the subject.
    path.write_text("name: rt_can\nduration_s: 2.0\nmode: realtime\ndashboard: false\n"
                    "supervision: {stale_after_s: 2.0}\n")
    rc, out = finish(launch(tmp_path / "runs", str(path)), 240)
    assert rc == 0, out
    rep = report(tmp_path / "runs")
    assert rep["falls"] == 0 and rep["rtf"] <= 1.05
    # Late drive outputs and STATE frames are counted, not fatal: the last values hold.
    for bus in BUS_NAMES:
        assert isinstance(rep["nodes"]["plant"]["deadline_misses_by_producer"][f"drives_{bus}"],
                          int)
    assert isinstance(rep["nodes"]["drive_master"]["deadline_misses"], int)
