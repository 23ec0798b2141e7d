"""``make bench``: the foundation's figures, measured side by side in one run.

- Zenoh round trip between two processes on loopback (p50, p99);
- plant physics steps per second (MuJoCo, contacts, ideal actuators) and the
  impedance controller's step time, in-process;
- lockstep ticks per second of a full launch with N extra idle participants;
- CAN: frames per second per bus, CPU per frame (send, receive, encode, decode);
- perception, in-process: the plant tick with and without the depth sensors and the
  artifact detector, and the perception core's map update per scan (p50, p99);
- the ``stand`` mission side by side: ideal actuators vs the drive emulators on CAN,
  each with and without the dashboard; the emulated tick broken down into plant
  step, drive step and the locomotion loop's cycle (SYNC -> STATE -> COMMAND);
- the drive emulator cores' cost per tick (one bus: three SEA drives and a wheel);
- how long the supervisor takes to see a crashed or a hung locomotion process.

``python -m benchmarks.run dashboard`` measures the dashboard's cost alone: stand and
drive_flat through CAN, with and without it, alternating, RTF side by side.

Results are printed and written to ``runs/bench-<stamp>.json``, and the headline
figures to ``docs/performance.md`` (``benchmarks/performance.py``).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from benchmarks import performance


def zenoh_rtt(n: int = 3000) -> dict[str, float]:
    from rwlink.session import ZenohSettings, free_loopback_endpoint, open_session

    ep = free_loopback_endpoint()
    prefix = f"bench/{time.monotonic_ns()}"
    lat: list[float] = []
    got = threading.Event()
    ready = threading.Event()
    with open_session(ZenohSettings(listen=(ep,))) as s:
        def on_pong(sample) -> None:  # noqa: ANN001
            lat.append(time.perf_counter_ns() - int(sample.payload.to_bytes()))
            got.set()

        subs = [s.declare_subscriber(f"{prefix}/pong", on_pong),
                s.declare_subscriber(f"{prefix}/ready", lambda _s: ready.set())]
        pub = s.declare_publisher(f"{prefix}/ping", express=True)
        echo = subprocess.Popen([sys.executable, "-m", "benchmarks.zenoh_echo", ep, prefix])
        try:
            ready.wait(30)
            time.sleep(0.5)
            lost = 0
            for i in range(n + 200):
                got.clear()
                pub.put(str(time.perf_counter_ns()).encode())
                if not got.wait(1.0):
                    lost += 1
                if i == 199:
                    lat.clear()  # warm-up
            pub.put(b"quit")
            echo.wait(10)
        finally:
            if echo.poll() is None:
                echo.kill()
            for x in subs:
                x.undeclare()
    us = np.asarray(lat) / 1e3
    return {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "samples": int(us.size), "lost": lost}


def fresh_process(module: str, *args: str) -> dict:
    """A component benchmark run as ``python -m module`` (it prints its figures as JSON).
    Run in this process after the launches, the estimator's and the WBC's step times
    were about twice those of a fresh process (estimator p50 0.28 vs 0.15 ms, WBC
    1.16 vs 0.57 ms); what in this process causes it was not pinned down."""
    out = subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True,
                         check=True, timeout=900)
    return json.loads(out.stdout)


def plant_speed(ticks: int = 2000) -> dict[str, float]:
    from controller.config import ImpedanceGains
    from controller.impedance import ImpedanceController
    from robot_sim.config import PlantConfig
    from robot_sim.plant import JointTargets, Plant

    cfg = PlantConfig()
    plant = Plant(cfg, np.random.default_rng(0))
    ctrl = ImpedanceController(plant.desc, ImpedanceGains())
    step_s, ctrl_s = [], []
    for _ in range(ticks):
        s = plant.sense()
        t0 = time.perf_counter()
        o = ctrl.step(s.joint_pos_rad)
        t1 = time.perf_counter()
        plant.step(JointTargets(o.q_des, o.dq_des, o.tau_ff, o.kp, o.kd))
        t2 = time.perf_counter()
        ctrl_s.append(t1 - t0)
        step_s.append(t2 - t1)
    tick_us = np.asarray(step_s) * 1e6
    return {"physics_steps_per_s": float(cfg.substeps / np.mean(step_s)),
            "tick_us_p50": float(np.percentile(tick_us, 50)),
            "tick_us_p99": float(np.percentile(tick_us, 99)),
            "impedance_step_us_p50": float(np.percentile(np.asarray(ctrl_s) * 1e6, 50))}


def launch_figures(idle: int, duration_s: float, actuators: str = "ideal",
                   dashboard: bool = False, mission: str = "stand") -> dict[str, object]:
    from mission.config import load_mission, replace
    from mission.launcher import Launcher
    from mission.progress import Progress

    cfg = replace(load_mission(mission), duration_s=duration_s, idle_participants=idle,
                  actuators=actuators, dashboard=dashboard)
    with tempfile.TemporaryDirectory() as tmp:
        rep, _ = Launcher(cfg, Path(tmp), Progress("bench", duration_s, enabled=False)).run()
    n = rep["nodes"]
    ticks = n["plant"].get("ticks") or 0
    out: dict[str, object] = {
        "ok": rep["ok"], "ticks_per_s": ticks / rep["loop_wall_time_s"], "rtf": rep["rtf"],
        "wall_time_s": rep["wall_time_s"], "loop_wall_time_s": rep["loop_wall_time_s"],
        "plant_step_ms_p50": n["plant"]["solve_ms_p50"],
        "controller_solve_ms_p50": n["controller"]["solve_ms_p50"],
        "controller_solve_ms_p99": n["controller"]["solve_ms_p99"],
        "estimator_solve_ms_p50": n["estimator"]["solve_ms_p50"],
        "estimator_solve_ms_p99": n["estimator"]["solve_ms_p99"],
        "falls": rep["falls"], "max_speed_mps": rep["max_speed_mps"]}
    if actuators == "emulated":
        out["drive_step_ms_p50"] = n["drives_LF"]["solve_ms_p50"]
        out["locomotion_cycle_ms_p50"] = n["drive_master"]["solve_ms_p50"]
        out["locomotion_cycle_ms_p99"] = n["drive_master"]["solve_ms_p99"]
        out["can"] = rep["can"]
        sim = rep["sim_time_s"] or 1.0
        out["can_frames_per_s_per_bus"] = {b: c["frames"] / sim for b, c in rep["can"].items()}
    return out


def fault_detection(how: str, stale_after_s: float = 0.3) -> dict[str, object]:
    """Wall time [s] from killing (``crash``) or stopping (``hang``) the locomotion process
    of a running ``stand`` mission (ideal actuators) to the supervisor's fault record."""
    import os
    import signal

    import psutil

    from mission.config import SupervisionConfig, load_mission, replace
    from mission.launcher import Launcher
    from mission.progress import Progress

    cfg = replace(load_mission("stand"), duration_s=60.0, actuators="ideal", dashboard=False,
                  supervision=SupervisionConfig(policy="abort", stale_after_s=stale_after_s))
    injected: dict[str, float] = {}

    def inject(tmp: Path) -> None:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:  # the plant past start-up, into the ticks
            logs = list(tmp.glob("*/logs/world-plant.log"))
            if logs and "robot description" in logs[0].read_text():
                break
            time.sleep(0.1)
        time.sleep(1.5)
        for p in psutil.Process().children(recursive=True):
            if p.cmdline()[-1:] == ["lpc-locomotion"]:
                injected["wall_unix"] = time.time()
                os.kill(p.pid, signal.SIGKILL if how == "crash" else signal.SIGSTOP)
                return

    with tempfile.TemporaryDirectory() as tmp:
        th = threading.Thread(target=inject, args=(Path(tmp),), name="fault-injector")
        th.start()
        rep, _ = Launcher(cfg, Path(tmp), Progress("bench", 60.0, enabled=False)).run()
        th.join()
    faults = rep["faults"]
    if not faults or "wall_unix" not in injected:
        return {"detected": False}
    return {"detected": True, "reaction": faults[0]["reaction"],
            "latency_s": faults[0]["detected_wall_unix"] - injected["wall_unix"]}
