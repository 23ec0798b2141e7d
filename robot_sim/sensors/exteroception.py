"""The plant's exteroceptive sensors as one unit: the depth sensors and the artifact
detector, stepped once per plant tick after the physics.

Its outputs are robot sensor data (published under the plant's sensor keys, never under
truth), stamped with sim time. The sensors draw from their own generators, split from the
one given here in a fixed order, so adding them to a run changes no other random stream.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from rwlink.errors import ConfigError
from rwlink.messages import ArtifactDetections, DepthScan

from . import _common as c
from .artifact_detector import ArtifactDetector, DetectorParams
from .depth_params import DepthParams, default_depth_sensors
from .ray_caster import DepthBank, base_pose


@dataclass(frozen=True)
class ExteroceptionParams:
    """depth: the depth sensors (names unique, each with a mount); detector: the artifact
    detector, or None for none."""

    depth: tuple[DepthParams, ...] = field(default_factory=default_depth_sensors)
    detector: DetectorParams | None = field(default_factory=DetectorParams)

    def __post_init__(self) -> None:
        names = [p.name for p in self.depth]
        if len(set(names)) != len(names):
            raise ConfigError(f"exteroception.depth: sensor names must be unique, got {names}")


@dataclass(frozen=True)
class ExteroceptionOutput:
    """What the sensors completed at one tick: whole scans and detection frames."""

    scans: tuple[DepthScan, ...]
    detections: tuple[ArtifactDetections, ...]


class Exteroception:
    """The depth sensors and the detector over one compiled plant model.

    Args:
        model: the plant's model. params: the sensors. tick_s: the plant tick [s].
        rng: split into one generator for the depth sensors and one for the detector.
    """

    def __init__(self, model: mujoco.MjModel, params: ExteroceptionParams, tick_s: float,
                 rng: np.random.Generator) -> None:
        self.params = params
        depth_rng, det_rng = c.check_rng(rng).spawn(2)
        # Staggered (the bank's default): the scans end on different ticks, so no tick
        # carries all the publishing and the perception PC fuses one scan at a time.
        self.depth = DepthBank(model, params.depth, tick_s, depth_rng)
        self.detector = (ArtifactDetector(model, params.detector, tick_s, det_rng)
                         if params.detector is not None else None)

    @property
    def rays_per_tick(self) -> int:
        """The most rays any tick casts (depth sensors; the detector's few are extra)."""
        return self.depth.rays_per_tick

    def step(self, data: mujoco.MjData, tick: int) -> ExteroceptionOutput:
        """Cast this tick's slices and frames from the state in ``data`` at ``tick``."""
        scans = tuple(self.depth.step(data, tick, base_pose(data)))
        dets = tuple(self.detector.detect(data, tick)) if self.detector is not None else ()
        return ExteroceptionOutput(scans, dets)
