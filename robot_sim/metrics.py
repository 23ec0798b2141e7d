"""Run figures computed from ground truth (evaluation side; never fed back).

Pure accumulation over ticks: distance, speeds and final place of the base, the mechanical
cost of transport (thesis eq. 2.5), base-height tracking, falls, and the
ground-truth digest that makes lockstep runs comparable.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from robot_sim.falls import FallTracker

G_MPS2 = 9.81
#: Below this average speed the cost of transport is undefined (division by ~0).
COT_MIN_SPEED_MPS = 0.05


def hash_pose(h: hashlib._Hash, base_pos_m: np.ndarray, base_quat_wxyz: np.ndarray) -> None:
    """Add one base pose (3,) W [m] and quaternion wxyz (4,) to the digest ``h``: rounded to
    1e-9, -0.0 folded into 0.0 so that equal poses hash equally."""
    pose = np.concatenate([base_pos_m, base_quat_wxyz])
    h.update(np.ascontiguousarray(np.round(pose, 9) + 0.0).tobytes())


class TruthMetrics:
    """Accumulates per-tick ground truth.

    Args:
        total_mass_kg: robot mass m of eq. 2.5.
        tick_s: tick period, s.
        digest_every_ticks: the base trajectory is hashed at ticks k with
            k % digest_every_ticks == 0, rounded to 1e-9.
    """

    def __init__(self, total_mass_kg: float, tick_s: float, digest_every_ticks: int = 40) -> None:
        self.mass = total_mass_kg
        self.tick_s = tick_s
        self.every = digest_every_ticks
        self._hash = hashlib.sha256()
        self.n = 0
        self._last_xy: np.ndarray | None = None
        self._last_pos: np.ndarray | None = None  # where the base ended, W [m]
        self.distance_m = 0.0
        self.max_speed_mps = 0.0
        self._speed_sum = 0.0
        self._pos_power_sum_w = 0.0
        self._height_sq_sum = 0.0
        self._height_n = 0
        self.fall_tracker = FallTracker()

    def update(
        self,
        tick: int,
        base_pos_m: np.ndarray,
        base_quat_wxyz: np.ndarray,
        base_linvel_mps: np.ndarray,
        joint_tau_nm: np.ndarray,
        joint_vel_radps: np.ndarray,
        height_ref_m: float | None,
        fallen: str | bool | None,
    ) -> None:
        """Add one tick. Arrays: pos (3,), quat (4,), linvel (3,) in W, joints (16,);
        height_ref_m: the base height [m] W the stance would have here (its start height
        above the ground plus the terrain height under the base), None: not tracked.
        fallen: the fall's cause (``Plant.fall_cause``; True: a fall of unknown cause,
        counted as a tilt), None or False: no fall."""
        self.n += 1
        if tick % self.every == 0:
            hash_pose(self._hash, base_pos_m, base_quat_wxyz)
        xy = np.asarray(base_pos_m[:2], dtype=float)
        if self._last_xy is not None:
            self.distance_m += float(np.hypot(*(xy - self._last_xy)))
        self._last_xy = xy.copy()
        self._last_pos = np.array(base_pos_m[:3], dtype=float)
        speed = float(np.linalg.norm(base_linvel_mps[:2]))
        self._speed_sum += speed
        self.max_speed_mps = max(self.max_speed_mps, speed)
        self._pos_power_sum_w += float(np.maximum(joint_tau_nm * joint_vel_radps, 0.0).sum())
        if height_ref_m is not None:
            self._height_sq_sum += (float(base_pos_m[2]) - height_ref_m) ** 2
            self._height_n += 1
        cause = ("tilt" if fallen is True else fallen) or None
        self.fall_tracker.update(tick * self.tick_s, base_pos_m, cause)

    @property
    def falls(self) -> int:
        """Falls, each counted once until the robot is up again (robot_sim.falls)."""
        return self.fall_tracker.falls

    @property
    def digest(self) -> str:
        return self._hash.copy().hexdigest()

    @property
    def mean_speed_mps(self) -> float:
        return self._speed_sum / self.n if self.n else 0.0

    @property
    def cot_mech(self) -> float | None:
        """Eq. 2.5: sum_j sum_i max(tau v, 0) / (n m g v_avg); None when v_avg ~ 0."""
        v_avg = self.mean_speed_mps
        if self.n == 0 or v_avg < COT_MIN_SPEED_MPS:
            return None
        return self._pos_power_sum_w / (self.n * self.mass * G_MPS2 * v_avg)

    @property
    def base_height_rmse_m(self) -> float | None:
        if not self._height_n:
            return None
        return math.sqrt(self._height_sq_sum / self._height_n)

    def summary(self) -> dict[str, float | int | str | None]:
        return {
            "ground_truth_digest": self.digest,
            "distance_m": self.distance_m,
            "mean_speed_mps": self.mean_speed_mps,
            "max_speed_mps": self.max_speed_mps,
            "cot_mech": self.cot_mech,
            "falls": self.falls,
            "fall_events": self.fall_tracker.summary(),
            "base_height_rmse_m": self.base_height_rmse_m,
            "final_base_pos_m": None if self._last_pos is None else self._last_pos.tolist(),
        }