def dashboard_cost(mission: str = "drive_flat", duration_s: float = 5.0, pairs: int = 5,
                   ) -> dict[str, object]:
    """RTF through CAN with and without the dashboard, alternating (off, on, off, on ...)
    so that the machine's other load falls on both alike; the cost is 1 - on / off of the
    medians, and per pair; with the dashboard's CPU per tick as a share of the run's other
    processes' (what it takes from them on a saturated machine)."""
    from benchmarks.stand_pair import CpuSampler

    off: list[float] = []
    on: list[float] = []
    cpu_share: list[float] = []
    for i in range(pairs):
        for dash, out in ((False, off), (True, on)):
            with CpuSampler() as cpu:
                r = launch_figures(0, duration_s, "emulated", dash, mission)
            out.append(float(r["rtf"]))  # type: ignore[arg-type]
            line = (f"  {mission} pair {i + 1}/{pairs} dashboard {'on ' if dash else 'off'}: "
                    f"rtf {out[-1]:.3f}")
            if dash:  # the dashboard's CPU per tick against the run's other processes'
                ms = cpu.per_tick_ms(float(r["ticks_per_s"]))  # type: ignore[arg-type]
                dash_ms = ms.get("operator-dashboard", 0.0)
                rest = sum(v for k, v in ms.items() if k != "operator-dashboard")
                if rest > 0:
                    cpu_share.append(dash_ms / rest)
                    line += f", dashboard CPU {dash_ms:.3f} ms/tick ({dash_ms / rest:.1%} of the run's)"
            print(line, flush=True)
    per_pair = [1.0 - b / a for a, b in zip(off, on, strict=True)]
    return {"mission": mission, "duration_s": duration_s, "rtf_off": off, "rtf_on": on,
            "rtf_off_median": float(np.median(off)), "rtf_on_median": float(np.median(on)),
            "cost_median": 1.0 - float(np.median(on)) / float(np.median(off)),
            "cost_per_pair": per_pair, "cost_per_pair_median": float(np.median(per_pair)),
            "dashboard_cpu_share": cpu_share,
            "dashboard_cpu_share_median": float(np.median(cpu_share)) if cpu_share else None}


