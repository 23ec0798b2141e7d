"""Stalled wheels: a grounded wheel that stops rolling while the base drives on.

A wheel cannot roll up a step higher than its radius: on a 0.20 m riser it meets the
riser face at its own centre height and stops. Blind, the robot feels that first in
its encoders: a rolling wheel's centre moves at its spin rate about the axle (wheel
joint rate plus the shank's pitch rate: the HFE and KFE rates and the base's pitch
rate) times the radius, and a stalled one does not, while the base still moves.
Slowness alone is not enough: a trotting wheel may stand still for a moment in its
stance (the MPC plans the stance legs' motion, rolling included: a hind stance wheel
at 0.78 m/s rolls at 0.0 for 0.05 s), its contact force then pointing forward. A
wheel against a riser is pushed back by it: its contact force points back along the
heading at a sizeable fraction of its normal force. A wheel counts as stalled when
both hold. Both the locomotion loop (to brake at once) and the planner (to step the
leg) judge it from the same estimates. Pure: time comes in with the inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rwlink.config import positive_fields
from rwlink.errors import ConfigError


def wheel_rolling_speed(dq_joints: np.ndarray, omega_B: np.ndarray, radius_m: float) -> np.ndarray:
    """(4,) forward speed [m/s] of each wheel centre if its wheel rolls without slip.

    dq_joints: (16,) joint rates [rad/s] (LF, RF, LH, RH; HAA, HFE, KFE, WHEEL);
    omega_B: (3,) base angular velocity in B [rad/s]; radius_m: wheel radius [m].
    The spin about the (lateral) axle is the sum of the pitch-axis rates from the base
    to the wheel (HAA ignored: it turns the axle, not about it).
    """
    d = np.asarray(dq_joints, dtype=float).reshape(4, 4)
    return (d[:, 1] + d[:, 2] + d[:, 3] + float(np.asarray(omega_B)[1])) * float(radius_m)


@dataclass(frozen=True)
class StallParams:
    """ratio: a wheel rolling forward slower than this fraction of the base's forward
    speed is stalling (trotting at 1 m/s on flat ground, stance wheels roll at 0.9 to
    1.1 of the base speed, and down to 0.23 of it while accelerating at 0.5 m/s: the
    stance legs walk a little; a wheel at a riser rolls at 0.0 +- 0.1);
    push_back: and its contact force points back along the heading by more than this
    fraction of its normal force (at a riser the front wheels' forces point back at
    0.15-0.5 of their normal force; a trotting stance wheel that pauses pushes forward,
    +22 N of 255 N);
    min_speed_mps: below this base speed nothing is judged [m/s];
    settle_s: a wheel is judged only after this long on the ground [s] (touch-down
    transients); persist_s: it must stall this long [s]."""

    ratio: float = 0.15
    push_back: float = 0.1
    min_speed_mps: float = 0.6
    settle_s: float = 0.06
    persist_s: float = 0.02

    def __post_init__(self) -> None:
        if not 0.0 < self.ratio < 1.0:
            raise ConfigError(f"StallParams.ratio={self.ratio!r}: must lie in (0, 1)")
        positive_fields(self, "push_back", "min_speed_mps", "settle_s", "persist_s", allow_zero=True)


class StallDetector:
    """Per wheel: how long it has been down and how long it has stalled."""

    def __init__(self, params: StallParams | None = None) -> None:
        self.params = params or StallParams()
        self._down_s = np.zeros(4)
        self._stall_s = np.zeros(4)

    def update(self, dt_s: float, rolling_mps: np.ndarray, base_mps: float,
               grounded: np.ndarray, force_W: np.ndarray, heading_W: np.ndarray,
               normal_W: np.ndarray) -> np.ndarray:
        """(4,) bool: grounded wheels stalled over the last dt_s [s].

        rolling_mps: (4,) wheel rolling speeds (wheel_rolling_speed) [m/s]; base_mps:
        the base's forward speed [m/s]; grounded: (4,) bool, planned and felt down;
        force_W: (4, 3) estimated contact forces on the robot, W [N]; heading_W,
        normal_W: (3,) unit heading (in the terrain plane) and terrain normal.
        """
        p = self.params
        g = np.asarray(grounded, dtype=bool)
        self._down_s = np.where(g, self._down_s + dt_s, 0.0)
        f = np.asarray(force_W, dtype=float).reshape(4, 3)
        normal_n = f @ np.asarray(normal_W, dtype=float)
        pushed = f @ np.asarray(heading_W, dtype=float) < -p.push_back * normal_n
        roll = np.asarray(rolling_mps, dtype=float)
        slow = (np.abs(roll) < p.ratio * base_mps) & (base_mps > p.min_speed_mps) & pushed
        judged = g & (self._down_s >= p.settle_s)
        self._stall_s = np.where(judged & slow, self._stall_s + dt_s, 0.0)
        return self._stall_s >= max(p.persist_s, 1e-9) - 1e-12


__all__ = ["StallDetector", "StallParams", "wheel_rolling_speed"]
