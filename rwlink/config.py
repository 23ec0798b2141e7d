"""Strict parsing of plain data (YAML, JSON) into frozen config dataclasses.

Every unknown key, wrong type or out-of-set value is rejected with a
ConfigError naming the key path and, where there is a closed set, the valid
choices. A field may carry ``metadata={"parse": fn}`` to take over its own
parsing (``fn(value, path)``), e.g. the terrain element list.

:func:`positive` is the one rule for a parameter that must be > 0 (or >= 0): every
parameter record checks its positive fields with it.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from typing import Any, Literal, TypeVar, get_args, get_origin

from rwlink.errors import ConfigError

T = TypeVar("T")


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _parse(tp: Any, value: Any, path: str) -> Any:
    origin = get_origin(tp)
    if origin is Literal:
        choices = get_args(tp)
        # Same type as well as equal: True == 1 and 1.0 == 1, but neither is the choice 1.
        if not any(type(value) is type(c) and value == c for c in choices):
            raise ConfigError(
                f"{path}: {value!r} is not valid; valid choices: {', '.join(map(str, choices))}"
            )
        return value
    if origin in (typing.Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _parse(a, value, path)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(errors[0] if len(errors) == 1 else f"{path}: {value!r} matches none of "
                          f"{', '.join(_type_name(a) for a in args)}")
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_parse(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{path}: expected {len(args)} items, got {len(value)}")
        return tuple(_parse(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: expected a mapping, got {value!r}")
        return dict(value)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, path)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: expected a number, got {value!r}")
        try:
            f = float(value)
        except OverflowError:  # an int beyond the float range
            raise ConfigError(f"{path}: {value!r} is out of range for a number") from None
        if not math.isfinite(f):  # YAML .nan / .inf
            raise ConfigError(f"{path}: {value!r} is not a finite number")
        return f
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {value!r}")
        return value
    if tp is Any:
        return value
    raise ConfigError(f"{path}: unsupported config type {tp!r}")  # a programming error


def from_dict(cls: type[T], data: Any, path: str = "$") -> T:
    """Build the frozen dataclass ``cls`` from a mapping, strictly."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys to values, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    hints = typing.get_type_hints(cls)
    for k in data:
        if k not in fields:
            raise ConfigError(
                f"{path}.{k}: unknown key; valid keys: {', '.join(sorted(fields))}"
            )
    kwargs = {}
    for name, f in fields.items():
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"{path}.{name}: required key is missing")
            continue
        sub = f"{path}.{name}"
        parse = f.metadata.get("parse")
        kwargs[name] = parse(data[name], sub) if parse else _parse(hints[name], data[name], sub)
    try:
        return cls(**kwargs)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


def to_dict(obj: Any) -> Any:
    """The inverse of from_dict for writing resolved configs (tuples become lists)."""
    if hasattr(type(obj), "to_config"):  # a record with its own written form
        return obj.to_config()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        kind = getattr(type(obj), "kind", None)  # tagged element lists (e.g. terrain)
        return {"type": kind, **out} if isinstance(kind, str) else out
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    return obj


def positive(owner: str, field: str, value: Any, *, allow_zero: bool = False) -> float:
    """``value`` as a float if it is a finite number > 0 (``allow_zero``: >= 0).

    Otherwise a :class:`ConfigError` naming the field, the value and the rule, e.g.
    ``WbcParams.dt_s=-0.0025: must be a finite number > 0``. A bool is not a number
    here (``true`` in a mission file is a typo, not 1). ``owner`` is the record (or
    section) the field belongs to; empty for a bare argument.
    """
    # a Python or numpy number, or a 0-d array of one; never a bool
    ok = (isinstance(value, numbers.Real) or getattr(value, "shape", None) == ()) \
        and not isinstance(value, bool) and getattr(getattr(value, "dtype", None), "kind", "") != "b"
    out = math.nan
    if ok:
        try:
            out = float(value)
        except (OverflowError, TypeError, ValueError):  # beyond the float range; not a number
            ok = False
        else:
            ok = math.isfinite(out) and (out >= 0.0 if allow_zero else out > 0.0)
    if not ok:
        where = f"{owner}.{field}" if owner else field
        raise ConfigError(f"{where}={value!r}: must be a finite number {'>= 0' if allow_zero else '> 0'}")
    return out


def positive_fields(record: Any, *names: str, allow_zero: bool = False,
                    owner: str | None = None) -> None:
    """:func:`positive` on each named field of ``record`` (owner: its class name)."""
    owner = type(record).__name__ if owner is None else owner
    for name in names:
        positive(owner, name, getattr(record, name), allow_zero=allow_zero)