def can_costs(n: int = 2000) -> dict[str, float]:
    """CPU per frame on one udp_multicast bus pair, and per DBC encode/decode, in µs."""
    from actuator_emulator.protocol.buses import open_run_bus
    from actuator_emulator.protocol.codec import CanCodec

    codec = CanCodec()
    fields = {"counter": 1, "mode": "JOINT_PD", "control": "NONE", "q_ref": 0.5, "dq_ref": 0.1,
              "tau_ff": 3.0, "kp": 100.0, "kd": 2.0}
    msg = codec.encode_command("LF", "HAA", fields)[0]
    t0 = time.perf_counter()
    for _ in range(n):
        codec.encode_command("LF", "HAA", fields)
    enc = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(n):
        codec.decode(msg)
    dec = (time.perf_counter() - t0) / n
    run = f"bench-{time.monotonic_ns()}"
    with open_run_bus("udp_multicast", run, "LF", side="master") as m, \
            open_run_bus("udp_multicast", run, "LF", side="drive") as d:
        time.sleep(0.2)
        ts = tr = 0.0
        got = 0
        for _ in range(n):
            a = time.perf_counter()
            m.send(msg)
            b = time.perf_counter()
            got += d.recv(timeout=0.5) is not None
            tr += time.perf_counter() - b
            ts += b - a
    return {"send_us": ts / n * 1e6, "receive_us": tr / n * 1e6, "encode_us": enc * 1e6,
            "decode_us": dec * 1e6, "delivered": got / n}


