"""Configuration of the plant (the ``plant`` section of a mission file)."""

from __future__ import annotations

from dataclasses import dataclass, field

from robot_model.imu import ImuParams
from robot_sim.sensors import EncoderParams
from robot_sim.terrain import Element, Flat, terrain_from_config
from rwlink.errors import ConfigError


def _parse_terrain(value: object, path: str) -> tuple[Element, ...]:
    try:
        return terrain_from_config(value)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


@dataclass(frozen=True)
class StartPose:
    """Where the robot starts, standing, wheels on the terrain.

    joint_jitter_rad: the leg joints start at the nominal stance plus a uniform
        random offset of at most this much, drawn from the run's seed (a real
        robot never starts exactly at nominal; it also makes the seed matter).
    """

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_deg: float = 0.0
    joint_jitter_rad: float = 0.01

    def __post_init__(self) -> None:
        if not 0.0 <= self.joint_jitter_rad <= 0.2:
            raise ConfigError(f"joint_jitter_rad={self.joint_jitter_rad} must lie in [0, 0.2] rad")


@dataclass(frozen=True)
class FallDetection:
    """A fall: the base tilts past ``max_tilt_deg`` or a body other than a
    wheel touches the terrain (after ``grace_s``, the settling time)."""

    max_tilt_deg: float = 60.0
    grace_s: float = 0.2


@dataclass(frozen=True)
class PlantConfig:
    """physics_dt_s: MuJoCo step (<= 1 ms); tick_s: exchange tick (2.5 ms = 400 Hz),
    a whole number of physics steps. nan_history_ticks: states kept for the NaN dump."""

    physics_dt_s: float = 0.0005
    tick_s: float = 0.0025
    terrain: tuple[Element, ...] = field(
        default_factory=lambda: (Flat(),), metadata={"parse": _parse_terrain}
    )
    start: StartPose = field(default_factory=StartPose)
    imu: ImuParams = field(default_factory=ImuParams)
    encoders: EncoderParams = field(default_factory=EncoderParams)
    falls: FallDetection = field(default_factory=FallDetection)
    nan_history_ticks: int = 200

    def __post_init__(self) -> None:
        if not 0.0 < self.physics_dt_s <= 0.001:
            raise ConfigError(f"physics_dt_s={self.physics_dt_s} must lie in (0, 0.001] s")
        n = self.tick_s / self.physics_dt_s
        if self.tick_s <= 0 or abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ConfigError(
                f"tick_s={self.tick_s} must be a whole multiple of physics_dt_s={self.physics_dt_s}"
            )
        if self.nan_history_ticks < 1:
            raise ConfigError("nan_history_ticks must be >= 1")

    @property
    def substeps(self) -> int:
        return int(round(self.tick_s / self.physics_dt_s))
