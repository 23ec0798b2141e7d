"""End-to-end runs: real processes, real Zenoh on loopback, the report contract."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh
from runs_helpers import (
    finish,
    launch,
    node_process,
    report,
    run_dir,
    run_processes,
    sigint,
    wait_running,
)

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]  # launched runs
IDEAL = ("--actuators", "ideal")

CONTRACT = ("mission", "mode", "seed", "ok", "failure_reason", "sim_time_s", "wall_time_s", "rtf",
            "ground_truth_digest", "distance_m", "mean_speed_mps", "max_speed_mps", "cot_mech",
            "falls", "tracking", "estimator", "nodes", "can", "faults", "mission_result")


def _mission_file(tmp: Path, duration_s: float, policy: str = "abort") -> Path:
    path = tmp / f"stand_{policy}.yaml"
    path.write_text(
        "name: stand_test\n"
        f"duration_s: {duration_s}\n"
        f"supervision: {{policy: {policy}, stale_after_s: 0.3}}\n"
        "plant:\n  terrain: [{type: flat}]\n"
    )
    return path


def test_lockstep_same_seed_same_digest_concurrently_other_seed_differs(tmp_path: Path) -> None:
    # Two runs at once with one seed, on a machine loaded by a busy loop as well
    # as by each other; then another seed.
    a, b = tmp_path / "a", tmp_path / "b"
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        pa, pb = launch(a, "stand", "--duration", "1.5", "--seed", "7", *IDEAL, "--no-dashboard"), \
            launch(b, "stand", "--duration", "1.5", "--seed", "7", *IDEAL, "--no-dashboard")
        (ra, oa), (rb, ob) = finish(pa), finish(pb)
    finally:
        hog.kill()
        hog.wait()
    assert ra == 0, oa
    assert rb == 0, ob
    rep_a, rep_b = report(a), report(b)
    assert rep_a["run_id"] != rep_b["run_id"]
    assert rep_a["ground_truth_digest"] == rep_b["ground_truth_digest"]
    # Each run saw only its own plant: exactly one command per published tick.
    for rep in (rep_a, rep_b):
        assert rep["nodes"]["controller"]["outputs"] == 601  # ticks 0..600
        assert rep["nodes"]["controller"]["decode_errors"] == 0
    c = tmp_path / "c"
    rc, oc = finish(launch(c, "stand", "--duration", "1.5", "--seed", "8", *IDEAL, "--no-dashboard"))
    assert rc == 0, oc
    assert report(c)["ground_truth_digest"] != rep_a["ground_truth_digest"]


def test_report_contract_and_run_folder(tmp_path: Path) -> None:
    rc, out = finish(launch(tmp_path, "stand", "--duration", "1.0", *IDEAL))
    assert rc == 0, out
    rdir = run_dir(tmp_path)
    rep = report(tmp_path)
    for k in CONTRACT:
        assert k in rep, k
    assert rep["ok"] is True and rep["falls"] == 0
    assert rep["sim_time_s"] == pytest.approx(1.0)
    assert rep["tracking"]["base_height_rmse_m"] < 0.02
    assert rep["rtf"] == pytest.approx(rep["sim_time_s"] / rep["loop_wall_time_s"])
    for name in ("plant", "controller", "mission", "estimator", "planner", "dashboard"):
        assert set(rep["nodes"][name]) >= {"rate_hz", "deadline_misses", "solve_ms_p50",
                                           "solve_ms_p99", "decode_errors"}
    assert rep["nodes"]["controller"]["rate_hz"] == pytest.approx(400.0, rel=1e-6)
    # The EKF runs in the loop on the robot's own sensors; the plant scores it.
    est = rep["estimator"]
    assert est["velocity_rmse_mps"] < 0.05 and est["roll_pitch_rmse_deg"] < 0.5, est
    assert est["position_drift_pct"] is None and est["position_drift_m"] < 0.05, est
    assert rep["nodes"]["estimator"]["rate_hz"] == pytest.approx(400.0, rel=1e-6)
    assert rep["tracking"]["base_velocity_rmse_mps"] is None  # impedance: no reference
    for f in ("mission.yaml", "launch.json", "zenoh.json5", "logs/world-plant.log",
              "logs/lpc-locomotion.log"):
        assert (rdir / f).exists(), f
    zenoh.Config.from_file(str(rdir / "zenoh.json5"))  # outside tools can attach
    # The recording: Rerun's own tooling reads it, and it holds the robot and the truth.
    from test_dashboard import entity_rows, rrd_chunks

    rows = {p.lstrip("/") for p in entity_rows(rrd_chunks(rdir / "recording.rrd"))}
    assert any(p.startswith("world/robot/") for p in rows), sorted(rows)
    assert "world/base/truth" in rows and {"gait/LF", "gait/RH"} <= rows
    assert rep["nodes"]["dashboard"]["decode_errors"] == 0
    # every 8th tick of truth (truth/preview, 50 Hz) at least, plus heartbeats
    assert rep["nodes"]["dashboard"]["messages_by_kind"]["truth"] == 400 // 8 + 1


def test_garbage_on_an_input_key_is_counted_and_run_goes_on(tmp_path: Path) -> None:
    proc = launch(tmp_path, "stand", "--duration", "15", *IDEAL)
    rdir = wait_running(tmp_path, proc)
    ctx = json.loads((rdir / "context.json").read_text())
    sensors_key = f"rw/{ctx['run_id']}/world/plant/sensors"
    with zenoh.open(zenoh.Config.from_file(str(rdir / "zenoh.json5"))) as s:
        time.sleep(0.5)
        for i in range(50):
            s.put(sensors_key, b"\x93garbage" + bytes([i]))
        time.sleep(0.3)
        replies = [r.ok for r in s.get(f"rw/{ctx['run_id']}/lpc/controller/stats", timeout=3.0)
                   if r.ok is not None]
    assert replies, "no stats reply from the controller"
    live = json.loads(replies[0].payload.to_bytes())
    assert live["decode_errors"] == 50
    rc, out = finish(proc)
    assert rc == 0, out
    rep = report(tmp_path)
    assert rep["ok"] and rep["nodes"]["controller"]["decode_errors"] == 50


def test_sigint_stops_everything(tmp_path: Path) -> None:
    proc = launch(tmp_path, "stand", "--duration", "60", *IDEAL)
    rdir = wait_running(tmp_path, proc)
    assert len(run_processes(rdir)) >= 2
    sigint(proc)
    rc, out = finish(proc, 30)
    assert rc == 1, out
    rep = report(tmp_path)
    assert rep["ok"] is False and "SIGINT" in rep["failure_reason"]
    time.sleep(0.2)
    assert run_processes(rdir) == [], "orphans left behind"


@pytest.mark.parametrize("how", ["crash", "hang"])
def test_crashed_or_hung_node_is_detected_and_aborts_the_run(tmp_path: Path, how: str) -> None:
    """The supervisor sees the node stop beating, aborts the run long before its end and
    names the node (how fast it sees it is a figure of ``make bench``)."""
    proc = launch(tmp_path, str(_mission_file(tmp_path, 60.0)), *IDEAL)
    rdir = wait_running(tmp_path, proc)
    victim = node_process(rdir, "lpc-locomotion")
    t_fault = time.time()
    victim.send_signal(signal.SIGKILL if how == "crash" else signal.SIGSTOP)
    rc, out = finish(proc, 60)
    assert rc == 1, out
    rep = report(tmp_path)
    assert rep["faults"], rep
    fault = rep["faults"][0]
    assert fault["reaction"] == "abort" and fault["recovered"] is False
    assert fault["detected_wall_unix"] >= t_fault, fault  # seen after it happened
    assert rep["sim_time_s"] < 60.0 and rep["ok"] is False
    assert "lpc-locomotion" in rep["failure_reason"] or "controller" in rep["failure_reason"]
    time.sleep(0.2)
    assert run_processes(rdir) == []


def test_restart_policy_brings_the_controller_back(tmp_path: Path) -> None:
    proc = launch(tmp_path, str(_mission_file(tmp_path, 8.0, policy="restart")), *IDEAL)
    rdir = wait_running(tmp_path, proc)
    node_process(rdir, "lpc-locomotion").kill()
    rc, out = finish(proc, 90)
    rep = report(tmp_path)
    assert rep["faults"] and rep["faults"][0]["reaction"] == "restart", rep["faults"]
    assert rep["faults"][0]["recovered"] is True
    assert rep["mission_result"]["restarts"] == 1
    assert rc == 0, out
    assert rep["sim_time_s"] == pytest.approx(8.0)


def test_bad_mission_is_rejected_before_anything_starts(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nmode: warp\n")
    out = tmp_path / "runs"
    rc, text = finish(launch(out, str(bad)))
    assert rc == 2
    assert "$.mode" in text and "lockstep" in text and "realtime" in text
    assert not out.exists(), "a run folder was created for a rejected mission"
    bad.write_text("name: bad\nplant: {terrain: [{type: lava}]}\n")
    rc, text = finish(launch(out, str(bad)))
    assert rc == 2 and "lava" in text and "incline" in text
    assert not out.exists()


def test_missions_lists_builtins() -> None:
    import subprocess

    from runs_helpers import ROLLERWALK

    out = subprocess.run([*ROLLERWALK, "missions"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "stand" in out.stdout


def test_router_endpoint_option(tmp_path: Path) -> None:
    from rwlink.session import free_loopback_endpoint

    ep = free_loopback_endpoint()
    cfg = {"mode": "router", "listen": {"endpoints": [ep]},
           "scouting": {"multicast": {"enabled": False}}}
    with zenoh.open(zenoh.Config.from_json5(json.dumps(cfg))):
        path = tmp_path / "router.yaml"
        path.write_text(f"name: via_router\nduration_s: 1.0\nactuators: ideal\n"
                        f"zenoh: {{router: '{ep}'}}\n")
        rc, out = finish(launch(tmp_path / "runs", str(path)))
    assert rc == 0, out
    rep = report(tmp_path / "runs")
    assert rep["ok"] and rep["nodes"]["controller"]["outputs"] == 401
    assert json.loads((run_dir(tmp_path / "runs") / "zenoh.json5").read_text())["mode"] == "client"


def test_realtime_paces_to_the_wall_clock_and_counts_late_outputs(tmp_path: Path) -> None:
    path = tmp_path / "rt.yaml"
    # One participant needs 4 ms of work per 2.5 ms tick: most of its outputs are late.
    path.write_text("name: rt\nduration_s: 2.0\nmode: realtime\nactuators: ideal\n"
                    "dashboard: false\nidle_participants: 1\nidle_work_ms: 4.0\n"
                    # a saturated machine: supervision is not what this test is about
                    "supervision: {stale_after_s: 2.0}\n")
    rc, out = finish(launch(tmp_path / "runs", str(path)))
    assert rc == 0, out
    rep = report(tmp_path / "runs")
    assert rep["mode"] == "realtime" and rep["falls"] == 0
    # Paced: never faster than the wall clock (a slow machine only lowers it); and the
    # plant never waits for the late participant: every tick of the duration ran.
    assert rep["rtf"] <= 1.05, rep["rtf"]
    assert rep["sim_time_s"] == pytest.approx(2.0)
    misses = rep["nodes"]["plant"]["deadline_misses_by_producer"]
    assert misses["idle0"] > 400, misses  # of 800 ticks
    assert rep["nodes"]["idle0"]["deadline_misses"] == misses["idle0"]
    assert isinstance(misses["controller"], int)
