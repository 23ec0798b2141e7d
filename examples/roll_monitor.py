"""A safety monitor node: raises an alarm when the estimated roll passes a limit.

Named in a mission file's ``nodes:`` (``entry: examples.roll_monitor:RollMonitor``), it
runs on the operator host in a process of its own, clocked on the locomotion loop's
published state (``lpc/controller/state``, the estimator's base orientation), and
publishes an ``Alarm`` on ``operator/<name>/alarm`` when the roll passes
``roll_limit_deg`` and again when it comes back below ``roll_limit_deg -
clear_margin_deg`` (hysteresis, so that a roll hovering at the limit does not flood the
link). Pure: everything it knows comes in with the states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from rwlink.config import positive_fields
from rwlink.errors import ConfigError
from rwlink.messages import Alarm, LocomotionState
from rwlink.nodes import Inputs, NodeSetup


@dataclass(frozen=True)
class RollMonitorConfig:
    """roll_limit_deg: |roll| beyond it raises the alarm [deg]; clear_margin_deg: the alarm
    clears once |roll| is this far back below the limit [deg]."""

    roll_limit_deg: float = 8.0
    clear_margin_deg: float = 1.0

    def __post_init__(self) -> None:
        positive_fields(self, "roll_limit_deg")
        positive_fields(self, "clear_margin_deg", allow_zero=True)
        if self.clear_margin_deg >= self.roll_limit_deg:
            raise ConfigError(f"clear_margin_deg={self.clear_margin_deg} must be below "
                              f"roll_limit_deg={self.roll_limit_deg}")


def roll_rad(quat_wxyz: list[float]) -> float:
    """Roll of the ZYX Euler angles of a base orientation (B -> W), rad."""
    w, x, y, z = quat_wxyz
    return math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))


class RollMonitor:
    """``step``: the state of the tick in, an ``alarm`` out when the verdict changes."""

    Config = RollMonitorConfig

    def __init__(self, setup: NodeSetup[RollMonitorConfig]) -> None:
        cfg = setup.config or RollMonitorConfig()
        self.limit = math.radians(cfg.roll_limit_deg)
        self.clear = math.radians(cfg.roll_limit_deg - cfg.clear_margin_deg)
        self.active = False
        self.raised = 0
        self.max_abs_roll = 0.0
        self.first_raised_s: float | None = None

    def step(self, inputs: Inputs) -> dict[str, Alarm] | None:
        state: LocomotionState = inputs["state"]
        roll = roll_rad(state.est_quat_wxyz)
        self.max_abs_roll = max(self.max_abs_roll, abs(roll))
        if not self.active and abs(roll) > self.limit:
            self.active = True
            self.raised += 1
            if self.first_raised_s is None:
                self.first_raised_s = inputs.sim_time_s
            text = f"roll {math.degrees(roll):.1f} deg past {math.degrees(self.limit):.1f} deg"
        elif self.active and abs(roll) < self.clear:
            self.active = False
            text = f"roll {math.degrees(roll):.1f} deg back within {math.degrees(self.clear):.1f} deg"
        else:
            return None
        return {"alarm": Alarm(inputs.tick, inputs.sim_time_s, "roll", self.active, roll,
                               self.limit, text)}

    def summary(self) -> dict[str, Any]:
        return {"alarms_raised": self.raised, "alarm_active": self.active,
                "max_abs_roll_deg": math.degrees(self.max_abs_roll),
                "first_raised_s": self.first_raised_s}
