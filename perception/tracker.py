"""Artifact confirmation: raw detections fused over several views into tracks.

A raw detection (class, camera-frame position, score) is placed in the odometry frame with
the EKF pose of its frame and the camera's mount, with a covariance from the detector's
noise model and the attitude uncertainty. It is associated with the nearest track of its
class within ``gate_m``, or starts a tentative track. A track is updated as a Kalman
filter of a static position (information form); it is confirmed after ``confirm_views``
views, and a tentative track not seen again within ``tentative_timeout_s`` is dropped.
A real detector's false positives are isolated (one frame, a random place), so they
expire as tentative tracks; a real artifact is seen frame after frame.

Confidence: the noisy-or of the scores fused, 1 - prod(1 - score).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rwlink.errors import ConfigError
from rwlink.messages import ArtifactTrack


@dataclass(frozen=True)
class TrackerParams:
    """Fields:
        gate_m: association distance (1.0 m: beyond the position noise at 10 m, ~0.25 m
            per axis, and below the spacing of two artifacts of one class).
        confirm_views: views before a track is confirmed.
        tentative_timeout_s: a tentative track unseen this long is dropped.
        min_score: detections scoring lower are ignored.
        position_std_m, position_std_per_m: the detector's position noise as the onboard
            side models it, a + b * range (per axis).
    """

    gate_m: float = 1.0
    confirm_views: int = 3
    tentative_timeout_s: float = 3.0
    min_score: float = 0.3
    position_std_m: float = 0.05
    position_std_per_m: float = 0.02

    def __post_init__(self) -> None:
        for f in ("gate_m", "tentative_timeout_s", "position_std_m"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise ConfigError(f"tracker.{f} must be finite and > 0, got {v!r}")
        for f in ("min_score", "position_std_per_m"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v >= 0):
                raise ConfigError(f"tracker.{f} must be finite and >= 0, got {v!r}")
        if isinstance(self.confirm_views, bool) or not isinstance(self.confirm_views, int) \
                or self.confirm_views < 1:
            raise ConfigError(f"tracker.confirm_views must be an integer >= 1, "
                              f"got {self.confirm_views!r}")


@dataclass
class Track:
    """One artifact hypothesis: class, information matrix and vector of its position."""

    track_id: int
    artifact_class: str
    info: np.ndarray  # (3, 3)
    info_vec: np.ndarray  # (3,)
    views: int
    miss_prob: float  # prod(1 - score)
    first_seen_s: float
    last_seen_s: float
    confirmed: bool = False

    @property
    def covariance(self) -> np.ndarray:
        return np.linalg.inv(self.info)

    @property
    def position(self) -> np.ndarray:
        return np.linalg.solve(self.info, self.info_vec)

    def to_msg(self) -> ArtifactTrack:
        cov = self.covariance
        cov = 0.5 * (cov + cov.T)
        return ArtifactTrack(self.track_id, self.artifact_class,  # type: ignore[arg-type]
                             self.position.tolist(), cov.reshape(-1).tolist(),
                             1.0 - self.miss_prob, self.views, self.first_seen_s,
                             self.last_seen_s)


@dataclass
class TrackerStats:
    detections: int = 0
    low_score: int = 0
    tracks_started: int = 0
    tracks_dropped: int = 0
    confirmed: int = 0
    by_class: dict[str, int] = field(default_factory=dict)


class ArtifactTracker:
    """Tracks of artifacts in the odometry frame (pure: time comes with the detections)."""

    def __init__(self, params: TrackerParams = TrackerParams()) -> None:
        self.params = params
        self.tracks: list[Track] = []
        self.stats = TrackerStats()
        self._next_id = 0

    def detection_covariance(self, range_m: float, attitude_std_rad: float) -> np.ndarray:
        """(3, 3) covariance of a detection's position at ``range_m`` in the odometry frame."""
        s = self.params.position_std_m + self.params.position_std_per_m * range_m
        return np.eye(3) * (s * s + (range_m * attitude_std_rad) ** 2)

    def update(self, t_s: float, classes: list[str], positions: np.ndarray,
               covariances: np.ndarray, scores: np.ndarray) -> list[Track]:
        """Fuse one frame's detections (k,) placed in the odometry frame: positions (k, 3),
        covariances (k, 3, 3), scores (k,). Returns the tracks confirmed by this frame."""
        p = self.params
        newly: list[Track] = []
        used: set[int] = set()  # one detection per track and frame
        for cls, pos, cov, score in zip(classes, positions, covariances, scores, strict=True):
            self.stats.detections += 1
            if score < p.min_score:
                self.stats.low_score += 1
                continue
            best, best_d = None, p.gate_m
            for tr in self.tracks:
                if tr.artifact_class != cls or tr.track_id in used:
                    continue
                d = float(np.linalg.norm(tr.position - pos))
                if d <= best_d:
                    best, best_d = tr, d
            R_inv = np.linalg.inv(cov)
            if best is None:
                best = Track(self._next_id, cls, R_inv, R_inv @ pos, 1, 1.0 - float(score),
                             t_s, t_s)
                self._next_id += 1
                self.tracks.append(best)
                self.stats.tracks_started += 1
            else:
                best.info = best.info + R_inv
                best.info_vec = best.info_vec + R_inv @ pos
                best.views += 1
                best.miss_prob *= 1.0 - float(score)
                best.last_seen_s = max(best.last_seen_s, t_s)
            used.add(best.track_id)
            if not best.confirmed and best.views >= p.confirm_views:
                best.confirmed = True
                self.stats.confirmed += 1
                self.stats.by_class[cls] = self.stats.by_class.get(cls, 0) + 1
                newly.append(best)
        self.expire(t_s)
        return newly

    def expire(self, t_s: float) -> None:
        """Drop tentative tracks unseen for ``tentative_timeout_s`` at time ``t_s``."""
        keep = [tr for tr in self.tracks
                if tr.confirmed or t_s - tr.last_seen_s <= self.params.tentative_timeout_s]
        self.stats.tracks_dropped += len(self.tracks) - len(keep)
        self.tracks = keep

    @property
    def confirmed(self) -> list[Track]:
        return [tr for tr in self.tracks if tr.confirmed]
