"""Bit layouts compiled from the DBC for the cyclic frames (the codec's fast path).

cantools' generic encode/decode costs ~16/9 us per frame in Python; a lockstep tick
moves 36 frames through each side, so that alone was ~1 ms per tick. A layout is
built from cantools' own signal records (the DBC stays the single source): per
signal start bit, length, sign, scale, offset, [min|max] and value table. Only
little-endian, non-multiplexed messages are compiled; the rest keep going through
cantools. A test holds both paths to the same bytes and values.

Each layout also generates straight-line Python for its encode and decode (one
expression per signal, constants inlined: ~3x faster than a loop over the signal
records, which matters for the 30- and 48-signal per-leg frames). Whenever the
generated code meets something it does not handle (a bad value, a missing name, a
raw value outside the value table), the loop runs instead and raises its error.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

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


def check_physical(message: str, s: _Sig, v: float) -> None:
    """Raise :class:`LayoutEncodeError` unless the physical value ``v`` of signal ``s`` is
    finite and inside its DBC [min|max]."""
    if not math.isfinite(v):
        raise LayoutEncodeError(f"{message}.{s.name} is not finite: {v}")
    if (s.minimum is not None and v < s.minimum) or (s.maximum is not None and v > s.maximum):
        raise LayoutEncodeError(f"{message}.{s.name} = {v} outside [{s.minimum}, {s.maximum}]")


def decode_physical(message: str, s: _Sig, raw: int) -> float | int:
    """The physical value of signal ``s`` from its raw value; :class:`DecodeError` if it
    lies outside the DBC [min|max] (beyond the float noise of the scaling)."""
    v = raw * int(s.scale) + int(s.offset) if s.integral else raw * s.scale + s.offset
    if (s.minimum is not None and v < s.minimum - s.tol) or (
            s.maximum is not None and v > s.maximum + s.tol):
        raise DecodeError(f"{message}.{s.name} = {v} outside [{s.minimum}, {s.maximum}]")
    return v


@dataclass(frozen=True)
class MessageLayout:
    """Encoder/decoder of one DBC message: physical values <-> payload bytes."""

    name: str
    length: int
    signals: tuple[_Sig, ...]
    names: frozenset[str]
    _fast_encode: Callable[[Mapping], bytes] | None = field(default=None, repr=False, compare=False)
    _fast_decode: Callable[[bytes], dict] | None = field(default=None, repr=False, compare=False)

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
        layout = MessageLayout(dbc.name, dbc.length, tuple(sigs), frozenset(s.name for s in sigs))
        enc, dec = _generate(layout)
        object.__setattr__(layout, "_fast_encode", enc)
        object.__setattr__(layout, "_fast_decode", dec)
        return layout

    def encode(self, values: Mapping[str, float | int | str]) -> bytes:
        """Payload from physical values (every signal required; enums by name or raw).

        Raises:
            LayoutEncodeError: a missing or unknown signal, a non-finite value, a value
                outside the DBC [min|max] range or an unknown enum name.
        """
        if self._fast_encode is not None:
            try:
                data = self._fast_encode(values)
            except (KeyError, TypeError, ValueError, OverflowError):
                data = None
            if data is not None:
                return data
        return self._encode_checked(values)

    def _encode_checked(self, values: Mapping[str, float | int | str]) -> bytes:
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
                check_physical(self.name, s, v)
                raw = round((v - s.offset) / s.scale)  # round half to even, as cantools
            word |= (raw & s.mask) << s.start
        return word.to_bytes(self.length, "little")

    def decode(self, data: bytes) -> dict[str, float | int | str]:
        """Physical values from a payload of exactly ``length`` bytes.

        Raises:
            DecodeError: wrong length, a raw value outside the value table, or a value
                outside the DBC [min|max] range.
        """
        if self._fast_decode is not None and len(data) == self.length:
            out = self._fast_decode(data)
            if out is not None:
                return out
        return self._decode_checked(data)

    def _decode_checked(self, data: bytes) -> dict[str, float | int | str]:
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
            out[s.name] = decode_physical(self.name, s, raw)
        return out


def _generate(layout: MessageLayout) -> tuple[Callable[[Mapping], bytes | None],
                                              Callable[[bytes], dict | None]]:
    """Straight-line encode/decode of ``layout``; they return None (encode) or None (decode)
    where the checked loop must decide, so that its error messages stay the only ones."""
    env: dict[str, object] = {}
    enc = [f"def encode(values, _names={sorted(layout.names)!r}):",
           f"    if len(values) != {len(layout.signals)}:", "        return None",
           "    word = 0"]
    dec = ["def decode(data):", "    word = int.from_bytes(data, 'little')"]
    out = []
    for i, s in enumerate(layout.signals):
        n = repr(s.name)
        enc.append(f"    v = values[{n}]")
        num = []
        lo = None if s.minimum is None else repr(float(s.minimum))
        hi = None if s.maximum is None else repr(float(s.maximum))
        if lo is not None and hi is not None:
            num.append(f"if not ({lo} <= v <= {hi}): return None")
        elif lo is not None:
            num.append(f"if not ({lo} <= v) or v != v or v - v != 0: return None")
        elif hi is not None:
            num.append(f"if not (v <= {hi}) or v != v or v - v != 0: return None")
        else:
            num.append("if v != v or v - v != 0: return None")
        # (v - 0.0) / 1.0 is v exactly (a -0.0 rounds to 0 either way): dropped where so.
        x = "v" if s.offset == 0.0 else f"(v - {s.offset!r})"
        num.append(f"raw = round({x})" if s.scale == 1.0 else f"raw = round({x} / {s.scale!r})")
        if s.to_raw is not None:
            env[f"to_raw{i}"] = s.to_raw
            enc.append(f"    if v.__class__ is str: raw = to_raw{i}[v]")
            enc.append("    else:")
            enc += [f"        {x}" for x in num]
        else:
            enc.append("    if v.__class__ is str: return None")
            enc += [f"    {x}" for x in num]
        enc.append(f"    word |= (raw & {s.mask}) << {s.start}")
        dec.append(f"    raw = (word >> {s.start}) & {s.mask}")
        if s.sign_bit:
            dec.append(f"    if raw & {s.sign_bit}: raw -= {s.mask + 1}")
        if s.to_name is not None:
            env[f"to_name{i}"] = s.to_name
            dec.append(f"    v{i} = to_name{i}.get(raw)")
            dec.append(f"    if v{i} is None: return None")
        else:
            # raw * 1 + 0 is raw; raw * scale + 0.0 is raw * scale for scale > 0 (never -0.0).
            if s.integral:
                dec.append(f"    v{i} = raw" if (s.scale, s.offset) == (1.0, 0.0)
                           else f"    v{i} = raw * {int(s.scale)} + {int(s.offset)}")
            elif s.offset == 0.0 and s.scale > 0.0:
                dec.append(f"    v{i} = raw * {s.scale!r}")
            else:
                dec.append(f"    v{i} = raw * {s.scale!r} + {s.offset!r}")
            conds = []
            if s.minimum is not None:
                conds.append(f"v{i} < {s.minimum!r} - {s.tol!r}")
            if s.maximum is not None:
                conds.append(f"v{i} > {s.maximum!r} + {s.tol!r}")
            if conds:
                dec.append(f"    if {' or '.join(conds)}: return None")
        out.append(f"{n}: v{i}")
    enc.append(f"    return word.to_bytes({layout.length}, 'little')")
    dec.append("    return {" + ", ".join(out) + "}")
    exec(compile("\n".join(enc) + "\n\n" + "\n".join(dec) + "\n",  # noqa: S102 - own DBC
                 f"<layout {layout.name}>", "exec"), env)
    return env["encode"], env["decode"]  # type: ignore[return-value]
