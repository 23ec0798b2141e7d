"""The mission panel's text (markdown): the resolved mission and how to read the dashboard."""

from __future__ import annotations

from typing import Any


def mission_markdown(mission: dict[str, Any] | None, run_id: str = "") -> str:
    """The mission panel's text (markdown)."""
    m = mission or {}
    plant = m.get("plant") or {}
    lines = [f"# {m.get('name', 'rollerwalk run')}", ""]
    if m.get("description"):
        lines += [str(m["description"]), ""]
    rows = [("run", run_id), ("mode", m.get("mode")), ("seed", m.get("seed")),
            ("duration", f"{m.get('duration_s')} s" if "duration_s" in m else None),
            ("actuators", m.get("actuators")),
            ("controller", (m.get("controller") or {}).get("type")),
            ("tick", f"{plant.get('tick_s')} s" if "tick_s" in plant else None)]
    lines += ["| | |", "|---|---|"] + [f"| {k} | {v} |" for k, v in rows if v not in (None, "")]
    terrain = plant.get("terrain") or []
    if terrain:
        lines += ["", "## Terrain", ""]
        for i, el in enumerate(terrain):
            if isinstance(el, dict):
                args = ", ".join(f"{k}={v}" for k, v in el.items() if k != "type")
                lines.append(f"{i}. **{el.get('type')}** {args}")
    lines += ["", "## Reading the dashboard", "",
              "* **robot**: the camera follows the true base. "
              "The robot posed from ground truth, its base axes, wheel "
              "contacts (green dots) and rolling directions (arrows: green in contact, grey "
              "in the air; length: distance rolled in 0.5 s); the true base path (white).",
              "* The locomotion loop's belief (runs with the WBC): the estimated base (blue "
              "wireframe box and axes) and its path (blue), estimated contact forces (magenta, "
              "2 mm/N, from the nominal stance under the estimated base) and the estimated "
              "terrain normal (yellow).",
              "* The MPC plan (runs with a planner), one every 0.2 s: the planned base "
              "(orange) and CoM (purple) over the horizon, the first node's contact forces "
              "(orange arrows); red: a rejected solve's fallback plan; cleared when plans stop.",
              "* **course**: the whole course from above.",
              "* **gait**: per-leg wheel contact from ground truth. **contacts**: leg i's "
              "lane runs from i (no contact) to i + 0.8 (contact), LF 0, RF 1, LH 2, RH 3: "
              "true contact (wide green), planned for the plan's first node (orange), "
              "estimated (thin blue).",
              "* Colours: truth black, estimate blue, command grey, reference orange; x, y, z "
              "(roll, pitch, yaw; HAA, HFE, KFE) red, green, blue, the wheel grey; a desired "
              "joint value the same colour, lighter and thinner. Legends sit right of the "
              "time cursor; plots coloured this way have none.",
              "* Tabs: locomotion (command, reference, estimate and truth; WBC and MPC "
              "status), base and legs (truth), IMU, drives (the joint rule each drive "
              "applies), CAN (per bus: load, errors, its drives' worst state and hottest "
              "winding), nodes (states, rates, deadline misses, decode errors, solve times).",
              "* Time series on the `sim_time` timeline (seconds of simulated time).",
              "* Events: node state changes, controller and planner status, stop requests, "
              "dropped payloads."]
    return "\n".join(lines)
