"""Positional encode/decode of one DBC message: values as a tuple in a fixed order.

The cyclic per-leg frames carry 30 (COMMAND_FD) and 48 (STATE_FD) signals, four
frames per tick and side. Through :class:`~.layout.MessageLayout` most of their cost
was not the bit arithmetic but building and reading 48-entry dicts, one name lookup
per signal and enum names as strings. Here the caller gives and gets the values as a
sequence in an order it names once (``order``), enums as their raw integers, and the
generated code unpacks them into locals: per value one range check and one rounding
(or, for enums, flags and counters, one table lookup), per signal one shift, no dict
of names.

Built from the same signal records as the layout (so from cantools' reading of the
DBC): the bytes are the layout's, which a test holds to cantools. Whenever the
straight-line code meets something it does not handle, a checked loop decides and
raises a clear error (:class:`LayoutEncodeError`, :class:`DecodeError`).
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from rwlink.errors import DecodeError

from .layout import LayoutEncodeError, MessageLayout, _Sig, check_physical, decode_physical


@dataclass(frozen=True)
class PositionalLayout:
    """Payload bytes <-> a tuple of physical values in ``order`` (enums as raw ints).

    Decoded values have the layout's types: int where scale and offset are integers
    (counters, flags, enums, temperature), float otherwise.
    """

    name: str
    length: int
    order: tuple[str, ...]
    signals: tuple[_Sig, ...]  # in ``order``
    _encode: Callable[[Sequence], bytes | None] = field(repr=False, compare=False)
    _decode: Callable[[bytes], tuple | None] = field(repr=False, compare=False)

    @staticmethod
    def compile(layout: MessageLayout, order: Sequence[str] | None = None) -> PositionalLayout:
        """``layout`` with values in ``order`` (default: the DBC's signal order); ``order``
        must name every signal once."""
        by_name = {s.name: s for s in layout.signals}
        order = tuple(by_name) if order is None else tuple(order)
        if sorted(order) != sorted(by_name):
            raise ValueError(f"{layout.name}: order must name each of {sorted(by_name)} once, "
                             f"got {list(order)}")
        sigs = tuple(by_name[n] for n in order)
        enc, dec = _generate(layout.name, layout.length, sigs)
        return PositionalLayout(layout.name, layout.length, order, sigs, enc, dec)

    def index(self, name: str) -> int:
        """Position of signal ``name`` in the value tuples."""
        return self.order.index(name)

    def value_names(self, name: str) -> dict[int, str]:
        """Raw value -> name of an enum signal's value table."""
        to_name = self.signals[self.index(name)].to_name
        if to_name is None:
            raise ValueError(f"{self.name}.{name} has no value table")
        return dict(to_name)

    def encode(self, values: Sequence[float | int]) -> bytes:
        """Payload from ``len(order)`` values in ``order`` (enums as raw ints).

        Raises:
            LayoutEncodeError: wrong number of values, a non-number, a non-finite value, a
                value outside the DBC [min|max] range or an enum raw outside its table.
        """
        try:
            data = self._encode(values)
        except (KeyError, TypeError, ValueError, OverflowError):
            data = None
        return self._encode_checked(values) if data is None else data

    def decode(self, data: bytes | bytearray) -> tuple:
        """Values in ``order`` from a payload of exactly ``length`` bytes.

        Raises:
            DecodeError: wrong length, an enum raw outside its value table, or a value
                outside the DBC [min|max] range.
        """
        if len(data) == self.length:
            out = self._decode(data)
            if out is not None:
                return out
        return self._decode_checked(data)

    # -- the checked loops: only reached with bad input, for the error message -------------
    def _encode_checked(self, values: Sequence) -> bytes:
        if len(values) != len(self.signals):
            raise LayoutEncodeError(f"{self.name}: {len(values)} values, expected "
                                    f"{len(self.signals)} ({', '.join(self.order)})")
        word = 0
        for s, v in zip(self.signals, values, strict=True):
            if isinstance(v, str) and s.to_name is not None:
                raise LayoutEncodeError(f"{self.name}.{s.name}: {v!r} is a name; the value "
                                        f"tuples take the raw value: {dict(s.to_name)}")
            if not isinstance(v, numbers.Real):
                raise LayoutEncodeError(f"{self.name}.{s.name}: {v!r} is not a number")
            check_physical(self.name, s, v)
            if s.to_name is not None and v not in s.to_name:
                raise LayoutEncodeError(f"{self.name}.{s.name}: raw {v!r} not in the value "
                                        f"table {dict(s.to_name)}")
            word |= (round((v - s.offset) / s.scale) & s.mask) << s.start
        # Valid values the straight-line code left here (a counter of 3.5: not in its
        # table) encode as the layout encodes them.
        return word.to_bytes(self.length, "little")

    def _decode_checked(self, data: bytes | bytearray) -> tuple:
        if len(data) != self.length:
            raise DecodeError(f"{self.name}: payload of {len(data)} B, expected {self.length} B")
        word = int.from_bytes(data, "little")
        out = []
        for s in self.signals:
            raw = (word >> s.start) & s.mask
            if s.sign_bit and raw & s.sign_bit:
                raw -= s.mask + 1
            if s.to_name is not None:
                if raw not in s.to_name:
                    raise DecodeError(f"{self.name}.{s.name}: {raw!r} not in the value table")
                out.append(raw)
                continue
            out.append(decode_physical(self.name, s, raw))
        return tuple(out)


def _phys(s: _Sig) -> Callable[[str], str]:
    """The decode expression of a signal from its raw value (the layout's, term by term:
    the same float operations give the same values)."""
    if s.integral:
        if (s.scale, s.offset) == (1.0, 0.0):
            return lambda r: r
        return lambda r: f"{r} * {int(s.scale)} + {int(s.offset)}"
    if s.offset == 0.0 and s.scale > 0.0:
        return lambda r: f"{r} * {s.scale!r}"
    return lambda r: f"{r} * {s.scale!r} + {s.offset!r}"


def _by_table(s: _Sig) -> bool:
    """Encode by table lookup: integer fields of at most 8 bits with scale 1, offset 0."""
    return s.integral and (s.scale, s.offset) == (1.0, 0.0) and s.mask <= 0xFF


def _raw_table(s: _Sig, shift: int) -> dict[int, int]:
    """Every valid integer value of ``s`` -> its raw, masked and shifted by ``shift`` (what
    the general path computes for it: raw = value for scale 1, offset 0)."""
    lo, hi = _raw_span(s)
    return {r: (r & s.mask) << shift for r in range(lo, hi + 1)
            if (s.minimum is None or r >= s.minimum) and (s.maximum is None or r <= s.maximum)
            and (s.to_name is None or r in s.to_name)}


def _raw_span(s: _Sig) -> tuple[int, int]:
    return (-s.sign_bit, s.sign_bit - 1) if s.sign_bit else (0, s.mask)


def _chunks(sigs: tuple[_Sig, ...], length: int, max_bits: int = 60) -> list[tuple[int, int]]:
    """The payload's bits cut into ranges [a, b) at byte boundaries that no signal crosses,
    each up to ``max_bits`` wide where the signals allow, with a signal in each.

    Why: shifting and masking a 384-bit int per signal costs twice what the same on the
    two-digit ints of a 60-bit chunk costs (the decode of a STATE_FD, 4.5 -> 2.5 us).
    """
    spans = [(s.start, s.start + s.mask.bit_length()) for s in sigs]
    cuts = [b for b in range(8, 8 * length + 1, 8) if not any(a < b < e for a, e in spans)]
    out, a = [], 0
    while a < 8 * length:
        within = [b for b in cuts if a < b <= a + max_bits]
        b = within[-1] if within else next(b for b in cuts if b > a)
        if any(a <= s < b for s, _ in spans):
            out.append((a, b))
        a = b
    return out


def _generate(name: str, length: int, sigs: tuple[_Sig, ...]) -> tuple[Callable, Callable]:
    """Straight-line encode (values -> bytes, None where the checked loop must decide)
    and decode (bytes -> tuple, None likewise) of ``sigs`` in their order; both work on
    the payload's :func:`_chunks`."""
    if any(s.scale <= 0.0 for s in sigs):  # the decode range shortcut assumes monotonic
        raise ValueError(f"{name}: a signal with scale <= 0 (not supported positionally)")
    env: dict[str, object] = {}
    chunks = _chunks(sigs, length)
    chunk_of = [next(k for k, (a, b) in enumerate(chunks) if a <= s.start < b) for s in sigs]
    vs = [f"v{i}" for i in range(len(sigs))]
    checks: list[str] = []
    terms: list[list[str]] = [[] for _ in chunks]
    dec = ["def decode(data):", "    w = int.from_bytes(data, 'little')"]
    for k, (a, b) in enumerate(chunks):
        dec.append(f"    c{k} = (w >> {a}) & {(1 << (b - a)) - 1}" if a else
                   f"    c{k} = w & {(1 << b) - 1}")
    dchecks, outs = [], []
    for i, s in enumerate(sigs):
        v, k = vs[i], chunk_of[i]
        shift = s.start - chunks[k][0]  # within the chunk
        if _by_table(s):
            # An integer-valued field (enum, flag, counter) maps to its shifted raw in one
            # dict lookup; any other value (a fraction, NaN, a raw outside the value table
            # or the range) misses and the checked loop decides.
            env[f"D{i}"] = _raw_table(s, shift)
            terms[k].append(f"D{i}[{v}]")
        else:
            # NaN fails every comparison; a signal without limits checks finiteness.
            if s.minimum is not None and s.maximum is not None:
                checks.append(f"{float(s.minimum)!r} <= {v} <= {float(s.maximum)!r}")
            else:
                if s.minimum is not None:
                    checks.append(f"{float(s.minimum)!r} <= {v}")
                if s.maximum is not None:
                    checks.append(f"{v} <= {float(s.maximum)!r}")
                checks.append(f"{v} - {v} == 0")
            if s.to_name is not None:
                env[f"T{i}"] = frozenset(s.to_name)
                checks.append(f"{v} in T{i}")
            # (v - 0.0) / 1.0 is v up to a -0.0, which rounds to 0 either way: as the layout.
            x = v if s.offset == 0.0 else f"({v} - {s.offset!r})"
            raw = f"round({x})" if s.scale == 1.0 else f"round({x} / {s.scale!r})"
            terms[k].append(f"(({raw} & {s.mask}) << {shift})" if shift else f"({raw} & {s.mask})")
        # Decode: sign extension as (x ^ sign) - sign.
        r = f"(c{k} >> {shift}) & {s.mask}" if shift else f"c{k} & {s.mask}"
        if s.sign_bit:
            r = f"((({r}) ^ {s.sign_bit}) - {s.sign_bit})"
        lo, hi = _raw_span(s)
        if s.to_name is not None:
            if set(range(lo, hi + 1)) <= set(s.to_name):
                outs.append(f"({r})")
                continue
            env[f"T{i}"] = frozenset(s.to_name)
            dec.append(f"    x{i} = {r}")
            dchecks.append(f"x{i} in T{i}")
            outs.append(f"x{i}")
            continue
        phys = _phys(s)
        # Skip the range checks no raw value of the field can fail (the extremes map to
        # the extremes: scale > 0, and the same float operations as at run time).
        vlo, vhi = (eval(phys(str(b)), {}) for b in (lo, hi))  # noqa: S307 - own numbers
        conds = []
        if s.minimum is not None and not vlo >= s.minimum - s.tol:
            conds.append(f"x{i} >= {s.minimum - s.tol!r}")
        if s.maximum is not None and not vhi <= s.maximum + s.tol:
            conds.append(f"x{i} <= {s.maximum + s.tol!r}")
        if conds:
            dec.append(f"    x{i} = {phys(f'({r})')}")
            dchecks += conds
            outs.append(f"x{i}")
        else:
            outs.append(f"({phys(f'({r})')})")
    words = [f"(({' | '.join(t)}) << {a})" if a else f"({' | '.join(t)})"
             for t, (a, _) in zip(terms, chunks, strict=True)]
    enc = ["def encode(values):", f"    {', '.join(vs)}, = values"]
    if checks:
        enc += [f"    if not ({' and '.join(checks)}):", "        return None"]
    enc.append(f"    return ({' | '.join(words)}).to_bytes({length}, 'little')")
    if dchecks:
        dec += [f"    if not ({' and '.join(dchecks)}):", "        return None"]
    dec.append(f"    return ({', '.join(outs)},)")
    exec(compile("\n".join(enc) + "\n\n" + "\n".join(dec) + "\n",  # noqa: S102 - own DBC
                 f"<positional {name}>", "exec"), env)
    return env["encode"], env["decode"]  # type: ignore[return-value]
