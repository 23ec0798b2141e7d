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
              "* 3D: the robot posed from ground truth (`world/robot`), ground-truth base axes "
              "(`world/base/truth`), wheel contacts (green dots) and rolling directions "
              "(arrows: green in contact, grey in the air; length: distance rolled in 0.5 s).",
              "* The locomotion loop's belief (runs with the WBC only): estimated base "
              "(`world/base/estimate`, blue wireframe box and axes), estimated contact forces "
              "(magenta arrows, `force_scale_m_per_n`: 2 mm/N by default, from the nominal "
              "stance's wheel contact points under the *estimated* base, not from the true "
              "wheels) and the estimated terrain "
              "normal (yellow).",
              "* The MPC plan (runs with a planner only), a plan every 0.2 s, in the estimator's "
              "world frame: the planned base (orange) and CoM (purple) trajectories over the "
              "horizon (`world/plan`; red: a "
              "rejected solve's fallback plan) and the first node's contact forces (orange "
              "arrows, from the nominal stance under the planned base); cleared when plans stop.",
              "* Gait: per-leg wheel contact (stance / swing) from ground truth; the contact "
              "schedule plots, per leg, estimated contact (thin blue), the contact planned for "
              "the plan's first node (orange) and true contact (wide grey): leg i's lane is i "
              "(no contact) .. i + 0.8 (contact), LF = 0 ... RH = 3.",
              "* Locomotion tab: forward speed and yaw rate command vs WBC reference vs truth, "
              "estimator errors (same tick), WBC solve time, QP failures, controller mode, "
              "MPC planner status (1 ok, 0 rejected), solve time and SQP iterations.",
              "* Time series on the `sim_time` timeline (seconds of simulated time).",
              "* Events: node state changes, stop requests, dropped payloads."]
    return "\n".join(lines)
