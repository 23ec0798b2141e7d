"""The locomotion PC's CAN drive master: the pure core (frames in, frames out).

Keeps a table of the 16 drives (state, mode, errors, last STATE frame and the
tick it belongs to), brings them up to OPERATION_ENABLED with CiA 402-like
control words, assembles the joint state the controllers read (unwrapping the
single-turn wheel angle), and encodes joint commands into COMMAND frames (four
per bus, or one COMMAND_FD: the frame layout). A malformed or foreign frame is
counted and dropped.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass, field

import can
import numpy as np

from actuator_emulator.protocol.codec import (
    BUS_NAMES,
    DEFAULT_LAYOUT,
    DRIVE_NAMES,
    CanCodec,
    FrameKind,
    FrameLayout,
    check_layout,
    clamp,
)
from actuator_emulator.protocol.cyclic import CyclicCodec
from rwlink.errors import DecodeError, RollerwalkError

log = logging.getLogger(__name__)
N = 16
ERROR_FLAGS = ("err_over_current", "err_over_temperature", "err_position_limit",
               "err_command_timeout", "err_bus_error")
#: The control word that moves a drive one step towards OPERATION_ENABLED (a drive in
#: FAULT is reset: its firmware refuses while the cause persists, e.g. a hot winding).
NEXT_WORD = {"SWITCH_ON_DISABLED": "ENABLE", "READY_TO_SWITCH_ON": "ENABLE",
             "SWITCHED_ON": "OPERATE", "OPERATION_ENABLED": "NONE", "FAULT": "FAULT_RESET",
             "NOT_READY_TO_SWITCH_ON": "NONE"}


#: A drive's COMMAND fields (but the counter) in the order command_frames builds them.
COMMAND_FIELDS = ("mode", "control", "q_ref", "dq_ref", "tau_ff", "kp", "kd")
#: A drive's STATE fields in the order the cyclic path reads them from a STATE_FD.
STATE_FIELDS = ("counter", "state", "mode", "q", "dq", "tau", "temperature", *ERROR_FLAGS)
#: err_* flags (ERROR_FLAGS order) -> the error names DriveHealth lists.
_ERROR_NAMES = {f: tuple(s[4:] for s, x in zip(ERROR_FLAGS, f, strict=True) if x)
                for f in itertools.product((0, 1), repeat=len(ERROR_FLAGS))}
_BUS_INDEX = {b: i for i, b in enumerate(BUS_NAMES)}
_Q_MAX = 4 * math.pi  # rad, the command's position range (within the DBC's +-12.566371)


class BringUpError(RollerwalkError):
    """Drives did not reach OPERATION_ENABLED; the message names them."""


def joint_name(j: int) -> str:
    return f"{BUS_NAMES[j // 4]}_{DRIVE_NAMES[j % 4]}"


@dataclass
class DriveHealth:
    """What the master knows of one drive."""

    state: str = "UNKNOWN"
    mode: str = "UNKNOWN"
    errors: tuple[str, ...] = ()
    last_counter: int = -1
    state_frames: int = 0
    timeouts: int = 0  # ticks its STATE was missing when the loop needed it
    missed_in_row: int = 0  # of those, in a row up to now (0: the last STATE came)
    temperature_c: float | None = None


@dataclass
class MasterCounters:
    frames_rx: int = 0
    frames_tx: int = 0
    decode_errors: int = 0
    foreign: int = 0  # decodable, but not a frame a master should receive
    error_frames: int = 0  # CAN error frames (a receiver's failed CRC check, ...)
    by_bus_errors: dict[str, int] = field(default_factory=lambda: dict.fromkeys(BUS_NAMES, 0))
    by_bus_foreign: dict[str, int] = field(default_factory=lambda: dict.fromkeys(BUS_NAMES, 0))
    by_bus_rx: dict[str, int] = field(default_factory=lambda: dict.fromkeys(BUS_NAMES, 0))


class DriveMaster:
    """The 16 drives on the four buses LF, RF, LH, RH.

    ``layout``: the cyclic frames it sends, "per_leg" (one COMMAND_FD per bus, no SYNC
    per tick) or "per_drive" (SYNC + four COMMAND); it reads STATE in either layout.
    """

    def __init__(self, codec: CanCodec, layout: FrameLayout = DEFAULT_LAYOUT) -> None:
        self.codec = codec
        self.layout = check_layout(layout)
        self.health = [DriveHealth() for _ in range(N)]
        self.counters = MasterCounters()
        # Python floats, not arrays: written per drive 16 times a tick, read once.
        self._q = [0.0] * N
        self._dq = [0.0] * N
        self._tau = [0.0] * N
        self._wheel_turns = [0.0] * 4
        self._wheel_raw = [math.nan] * 4
        self._cfd_names: list[tuple[str, ...]] | None = None
        self._init_cyclic()

    def _init_cyclic(self) -> None:
        """The per-leg frames as value tuples (the cyclic path: no dict per frame), and per
        drive the tables between enum names and raw values, from the DBC."""
        cfd = self._command_fd_names()
        self._cfd = CyclicCodec(self.codec, FrameKind.COMMAND_FD,
                                ["counter", "sim_time_us", *(n for d in cfd for n in d)])
        self._cmd_raw = [tuple({v: k for k, v in self._cfd.value_names(n).items()} for n in d[:2])
                         for d in cfd]  # per drive: (mode, control) name -> raw
        sfd = [{p: n for n, p in d} for d in self.codec.leg_signal_names(FrameKind.STATE_FD)]
        sfd = [tuple(d[f] for f in STATE_FIELDS) for d in sfd]
        self._sfd = CyclicCodec(self.codec, FrameKind.STATE_FD, [n for d in sfd for n in d])
        self._state_names = [(self._sfd.value_names(d[1]), self._sfd.value_names(d[2]))
                             for d in sfd]  # per drive: (state, mode) raw -> name

    def _command_fd_names(self) -> list[tuple[str, ...]]:
        """Per drive, COMMAND_FD's prefixed signal names in COMMAND_FIELDS order."""
        if self._cfd_names is None:
            by_plain = [{p: q for q, p in d}
                        for d in self.codec.leg_signal_names(FrameKind.COMMAND_FD)]
            self._cfd_names = [tuple(d[f] for f in COMMAND_FIELDS) for d in by_plain]
        return self._cfd_names

    # -- frames in -----------------------------------------------------------------
    def on_frame(self, bus: str, msg: can.Message) -> None:
        c = self.counters
        c.frames_rx += 1
        c.by_bus_rx[bus] += 1
        if msg.is_error_frame:
            c.error_frames += 1
            c.by_bus_errors[bus] += 1
            return
        try:
            if msg.arbitration_id == self._sfd.frame_id:  # the cyclic frame: no dicts
                self._take_state_fd(4 * _BUS_INDEX[bus], self._sfd.decode(msg))
                return
            f = self.codec.decode(msg)
        except DecodeError as e:
            c.decode_errors += 1
            if c.decode_errors <= 10:
                log.warning("bus %s: dropped frame 0x%x: %s", bus, msg.arbitration_id, e)
            return
        if f.kind not in (FrameKind.STATE, FrameKind.HEARTBEAT, FrameKind.ERROR):
            c.foreign += 1
            c.by_bus_foreign[bus] += 1
            return
        j = 4 * BUS_NAMES.index(bus) + f.node - 1
        h = self.health[j]
        h.state = str(f.fields["state"])
        if f.kind is FrameKind.STATE:
            x = f.fields
            self._take_state(j, int(x["counter"]), str(x["mode"]), float(x["q"]), float(x["dq"]),
                             float(x["tau"]), float(x["temperature"]),
                             tuple(int(x.get(s, 0)) for s in ERROR_FLAGS))
        elif f.kind is FrameKind.ERROR:
            log.warning("drive %s reports %s", joint_name(j), f.fields.get("error_code"))

    def _take_state_fd(self, j0: int, v: tuple) -> None:
        """A STATE_FD's values (STATE_FIELDS per drive, enums raw) for joints j0 .. j0 + 3:
        :meth:`_take_state` for the four, inline (its call was a third of the cost)."""
        health, qs, dqs, taus = self.health, self._q, self._dq, self._tau
        for i, (states, modes) in enumerate(self._state_names):
            o, j = 12 * i, j0 + i
            h = health[j]
            h.state, h.mode, h.last_counter = states[v[o + 1]], modes[v[o + 2]], v[o]
            flags = v[o + 7:o + 12]
            errors = _ERROR_NAMES.get(flags)
            h.errors = errors if errors is not None else self._error_names(flags)
            h.state_frames += 1
            h.temperature_c = float(v[o + 6])
            q = v[o + 3]
            qs[j], dqs[j], taus[j] = self._unwrap(j, q) if i == 3 else q, v[o + 4], v[o + 5]

    def _take_state(self, j: int, counter: int, mode: str, q: float, dq: float, tau: float,
                    temperature_c: float, flags: tuple[int, ...]) -> None:
        """One drive's STATE: q rad, dq rad/s, tau Nm; ``flags`` the err_* in ERROR_FLAGS order."""
        h = self.health[j]
        h.mode = mode
        errors = _ERROR_NAMES.get(flags)
        h.errors = errors if errors is not None else self._error_names(flags)
        h.last_counter = counter
        h.state_frames += 1
        h.temperature_c = temperature_c
        self._q[j] = self._unwrap(j, q) if j % 4 == 3 else q
        self._dq[j], self._tau[j] = dq, tau

    @staticmethod
    def _error_names(flags: tuple[int, ...]) -> tuple[str, ...]:
        return tuple(s[4:] for s, x in zip(ERROR_FLAGS, flags, strict=True) if x)

    def _unwrap(self, j: int, q: float) -> float:
        """The wheel's angle q (single-turn on the wire, rad) as a continuous one."""
        w = j // 4
        if not math.isnan(self._wheel_raw[w]):
            step = q - self._wheel_raw[w]
            self._wheel_turns[w] -= round(step / (2 * math.pi))
        self._wheel_raw[w] = q
        return q + 2 * math.pi * self._wheel_turns[w]

    # -- the cyclic exchange -------------------------------------------------------
    def missing(self, counter: int) -> list[int]:
        """Joints whose STATE for ``counter`` has not arrived."""
        return [j for j, h in enumerate(self.health) if h.last_counter != counter & 0xFF]

    def mark_timeouts(self, counter: int) -> list[int]:
        """At the tick ``counter``'s deadline: the joints whose STATE did not come count a
        timeout (and one more in a row); the others' rows end. Returns the missing."""
        missing = self.missing(counter)
        gone = set(missing)
        for j, h in enumerate(self.health):
            if j in gone:
                h.timeouts += 1
                h.missed_in_row += 1
            else:
                h.missed_in_row = 0
        return missing

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q (16,) rad, dq (16,) rad/s, measured torque (16,) Nm, as last reported."""
        return np.array(self._q), np.array(self._dq), np.array(self._tau)

    @property
    def sync_every_tick(self) -> bool:
        """The layout opens each tick with a SYNC (per_drive); per_leg sends SYNC only to
        re-request a lost STATE_FD (and at bring-up)."""
        return self.layout == "per_drive"

    def sync_frame(self, counter: int, sim_time_s: float) -> can.Message:
        us = int(round(sim_time_s * 1e6)) % 2**32
        return self.codec.encode_sync(counter & 0xFF, us, timestamp=sim_time_s)

    def command_frames(self, bus: str, counter: int, mode: str, q_des: np.ndarray,
                       dq_des: np.ndarray, tau_ff: np.ndarray, kp: np.ndarray, kd: np.ndarray,
                       sim_time_s: float, control: str | None = None) -> list[can.Message]:
        """COMMAND frames of the four drives of ``bus`` (one COMMAND_FD in the per_leg
        layout, stamped with ``sim_time_s``); arrays (16,) in joint order.

        Without ``control`` each drive gets the word that brings it up (NONE once it is
        OPERATION_ENABLED). Setpoints are clipped into what the DBC can carry.
        """
        j0 = 4 * _BUS_INDEX[bus]
        j1 = j0 + 4
        q4, dq4, tau4 = (np.asarray(q_des, float)[j0:j1].tolist(),
                         np.asarray(dq_des, float)[j0:j1].tolist(),
                         np.asarray(tau_ff, float)[j0:j1].tolist())
        kp4, kd4 = np.asarray(kp, float)[j0:j1].tolist(), np.asarray(kd, float)[j0:j1].tolist()
        q4[3] = (q4[3] + math.pi) % (2 * math.pi) - math.pi  # the wheel: single-turn
        health = self.health
        if self.layout == "per_leg":  # the cyclic path: values in order, enums raw
            vals: list[float | int] = [counter % 256, int(round(sim_time_s * 1e6)) % 2**32]
            add = vals.extend
            for i, (mode_raw, control_raw) in enumerate(self._cmd_raw):
                word = control or NEXT_WORD.get(health[j0 + i].state, "ENABLE")
                q, dq, tau, p, d = q4[i], dq4[i], tau4[i], kp4[i], kd4[i]
                # clamp() inline, as conditionals (same values, NaN stays NaN for the encoder
                # to reject; min/max calls were half of this frame's cost).
                add((mode_raw.get(mode, mode), control_raw.get(word, word),
                     -_Q_MAX if q < -_Q_MAX else _Q_MAX if q > _Q_MAX else q,
                     -60.0 if dq < -60.0 else 60.0 if dq > 60.0 else dq,
                     -100.0 if tau < -100.0 else 100.0 if tau > 100.0 else tau,
                     0.0 if p < 0.0 else 1000.0 if p > 1000.0 else p,
                     0.0 if d < 0.0 else 50.0 if d > 50.0 else d))
            out = [self._cfd.encode(vals, bus, sim_time_s)]
            self.counters.frames_tx += 1
            return out
        rows = [(mode, control or NEXT_WORD.get(health[j0 + i].state, "ENABLE"),
                 clamp(q4[i], -4 * math.pi, 4 * math.pi), clamp(dq4[i], -60.0, 60.0),
                 clamp(tau4[i], -100.0, 100.0), clamp(kp4[i], 0.0, 1000.0),
                 clamp(kd4[i], 0.0, 50.0)) for i in range(4)]
        c = counter & 0xFF
        out = [m for name, row in zip(DRIVE_NAMES, rows, strict=True)
               for m in self.codec.encode_command(
                   bus, name, {"counter": c, **dict(zip(COMMAND_FIELDS, row, strict=True))},
                   timestamp=sim_time_s)]
        self.counters.frames_tx += len(out)
        return out

    def all_operational(self) -> bool:
        return all(h.state == "OPERATION_ENABLED" for h in self.health)

    def not_operational(self) -> list[str]:
        return [f"{joint_name(j)} ({h.state})" for j, h in enumerate(self.health)
                if h.state != "OPERATION_ENABLED"]

    def summary(self) -> dict[str, object]:
        c = self.counters
        return {
            "decode_errors": c.decode_errors, "foreign_frames": c.foreign,
            "error_frames": c.error_frames,
            "frames_rx": c.frames_rx, "frames_tx": c.frames_tx,
            "drives": {joint_name(j): {"state": h.state, "mode": h.mode,
                                       "errors": list(h.errors), "timeouts": h.timeouts,
                                       "state_frames": h.state_frames,
                                       "temperature_c": h.temperature_c}
                       for j, h in enumerate(self.health)},
        }
