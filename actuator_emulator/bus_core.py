"""The four drives of one leg's CAN bus, as the master sees them: the pure core.

One ``BusEmulator`` holds the leg's three series-elastic drives (HAA, HFE, KFE),
its wheel drive, their encoders, and the CAN side of their firmware: it takes
decoded frames in and gives frames out, and advances the drives one tick
against the joint state the plant sent. No bus, no Zenoh, no wall clock.

Timing per tick k: the drives apply the command the master computed at tick
k-1 (frame counter (k-1) mod 256) over [k, k+1] and report their state at tick k
(STATE x 4 or one STATE_FD, by the frame layout; again on a SYNC(k)).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import can
import numpy as np

from actuator_emulator.drives import (
    ControlWord,
    DriveCommand,
    DriveCouplingOutput,
    DriveState,
    ErrorCode,
    FirmwareParams,
    Mode,
    SeaDriveBank,
    SeaParams,
    WheelDriveBank,
    WheelDriveParams,
)
from actuator_emulator.protocol.codec import (
    DEFAULT_LAYOUT,
    DRIVE_NAMES,
    CanCodec,
    FrameKind,
    FrameLayout,
    check_layout,
    clamp,
)
from robot_sim.sensors import EncoderModel, EncoderParams
from rwlink.errors import DecodeError

log = logging.getLogger(__name__)

#: Firmware states as CiA 402 names on the wire.
STATE_ON_WIRE = {
    DriveState.DISABLED: "SWITCH_ON_DISABLED",
    DriveState.READY: "SWITCHED_ON",
    DriveState.OPERATIONAL: "OPERATION_ENABLED",
    DriveState.FAULT: "FAULT",
}
FLAG_SIGNALS = {
    ErrorCode.OVER_CURRENT: "err_over_current",
    ErrorCode.OVER_TEMPERATURE: "err_over_temperature",
    ErrorCode.POSITION_LIMIT: "err_position_limit",
    ErrorCode.COMMAND_TIMEOUT: "err_command_timeout",
    ErrorCode.BUS_ERROR: "err_bus_error",
}
SEA, WHEEL = np.arange(3), np.array([3])


def wrap_pi(x: float) -> float:
    """Angle wrapped into [-pi, pi), rad (the wheel's encoder is single-turn on the wire)."""
    return (x + math.pi) % (2 * math.pi) - math.pi


@dataclass
class BusCounters:
    frames_rx: int = 0
    frames_tx: int = 0
    decode_errors: int = 0
    # COMMAND frames lost (a drive had none for the tick it was due) or late (stamped
    # before the command the drive already applied): the frames that never took effect.
    dropped: int = 0
    bits: int = 0  # worst-case stuffed bits of every frame seen on the bus
    by_kind: dict[str, int] = field(default_factory=dict)


class BusEmulator:
    """Drives HAA, HFE, KFE (series-elastic) and WHEEL of one leg.

    Args:
        bus: "LF", "RF", "LH" or "RH".
        codec: the DBC codec.
        q_lower, q_upper: joint position limits (4,) rad (wheel: +-inf).
        rng: encoder noise.
        tick_s: exchange tick, s.
        layout: the cyclic frames it sends, "per_leg" (one STATE_FD) or "per_drive"
            (four STATE); it takes commands in either layout.
    """

    def __init__(self, bus: str, codec: CanCodec, q_lower: np.ndarray, q_upper: np.ndarray,
                 rng: np.random.Generator, tick_s: float,
                 sea: SeaParams = SeaParams(), wheel: WheelDriveParams = WheelDriveParams(),
                 firmware: FirmwareParams = FirmwareParams(),
                 encoders: EncoderParams = EncoderParams(),
                 layout: FrameLayout = DEFAULT_LAYOUT) -> None:
        self.bus, self.codec, self.tick_s = bus, codec, tick_s
        self.layout = check_layout(layout)
        self._limits = (np.asarray(q_lower, float), np.asarray(q_upper, float))
        self._params = (sea, wheel, firmware)
        self.encoders = EncoderModel(encoders, rng)
        self.sea: SeaDriveBank | None = None
        self.wheel: WheelDriveBank | None = None
        self.counters = BusCounters()
        self.commands: list[dict[int, Mapping]] = [{} for _ in DRIVE_NAMES]  # by counter
        self.latest: list[Mapping | None] = [None] * 4
        self.applied: list[int | None] = [None] * 4  # counter of each drive's last command
        self.pending_words = np.zeros(4, dtype=np.int64)
        self.syncs: set[int] = set()
        self.torque_nm = np.zeros(4)
        self.last_q = np.zeros(4)
        self.last_dq = np.zeros(4)

    # -- CAN in ------------------------------------------------------------------
    def on_frame(self, msg: can.Message) -> FrameKind | None:
        """Take one received frame; malformed or foreign frames are counted and dropped."""
        self.counters.frames_rx += 1
        try:
            f = self.codec.decode(msg)
        except DecodeError as e:
            self.counters.decode_errors += 1
            if self.counters.decode_errors <= 10:
                log.warning("bus %s: dropped frame 0x%x: %s", self.bus, msg.arbitration_id, e)
            return None
        self.counters.by_kind[f.kind.value] = self.counters.by_kind.get(f.kind.value, 0) + 1
        if f.kind is FrameKind.SYNC:
            self.syncs.add(int(f.fields["counter"]))
            if len(self.syncs) > 64:
                self.syncs = set(sorted(self.syncs)[-32:])
        elif f.kind is FrameKind.COMMAND:
            i = f.node - 1  # node ids 1..4 = HAA, HFE, KFE, WHEEL
            self._count_late(i, f.fields)
            self._take_command(i, f.fields)
        elif f.kind is FrameKind.COMMAND_FD:
            self._count_late(0, f.fields)
            for i, fields in enumerate(self.codec.split_leg(f)):
                self._take_command(i, fields)
        return f.kind

    def _count_late(self, i: int, fields: Mapping) -> None:
        """A command stamped before the one drive i already applied arrived too late."""
        a = self.applied[i]
        if a is not None and 0 < (a - int(fields["counter"])) % 256 < 128:
            self.counters.dropped += 1

    def _take_command(self, i: int, fields: Mapping) -> None:
        book = self.commands[i]
        book[int(fields["counter"])] = fields
        if len(book) > 8:
            del book[next(iter(book))]
        self.latest[i] = fields
        word = fields["control"]
        if word != "NONE":
            self.pending_words[i] = int(ControlWord[word])

    def has_commands(self, counter: int) -> bool:
        """All four drives hold a command stamped ``counter``."""
        return all(counter in book for book in self.commands)

    # -- the tick ----------------------------------------------------------------
    def _banks(self, q: np.ndarray) -> tuple[SeaDriveBank, WheelDriveBank]:
        if self.sea is None or self.wheel is None:
            sea, wheel, fw = self._params
            lo, hi = self._limits
            # The motor end starts where the joint is: no preloaded spring at power-up.
            self.sea = SeaDriveBank(3, sea, fw, self.tick_s, q0_rad=q[SEA], q_min_rad=lo[SEA],
                                    q_max_rad=hi[SEA])
            self.wheel = WheelDriveBank(1, wheel, fw, self.tick_s)
        return self.sea, self.wheel

    def _command(self, counter: int | None) -> DriveCommand:
        fields = []
        for i in range(4):
            f = self.commands[i].get(counter) if counter is not None else None
            fields.append(f if f is not None else (self.latest[i] if counter is None else None))
        valid = np.array([f is not None for f in fields])
        for i, f in enumerate(fields):
            if f is not None:
                self.applied[i] = int(f["counter"])
        if counter is not None:  # due, but not there: lost (one frame per leg, or per drive)
            missing = int(4 - valid.sum())
            self.counters.dropped += missing if self.layout == "per_drive" else int(missing > 0)
        f0 = {"mode": "FREEZE", "q_ref": 0.0, "dq_ref": 0.0, "tau_ff": 0.0, "kp": 0.0, "kd": 0.0}
        g = [f if f is not None else f0 for f in fields]
        return DriveCommand(
            mode=np.array([int(Mode[x["mode"]]) for x in g], dtype=np.int64),
            tau_ff=np.array([float(x["tau_ff"]) for x in g]),
            q_des=np.array([float(x["q_ref"]) for x in g]),
            dq_des=np.array([float(x["dq_ref"]) for x in g]),
            kp=np.array([float(x["kp"]) for x in g]), kd=np.array([float(x["kd"]) for x in g]),
            valid=valid)

    def step(self, t_s: float, q: np.ndarray, dq: np.ndarray,
             counter: int | None) -> DriveCouplingOutput:
        """Advance the drives over [t_s, t_s + tick] with the joint state (q, dq) (4,).

        ``counter``: the command stamp to apply (None: the newest of each drive, as in
        realtime). A drive without that command gets none this tick (its watchdog runs).
        Same as :meth:`begin_tick` then :meth:`finish_tick`.
        """
        self.begin_tick(t_s, q, dq, counter)
        return self.finish_tick()

    def begin_tick(self, t_s: float, q: np.ndarray, dq: np.ndarray, counter: int | None) -> None:
        """The tick instant t_s (arguments as :meth:`step`): the drives take the command and
        sample their state; :meth:`state_frames` then reports the state at t_s, before the
        (costlier) integration over the tick in :meth:`finish_tick`."""
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        sea, wheel = self._banks(q)
        self.torque_nm = np.concatenate([sea.status.joint_torque_nm if sea.status else
                                         np.zeros(3),
                                         wheel.status.joint_torque_nm if wheel.status else
                                         np.zeros(1)])
        self.last_q, self.last_dq = q.copy(), dq.copy()
        cmd = self._command(counter)
        words, self.pending_words = self.pending_words, np.zeros(4, dtype=np.int64)
        take = lambda c, idx: DriveCommand(*(getattr(c, k)[idx] for k in  # noqa: E731
                                             ("mode", "tau_ff", "q_des", "dq_des", "kp", "kd",
                                              "valid")))
        sea.begin(t_s, q[SEA], dq[SEA], take(cmd, SEA), words[SEA])
        wheel.begin(t_s, q[WHEEL], dq[WHEEL], take(cmd, WHEEL), words[WHEEL])

    def finish_tick(self) -> DriveCouplingOutput:
        """Integrate the tick :meth:`begin_tick` opened: what the drives apply over it."""
        assert self.sea is not None and self.wheel is not None
        out_s = self.sea.finish()
        out_w = self.wheel.finish()
        return DriveCouplingOutput.scatter(4, [(SEA, out_s), (WHEEL, out_w)])

    def prepare(self, q: np.ndarray) -> None:
        """Power the drives up at the joint state of the first tick (and apply words sent before)."""
        if self.sea is None:
            self._banks(np.asarray(q, float))
            self.last_q = np.asarray(q, float).copy()
            self.apply_control_words_now()

    @property
    def sim_ready(self) -> bool:
        return self.sea is not None

    def all_operational(self) -> bool:
        if self.sea is None or self.wheel is None:
            return False
        return bool((self.sea.fw.state == DriveState.OPERATIONAL).all()
                    and (self.wheel.fw.state == DriveState.OPERATIONAL).all())

    def health(self) -> dict[str, dict[str, object]]:
        """Per drive: firmware state, error names, temperature."""
        if self.sea is None or self.wheel is None:
            return {}
        fw = [(self.sea.fw, i) for i in range(3)] + [(self.wheel.fw, 0)]
        return {f"{self.bus}_{name}": {
            "state": DriveState(int(f.state[i])).name,
            "errors": [c.name for c in FLAG_SIGNALS if int(f.errors[i]) & int(c)],
            "temperature_c": float(f.temperature_c[i])}
            for name, (f, i) in zip(DRIVE_NAMES, fw, strict=True)}

    def apply_control_words_now(self) -> None:
        """Bring-up, before the clock runs: apply pending control words without physics."""
        if not self.pending_words.any() or self.sea is None or self.wheel is None:
            return
        words, self.pending_words = self.pending_words, np.zeros(4, dtype=np.int64)
        self.sea.fw.control(words[SEA])
        self.wheel.fw.control(words[WHEEL])

    # -- CAN out -----------------------------------------------------------------
    def state_frames(self, counter: int, sim_time_s: float) -> list[can.Message]:
        """STATE of the four drives at the current tick, as the encoders measure it (four
        STATE frames or one STATE_FD, by the layout)."""
        sea, wheel = self.sea, self.wheel
        if sea is None or wheel is None:
            return []
        q_m, dq_m = self.encoders.measure(self.last_q, self.last_dq)
        states = np.concatenate([sea.fw.state, wheel.fw.state])
        errors = np.concatenate([sea.fw.errors, wheel.fw.errors])
        temps = np.concatenate([sea.fw.temperature_c, wheel.fw.temperature_c])
        modes = [self.latest[i]["mode"] if self.latest[i] else "FREEZE" for i in range(4)]
        drives = []
        for i, name in enumerate(DRIVE_NAMES):
            q_wire = wrap_pi(float(q_m[i])) if name == "WHEEL" else float(q_m[i])
            fields = {
                "counter": counter & 0xFF, "state": STATE_ON_WIRE[DriveState(int(states[i]))],
                "mode": modes[i], "q": q_wire, "dq": clamp(dq_m[i], -60.0, 60.0),
                "tau": clamp(self.torque_nm[i], -100.0, 100.0),
                "temperature": clamp(temps[i], -40.0, 215.0),
            }
            for code, sig in FLAG_SIGNALS.items():
                fields[sig] = int(bool(int(errors[i]) & int(code)))
            drives.append(fields)
        if self.layout == "per_leg":
            out = [self.codec.encode_leg_state(self.bus, drives, timestamp=sim_time_s)]
        else:
            out = [m for name, fields in zip(DRIVE_NAMES, drives, strict=True)
                   for m in self.codec.encode_state(self.bus, name, fields, timestamp=sim_time_s)]
        self.counters.frames_tx += len(out)
        return out