def main() -> None:
    results: dict[str, object] = {"machine_cores": __import__("os").cpu_count()}
    print("Zenoh round trip, two processes, loopback ...", flush=True)
    results["zenoh_rtt"] = zenoh_rtt()
    print("  ", results["zenoh_rtt"])
    print("Plant core (in-process) ...", flush=True)
    results["plant"] = plant_speed()
    print("  ", results["plant"])
    results["lockstep"] = {}
    for n in (0, 1, 2, 4):
        print(f"Lockstep launch, controller + {n} idle participants ...", flush=True)
        r = launch_figures(n, 4.0)
        results["lockstep"][f"idle_{n}"] = r  # type: ignore[index]
        print("  ", r)
    print("CAN per-frame costs ...", flush=True)
    results["can_costs"] = can_costs()
    print("  ", results["can_costs"])
    stand: dict[str, object] = {}
    for act, dur in (("ideal", 10.0), ("emulated", 4.0)):
        for dash in (False, True):
            name = f"{act}{'_dashboard' if dash else ''}"
            print(f"stand mission, {act} actuators, dashboard {'on' if dash else 'off'}, "
                  f"{dur:.0f} s ...", flush=True)
            stand[name] = launch_figures(0, dur, act, dash)
            print("  ", {k: v for k, v in stand[name].items() if k != "can"})
    results["stand"] = stand
    ideal, emu = stand["ideal"]["rtf"], stand["emulated"]["rtf"]  # type: ignore[index]
    results["rtf_emulated_over_ideal"] = emu / ideal
    for act in ("ideal", "emulated"):
        on, off = stand[f"{act}_dashboard"], stand[act]
        results[f"dashboard_loop_time_cost_{act}"] = (
            on["loop_wall_time_s"] / off["loop_wall_time_s"] - 1.0)  # type: ignore[index,operator]
    print("Estimator update (in-process, fresh process) ...", flush=True)
    results["estimator_update"] = fresh_process("benchmarks.estimator_bench")
    print("  ", results["estimator_update"])
    print("WBC step (in-process, 2 m/s driving state, fresh process) ...", flush=True)
    results["wbc"] = fresh_process("benchmarks.wbc_bench")
    print("  ", results["wbc"])
    drive: dict[str, object] = {}
    for act, dur, dash in (("ideal", 12.0, False), ("ideal", 12.0, True),
                           ("emulated", 4.0, False), ("emulated", 4.0, True)):
        name = f"{act}{'_dashboard' if dash else ''}"
        print(f"drive_flat mission, {act} actuators, dashboard {'on' if dash else 'off'}, "
              f"{dur:.0f} s ...", flush=True)
        drive[name] = launch_figures(0, dur, act, dash, "drive_flat")
        print("  ", {k: v for k, v in drive[name].items() if k != "can"})
    results["drive_flat"] = drive
    for act in ("ideal", "emulated"):
        on, off = drive[f"{act}_dashboard"], drive[act]
        results[f"dashboard_loop_time_cost_drive_flat_{act}"] = (
            on["loop_wall_time_s"] / off["loop_wall_time_s"] - 1.0)  # type: ignore[index,operator]
    results["rtf_emulated_over_ideal_drive_flat"] = (
        drive["emulated"]["rtf"] / drive["ideal"]["rtf"])  # type: ignore[index,operator]
    print("Drive emulator cores per tick (one bus, fresh process) ...", flush=True)
    results["drives"] = fresh_process("benchmarks.drives_bench", "--json")
    print("  ", results["drives"])
    for how in ("crash", "hang"):
        print(f"Fault detection, a {how} of the locomotion process (stale_after_s 0.3) ...",
              flush=True)
        results[f"fault_detection_{how}"] = fault_detection(how)
        print("  ", results[f"fault_detection_{how}"])
    print("Perception: plant tick with/without sensors, map update per scan (fresh process) ...",
          flush=True)
    results["perception"] = fresh_process("benchmarks.perception_bench")
    pp, pm = results["perception"]["plant"], results["perception"]["map"]  # type: ignore[index]
    print("   plant tick p50 us without / with sensors:",
          round(pp["plant_tick_without_sensors"]["p50_us"]),
          round(pp["plant_tick_with_sensors"]["p50_us"]), "; map update per LiDAR scan ms "
          f"p50/p99: {pm['scan_fuse']['lidar']['p50_ms']:.2f}/{pm['scan_fuse']['lidar']['p99_ms']:.2f}")
    print("MPC real-time iteration (in-process, hybrid trot, fresh process) ...", flush=True)
    results["mpc"] = fresh_process("benchmarks.mpc_bench")
    print("  ", results["mpc"])
    print("RTF emulated / ideal (stand, drive_flat):", round(results["rtf_emulated_over_ideal"], 3),
          round(results["rtf_emulated_over_ideal_drive_flat"], 3))
    print("dashboard cost on drive_flat (loop wall time, ideal / emulated): "
          f"{results['dashboard_loop_time_cost_drive_flat_ideal']:+.0%} / "
          f"{results['dashboard_loop_time_cost_drive_flat_emulated']:+.0%}")
    print("dashboard cost (loop wall time, ideal / emulated): "
          f"{results['dashboard_loop_time_cost_ideal']:+.0%} / "
          f"{results['dashboard_loop_time_cost_emulated']:+.0%}")
    out = Path("runs")
    out.mkdir(exist_ok=True)
    path = out / f"bench-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}.json"
    path.write_text(json.dumps(results, indent=2) + "\n")
    print(f"written: {path}")
    print(f"written: {performance.write(results)}")


def dashboard_main(argv: list[str]) -> None:
    """``python -m benchmarks.run dashboard [--mission M] [--duration S] [--pairs N]``"""
    import argparse

    ap = argparse.ArgumentParser(prog="benchmarks.run dashboard",
                                 description="the dashboard's cost in RTF, side by side")
    ap.add_argument("--mission", action="append", help="default: stand and drive_flat")
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--pairs", type=int, default=5)
    args = ap.parse_args(argv)
    results = {}
    for m in args.mission or ["stand", "drive_flat"]:
        print(f"{m} through CAN, dashboard off / on alternating, {args.pairs} pairs ...",
              flush=True)
        r = results[m] = dashboard_cost(m, args.duration, args.pairs)
        print(f"  rtf off {r['rtf_off_median']:.3f}, on {r['rtf_on_median']:.3f}: dashboard "
              f"cost {r['cost_median']:+.1%} of RTF (medians), {r['cost_per_pair_median']:+.1%} "
              f"(median of pairs)", flush=True)
    out = Path("runs")
    out.mkdir(exist_ok=True)
    path = out / f"bench-dashboard-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}.json"
    path.write_text(json.dumps(results, indent=2) + "\n")
    print(f"written: {path}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["dashboard"]:
        dashboard_main(sys.argv[2:])
    else:
        main()
