"""``make bench``: the foundation's figures, measured side by side in one run.

- Zenoh round trip between two processes on loopback (p50, p99);
- plant physics steps per second (MuJoCo, contacts, ideal actuators) and the
  impedance controller's step time, in-process;
- lockstep ticks per second of a full launch with N extra idle participants;
- RTF of the ``stand`` mission (lockstep, ideal actuators).

Results are printed and written to ``runs/bench-<stamp>.json``.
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


def plant_speed(ticks: int = 2000) -> dict[str, float]:
    from controller.impedance import ImpedanceController, ImpedanceGains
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


def launch_figures(idle: int, duration_s: float) -> dict[str, float]:
    from mission.config import load_mission, replace
    from mission.launcher import Launcher
    from mission.progress import Progress

    cfg = replace(load_mission("stand"), duration_s=duration_s, idle_participants=idle)
    with tempfile.TemporaryDirectory() as tmp:
        rep, _ = Launcher(cfg, Path(tmp), Progress("bench", duration_s, enabled=False)).run()
    ticks = rep["nodes"]["plant"].get("ticks") or 0
    return {"ok": rep["ok"], "ticks_per_s": ticks / rep["loop_wall_time_s"], "rtf": rep["rtf"],
            "controller_solve_ms_p50": rep["nodes"]["controller"]["solve_ms_p50"]}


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
    print("stand mission, 10 s ...", flush=True)
    results["stand"] = launch_figures(0, 10.0)
    print("  ", results["stand"])
    out = Path("runs")
    out.mkdir(exist_ok=True)
    path = out / f"bench-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}.json"
    path.write_text(json.dumps(results, indent=2) + "\n")
    print(f"written: {path}")


if __name__ == "__main__":
    main()
