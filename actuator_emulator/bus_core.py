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
from actuator_emulator.protocol.cyclic import CyclicCodec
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
_STATE_NAME = {int(k): v for k, v in STATE_ON_WIRE.items()}
_FLAG_CODES = tuple(int(code) for code in FLAG_SIGNALS)
#: A STATE's fields in the order state_frames builds them.
STATE_FIELDS = ("counter", "state", "mode", "q", "dq", "tau", "temperature",
                *FLAG_SIGNALS.values())
_MODE = {m.name: int(m) for m in Mode}
#: COMMAND_FD's per-drive signals (COMMAND's but the counter) in the order on_frame reads.
COMMAND_FD_FIELDS = ("mode", "control", "q_ref", "dq_ref", "tau_ff", "kp", "kd")
#: Error bit mask -> the err_* flags, in STATE_FIELDS order.
_FLAG_ROWS = {e: tuple(1 if e & code else 0 for code in _FLAG_CODES) for e in range(32)}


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
        # The encoders read a sample once (one draw of their noise), and a STATE is
        # built once per sample and counter and re-sent as is. Measured again for each
        # re-sent SYNC or bring-up poll, whose number is timing, the noise stream
        # shifted and the master could take the later values: lockstep runs through
        # CAN differed with the machine's load.
        self.sample_seq = 0
        self._meas: tuple[list[float], list[float]] | None = None
        self._state_cache: tuple[tuple[int, int], list[can.Message]] | None = None
        self._fw_hold: tuple[int, tuple[list, list, list]] | None = None  # hold_firmware
        # Set by DriveGroup.attach: the drives live in the group's banks (this bus's
        # slice), the group steps them; this core keeps the bus's CAN side.
        self.group: DriveGroup | None = None
        self._gi = 0
        self._sfd_names: list[tuple[str, ...]] | None = None
        self._init_cyclic()

    def _init_cyclic(self) -> None:
        """The per-leg frames as value tuples (the cyclic path: no dict per frame), and per
        drive the tables between names and the raw enum values, from the DBC."""
        sfd = self._state_fd_names()
        self._sfd = CyclicCodec(self.codec, FrameKind.STATE_FD, [n for d in sfd for n in d])
        cfd = [{p: n for n, p in d} for d in self.codec.leg_signal_names(FrameKind.COMMAND_FD)]
        self._cfd = CyclicCodec(self.codec, FrameKind.COMMAND_FD, [
            "counter", "sim_time_us", *(d[f] for d in cfd for f in COMMAND_FD_FIELDS)])
        raw_of = [{v: k for k, v in self._sfd.value_names(n).items()}
                  for d in sfd for n in d[1:3]]  # per drive: state, mode
        self._state_raw = [{k: raw_of[2 * i][v] for k, v in _STATE_NAME.items()}
                           for i in range(len(sfd))]
        self._mode_raw = raw_of[1::2]
        self._cmd_enums = [(self._cfd.value_names(d["mode"]), self._cfd.value_names(d["control"]))
                           for d in cfd]

    # -- CAN in ------------------------------------------------------------------
    def on_frame(self, msg: can.Message) -> FrameKind | None:
        """Take one received frame; malformed or foreign frames are counted and dropped."""
        self.counters.frames_rx += 1
        if msg.arbitration_id == self._cfd.frame_id:
            return self._on_command_fd(msg)
        try:
            f = self.codec.decode(msg)
        except DecodeError as e:
            self._drop(msg, e)
            return None
        self.counters.by_kind[f.kind.value] = self.counters.by_kind.get(f.kind.value, 0) + 1
        if f.kind is FrameKind.SYNC:
            self.syncs.add(int(f.fields["counter"]))
            if len(self.syncs) > 64:
                self.syncs = set(sorted(self.syncs)[-32:])
        elif f.kind is FrameKind.COMMAND:
            i = f.node - 1  # node ids 1..4 = HAA, HFE, KFE, WHEEL
            self._count_late(i, int(f.fields["counter"]))
            self._take_command(i, f.fields)
        return f.kind

    def _on_command_fd(self, msg: can.Message) -> FrameKind | None:
        """A COMMAND_FD: the four drives' commands, as the per-drive COMMAND fields."""
        try:
            v = self._cfd.decode(msg)
        except DecodeError as e:
            self._drop(msg, e)
            return None
        by_kind = self.counters.by_kind
        by_kind["COMMAND_FD"] = by_kind.get("COMMAND_FD", 0) + 1
        counter = v[0]
        self._count_late(0, counter)
        commands, latest = self.commands, self.latest
        for i, (modes, controls) in enumerate(self._cmd_enums):
            o = 2 + 7 * i  # after counter, sim_time_us: COMMAND_FD_FIELDS per drive
            word = controls[v[o + 1]]
            fields = {"mode": modes[v[o]], "control": word, "q_ref": v[o + 2],
                      "dq_ref": v[o + 3], "tau_ff": v[o + 4], "kp": v[o + 5], "kd": v[o + 6],
                      "counter": counter}
            # _take_command, inline (its four calls were a fifth of this frame's cost)
            book = commands[i]
            book[counter] = fields
            if len(book) > 8:
                del book[next(iter(book))]
            latest[i] = fields
            if word != "NONE":
                self.pending_words[i] = int(ControlWord[word])
        return FrameKind.COMMAND_FD

    def _drop(self, msg: can.Message, e: DecodeError) -> None:
        self.counters.decode_errors += 1
        if self.counters.decode_errors <= 10:
            log.warning("bus %s: dropped frame 0x%x: %s", self.bus, msg.arbitration_id, e)

    def _count_late(self, i: int, counter: int) -> None:
        """A command stamped before the one drive i already applied arrived too late."""
        a = self.applied[i]
        if a is not None and 0 < (a - counter) % 256 < 128:
            self.counters.dropped += 1

    def _take_command(self, i: int, fields: Mapping) -> None:
        """Drive i's command (COMMAND fields; :meth:`_on_command_fd` has it inline)."""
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

    def _command_lists(self, counter: int | None) -> tuple[list, ...]:
        """The command each drive applies this tick, as lists of 4: mode ints, tau_ff,
        q_des, dq_des, kp, kd, valid (a drive without one gets FREEZE zeros, not valid)."""
        latest = counter is None
        mode, tau, qd, dqd, kp, kd, valid = [], [], [], [], [], [], []
        for i in range(4):
            f = self.latest[i] if latest else self.commands[i].get(counter)
            if f is None:
                valid.append(False)
                mode.append(int(Mode.FREEZE))
                tau.append(0.0)
                qd.append(0.0)
                dqd.append(0.0)
                kp.append(0.0)
                kd.append(0.0)
                continue
            self.applied[i] = int(f["counter"])
            valid.append(True)
            mode.append(_MODE[f["mode"]])
            tau.append(float(f["tau_ff"]))
            qd.append(float(f["q_ref"]))
            dqd.append(float(f["dq_ref"]))
            kp.append(float(f["kp"]))
            kd.append(float(f["kd"]))
        if not latest:  # due, but not there: lost (one frame per leg, or per drive)
            missing = valid.count(False)
            self.counters.dropped += missing if self.layout == "per_drive" else int(missing > 0)
        return mode, tau, qd, dqd, kp, kd, valid

    def _command(self, counter: int | None) -> DriveCommand:
        mode, tau, qd, dqd, kp, kd, valid = self._command_lists(counter)
        return DriveCommand(np.array(mode, dtype=np.int64), np.array(tau), np.array(qd),
                            np.array(dqd), np.array(kp), np.array(kd), np.array(valid))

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
        if self.group is not None:
            raise RuntimeError(f"bus {self.bus}: its drives step in a DriveGroup (use the group)")
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        sea, wheel = self._banks(q)
        self.torque_nm = np.concatenate([sea.status.joint_torque_nm if sea.status else
                                         np.zeros(3),
                                         wheel.status.joint_torque_nm if wheel.status else
                                         np.zeros(1)])
        self.take_sample(q, dq)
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
        if self.group is not None:
            raise RuntimeError(f"bus {self.bus}: its drives step in a DriveGroup (use the group)")
        if self.sea is None:
            self._banks(np.asarray(q, float))
            self.take_sample(q, self.last_dq)
            self.apply_control_words_now()

    def take_sample(self, q: np.ndarray, dq: np.ndarray) -> None:
        """The joints' state at this instant, (4,) each [rad, rad/s]: what STATE reports
        until the next sample (measured by the encoders once, at the first report)."""
        self.last_q = np.array(q, dtype=float)
        self.last_dq = np.array(dq, dtype=float)
        self.sample_seq += 1
        self._meas = None

    @property
    def sim_ready(self) -> bool:
        return self.sea is not None

    def _fw_index(self) -> tuple[tuple[int, int, int], int]:
        """This bus's drives in its banks: SEA indices (HAA, HFE, KFE), wheel index."""
        g = self._gi
        return (3 * g, 3 * g + 1, 3 * g + 2), g

    def _fw_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Firmware state, errors and temperature of the four drives, (4,) each."""
        assert self.sea is not None and self.wheel is not None
        sf, wf = self.sea.fw, self.wheel.fw
        if self.group is None:
            return (np.concatenate([sf.state, wf.state]), np.concatenate([sf.errors, wf.errors]),
                    np.concatenate([sf.temperature_c, wf.temperature_c]))
        si, wi = self._fw_index()
        si = list(si)
        return (np.append(sf.state[si], wf.state[wi]), np.append(sf.errors[si], wf.errors[wi]),
                np.append(sf.temperature_c[si], wf.temperature_c[wi]))

    def _fw_lists(self) -> tuple[list[int], list[int], list[float]]:
        """As :meth:`_fw_arrays`, as lists."""
        assert self.sea is not None and self.wheel is not None
        sf, wf = self.sea.fw, self.wheel.fw
        if self.group is None:
            return (sf.state.tolist() + wf.state.tolist(), sf.errors.tolist() + wf.errors.tolist(),
                    sf.temperature_c.tolist() + wf.temperature_c.tolist())
        a, g = 3 * self._gi, self._gi
        return (sf.state[a:a + 3].tolist() + wf.state[g:g + 1].tolist(),
                sf.errors[a:a + 3].tolist() + wf.errors[g:g + 1].tolist(),
                sf.temperature_c[a:a + 3].tolist() + wf.temperature_c[g:g + 1].tolist())

    def _state_fd_names(self) -> list[tuple[str, ...]]:
        """Per drive, STATE_FD's prefixed signal names in STATE_FIELDS order."""
        names = self._sfd_names
        if names is None:
            by_plain = [dict((p, q) for q, p in d)
                        for d in self.codec.leg_signal_names(FrameKind.STATE_FD)]
            names = self._sfd_names = [tuple(d[f] for f in STATE_FIELDS) for d in by_plain]
        return names

    def all_operational(self) -> bool:
        if self.sea is None or self.wheel is None:
            return False
        return bool((self._fw_arrays()[0] == DriveState.OPERATIONAL).all())

    def health(self) -> dict[str, dict[str, object]]:
        """Per drive: firmware state, error names, temperature."""
        if self.sea is None or self.wheel is None:
            return {}
        si, wi = self._fw_index() if self.group is not None else ((0, 1, 2), 0)
        fw = [(self.sea.fw, i) for i in si] + [(self.wheel.fw, wi)]
        return {f"{self.bus}_{name}": {
            "state": DriveState(int(f.state[i])).name,
            "errors": [c.name for c in FLAG_SIGNALS if int(f.errors[i]) & int(c)],
            "temperature_c": float(f.temperature_c[i])}
            for name, (f, i) in zip(DRIVE_NAMES, fw, strict=True)}

    def apply_control_words_now(self) -> None:
        """Bring-up, before the clock runs: apply pending control words without physics."""
        if not self.pending_words.any() or self.sea is None or self.wheel is None:
            return
        self.sample_seq += 1  # the drive states change: a fresh STATE
        words, self.pending_words = self.pending_words, np.zeros(4, dtype=np.int64)
        if self.group is None:
            self.sea.fw.control(words[SEA])
            self.wheel.fw.control(words[WHEEL])
            return
        # The group's banks hold every bus's drives: NONE (a no-op) for the others.
        si, wi = self._fw_index()
        ws, ww = np.zeros(self.sea.n, dtype=np.int64), np.zeros(self.wheel.n, dtype=np.int64)
        ws[list(si)], ww[wi] = words[SEA], words[3]
        self.sea.fw.control(ws)
        self.wheel.fw.control(ww)

    # -- CAN out -----------------------------------------------------------------
    def hold_firmware(self) -> None:
        """Keep the firmware's state, errors and temperatures of this instant for the
        STATE of the current sample: a node that integrates the tick before it encodes
        STATE still reports the drives as they were at the tick."""
        self._fw_hold = (self.sample_seq, self._fw_lists())

    def state_frames(self, counter: int, sim_time_s: float) -> list[can.Message]:
        """STATE of the four drives at the current tick, as the encoders measure it (four
        STATE frames or one STATE_FD, by the layout)."""
        sea, wheel = self.sea, self.wheel
        if sea is None or wheel is None:
            return []
        key = (counter & 0xFF, self.sample_seq)
        if self._state_cache is not None and self._state_cache[0] == key:
            self.counters.frames_tx += len(self._state_cache[1])
            return self._state_cache[1]
        if self._meas is None:
            self._meas = self.encoders.measure_floats(self.last_q, self.last_dq)
        q_m, dq_m = self._meas
        hold = self._fw_hold
        states, errors, temps = (hold[1] if hold is not None and hold[0] == self.sample_seq
                                 else self._fw_lists())
        tau = self.torque_nm.tolist()
        latest = self.latest
        c = counter & 0xFF
        if self.layout == "per_leg":
            out = [self._state_fd(c, states, errors, temps, q_m, dq_m, tau, sim_time_s)]
            self._state_cache = (key, out)
            self.counters.frames_tx += 1
            return out
        rows = []
        for i in range(4):
            e = errors[i]
            # Order of STATE_FIELDS; the wheel's encoder is single-turn on the wire.
            rows.append((c, _STATE_NAME[states[i]], latest[i]["mode"] if latest[i] else "FREEZE",
                         wrap_pi(q_m[i]) if i == 3 else q_m[i], clamp(dq_m[i], -60.0, 60.0),
                         clamp(tau[i], -100.0, 100.0), clamp(temps[i], -40.0, 200.0),
                         *[1 if e & code else 0 for code in _FLAG_CODES]))
        out = [m for name, row in zip(DRIVE_NAMES, rows, strict=True)
               for m in self.codec.encode_state(self.bus, name, dict(zip(STATE_FIELDS, row, strict=True)),
                                                timestamp=sim_time_s)]
        self._state_cache = (key, out)
        self.counters.frames_tx += len(out)
        return out

    def _state_fd(self, c: int, states: list[int], errors: list[int], temps: list[float],
                  q_m: list[float], dq_m: list[float], tau: list[float],
                  sim_time_s: float) -> can.Message:
        """The STATE_FD of the four drives (the values of the STATE rows above, enums raw,
        in STATE_FIELDS order per drive)."""
        latest, state_raw, mode_raw = self.latest, self._state_raw, self._mode_raw
        vals: list[float | int] = []
        add = vals.extend
        for i in range(4):
            e, cmd, x, y, t = errors[i], latest[i], dq_m[i], tau[i], temps[i]
            # clamp() inline, as conditionals (same values, NaN stays NaN; min/max calls
            # were a third of this frame's cost); the wheel is single-turn.
            add((c, state_raw[i][states[i]], mode_raw[i][cmd["mode"] if cmd else "FREEZE"],
                 wrap_pi(q_m[i]) if i == 3 else q_m[i],
                 -60.0 if x < -60.0 else 60.0 if x > 60.0 else x,
                 -100.0 if y < -100.0 else 100.0 if y > 100.0 else y,
                 -40.0 if t < -40.0 else 200.0 if t > 200.0 else t))
            flags = _FLAG_ROWS.get(e)
            add(flags if flags is not None else [1 if e & code else 0 for code in _FLAG_CODES])
        return self._sfd.encode(vals, self.bus, sim_time_s)


