"""report.json: the contract tests, benchmarks and users read (ARCHITECTURE.md §5).

Every contract key is always present; what a run could not measure is null.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

NODE_NAMES = (
    "plant", "drives_LF", "drives_RF", "drives_LH", "drives_RH", "drive_master", "estimator",
    "controller", "planner", "navigation", "perception", "mission", "dashboard",
)
CAN_BUSES = ("LF", "RF", "LH", "RH")
NODE_KEYS = ("rate_hz", "deadline_misses", "solve_ms_p50", "solve_ms_p99", "decode_errors")


def empty_report(mission: str, mode: str, seed: int) -> dict[str, Any]:
    """A report with every contract key, all unmeasured (null)."""
    return {
        "mission": mission, "mode": mode, "seed": seed, "ok": False, "failure_reason": None,
        "sim_time_s": None, "wall_time_s": None, "rtf": None, "ground_truth_digest": None,
        "distance_m": None, "mean_speed_mps": None, "max_speed_mps": None, "cot_mech": None,
        "falls": None, "fall_events": [], "final_base_pos_m": None,
        "tracking": {"base_velocity_rmse_mps": None, "base_height_rmse_m": None,
                     "yaw_rate_rmse_radps": None},
        "estimator": {"velocity_rmse_mps": None, "position_drift_pct": None,
                      "roll_pitch_rmse_deg": None, "yaw_drift_deg": None},
        "planner": {"prediction_error_m": None, "prediction_error_std_m": None,
                    "prediction_samples": None},
        "nodes": {n: dict.fromkeys(NODE_KEYS) for n in NODE_NAMES},
        "can": {b: {"load_pct": None, "frames": None, "errors": None, "dropped": None}
                for b in CAN_BUSES},
        "faults": [],
        "step_crossings": [],
        "mission_result": {},
    }


def merge_node(report: dict[str, Any], name: str, stats: dict[str, Any]) -> None:
    """Put one node's stats under ``nodes.<name>`` (contract keys first, extras kept)."""
    entry = report["nodes"].setdefault(name, dict.fromkeys(NODE_KEYS))
    for k, v in stats.items():
        if k not in ("plant_metrics", "also", "can_bus", "evaluation", "step_crossings"):
            entry[k] = v


def write_report(path: Path, report: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(report, indent=2, sort_keys=False) + "\n")
    tmp.replace(path)
