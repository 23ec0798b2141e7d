"""The mission file: schema, defaults, strict validation.

A mission file is YAML; every key is checked before any process starts. See
the README for the format. Built-in missions live in ``mission/missions``.
Each node's section is that node's own config type (``robot_sim.config.PlantConfig``,
``controller.config.ControllerConfig``, ``planner.config.PlannerConfig``): parsing a
mission loads none of the nodes (no WBC, MPC, Pinocchio or MuJoCo).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml

from controller.config import ControllerConfig, EstimatorConfig
from faults.spec import FaultSpec, check_in_mission, parse_faults
from mission.user_nodes import NodeEntry, check_nodes
from planner.config import PlannerConfig
from robot_sim.config import PlantConfig
from rwlink.clock import Mode
from rwlink.config import from_dict, positive_fields, to_dict
from rwlink.errors import ConfigError

Actuators = Literal["emulated", "ideal"]


@dataclass(frozen=True)
class SupervisionConfig:
    """How the launcher watches its processes.

    stale_after_s: a node whose heartbeats stop for this long (wall time) is
        declared hung; heartbeats come every 0.05 s. 1.0 s by default: 0.3 s took a
        loaded 2-core machine for a hang (four CAN runs at once: a controller
        descheduled for 0.33 s ended its run); a crash is seen at once anyway (the
        process exits, its liveliness token goes).
    policy: what a crashed or hung node triggers: end the run cleanly
        ("abort") or start its process again ("restart", at most max_restarts;
        the plant is never restarted).
    """

    policy: Literal["abort", "restart"] = "abort"
    stale_after_s: float = 1.0
    startup_timeout_s: float = 60.0
    max_restarts: int = 2

    def __post_init__(self) -> None:
        if not 0.1 <= self.stale_after_s <= 10.0:
            raise ConfigError(f"stale_after_s={self.stale_after_s} must lie in [0.1, 10] s")
        positive_fields(self, "startup_timeout_s")
        positive_fields(self, "max_restarts", allow_zero=True)


@dataclass(frozen=True)
class CanOptions:
    """The drive buses. ``interface``: udp_multicast (default; crosses processes with no
    kernel support, one group and port per run and bus) or socketcan (vcan or a real
    adapter; ``channels`` maps LF, RF, LH, RH to devices). python-can's ``virtual``
    interface only works inside one process: for tests, not for launches.
    ``layout``: the cyclic frames, per_leg (default: one COMMAND_FD and one STATE_FD
    per bus and tick) or per_drive (SYNC + 4 COMMAND + 4 STATE per bus and tick); see
    ``actuator_emulator.protocol.codec``."""

    interface: Literal["udp_multicast", "socketcan"] = "udp_multicast"
    channels: dict[str, str] = field(default_factory=dict)
    layout: Literal["per_leg", "per_drive"] = "per_leg"

    def __post_init__(self) -> None:
        buses = ("LF", "RF", "LH", "RH")
        bad = [b for b in self.channels if b not in buses]
        if bad:
            raise ConfigError(f"channels: unknown bus {bad[0]!r}; valid: {', '.join(buses)}")
        if self.interface == "socketcan" and set(self.channels) != set(buses):
            raise ConfigError("interface=socketcan needs channels for LF, RF, LH and RH")


@dataclass(frozen=True)
class ZenohOptions:
    """``router``: a Zenoh router endpoint (e.g. ``tcp/10.0.0.2:7447``) that all
    sessions connect to as clients, instead of the default router-less loopback peers."""

    router: str | None = None


@dataclass(frozen=True)
class MissionConfig:
    """A mission. ``dashboard``: record the run to Rerun (``recording.rrd``);
    ``dashboard_detail``: also the sensors, commands and drive outputs (each a 400 Hz
    subscription more, which costs the run real-time factor on a small machine).
    ``faults``: the faults to inject (``faults.spec``: text or mapping items; see
    docs/faults.md). ``idle_participants`` extra clocked nodes that only acknowledge
    each tick (after busy work of ``idle_work_ms``) measure what the clock costs
    per participant and how deadline misses are counted; 0 in real missions.
    ``estimator``: the loop's estimator (the EKF, or a user's). ``nodes``: user nodes
    added to the launch (``mission.user_nodes``)."""

    name: str
    description: str = ""
    mode: Mode = "lockstep"
    seed: int = 0
    duration_s: float = 10.0
    actuators: Actuators = "emulated"
    rtf_target: float = 1.0
    plant: PlantConfig = field(default_factory=PlantConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    supervision: SupervisionConfig = field(default_factory=SupervisionConfig)
    zenoh: ZenohOptions = field(default_factory=ZenohOptions)
    can: CanOptions = field(default_factory=CanOptions)
    dashboard: bool = True
    dashboard_detail: bool = False
    idle_participants: int = 0
    idle_work_ms: float = 0.0
    faults: tuple[FaultSpec, ...] = field(default=(), metadata={"parse": parse_faults})
    nodes: tuple[NodeEntry, ...] = ()

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("_", "").replace("-", "").isalnum():
            raise ConfigError(f"name={self.name!r}: use letters, digits, '_' and '-'")
        if not 0.0 < self.duration_s <= 3600.0:
            raise ConfigError(f"duration_s={self.duration_s} must lie in (0, 3600] s")
        positive_fields(self, "rtf_target")
        if not 0 <= self.idle_participants <= 32:
            raise ConfigError(f"idle_participants={self.idle_participants} must lie in [0, 32]")
        if not 0.0 <= self.idle_work_ms <= 100.0:
            raise ConfigError(f"idle_work_ms={self.idle_work_ms} must lie in [0, 100] ms")
        check_in_mission(self.faults, self.duration_s)
        if self.planner.enabled:
            if self.controller.type != "wbc":
                raise ConfigError("planner.enabled needs controller.type: wbc (the WBC tracks "
                                  "the plan)")
            if self.planner.period_ticks % self.controller.state_every_ticks:
                raise ConfigError(
                    f"planner.period_ticks={self.planner.period_ticks} must be a multiple of "
                    f"controller.state_every_ticks={self.controller.state_every_ticks} (the "
                    "planner plans from the loop's published states)")
        check_nodes(self)

    @property
    def ticks(self) -> int:
        return int(round(self.duration_s / self.plant.tick_s))

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)


def builtin_missions() -> dict[str, Path]:
    """Built-in mission names and their files."""
    root = resources.files("mission") / "missions"
    return {Path(str(p)).stem: Path(str(p)) for p in root.iterdir() if str(p).endswith(".yaml")}


def load_mission(name_or_path: str | Path, sets: Sequence[str] = (), **overrides: Any) -> MissionConfig:
    """Load, override (CLI options; None means keep) and validate a mission.

    ``sets``: dotted keys of the file set to a YAML value, applied after ``overrides``,
    e.g. ``"planner.mpc.swing_apex_m=0.1"`` or ``"plant.terrain=[{type: flat}]"``.
    """
    name_or_path = str(name_or_path)
    missions = builtin_missions()
    path = Path(name_or_path)
    if name_or_path in missions:
        path = missions[name_or_path]
    elif not path.is_file():
        raise ConfigError(
            f"mission {name_or_path!r} is neither a built-in mission nor a file; "
            f"built-in missions: {', '.join(sorted(missions))}"
        )
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a mission file is a mapping of keys to values")
    for k, v in overrides.items():
        if v is not None:
            data[k] = v
    for item in sets:
        _set_dotted(data, item)
    try:
        return from_dict(MissionConfig, data, "$")
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


def _set_dotted(data: dict[str, Any], item: str) -> None:
    """``"a.b.c=value"``: data["a"]["b"]["c"] = the YAML value (missing levels created)."""
    key, sep, text = item.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"set {item!r}: expected dotted.key=value")
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"set {item!r}: the value is not valid YAML: {e}") from None
    *path, last = key.strip().split(".")
    node = data
    for i, p in enumerate(path):
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ConfigError(f"set {item!r}: {'.'.join(path[:i + 1])} is not a mapping")
    node[last] = value


def replace(cfg: MissionConfig, **changes: Any) -> MissionConfig:
    return dataclasses.replace(cfg, **changes)