class DriveGroup:
    """The drives of several buses stepped as one bank of SEA drives and one of wheel
    drives (3 and 1 per bus, in the order of ``cores``), while each bus keeps its own
    CAN side, counters, encoders and health in its :class:`BusEmulator`.

    Why: a bank's per-tick cost is mostly per call (firmware load/store, list and array
    conversions), not per drive; one process serving four buses stepped eight small
    banks per tick. Each drive's arithmetic is the same as in its bus's own banks (the
    drives are independent), so the results are bitwise the same. Per-drive faults go
    through the banks as before (``sea.fw`` / ``wheel.fw``, drive ``3 i + j`` / ``i``
    of bus ``i``); :meth:`BusEmulator.health` reports each bus's slice.
    """

    def __init__(self, cores: list[BusEmulator]) -> None:
        self.cores = cores
        self.sea: SeaDriveBank | None = None
        self.wheel: WheelDriveBank | None = None
        for i, core in enumerate(cores):
            if core.sea is not None or core.group is not None:
                raise RuntimeError(f"bus {core.bus}: drives already powered or grouped")
            core.group, core._gi = self, i
        c0 = cores[0]
        self.tick_s = c0.tick_s
        self._sea_idx = [4 * i + j for i in range(len(cores)) for j in range(3)]
        self._wheel_idx = [4 * i + 3 for i in range(len(cores))]

    @property
    def n(self) -> int:
        return 4 * len(self.cores)

    def prepare(self, q: np.ndarray) -> None:
        """Power every drive up at the joint state ``q`` (4 per core, in core order) of
        the first tick, and apply the control words sent before."""
        if self.sea is not None:
            return
        q = np.asarray(q, float)
        si, wi = self._sea_idx, self._wheel_idx
        sea, wheel, fw = self.cores[0]._params
        lo = np.concatenate([c._limits[0] for c in self.cores])
        hi = np.concatenate([c._limits[1] for c in self.cores])
        self.sea = SeaDriveBank(len(si), sea, fw, self.tick_s, q0_rad=q[si], q_min_rad=lo[si],
                                q_max_rad=hi[si])
        self.wheel = WheelDriveBank(len(wi), wheel, fw, self.tick_s)
        for i, core in enumerate(self.cores):
            core.sea, core.wheel = self.sea, self.wheel
            core.take_sample(q[4 * i:4 * i + 4], core.last_dq)
            core.apply_control_words_now()

    def begin_tick(self, t_s: float, q: np.ndarray, dq: np.ndarray, counter: int | None) -> None:
        """:meth:`BusEmulator.begin_tick` of every core at once; ``q``, ``dq`` (4 per core)."""
        assert self.sea is not None and self.wheel is not None
        sea, wheel = self.sea, self.wheel
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        ql, dql = q.tolist(), dq.tolist()
        ts = sea.status.joint_torque_nm.tolist() if sea.status else [0.0] * sea.n
        tw = wheel.status.joint_torque_nm.tolist() if wheel.status else [0.0] * wheel.n
        sc: list[list] = [[] for _ in range(7)]
        wc: list[list] = [[] for _ in range(7)]
        sw: list[int] = []
        ww: list[int] = []
        for i, core in enumerate(self.cores):
            core.torque_nm = np.array(ts[3 * i:3 * i + 3] + tw[i:i + 1])
            core.take_sample(q[4 * i:4 * i + 4], dq[4 * i:4 * i + 4])
            cmd = core._command_lists(counter)
            for dst, src in zip(sc, cmd, strict=True):
                dst += src[:3]
            for dst, src in zip(wc, cmd, strict=True):
                dst.append(src[3])
            words = core.pending_words.tolist()
            core.pending_words = np.zeros(4, dtype=np.int64)
            sw += words[:3]
            ww.append(words[3])
        si, wi = self._sea_idx, self._wheel_idx
        sea.begin_lists(t_s, [ql[j] for j in si], [dql[j] for j in si], tuple(sc), sw)
        wheel.begin_lists(t_s, [ql[j] for j in wi], [dql[j] for j in wi], tuple(wc), ww)

    def finish_tick(self) -> DriveCouplingOutput:
        """Integrate the tick :meth:`begin_tick` opened: what the drives apply, 4 per core."""
        assert self.sea is not None and self.wheel is not None
        out_s = self.sea.finish()
        out_w = self.wheel.finish()
        return DriveCouplingOutput.scatter(self.n, [(np.array(self._sea_idx), out_s),
                                                    (np.array(self._wheel_idx), out_w)])
