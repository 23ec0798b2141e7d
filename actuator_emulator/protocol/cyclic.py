"""The cyclic per-leg frames as tuples: what the drives and the master send every tick.

:meth:`CanCodec.encode_leg_fields` / :meth:`CanCodec.decode` take and give a dict of
signal names, enum names as strings; at 48 signals per STATE_FD that bookkeeping was
most of the CAN protocol's CPU per tick. A :class:`CyclicCodec` takes and gives the
values of one message as a sequence in an order its user names once (enums as raw
integers, see :meth:`CyclicCodec.value_names`), through
:class:`~.positional.PositionalLayout`. Same bytes, same checks, same errors as the
codec: :class:`EncodeError` for a bad value, :class:`DecodeError` for a bad frame.
"""

from __future__ import annotations

from collections.abc import Sequence

import can

from rwlink.errors import DecodeError

from .codec import BUS_KINDS, CanCodec, EncodeError, FrameKind
from .layout import LayoutEncodeError
from .positional import PositionalLayout


class CyclicCodec:
    """One bus-wide message (``COMMAND_FD``, ``STATE_FD``, ``SYNC``) as a value tuple.

    Args:
        codec: the DBC codec (its compiled layout of the message is reused).
        kind: the message.
        order: signal names in the order of the value tuples (default: the DBC's).
    """

    def __init__(self, codec: CanCodec, kind: FrameKind | str,
                 order: Sequence[str] | None = None) -> None:
        kind = FrameKind(kind)
        if kind not in BUS_KINDS:
            raise ValueError(f"{kind} is per drive; a CyclicCodec is for {sorted(BUS_KINDS)}")
        dbc = codec.message(kind)
        layout = codec._layout[dbc.frame_id]
        if layout is None:
            raise ValueError(f"{dbc.name} has no compiled layout (multiplexed or big-endian)")
        self.kind = kind
        self.frame_id: int = dbc.frame_id
        self.is_fd: bool = dbc.is_fd
        self.pos = PositionalLayout.compile(layout, order)
        self.order = self.pos.order
        self._encode = self.pos.encode
        self._decode = self.pos.decode

    def index(self, name: str) -> int:
        """Position of signal ``name`` in the value tuples."""
        return self.pos.index(name)

    def value_names(self, name: str) -> dict[int, str]:
        """Raw value -> name of enum signal ``name`` (from the DBC's value table)."""
        return self.pos.value_names(name)

    def encode(self, values: Sequence[float | int], bus: str | None = None,
               timestamp: float = 0.0) -> can.Message:
        """The frame of ``values`` (physical units, enums raw, in ``order``); ``timestamp`` s.

        Raises:
            EncodeError: a missing value, a non-finite one, one outside the DBC [min|max]
                range, or an enum raw outside its value table.
        """
        try:
            data = self._encode(values)
        except LayoutEncodeError as exc:
            raise EncodeError(str(exc)) from exc
        return can.Message(arbitration_id=self.frame_id, data=data, is_extended_id=False,
                           is_fd=self.is_fd, bitrate_switch=self.is_fd, channel=bus,
                           timestamp=timestamp)

    def decode(self, msg: can.Message) -> tuple:
        """Values in ``order`` (enums raw) of a frame with this message's id.

        Raises:
            DecodeError (and nothing else): not a standard-id data frame of this message,
                a payload length other than the DBC's, an enum raw outside its value
                table, a value outside the DBC [min|max] range.
        """
        try:
            if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
                raise DecodeError(f"{self.pos.name}: not a standard data frame "
                                  f"(id {msg.arbitration_id:#x})")
            if msg.arbitration_id != self.frame_id:
                raise DecodeError(f"{self.pos.name}: id {msg.arbitration_id:#x}, expected "
                                  f"{self.frame_id:#x}")
            return self._decode(msg.data)
        except DecodeError:
            raise
        except Exception as exc:  # anything unforeseen in a malformed message object
            raise DecodeError(f"malformed frame: {exc!r}") from exc
