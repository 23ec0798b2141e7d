"""The safety policy: what the locomotion loop does when a part of the robot fails.

Written down once, here. The loop's own monitors notice faults from their own inputs
(no part of the robot reads a fault list):

* the drive master: a drive's STATE missing at its tick (a timeout), CAN error frames,
  frames with an id a master should not receive, a drive out of OPERATION_ENABLED;
* the drive firmware: its error flags as the STATE frames carry them (over-temperature,
  over-current, command timeout);
* the estimator's IMU watchdog (``estimator.imu_watchdog``): a frozen or lost IMU.

Each noticing is a :class:`Detection` (time, detector, subject, what); the policy turns
the ones in force into one reaction, the strongest of:

``ride_through``
    a transient: a STATE missing for fewer than ``lost_drive_after_ticks`` ticks, an
    error frame, a foreign frame. The loop keeps going on the last values.
``stop``
    the IMU is lost or frozen (or the navigation command is): the velocity command goes
    to zero and the controller brakes within its limits; the IMU's samples are dropped.
``safe_stop``
    a drive or a bus is lost (its STATE missing ``lost_drive_after_ticks`` in a row, a
    drive in FAULT): the command goes to zero, and once the robot is slower than
    ``hold_below_mps`` the loop holds the legs' posture and damps the wheels (kp 0: a
    wheel is never locked at speed; the drives' own safe reaction of a wheel is
    damping too).

``stop`` and ``safe_stop`` are latched for the rest of the run: the robot stays down
until an operator takes over.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from actuator_emulator.protocol.codec import BUS_NAMES

LEVEL = {"none": 0, "ride_through": 1, "stop": 2, "safe_stop": 3}


@dataclass(frozen=True)
class SafetyParams:
    """lost_drive_after_ticks: a drive's STATE missing this many ticks in a row (8: 20
    ms at 400 Hz, the drives' own command watchdog) loses the drive. hold_below_mps:
    the safe stop holds with damping below this base speed [m/s]. wheel_damping_nms:
    the wheels' damping of the hold [Nm s/rad]."""

    lost_drive_after_ticks: int = 8
    hold_below_mps: float = 0.15
    wheel_damping_nms: float = 1.0


@dataclass(frozen=True)
class Detection:
    """An onboard component noticed something: at t_s [s] sim time, who (a
    faults.catalogue.DETECTORS name), about what (a joint, a bus, ``imu``), what."""

    t_s: float
    detector: str
    subject: str
    what: str

    def as_dict(self) -> dict[str, object]:
        return {"t_s": self.t_s, "detector": self.detector, "subject": self.subject,
                "what": self.what}


@dataclass
class SafetyPolicy:
    """Collects detections and decides the reaction (module doc)."""

    params: SafetyParams = field(default_factory=SafetyParams)
    detections: list[Detection] = field(default_factory=list)
    latched: str = "none"
    current: str = "none"
    _open: dict[tuple[str, str, str], float] = field(default_factory=dict)
    _errors: dict[str, int] = field(default_factory=lambda: dict.fromkeys(BUS_NAMES, 0))
    _foreign: dict[str, int] = field(default_factory=lambda: dict.fromkeys(BUS_NAMES, 0))
    _closed: list[tuple[tuple[str, str, str], float, float]] = field(default_factory=list)
    #: (t_s, reaction) at each change of the reaction in force.
    reaction_log: list[tuple[float, str]] = field(default_factory=list)

    @property
    def reaction(self) -> str:
        return self.current if LEVEL[self.current] >= LEVEL[self.latched] else self.latched

    def _raise(self, now: set, t_s: float, detector: str, subject: str, what: str) -> None:
        key = (detector, subject, what)
        now.add(key)
        if key not in self._open:
            self._open[key] = t_s
            self.detections.append(Detection(t_s, detector, subject, what))

    def observe(self, t_s: float, master=None, imu: str | None = None) -> str:  # noqa: ANN001
        """One tick's monitors: the drive master (controller.drive_master.DriveMaster,
        after its timeouts were marked), the IMU watchdog's verdict. The reaction."""
        now: set[tuple[str, str, str]] = set()
        level = "none"

        def up(r: str) -> None:
            nonlocal level
            if LEVEL[r] > LEVEL[level]:
                level = r

        if master is not None:
            from controller.drive_master import joint_name

            lost_after = self.params.lost_drive_after_ticks
            for j, h in enumerate(master.health):
                name = joint_name(j)
                if h.missed_in_row > 0:
                    self._raise(now, t_s, "drive_master", name, "state_timeout")
                    up("ride_through")
                    if h.missed_in_row >= lost_after:
                        self._raise(now, t_s, "drive_master", name, "drive_lost")
                        up("safe_stop")
                if h.state_frames and h.state not in ("OPERATION_ENABLED", "UNKNOWN"):
                    self._raise(now, t_s, "drive_master", name, f"state_{h.state.lower()}")
                    up("safe_stop")
                for e in h.errors:
                    detector = "drive_firmware" if e in ("over_temperature", "over_current") \
                        else "drive_master"
                    self._raise(now, t_s, detector, name, e)
                    up("safe_stop")
            c = master.counters
            for b in BUS_NAMES:
                if c.by_bus_errors[b] > self._errors[b]:
                    self._raise(now, t_s, "drive_master", b, "error_frame")
                    up("ride_through")
                if c.by_bus_foreign[b] > self._foreign[b]:
                    self._raise(now, t_s, "drive_master", b, "foreign_frame")
                    up("ride_through")
                self._errors[b], self._foreign[b] = c.by_bus_errors[b], c.by_bus_foreign[b]
        if imu is not None:
            self._raise(now, t_s, "estimator", "imu", f"imu_{imu}")
            up("stop")
        for key in [k for k in self._open if k not in now]:
            self._closed.append((key, self._open.pop(key), t_s))
        before = self.reaction
        self.current = level
        if level in ("stop", "safe_stop") and LEVEL[level] > LEVEL[self.latched]:
            self.latched = level
        if self.reaction != before:
            self.reaction_log.append((t_s, self.reaction))
        return self.reaction

    def cleared(self, detector: str, subject_prefix: str, after_s: float) -> bool:
        """Whether every detection by ``detector`` of a subject starting with
        ``subject_prefix`` raised at or after ``after_s`` has cleared."""
        return not any(k[0] == detector and k[1].startswith(subject_prefix) and t >= after_s
                       for k, t in self._open.items())
