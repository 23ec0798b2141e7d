"""Encode/decode rollerwalk CAN frames; the protocol itself lives in ``rollerwalk.dbc``.

Id map (11-bit ids, identical on every bus; node id n = 1..4 = HAA, HFE, KFE, WHEEL;
lower id = higher arbitration priority)::

    0x080        SYNC        master -> all    5 B  counter, sim_time_us
    0x080 + n    ERROR       drive -> master  8 B  error_code (multiplexer), counter, state, detail
    0x180        STATE_FD    leg -> master   48 B  <drive>_counter, _state, _mode, _q, ... x 4
    0x180 + n    STATE       drive -> master 12 B  counter, state, mode, q, dq, tau, temperature, err_*
    0x200        COMMAND_FD  master -> leg   64 B  counter, sim_time_us, <drive>_mode, ... x 4
    0x200 + n    COMMAND     master -> drive 16 B  counter, mode, control, q_ref, dq_ref, tau_ff, kp, kd
    0x700 + n    HEARTBEAT   drive -> master  2 B  state, mode, err_*

(CANopen-like bases: SYNC 0x080, EMCY 0x080+n, TPDO1 0x180+n, RPDO1 0x200+n,
heartbeat 0x700+n; node 0 = the whole leg.) All frames are CAN FD with bit-rate
switch (see :mod:`.busload` for why). Buses are LF, RF, LH, RH; the global joint
index is ``4 * bus index + node - 1``, i.e. the ``LF_HAA .. RH_WHEEL`` joint order.

Two frame layouts for the cyclic exchange (a mission setting, ``can.layout``):

* ``per_leg`` (default): per tick and bus one COMMAND_FD (master -> leg, the four
  drives' setpoints and the tick) and one STATE_FD (leg -> master): 2 frames per bus
  and tick. The drives sample and report at the tick without a SYNC; SYNC only
  re-requests a lost STATE_FD and polls at bring-up. Its <drive>_* signals are the
  per-drive messages' signals, checked by a test.
* ``per_drive``: SYNC + 4 COMMAND + 4 STATE per bus and tick (9 frames), every drive
  its own CAN node.

Counters: SYNC.counter = tick mod 256; COMMAND.counter = the SYNC counter of
the tick the setpoint is meant for (a drive ignores a command whose counter is
not the current tick's: stale); STATE.counter echoes the counter of the command
last applied; ERROR.counter = tick of detection.

Enum signals encode from and decode to their DBC value-table names (``"JOINT_PD"``);
encoding also accepts the raw integer.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from importlib import resources
from types import MappingProxyType
from typing import Literal

import can
import cantools
from cantools.database.can import Database
from cantools.database.can import Message as DbcMessage
from cantools.database.namedsignalvalue import NamedSignalValue

from rwlink.errors import ConfigError, DecodeError, RollerwalkError

from .layout import LayoutEncodeError, MessageLayout

log = logging.getLogger(__name__)

BUS_NAMES: tuple[str, ...] = ("LF", "RF", "LH", "RH")
DRIVE_NAMES: tuple[str, ...] = ("HAA", "HFE", "KFE", "WHEEL")  # node id = index + 1
DBC_RESOURCE = "rollerwalk.dbc"

FrameLayout = Literal["per_leg", "per_drive"]
FRAME_LAYOUTS: tuple[str, ...] = ("per_leg", "per_drive")
DEFAULT_LAYOUT: FrameLayout = "per_leg"


def check_layout(layout: str) -> FrameLayout:
    """``layout`` if it names a frame layout, else :class:`ConfigError` listing the valid ones."""
    if layout not in FRAME_LAYOUTS:
        raise ConfigError(f"unknown CAN frame layout {layout!r}; valid: {', '.join(FRAME_LAYOUTS)}")
    return layout  # type: ignore[return-value]


class FrameKind(StrEnum):
    SYNC = "SYNC"
    COMMAND = "COMMAND"
    STATE = "STATE"
    HEARTBEAT = "HEARTBEAT"
    ERROR = "ERROR"
    COMMAND_FD = "COMMAND_FD"
    STATE_FD = "STATE_FD"


#: Kinds with one frame per bus (node 0): no drive in their name or id.
BUS_KINDS = frozenset({FrameKind.SYNC, FrameKind.COMMAND_FD, FrameKind.STATE_FD})


#: Frame id = base + node id (SYNC: base only).
BASE_IDS: Mapping[FrameKind, int] = MappingProxyType({
    FrameKind.SYNC: 0x080,
    FrameKind.ERROR: 0x080,
    FrameKind.STATE: 0x180,
    FrameKind.COMMAND: 0x200,
    FrameKind.HEARTBEAT: 0x700,
    FrameKind.COMMAND_FD: 0x200,
    FrameKind.STATE_FD: 0x180,
})

#: Fields an encoder may omit (value used instead).
_DEFAULTS: Mapping[str, int | str] = MappingProxyType({
    "control": "NONE",
    "err_over_current": 0,
    "err_over_temperature": 0,
    "err_position_limit": 0,
    "err_command_timeout": 0,
    "err_bus_error": 0,
})

FieldValue = float | int | str
_MISSING = object()


class EncodeError(RollerwalkError, ValueError):
    """Fields cannot be encoded: missing, unknown, out of the DBC range, or not finite."""


@dataclass(frozen=True)
class DecodedFrame:
    """One decoded frame.

    ``node`` is the drive node id 1..4 (0 for SYNC and the per-leg frames); ``fields`` maps signal names to
    physical values in DBC units (rad, rad/s, Nm, ...) or enum names; ``timestamp``
    is the message's timestamp in s (sim time wherever rollerwalk stamps frames).
    """

    kind: FrameKind
    node: int
    fields: Mapping[str, FieldValue] = field(repr=True)
    timestamp: float = 0.0

    @property
    def drive(self) -> str | None:
        """Drive name (``"HAA"`` ...), None for SYNC and the per-leg frames."""
        return DRIVE_NAMES[self.node - 1] if self.node else None


def clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to [lo, hi] as a Python float (NaN stays NaN, for the encoder to reject)."""
    x = float(x)
    return lo if x < lo else hi if x > hi else x  # (min/max calls cost 3x as much)


