"""The fault catalogue: every fault type the framework injects, where it lives, what it
takes, what on the robot should notice it and what the safety policy does about it.

One :class:`FaultType` per type, keyed ``<layer>.<name>``. A type names the key of its
target (``bus=LF``, ``joint=LF_KFE``, ...), its parameters with their defaults and units,
the trigger fields it accepts (``p`` / ``rate``: a type that acts per opportunity within
its window), the onboard component that should notice it from its own inputs
(``detected_by``; None: nothing on the robot can tell, the fault is to be ridden through)
and the reaction the safety policy prescribes (``controller.safety``).

The layers are where the fault is injected:

* ``can``: the fault insertion unit between the drive master and the drives
  (:mod:`faults.can_unit`), on the frames as the wire carries them;
* ``drive``: inside the drive emulators' model and firmware;
* ``sensor``: in the plant's sensor models;
* ``network``: in the message layer between the onboard PCs;
* ``process``: by the launcher (signals to a process);
* ``env``: in the plant's world (forces, friction, bodies, masses).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from robot_model.params import JOINT_NAMES, LEGS

Layer = Literal["can", "drive", "sensor", "network", "process", "env"]
LAYERS: tuple[str, ...] = ("can", "drive", "sensor", "network", "process", "env")
#: Onboard components a fault may be detected by (the names report.json's
#: ``faults[].detected_by`` uses).
DETECTORS: tuple[str, ...] = ("drive_master", "drive_firmware", "estimator", "supervisor",
                              "loop")
#: The reactions the safety policy prescribes (controller.safety documents each).
REACTIONS: tuple[str, ...] = ("ride_through", "safe_stop", "stop", "restart", "none")

#: Target kinds: the valid names of each (``process`` and ``host_pair`` are the launch
#: description's and are checked against the mission's; ``none`` takes no target).
HOSTS: tuple[str, ...] = ("world", "lpc", "npc", "apc", "operator")
TARGETS: dict[str, tuple[str, ...]] = {
    "bus": LEGS,
    "joint": JOINT_NAMES,
    "wheel": LEGS,
    "imu": ("imu",),
    "lidar": ("lidar",),
    "sensor": ("imu", "lidar"),
    "node": (),
    "host_pair": (),
    "process": (),
    "base": ("base",),
}


@dataclass(frozen=True)
class Param:
    """A parameter of a fault type: name, default, unit (or ``-``), what it is, and the
    closed set of valid values where there is one."""

    name: str
    default: float | int | str
    unit: str
    doc: str
    choices: tuple[str, ...] = ()
    minimum: float | None = None
    maximum: float | None = None


@dataclass(frozen=True)
class FaultType:
    """One type of the catalogue (see the module doc)."""

    name: str
    layer: Layer
    target: str  # a TARGETS key
    doc: str
    params: tuple[Param, ...] = ()
    windowed: bool = False  # takes p (per opportunity) or rate (per s) within its window
    detected_by: str | None = None
    reaction: str = "ride_through"
    #: Tolerated time from injection to detection [s] (sim; wall for process faults).
    detect_within_s: float | None = None

    def __post_init__(self) -> None:
        if self.layer not in LAYERS:
            raise ValueError(f"{self.name}: layer {self.layer!r}; valid: {', '.join(LAYERS)}")
        if self.target not in TARGETS and self.target != "none":
            raise ValueError(f"{self.name}: target {self.target!r}")
        if self.detected_by is not None and self.detected_by not in DETECTORS:
            raise ValueError(f"{self.name}: detected_by {self.detected_by!r}")
        if self.reaction not in REACTIONS:
            raise ValueError(f"{self.name}: reaction {self.reaction!r}")

    @property
    def key(self) -> str:
        return f"{self.layer}.{self.name}"

    @property
    def detectable(self) -> bool:
        return self.detected_by is not None

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)


_DIRECTION = Param("direction", "both", "-", "which frames: to the drives, to the master, both",
                   ("both", "to_drives", "to_master"))

CATALOGUE: tuple[FaultType, ...] = (
    # -- CAN: the fault insertion unit on one bus ------------------------------------
    FaultType("frame_loss", "can", "bus",
              "frames lost on the wire; once one is lost, `burst` in a row are",
              (Param("burst", 1, "frames", "frames lost in a row per loss", minimum=1),
               _DIRECTION),
              windowed=True, detected_by="drive_master", reaction="ride_through",
              detect_within_s=0.025),
    FaultType("delay", "can", "bus",
              "every frame delivered late (a congested bus): a STATE that misses its tick "
              "is a timeout, 8 ticks of them a lost drive",
              (Param("delay_ms", 5.0, "ms", "extra latency of each frame", minimum=0.0,
                     maximum=1000.0), _DIRECTION),
              detected_by="drive_master", reaction="safe_stop", detect_within_s=0.025),
    FaultType("duplicate", "can", "bus",
              "frames delivered twice (a retransmission after a lost acknowledge)",
              (_DIRECTION,), windowed=True, detected_by=None, reaction="ride_through"),
    FaultType("corrupt", "can", "bus",
              "payload bits flipped: the receiver's CRC check fails and it counts an "
              "error frame instead of the frame", (_DIRECTION,), windowed=True,
              detected_by="drive_master", reaction="ride_through", detect_within_s=0.025),
    FaultType("stale_counter", "can", "bus",
              "a transmitter re-sends its previous frame in place of the new one",
              (_DIRECTION,), windowed=True, detected_by="drive_master",
              reaction="ride_through", detect_within_s=0.025),
    FaultType("bus_off", "can", "bus",
              "the bus goes bus-off: no frame either way until it has recovered",
              (Param("recovery_s", 0.05, "s", "bus-off recovery after the fault ends",
                     minimum=0.0, maximum=10.0),),
              detected_by="drive_master", reaction="safe_stop", detect_within_s=0.025),
    FaultType("babbling", "can", "bus",
              "a node floods a high-priority id: it wins arbitration and the bus's own "
              "frames are lost in proportion to its load",
              (Param("id", 1, "-", "the babbling frame's 11-bit id", minimum=0, maximum=0x7FF),
               Param("load", 1.0, "-", "share of the bus the babbler takes", minimum=0.0,
                     maximum=1.0)),
              detected_by="drive_master", reaction="safe_stop", detect_within_s=0.025),
    FaultType("wrong_id", "can", "bus",
              "frames to the master carry another node's id (a misconfigured drive)",
              (), detected_by="drive_master", reaction="safe_stop", detect_within_s=0.025),
    # -- drive: the emulator's model and firmware ------------------------------------
    FaultType("encoder_offset", "drive", "joint", "the joint encoder reads off by a constant",
              (Param("offset_rad", 0.02, "rad", "added to the reading"),),
              detected_by=None, reaction="ride_through"),
    FaultType("encoder_stuck", "drive", "joint", "the joint encoder repeats its last reading",
              (), detected_by=None, reaction="ride_through"),
    FaultType("encoder_noise", "drive", "joint", "white noise on the joint encoder",
              (Param("std_rad", 0.005, "rad", "noise standard deviation", minimum=0.0),),
              detected_by=None, reaction="ride_through"),
    FaultType("torque_loss", "drive", "joint",
              "a weak or free motor: its output torque scaled down",
              (Param("scale", 0.0, "-", "fraction of the torque left (0: free)",
                     minimum=0.0, maximum=1.0),), detected_by=None, reaction="ride_through"),
    FaultType("locked_joint", "drive", "joint",
              "the gear train jams: the joint held where it is, whatever is commanded",
              (), detected_by=None, reaction="ride_through"),
    FaultType("over_temperature", "drive", "joint",
              "the winding heats up: the firmware derates, then faults OVER_TEMPERATURE",
              (Param("heat_c_per_s", 200.0, "degC/s", "extra heating", minimum=0.0),),
              detected_by="drive_firmware", reaction="safe_stop", detect_within_s=2.0),
    FaultType("fault_state", "drive", "joint",
              "the drive resets or latches FAULT (its safe reaction acts)",
              (Param("kind", "fault", "-", "fault: latch FAULT; reset: back to disabled",
                     ("fault", "reset")),),
              detected_by="drive_master", reaction="safe_stop", detect_within_s=0.025),
    FaultType("spring_drift", "drive", "joint", "the series spring's stiffness drifts",
              (Param("scale", 0.8, "-", "stiffness factor", minimum=0.05, maximum=5.0),),
              detected_by=None, reaction="ride_through"),
    # -- sensor: the plant's sensor models --------------------------------------------
    FaultType("imu_bias", "sensor", "imu", "a step in the IMU's biases",
              (Param("gyro_radps", 0.02, "rad/s", "gyro bias step, every axis"),
               Param("accel_mps2", 0.0, "m/s^2", "accelerometer bias step, every axis")),
              detected_by=None, reaction="ride_through"),
    FaultType("imu_freeze", "sensor", "imu", "the IMU repeats its last sample",
              (), detected_by="estimator", reaction="stop", detect_within_s=0.05),
    FaultType("imu_dropout", "sensor", "imu", "IMU samples missing", (), windowed=True,
              detected_by="estimator", reaction="stop", detect_within_s=0.05),
    FaultType("gyro_saturation", "sensor", "imu", "the gyro clips at a lower range",
              (Param("range_radps", 0.05, "rad/s", "the clipped range", minimum=0.0),),
              detected_by=None, reaction="ride_through"),
    FaultType("lidar_dropout", "sensor", "lidar", "LiDAR scans missing (blackout at p=1)",
              (), windowed=True, detected_by="loop", reaction="ride_through",
              detect_within_s=0.5),
    FaultType("wrong_timestamp", "sensor", "sensor", "samples stamped off by a constant",
              (Param("offset_ms", 20.0, "ms", "added to the stamp"),),
              detected_by="estimator", reaction="stop", detect_within_s=0.05),
    # -- network: the message layer between the onboard PCs ---------------------------
    FaultType("delay", "network", "node", "a node's messages delayed, with jitter",
              (Param("delay_ms", 20.0, "ms", "mean extra latency", minimum=0.0),
               Param("jitter_ms", 5.0, "ms", "its standard deviation", minimum=0.0)),
              detected_by="loop", reaction="ride_through", detect_within_s=0.1),
    FaultType("loss", "network", "node", "a node's messages lost", (), windowed=True,
              detected_by="loop", reaction="ride_through", detect_within_s=0.1),
    FaultType("partition", "network", "host_pair",
              "two hosts cannot reach each other (e.g. lpc-npc)", (),
              detected_by="supervisor", reaction="stop", detect_within_s=1.5),
    FaultType("late_output", "network", "node",
              "a node's output later than its declared latency",
              (Param("late_ticks", 4, "ticks", "extra ticks", minimum=1),),
              detected_by="loop", reaction="ride_through", detect_within_s=0.1),
    # -- process: by the launcher ----------------------------------------------------
    FaultType("kill", "process", "process", "SIGKILL", (),
              detected_by="supervisor", reaction="safe_stop", detect_within_s=0.5),
    FaultType("hang", "process", "process", "SIGSTOP for the fault's duration, then SIGCONT",
              (), detected_by="supervisor", reaction="safe_stop", detect_within_s=1.5),
    FaultType("cpu_starvation", "process", "process",
              "the process gets a fraction of a core",
              (Param("share", 0.2, "-", "CPU share left", minimum=0.01, maximum=1.0),),
              detected_by="supervisor", reaction="ride_through", detect_within_s=1.5),
    # -- environment: the plant's world ------------------------------------------------
    FaultType("push", "env", "base", "an impulse on the base (a kick)",
              (Param("impulse_ns", 40.0, "N s", "impulse magnitude", minimum=0.0),
               Param("direction_deg", 90.0, "deg", "direction in the base's xy plane (90: "
                     "from the right)")),
              detected_by=None, reaction="ride_through"),
    FaultType("friction", "env", "wheel", "the ground friction under one wheel changes",
              (Param("mu", 0.2, "-", "the wheel's friction coefficient", minimum=0.0),),
              detected_by=None, reaction="ride_through"),
    FaultType("obstacle", "env", "none", "a box dropped ahead of the robot",
              (Param("ahead_m", 1.5, "m", "distance ahead of the base", minimum=0.3),
               Param("size_m", 0.1, "m", "box edge", minimum=0.01, maximum=1.0)),
              detected_by=None, reaction="ride_through"),
    FaultType("payload", "env", "base", "the base's mass changes (a payload added or lost)",
              (Param("mass_kg", 5.0, "kg", "mass added to the base (negative: removed)"),),
              detected_by=None, reaction="ride_through"),
)

BY_KEY: dict[str, FaultType] = {t.key: t for t in CATALOGUE}
if len(BY_KEY) != len(CATALOGUE):  # pragma: no cover - a programming error
    raise RuntimeError("fault catalogue: duplicate type keys")


def fault_type(key: str) -> FaultType:
    """The type ``layer.name``; a ConfigError names the valid ones."""
    from rwlink.errors import ConfigError

    t = BY_KEY.get(key)
    if t is None:
        raise ConfigError(f"fault type {key!r} is not known; valid types: "
                          f"{', '.join(sorted(BY_KEY))}")
    return t
