"""``docs/performance.md`` from one ``make bench`` run: one table, dated, machine named.

Every figure in the table comes from the results of the run that writes it; a figure
the run did not measure is left out rather than carried over from an older run.
Run again on a new machine kind and the page describes that machine.
"""

from __future__ import annotations

import os
import platform
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

# (figure, path into the results, unit, scale applied to the stored value)
ROWS: tuple[tuple[str, str, str, float], ...] = (
    ("Zenoh round trip, two processes, p50", "zenoh_rtt.p50_us", "µs", 1.0),
    ("Zenoh round trip, two processes, p99", "zenoh_rtt.p99_us", "µs", 1.0),
    ("plant tick in process (5 physics steps), p50", "plant.tick_us_p50", "µs", 1.0),
    ("plant tick in process, p99", "plant.tick_us_p99", "µs", 1.0),
    ("lockstep launch, controller only", "lockstep.idle_0.ticks_per_s", "ticks/s", 1.0),
    ("lockstep launch, + 4 idle participants", "lockstep.idle_4.ticks_per_s", "ticks/s", 1.0),
    ("CAN frame send (udp_multicast)", "can_costs.send_us", "µs", 1.0),
    ("CAN frame receive (udp_multicast)", "can_costs.receive_us", "µs", 1.0),
    ("CAN frame DBC encode", "can_costs.encode_us", "µs", 1.0),
    ("CAN frame DBC decode", "can_costs.decode_us", "µs", 1.0),
    ("`stand` RTF, ideal actuators", "stand.ideal.rtf", "", 1.0),
    ("`stand` RTF, through CAN", "stand.emulated.rtf", "", 1.0),
    ("`stand` RTF through CAN / ideal", "rtf_emulated_over_ideal", "", 1.0),
    ("`stand` RTF through CAN, with the dashboard", "stand.emulated_dashboard.rtf", "", 1.0),
    ("`stand` through CAN: locomotion cycle p50", "stand.emulated.locomotion_cycle_ms_p50", "ms", 1.0),
    ("`stand` through CAN: drive step p50", "stand.emulated.drive_step_ms_p50", "ms", 1.0),
    ("`drive_flat` RTF, ideal actuators", "drive_flat.ideal.rtf", "", 1.0),
    ("`drive_flat` RTF, through CAN", "drive_flat.emulated.rtf", "", 1.0),
    ("`drive_flat` RTF through CAN / ideal", "rtf_emulated_over_ideal_drive_flat", "", 1.0),
    ("dashboard cost, `drive_flat` through CAN (loop wall time)",
     "dashboard_loop_time_cost_drive_flat_emulated", "%", 100.0),
    ("dashboard cost, `drive_flat` ideal (loop wall time)",
     "dashboard_loop_time_cost_drive_flat_ideal", "%", 100.0),
    ("`drive_flat` through CAN: controller (WBC) p50", "drive_flat.emulated.controller_solve_ms_p50",
     "ms", 1.0),
    ("`drive_flat` through CAN: controller (WBC) p99", "drive_flat.emulated.controller_solve_ms_p99",
     "ms", 1.0),
    ("EKF update in process, p50", "estimator_update.update_ms_p50", "ms", 1.0),
    ("EKF update in process, p99", "estimator_update.update_ms_p99", "ms", 1.0),
    ("WBC step in process (2 m/s), p50", "wbc.wbc_step.p50_ms", "ms", 1.0),
    ("WBC step in process (2 m/s), p99", "wbc.wbc_step.p99_ms", "ms", 1.0),
    ("WBC step, recorded limit-active problems, p50", "wbc.wbc_step_qp_path_recorded.p50_ms", "ms", 1.0),
    ("MPC real-time iteration (trot 1 m/s), p50", "mpc.solve_ms_p50", "ms", 1.0),
    ("MPC real-time iteration (trot 1 m/s), p99", "mpc.solve_ms_p99", "ms", 1.0),
)


def lookup(results: dict[str, Any], path: str) -> Any:
    node: Any = results
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _fmt(x: float) -> str:
    a = abs(x)
    if a >= 100:
        return f"{x:.0f}"
    if a >= 10:
        return f"{x:.1f}"
    if a >= 1:
        return f"{x:.2f}"
    return f"{x:.3f}"


def machine() -> dict[str, str]:
    """What the figures were measured on: CPU model, cores, memory, OS, Python."""
    cpu = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = "unknown"
    try:
        kb = int(next(x for x in Path("/proc/meminfo").read_text().splitlines()
                      if x.startswith("MemTotal")).split()[1])
        mem = f"{kb / 1024 ** 2:.0f} GiB"
    except (OSError, StopIteration, ValueError):
        pass
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "unknown"
    return {"cpu": cpu, "cores": str(os.cpu_count()), "memory": mem, "load": load,
            "os": f"{platform.system()} {platform.release()}",
            "python": platform.python_version()}


def render(results: dict[str, Any], when: datetime | None = None) -> str:
    when = when or datetime.now(UTC)
    m = machine()
    lines = [
        "# Performance",
        "",
        f"Measured by `make bench` on {when:%Y-%m-%d} (UTC), on one machine:",
        f"{m['cpu']}, {m['cores']} cores, {m['memory']}, {m['os']}, Python {m['python']}.",
        f"Load average when the run ended (1, 5, 15 min): {m['load']}: other work on the",
        "machine slows every figure alike, so read the ratios.",
        "",
        "Machines of one kind differ by about 2x from one to the next: compare only",
        "figures measured side by side in one run, as the ratios in this table are.",
        "`make bench` rewrites this page; its full results go to `runs/bench-<stamp>.json`.",
        "",
        "| figure | value | unit |",
        "|---|---:|---|",
    ]
    for label, path, unit, scale in ROWS:
        v = lookup(results, path)
        if isinstance(v, int | float) and not isinstance(v, bool):
            lines.append(f"| {label} | {_fmt(float(v) * scale)} | {unit} |")
    return "\n".join(lines) + "\n"


def write(results: dict[str, Any], path: Path = Path("docs/performance.md")) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(results))
    return path
