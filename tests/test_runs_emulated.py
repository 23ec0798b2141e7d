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

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]  # launched runs
DBC = Path(__file__).resolve().parents[1] / "actuator_emulator" / "protocol" / "rollerwalk.dbc"


def _stand_mission(tmp_path: Path, layout: str, duration_s: float) -> str:
    """A stand mission file with the CAN frame layout ``layout``."""
    path = tmp_path / f"stand_{layout}.yaml"
    path.write_text(f"name: stand_{layout}\nduration_s: {duration_s}\ndashboard: false\n"
                    f"can: {{layout: {layout}}}\n")
    return str(path)


#: Frames per bus and tick of each layout: per_leg COMMAND_FD + STATE_FD; per_drive
#: SYNC + 4 COMMAND + 4 STATE.
FRAMES_PER_TICK = {"per_leg": 2, "per_drive": 9}


def test_stand_through_can_two_runs_at_once_in_both_frame_layouts(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    pa = launch(a, _stand_mission(tmp_path, "per_leg", 1.5), "--seed", "3")
    pb = launch(b, _stand_mission(tmp_path, "per_drive", 1.5), "--seed", "3")
    (ra, oa), (rb, ob) = finish(pa, 240), finish(pb, 240)
    assert ra == 0, oa
    assert rb == 0, ob
    rep_a, rep_b = report(a), report(b)
    # Lockstep through CAN is deterministic too, the runs' buses stay apart, and the two
    # frame layouts carry the same values at the same ticks: the same trajectory.
    assert rep_a["ground_truth_digest"] == rep_b["ground_truth_digest"]
    for rep, layout in ((rep_a, "per_leg"), (rep_b, "per_drive")):
        assert rep["ok"] and rep["falls"] == 0
        assert rep["tracking"]["base_height_rmse_m"] < 0.02
        for bus in BUS_NAMES:
            c = rep["can"][bus]
            assert 0 < c["load_pct"] < 80, c
            assert c["errors"] == 0 and 600 * FRAMES_PER_TICK[layout] < c["frames"] \
                < 620 * FRAMES_PER_TICK[layout] + 400, c
            d = rep["nodes"][f"drives_{bus}"]
            assert d["rate_hz"] == pytest.approx(400.0, rel=0.01) and d["decode_errors"] == 0
        m = rep["nodes"]["drive_master"]
        assert m["decode_errors"] == 0 and m["outputs"] == 601, {k: m[k] for k in m if k != "drives"}
        assert all(v["state"] == "OPERATION_ENABLED" for v in m["drives"].values())


@pytest.mark.parametrize("layout", ["per_leg", "per_drive"])
def test_can_log_replays_with_python_can_and_decodes_with_cantools(tmp_path: Path,
                                                                    layout: str) -> None:
    rc, out = finish(launch(tmp_path / "runs", _stand_mission(tmp_path, layout, 0.5)), 240)
    assert rc == 0, out
    log = run_dir(tmp_path / "runs") / "can" / "LF.log"
    frames = list(can.LogReader(str(log)))
    assert len(frames) > 200 * FRAMES_PER_TICK[layout]
    assert all(f.is_fd for f in frames)
    assert frames[-1].timestamp == pytest.approx(0.5, abs=0.01)  # sim time, not wall time
    player = subprocess.run([sys.executable, "-m", "can.player", "-i", "virtual", "-c", "replay",
                             "--ignore-timestamps", str(log)], capture_output=True, timeout=120)
    assert player.returncode == 0, player.stderr
    decoded = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line",
                              str(DBC)], stdin=log.open("rb"), capture_output=True, timeout=120)
    text = decoded.stdout.decode()
    assert decoded.returncode == 0, decoded.stderr
    names = {"per_leg": ("COMMAND_FD(", "STATE_FD(", "WHEEL_q_ref:", "HAA_state: OPERATION_ENABLED"),
             "per_drive": ("SYNC(", "COMMAND_HAA(", "STATE_WHEEL(", "OPERATION_ENABLED")}[layout]
    for name in (*names, "JOINT_PD"):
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
    assert isinstance(rep["nodes"]["plant"]["deadline_misses_by_producer"]["drives"], int)
    for bus in BUS_NAMES:
        assert f"drives_{bus}" in rep["nodes"]
    assert isinstance(rep["nodes"]["drive_master"]["deadline_misses"], int)
