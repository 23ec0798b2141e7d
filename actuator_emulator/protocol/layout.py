"""Bit layouts compiled from the DBC for the cyclic frames (the codec's fast path).

cantools' generic encode/decode costs ~16/9 us per frame in Python; a lockstep tick
moves 36 frames through each side, so that alone was ~1 ms per tick. A layout is
built from cantools' own signal records (the DBC stays the single source): per
signal start bit, length, sign, scale, offset, [min|max] and value table. Only
little-endian, non-multiplexed messages are compiled; the rest keep going through
cantools. A test holds both paths to the same bytes and values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from cantools.database.can import Message as DbcMessage

from rwlink.errors import DecodeError


class LayoutEncodeError(ValueError):
    """A value cannot be encoded (the codec re-raises it as its EncodeError)."""


@dataclass(frozen=True)
class _Sig:
    name: str
    start: int
    mask: int
    sign_bit: int  # 0 for unsigned
    scale: float
    offset: float
    minimum: float | None
    maximum: float | None
    tol: float  # float noise of raw * scale + offset
    integral: bool  # scale and offset are integers: values decode as int
    to_raw: Mapping[str, int] | None  # value table name -> raw
    to_name: Mapping[int, str] | None


@dataclass(frozen=True)
class MessageLayout:
    """Encoder/decoder of one DBC message: physical values <-> payload bytes."""

    name: str
    length: int
    signals: tuple[_Sig, ...]
    names: frozenset[str]

    @staticmethod
    def compile(dbc: DbcMessage) -> MessageLayout | None:
        """The layout of ``dbc``, or None if it needs cantools (multiplexed, big-endian, float)."""
        if dbc.is_multiplexed() or any(s.byte_order != "little_endian" or s.is_float
                                       for s in dbc.signals):
            return None
        sigs = []
        for s in dbc.signals:
            choices = {str(n): int(r) for r, n in (s.choices or {}).items()} or None
            sigs.append(_Sig(
                s.name, s.start, (1 << s.length) - 1, (1 << (s.length - 1)) if s.is_signed else 0,
                float(s.scale), float(s.offset), s.minimum, s.maximum, 1e-6 * abs(s.scale),
                float(s.scale).is_integer() and float(s.offset).is_integer(),
                choices, {r: n for n, r in choices.items()} if choices else None,
            ))
        return MessageLayout(dbc.name, dbc.length, tuple(sigs), frozenset(s.name for s in sigs))

    def encode(self, values: Mapping[str, float | int | str]) -> bytes:
        """Payload from physical values (every signal required; enums by name or raw).

        Raises:
            LayoutEncodeError: a missing or unknown signal, a non-finite value, a value
                outside the DBC [min|max] range or an unknown enum name.
        """
        if len(values) != len(self.signals) or not self.names.issuperset(values):
            missing = sorted(self.names - set(values))
            unknown = sorted(set(values) - self.names)
            raise LayoutEncodeError(f"{self.name}: missing {missing}, unknown {unknown}")
        word = 0
        for s in self.signals:
            v = values[s.name]
            if isinstance(v, str):
                if s.to_raw is None or v not in s.to_raw:
                    raise LayoutEncodeError(f"{self.name}.{s.name}: {v!r} not in "
                                            f"{sorted(s.to_raw or ())}")
                raw = s.to_raw[v]
            else:
                if not math.isfinite(v):
                    raise LayoutEncodeError(f"{self.name}.{s.name} is not finite: {v}")
                if (s.minimum is not None and v < s.minimum) or (
                        s.maximum is not None and v > s.maximum):
                    raise LayoutEncodeError(f"{self.name}.{s.name} = {v} outside "
                                            f"[{s.minimum}, {s.maximum}]")
                raw = round((v - s.offset) / s.scale)  # round half to even, as cantools
            word |= (raw & s.mask) << s.start
        return word.to_bytes(self.length, "little")

    def decode(self, data: bytes) -> dict[str, float | int | str]:
        """Physical values from a payload of exactly ``length`` bytes.

        Raises:
            DecodeError: wrong length, a raw value outside the value table, or a value
                outside the DBC [min|max] range.
        """
        if len(data) != self.length:
            raise DecodeError(f"{self.name}: payload of {len(data)} B, expected {self.length} B")
        word = int.from_bytes(data, "little")
        out: dict[str, float | int | str] = {}
        for s in self.signals:
            raw = (word >> s.start) & s.mask
            if s.sign_bit and raw & s.sign_bit:
                raw -= s.mask + 1
            if s.to_name is not None:
                name = s.to_name.get(raw)
                if name is None:
                    raise DecodeError(f"{self.name}.{s.name}: {raw!r} not in the value table")
                out[s.name] = name
                continue
            v = raw * int(s.scale) + int(s.offset) if s.integral else raw * s.scale + s.offset
            if (s.minimum is not None and v < s.minimum - s.tol) or (
                    s.maximum is not None and v > s.maximum + s.tol):
                raise DecodeError(f"{self.name}.{s.name} = {v} outside "
                                  f"[{s.minimum}, {s.maximum}]")
            out[s.name] = v
        return out