def _plain(signal: str) -> str:
    """A per-leg frame's signal name without its drive prefix (``HAA_q_ref`` -> ``q_ref``)."""
    head, _, rest = signal.partition("_")
    return rest if head in DRIVE_NAMES else signal


def load_dbc_text() -> str:
    """The packaged DBC file's text."""
    return resources.files(__package__).joinpath(DBC_RESOURCE).read_text(encoding="utf-8")


def drive_node(drive: str | int) -> int:
    """Node id 1..4 of a drive given by name (``"KFE"``) or node id."""
    if isinstance(drive, str):
        if drive not in DRIVE_NAMES:
            raise EncodeError(f"unknown drive {drive!r}; valid: {DRIVE_NAMES}")
        return DRIVE_NAMES.index(drive) + 1
    if isinstance(drive, bool) or not isinstance(drive, int) or not 1 <= drive <= len(DRIVE_NAMES):
        raise EncodeError(f"drive node id must be 1..{len(DRIVE_NAMES)}, got {drive!r}")
    return drive


def joint_index(bus: str, drive: str | int) -> int:
    """Global joint index 0..15 (``LF_HAA .. RH_WHEEL`` order) of a drive on a bus."""
    if bus not in BUS_NAMES:
        raise EncodeError(f"unknown bus {bus!r}; valid: {BUS_NAMES}")
    return BUS_NAMES.index(bus) * len(DRIVE_NAMES) + drive_node(drive) - 1


