"""A simulated artifact detector: the robot's cameras and their detection network.

It lives with the plant because seeing needs the world: an artifact (a terrain element of
type ``artifact``, a static body of its own) is a candidate when its centre is inside a
camera's field of view and within range, and it is seen only with line of sight, a ray
from the camera to its centre that hits the artifact's own geom first. A seen artifact is
detected with a probability that falls with distance, at a position with noise growing
with distance; every frame may also hold false detections at random places.

What comes out is what a detector on the robot publishes: raw detections (class,
position in the camera frame, score, sim time), false positives included. Filtering them
over several views is the perception PC's job.

Per frame the detector draws, in this order: per candidate in line of sight a uniform
(detected?), three normals (position) and one normal (score); then the number of false
detections (Poisson) and per false detection a class, two uniforms (bearing), one
(range) and one (score).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from robot_model.sensor_mounts import SensorMount, mount
from robot_sim.terrain.build import GEOM_PREFIX
from rwlink.config import positive
from rwlink.errors import ConfigError
from rwlink.messages import ARTIFACT_CLASSES, ArtifactDetection, ArtifactDetections

from . import _common as c
from .ray_caster import RAY_GEOMGROUP, base_pose

_ARTIFACT_TAG = "_artifact/"


@dataclass(frozen=True)
class DetectorParams:
    """The camera and detection network, as one record.

    Sources: the detector looks through the front and rear colour cameras
    (``camera_front``, ``camera_rear``); their optics are not in the description, so
    the field of view is a conservative one, the D435 colour camera's (69.4 x 42.5 deg,
    D435 datasheet). Range, the fall of
    the detection probability and the false-positive floor are the project's detector
    model: artifacts seen to about 10 m, at least 2 raw false detections per 100 m
    driven. Per frame: 0.01 false detections, two cameras at 5 Hz, make 0.1 per second,
    which is at least 2 per 100 m at any speed up to 5 m/s (the robot drives at most
    4.5 m/s).

    Fields:
        cameras: sensor names whose mounts the detector looks through.
        rate_hz: frames per second per camera (the cameras are staggered).
        hfov_deg, vfov_deg: field of view.
        max_range_m: beyond it nothing is detected.
        p_near: detection probability up to ``near_range_m``; falling linearly to
            ``p_far`` at ``max_range_m``.
        position_std_m, position_std_per_m: per-axis position noise std, a + b * range.
        score_std: spread of the score around the detection probability.
        min_score: the network's reporting threshold (no score is below it).
        false_positives_per_frame: mean of the Poisson number of false detections.
    """

    cameras: tuple[str, ...] = ("camera_front", "camera_rear")
    rate_hz: float = 5.0
    hfov_deg: float = 69.4
    vfov_deg: float = 42.5
    max_range_m: float = 10.0
    near_range_m: float = 3.0
    p_near: float = 0.9
    p_far: float = 0.2
    position_std_m: float = 0.05
    position_std_per_m: float = 0.02
    score_std: float = 0.05
    min_score: float = 0.3
    false_positives_per_frame: float = 0.01

    def __post_init__(self) -> None:
        o = "detector"
        if not self.cameras or len(set(self.cameras)) != len(self.cameras):
            raise ConfigError(f"{o}.cameras must name distinct cameras, got {self.cameras!r}")
        for name in self.cameras:
            mount(name)
        for f in ("rate_hz", "hfov_deg", "vfov_deg", "max_range_m", "near_range_m"):
            object.__setattr__(self, f, positive(o, f, getattr(self, f)))
        for f in ("position_std_m", "position_std_per_m", "score_std",
                  "false_positives_per_frame"):
            object.__setattr__(self, f, positive(o, f, getattr(self, f), allow_zero=True))
        for f in ("p_near", "p_far", "min_score"):
            v = positive(o, f, getattr(self, f), allow_zero=True)
            if v > 1.0:
                raise ConfigError(f"{o}.{f} must be in [0, 1], got {v!r}")
            object.__setattr__(self, f, v)
        if self.near_range_m > self.max_range_m:
            raise ConfigError(f"{o}.near_range_m must be <= max_range_m")
        if max(self.hfov_deg, self.vfov_deg) >= 180.0:
            raise ConfigError(f"{o}: the field of view must be < 180 deg")

    def detection_probability(self, range_m: np.ndarray) -> np.ndarray:
        """(n,) probability of detecting a visible artifact at ``range_m`` (n,)."""
        r = np.asarray(range_m, dtype=np.float64)
        span = max(self.max_range_m - self.near_range_m, 1e-9)
        f = np.clip((r - self.near_range_m) / span, 0.0, 1.0)
        p = self.p_near + (self.p_far - self.p_near) * f
        return np.where(r <= self.max_range_m, p, 0.0)

    def position_std(self, range_m: np.ndarray) -> np.ndarray:
        return self.position_std_m + self.position_std_per_m * np.asarray(range_m)

    def period_ticks(self, tick_s: float) -> int:
        ticks = 1.0 / (self.rate_hz * tick_s)
        n = int(round(ticks))
        if n < 1 or abs(ticks - n) > 1e-6 * ticks:
            raise ConfigError(f"detector.rate_hz={self.rate_hz!r} must divide the tick rate "
                              f"{1.0 / tick_s:g} Hz into a whole number of ticks")
        return n


@dataclass(frozen=True)
class ArtifactBody:
    """An artifact in the compiled model: its body, class and centre in W [m]."""

    body_id: int
    artifact_class: str
    centre_W_m: np.ndarray


def artifact_bodies(model: mujoco.MjModel) -> tuple[ArtifactBody, ...]:
    """The artifacts of a model built with :func:`robot_sim.terrain.add_terrain`."""
    out = []
    for b in range(model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or ""
        if name.startswith(GEOM_PREFIX) and _ARTIFACT_TAG in name:
            cls = name.rsplit("/", 1)[-1]
            if cls not in ARTIFACT_CLASSES:
                raise ConfigError(f"artifact body {name!r} has unknown class {cls!r}")
            out.append(ArtifactBody(b, cls, model.body_pos[b].copy()))
    return tuple(out)


class ArtifactDetector:
    """Raw artifact detections from the robot's cameras.

    Args:
        model: the plant's compiled model (its artifacts are found by body name).
        params: the detector's record.
        tick_s: the plant tick [s].
        rng: the detector's own generator.
    """

    def __init__(self, model: mujoco.MjModel, params: DetectorParams, tick_s: float,
                 rng: np.random.Generator) -> None:
        self.model, self.params, self.tick_s = model, params, float(tick_s)
        self._rng = c.check_rng(rng)
        self.artifacts = artifact_bodies(model)
        self._centres = (np.array([a.centre_W_m for a in self.artifacts])
                         if self.artifacts else np.zeros((0, 3)))
        self._bodies = np.array([a.body_id for a in self.artifacts], dtype=np.int64)
        self.mounts: tuple[SensorMount, ...] = tuple(mount(n) for n in params.cameras)
        self.period_ticks = params.period_ticks(self.tick_s)
        # Cameras staggered over the period: their frames fall on different ticks.
        self._phase = [i * self.period_ticks // len(self.mounts) for i in range(len(self.mounts))]
        self._seq = [0] * len(self.mounts)
        self._tan_h = math.tan(math.radians(params.hfov_deg) / 2)
        self._tan_v = math.tan(math.radians(params.vfov_deg) / 2)

    def visible(self, data: mujoco.MjData, cam: int) -> tuple[np.ndarray, np.ndarray]:
        """Artifacts camera ``cam`` sees now: (indices into :attr:`artifacts`, their
        centres in the camera frame (k, 3) [m]): in the field of view, within range and
        in line of sight."""
        if not len(self.artifacts):
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
        m = self.mounts[cam]
        pos_W, R_WB = base_pose(data)
        origin, R_WS = m.world_pose(pos_W, R_WB)
        p_S = (self._centres - origin) @ R_WS
        rng_m = np.linalg.norm(p_S, axis=1)
        x = p_S[:, 0]
        cand = np.flatnonzero((x > 1e-6) & (rng_m <= self.params.max_range_m)
                              & (np.abs(p_S[:, 1]) <= self._tan_h * x)
                              & (np.abs(p_S[:, 2]) <= self._tan_v * x))
        if cand.size == 0:
            return cand, np.zeros((0, 3))
        vec = np.ascontiguousarray((self._centres[cand] - origin)
                                   / rng_m[cand, None]).reshape(-1)
        geomid = np.empty(cand.size, dtype=np.int32)
        dist = np.empty(cand.size)
        mujoco.mj_multiRay(self.model, data, origin, vec, RAY_GEOMGROUP, 1, -1, geomid, dist,
                           None, cand.size, self.params.max_range_m + 1.0)
        hit_body = np.where(geomid >= 0, self.model.geom_bodyid[np.maximum(geomid, 0)], -1)
        seen = hit_body == self._bodies[cand]
        return cand[seen], p_S[cand[seen]]

    def detect(self, data: mujoco.MjData, tick: int) -> list[ArtifactDetections]:
        """The frames due at ``tick`` (sim time ``tick * tick_s``), one per camera due."""
        out = []
        for cam in range(len(self.mounts)):
            if (tick - self._phase[cam]) % self.period_ticks == 0:
                out.append(self._frame(data, tick, cam))
        return out

    def _frame(self, data: mujoco.MjData, tick: int, cam: int) -> ArtifactDetections:
        p, rng = self.params, self._rng
        idx, p_S = self.visible(data, cam)
        dets = []
        for i, pos in zip(idx.tolist(), p_S, strict=True):
            r = float(np.linalg.norm(pos))
            pd = float(p.detection_probability(r))
            u = rng.random()
            noise = rng.standard_normal(3) * float(p.position_std(r))
            zs = rng.standard_normal()
            if u < pd:
                score = min(max(pd + p.score_std * zs, p.min_score), 1.0)
                dets.append(ArtifactDetection(self.artifacts[i].artifact_class,
                                              (pos + noise).tolist(), score))
        for _ in range(int(rng.poisson(p.false_positives_per_frame))):
            cls = ARTIFACT_CLASSES[int(rng.integers(len(ARTIFACT_CLASSES)))]
            th, tv = rng.uniform(-1.0, 1.0, 2)
            r = rng.uniform(1.0, p.max_range_m)
            d = np.array([1.0, th * self._tan_h, tv * self._tan_v])
            score = rng.uniform(p.min_score, 0.6)
            dets.append(ArtifactDetection(cls, (d / np.linalg.norm(d) * r).tolist(), score))
        msg = ArtifactDetections(self.mounts[cam].name, self._seq[cam], tick,
                                 tick * self.tick_s, dets)
        self._seq[cam] += 1
        return msg
