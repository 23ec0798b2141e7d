"""report.json ``faults[]``: each injected fault matched with what the robot noticed.

The injectors say when each fault first acted (``injected_at_s``); the onboard safety
policy (``controller.safety``) lists what its monitors noticed from their own inputs,
knowing nothing of the fault list. A fault is detected by the first detection, at or
after its injection, by the component the catalogue says should notice it, about its
target (a joint of the bus, the joint, the IMU). The reaction is the strongest the
policy took from the injection on (``none``: nothing noticed).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from controller.safety import LEVEL, SafetyPolicy
from faults.spec import FaultSpec

FALL_WINDOW_S = 2.0


def _about(spec: FaultSpec, subject: str) -> bool:
    tk = spec.kind.target
    if tk == "bus":
        return subject == spec.target or subject.startswith(f"{spec.target}_")
    if tk == "joint":
        return subject == spec.target
    if tk in ("imu", "sensor"):
        return subject == "imu"
    return True


def fault_entries(specs: Sequence[FaultSpec], injected: dict[int, float],
                  policy: SafetyPolicy | None, fall_events: Sequence[dict[str, Any]],
                  end_s: float, tick_s: float) -> list[dict[str, Any]]:
    """One entry per spec (report.json ``faults[]``)."""
    out = []
    for i, s in enumerate(specs):
        t = s.kind
        ti = injected.get(i)
        e: dict[str, Any] = {"spec": s.text(), "type": s.type, "injected_at_s": ti,
                             "detected_at_s": None, "detected_by": None,
                             "detectable": t.detectable, "detect_within_s": t.detect_within_s,
                             "expected_reaction": t.reaction, "reaction": "none",
                             "recovered": None, "fell_within_2s": None}
        if ti is not None:
            e["fell_within_2s"] = any(ti <= f["t_s"] <= ti + FALL_WINDOW_S for f in fall_events)
        if ti is not None and policy is not None and t.detected_by is not None:
            hits = [d for d in policy.detections if d.detector == t.detected_by
                    and d.t_s >= ti - 0.5 * tick_s and _about(s, d.subject)]
            if hits:
                e["detected_at_s"] = hits[0].t_s
                e["detected_by"] = t.detected_by
                level = "none"
                prev = "none"
                for tr, r in policy.reaction_log:
                    if tr < ti - 0.5 * tick_s:
                        prev = r
                        continue
                    if LEVEL[r] > LEVEL[level]:
                        level = r
                if LEVEL[prev] > LEVEL[level]:
                    level = prev
                e["reaction"] = level if level != "none" else "ride_through"
                e["recovered"] = policy.cleared(t.detected_by, str(s.target or ""), ti) \
                    and LEVEL[policy.latched] < LEVEL["stop"]
        elif ti is not None and t.detected_by is None:
            e["reaction"] = "ride_through"
            e["recovered"] = not e["fell_within_2s"]
        out.append(e)
    return out


def undetected(entries: Sequence[dict[str, Any]]) -> list[str]:
    """The specs of faults the catalogue calls detectable that were injected but not
    detected (a run with one fails)."""
    return [e["spec"] for e in entries if e["detectable"] and e["injected_at_s"] is not None
            and e["detected_at_s"] is None]