class CanCodec:
    """Encoder/decoder for every rollerwalk frame, built from the DBC.

    Thread-safe after construction (read-only tables; cantools codecs are pure).
    """

    def __init__(self, dbc_text: str | None = None) -> None:
        self.db: Database = cantools.database.load_string(
            load_dbc_text() if dbc_text is None else dbc_text, database_format="dbc", strict=True
        )
        self._by_id: dict[int, tuple[FrameKind, int, DbcMessage]] = {}
        self._by_key: dict[tuple[FrameKind, int], DbcMessage] = {}
        self._layout: dict[int, MessageLayout | None] = {}
        self._names: dict[int, frozenset[str]] = {}
        #: (kind, drive) as passed to encode -> (message, signal names, layout, defaults).
        self._encoders: dict[tuple, tuple] = {}
        for msg in self.db.messages:
            if msg.name in FrameKind.__members__:
                kind, node = FrameKind(msg.name), 0
            else:
                kind_name, _, drive = msg.name.partition("_")
                kind = FrameKind(kind_name)
                node = drive_node(drive) if drive else 0
            if msg.frame_id != self.frame_id(kind, node) or msg.is_extended_frame:
                raise DecodeError(f"DBC message {msg.name} has id {msg.frame_id:#x}, id map says "
                                  f"{self.frame_id(kind, node):#x}")
            self._by_id[msg.frame_id] = (kind, node, msg)
            self._layout[msg.frame_id] = MessageLayout.compile(msg)
            self._names[msg.frame_id] = frozenset(s.name for s in msg.signals)
            self._by_key[(kind, node)] = msg
        #: Per-leg frames: per drive, (prefixed, plain) signal names.
        self._leg_names = {k: tuple(tuple((f"{d}_{n}", n) for n in self._drive_signals(k, d))
                                    for d in DRIVE_NAMES)
                           for k in (FrameKind.COMMAND_FD, FrameKind.STATE_FD)
                           if (k, 0) in self._by_key}
        self._leg_plain = {k: frozenset(p for d in v for _, p in d) for k, v in self._leg_names.items()}

    def _drive_signals(self, kind: FrameKind, drive: str) -> list[str]:
        msg = self._by_key[(kind, 0)]
        return [s.name.partition("_")[2] for s in msg.signals if s.name.startswith(drive + "_")]

    # ---- id map -------------------------------------------------------------------------------
    @staticmethod
    def frame_id(kind: FrameKind | str, drive: str | int | None = None) -> int:
        """11-bit id of a frame kind for a drive (None/0 for SYNC)."""
        kind = FrameKind(kind)
        if kind in BUS_KINDS:
            return BASE_IDS[kind]
        return BASE_IDS[kind] + drive_node(drive if drive is not None else 0)

    def message(self, kind: FrameKind | str, drive: str | int | None = None) -> DbcMessage:
        """The cantools message definition of a frame."""
        kind = FrameKind(kind)
        node = 0 if kind in BUS_KINDS else drive_node(drive if drive is not None else 0)
        return self._by_key[(kind, node)]

    @property
    def frame_ids(self) -> frozenset[int]:
        """Every id the protocol defines."""
        return frozenset(self._by_id)

    def ids_sent_by(self, sender: str) -> frozenset[int]:
        """Ids a node transmits (``"MASTER"`` or a drive name); for own-echo filtering."""
        return frozenset(i for i, (_, _, m) in self._by_id.items() if sender in m.senders)

    def payload_sizes(self) -> dict[str, int]:
        """Payload bytes per kind, from the DBC (``{"sync": 5, "command": 16, ...,
        "command_fd": 64, "state_fd": 48}``)."""
        return {k.value.lower(): self.message(k, 1).length for k in FrameKind}

    def choices(self, kind: FrameKind | str, signal: str) -> dict[str, int]:
        """Enum names -> raw values of a signal's DBC value table."""
        sig = self.message(kind, 1).get_signal_by_name(signal)
        return {str(name): int(raw) for raw, name in (sig.choices or {}).items()}

    # ---- encoding -----------------------------------------------------------------------------
    def encode(
        self,
        kind: FrameKind | str,
        drive: str | int | None,
        fields: Mapping[str, FieldValue],
        *,
        bus: str | None = None,
        timestamp: float = 0.0,
    ) -> can.Message:
        """One frame from physical values; raises :class:`EncodeError` for bad fields.

        ``bus`` becomes the message's channel; ``timestamp`` is in s.
        """
        entry = self._encoders.get((kind, drive))
        if entry is None:
            dbc = self.message(kind, drive)
            names = self._names[dbc.frame_id]
            entry = (dbc, names, self._layout[dbc.frame_id],
                     {n: _DEFAULTS[_plain(n)] for n in sorted(names) if _plain(n) in _DEFAULTS})
            self._encoders[(kind, drive)] = entry  # a few dozen keys at most
        dbc, names, layout, defaults = entry
        if not names.issuperset(fields):
            unknown = set(fields) - names
            raise EncodeError(f"{dbc.name}: unknown fields {sorted(unknown)}; valid: {sorted(names)}")
        values = {**defaults, **fields}
        if layout is None:  # (a layout checks finiteness itself, with the same message)
            for k, v in values.items():
                if isinstance(v, float) and not math.isfinite(v):
                    raise EncodeError(f"{dbc.name}.{k} is not finite: {v}")
        try:
            if layout is not None:
                data = layout.encode(values)
            else:
                data = dbc.encode(values, scaling=True, padding=False, strict=True)
        except LayoutEncodeError as exc:
            raise EncodeError(str(exc)) from exc
        except Exception as exc:  # cantools raises EncodeError, KeyError, ValueError, TypeError
            raise EncodeError(f"{dbc.name}: {exc}") from exc
        return can.Message(
            arbitration_id=dbc.frame_id,
            data=data,
            is_extended_id=False,
            is_fd=dbc.is_fd,
            bitrate_switch=dbc.is_fd,
            channel=bus,
            timestamp=timestamp,
        )

    def encode_command(
        self, bus: str | None, drive: str | int, fields: Mapping[str, FieldValue], *, timestamp: float = 0.0
    ) -> list[can.Message]:
        """Frames carrying one drive command (one CAN FD frame in this design).

        Fields: counter, mode, control (default NONE), q_ref [rad], dq_ref [rad/s],
        tau_ff [Nm], kp [Nm/rad], kd [Nm s/rad].
        """
        return [self.encode(FrameKind.COMMAND, drive, fields, bus=bus, timestamp=timestamp)]

    def encode_state(
        self, bus: str | None, drive: str | int, fields: Mapping[str, FieldValue], *, timestamp: float = 0.0
    ) -> list[can.Message]:
        """Frames carrying one drive state: counter, state, mode, q [rad], dq [rad/s], tau [Nm],
        temperature [degC], err_* flags (default 0)."""
        return [self.encode(FrameKind.STATE, drive, fields, bus=bus, timestamp=timestamp)]

    def encode_leg_command(
        self, bus: str | None, counter: int, sim_time_us: int, drives: Sequence[Mapping[str, FieldValue]],
        *, timestamp: float = 0.0,
    ) -> can.Message:
        """COMMAND_FD: the tick (``counter`` mod 256, ``sim_time_us`` mod 2^32) and the
        commands of HAA, HFE, KFE, WHEEL (``drives``: 4 mappings with the fields of
        :meth:`encode_command` except counter; control defaults to NONE)."""
        return self._encode_leg(FrameKind.COMMAND_FD, bus, drives, timestamp,
                                {"counter": counter % 256, "sim_time_us": sim_time_us % 2**32})

    def encode_leg_state(
        self, bus: str | None, drives: Sequence[Mapping[str, FieldValue]], *, timestamp: float = 0.0
    ) -> can.Message:
        """STATE_FD: the states of HAA, HFE, KFE, WHEEL (4 mappings with the fields of
        :meth:`encode_state`; err_* default to 0)."""
        return self._encode_leg(FrameKind.STATE_FD, bus, drives, timestamp, {})

    def _encode_leg(self, kind: FrameKind, bus: str | None, drives: Sequence[Mapping[str, FieldValue]],
                    timestamp: float, fields: dict[str, FieldValue]) -> can.Message:
        """One per-leg frame from per-drive fields (the cyclic path: no generic merge)."""
        dbc = self._by_key[(kind, 0)]
        if len(drives) != len(DRIVE_NAMES):
            raise EncodeError(f"{dbc.name}: {len(drives)} drives, expected {len(DRIVE_NAMES)}")
        plain_names = self._leg_plain[kind]
        for names, values in zip(self._leg_names[kind], drives, strict=True):
            if not plain_names.issuperset(values):
                raise EncodeError(f"{dbc.name}: unknown fields {sorted(set(values) - plain_names)}; "
                                  f"valid: {sorted(plain_names)}")
            for prefixed, plain in names:
                v = values.get(plain, _MISSING)
                fields[prefixed] = _DEFAULTS.get(plain, _MISSING) if v is _MISSING else v
        missing = [k for k, v in fields.items() if v is _MISSING]
        if missing:
            raise EncodeError(f"{dbc.name}: missing fields {missing}")
        return self.encode_leg_fields(kind, bus, fields, timestamp=timestamp)

    def leg_signal_names(self, kind: FrameKind) -> tuple[tuple[tuple[str, str], ...], ...]:
        """Per drive (HAA, HFE, KFE, WHEEL): the (prefixed, plain) signal names of a per-leg
        frame (``("HAA_q", "q")``, ...), for callers that build its fields themselves."""
        return self._leg_names[kind]

    def encode_leg_fields(self, kind: FrameKind, bus: str | None,
                          fields: Mapping[str, FieldValue], *, timestamp: float = 0.0) -> can.Message:
        """A COMMAND_FD or STATE_FD from its signals by their own (prefixed) names, every
        one given: the cyclic path's encoder (validated as :meth:`encode`)."""
        dbc = self._by_key[(kind, 0)]
        layout = self._layout[dbc.frame_id]
        try:
            data = layout.encode(fields) if layout is not None else dbc.encode(
                fields, scaling=True, padding=False, strict=True)
        except LayoutEncodeError as exc:
            raise EncodeError(str(exc)) from exc
        except Exception as exc:  # cantools raises EncodeError, KeyError, ValueError, TypeError
            raise EncodeError(f"{dbc.name}: {exc}") from exc
        return can.Message(arbitration_id=dbc.frame_id, data=data, is_extended_id=False,
                           is_fd=dbc.is_fd, bitrate_switch=dbc.is_fd, channel=bus,
                           timestamp=timestamp)

    def split_leg(self, frame: DecodedFrame) -> list[dict[str, FieldValue]]:
        """A decoded COMMAND_FD or STATE_FD as four per-drive field maps (HAA, HFE, KFE,
        WHEEL) named as in COMMAND/STATE; a COMMAND_FD's counter goes into each."""
        f = frame.fields
        out = [{plain: f[prefixed] for prefixed, plain in names}
               for names in self._leg_names[frame.kind]]
        if frame.kind is FrameKind.COMMAND_FD:
            for d in out:
                d["counter"] = f["counter"]
        return out

    def encode_sync(
        self, counter: int, sim_time_us: int, *, bus: str | None = None, timestamp: float = 0.0
    ) -> can.Message:
        """SYNC for a tick: ``counter`` = tick mod 256, ``sim_time_us`` mod 2^32 [us]."""
        return self.encode(
            FrameKind.SYNC, None, {"counter": counter % 256, "sim_time_us": sim_time_us % 2**32},
            bus=bus, timestamp=timestamp,
        )

    # ---- decoding -----------------------------------------------------------------------------
    def decode(self, msg: can.Message) -> DecodedFrame:
        """Decode one frame; raises :class:`rwlink.errors.DecodeError` and nothing else on bad input.

        Rejected: error/remote/extended-id frames, unknown ids, a payload length other
        than the DBC's, enum values outside the value table, values outside the DBC
        [min|max] range, unknown multiplexer values. The FD flag is not checked (the
        content is the same).
        """
        try:
            if msg.is_error_frame or msg.is_remote_frame:
                raise DecodeError(f"not a data frame: id {msg.arbitration_id:#x}")
            if msg.is_extended_id:
                raise DecodeError(f"unknown 29-bit id {msg.arbitration_id:#x}")
            entry = self._by_id.get(msg.arbitration_id)
            if entry is None:
                raise DecodeError(f"unknown id {msg.arbitration_id:#x}")
            kind, node, dbc = entry
            data = bytes(msg.data)
            if len(data) != dbc.length:
                raise DecodeError(f"{dbc.name}: payload of {len(data)} B, expected {dbc.length} B")
            layout = self._layout[msg.arbitration_id]
            if layout is not None:
                return DecodedFrame(kind, node, MappingProxyType(layout.decode(data)),
                                    float(msg.timestamp or 0.0))
            try:
                raw = dbc.decode(data, decode_choices=True, scaling=True, allow_truncated=False)
            except Exception as exc:  # cantools DecodeError, bad multiplexer, ...
                raise DecodeError(f"{dbc.name}: {exc}") from exc
            fields: dict[str, FieldValue] = {}
            for name, value in raw.items():
                sig = dbc.get_signal_by_name(name)
                if sig.choices:
                    if not isinstance(value, NamedSignalValue):
                        raise DecodeError(f"{dbc.name}.{name}: {value!r} not in the value table")
                    fields[name] = str(value.name)
                    continue
                if not isinstance(value, int | float):
                    raise DecodeError(f"{dbc.name}.{name}: unexpected value {value!r}")
                tol = 1e-6 * abs(sig.scale)  # float noise of raw * scale + offset
                if (sig.minimum is not None and value < sig.minimum - tol) or (
                    sig.maximum is not None and value > sig.maximum + tol
                ):
                    raise DecodeError(
                        f"{dbc.name}.{name} = {value} outside [{sig.minimum}, {sig.maximum}] {sig.unit or ''}"
                    )
                fields[name] = value
            ts = float(msg.timestamp or 0.0)
            return DecodedFrame(kind, node, MappingProxyType(fields), ts)
        except DecodeError:
            raise
        except Exception as exc:  # anything unforeseen in a malformed message object
            raise DecodeError(f"malformed frame: {exc!r}") from exc
