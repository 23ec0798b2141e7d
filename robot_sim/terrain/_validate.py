"""Field validation shared by the terrain elements.

Every check raises :class:`~rwlink.errors.ConfigError` naming the element, the field and the
bad value, so a mission-file author sees exactly what to fix.
"""

from __future__ import annotations

import math
from typing import Any

from rwlink import config
from rwlink.errors import ConfigError

# Magnitude bounds (in the field's unit): keep derived geometry (sums, tangents) finite and
# every size above MuJoCo's minimum, so anything that validates also compiles.
MAX_ABS = 1e6
MIN_POSITIVE = 1e-6


def _where(owner: str, field: str) -> str:
    return f"{owner}.{field}"


def number(owner: str, field: str, value: Any) -> float:
    """Return ``value`` as a finite float; bool and non-numbers are rejected."""
    # bool is an int subclass: `true` in a YAML file is a typo, not 1.0.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(
            f"{_where(owner, field)} must be a number, got {value!r} ({type(value).__name__})"
        )
    try:
        out = float(value)
    except OverflowError:  # an int beyond float range, e.g. 10**400
        out = math.inf
    if not math.isfinite(out):
        raise ConfigError(f"{_where(owner, field)} must be finite, got {value!r}")
    if abs(out) > MAX_ABS:
        raise ConfigError(f"{_where(owner, field)} must be within +-{MAX_ABS:g}, got {value!r}")
    return out


def positive(owner: str, field: str, value: Any) -> float:
    """A finite number > 0 (:func:`rwlink.config.positive`) within the bounds above."""
    out = number(owner, field, value)
    config.positive(owner, field, out)
    if out < MIN_POSITIVE:
        raise ConfigError(f"{_where(owner, field)} must be >= {MIN_POSITIVE:g}, got {value!r}")
    return out


def non_negative(owner: str, field: str, value: Any) -> float:
    """A finite number >= 0 (:func:`rwlink.config.positive`) within the bounds above."""
    out = number(owner, field, value)
    config.positive(owner, field, out, allow_zero=True)
    return out


def zero_or_size(owner: str, field: str, value: Any) -> float:
    """A length that may be 0 (the part is left out) or at least MIN_POSITIVE: a
    smaller positive one would become a geom MuJoCo rejects as size 0."""
    out = non_negative(owner, field, value)
    if 0.0 < out < MIN_POSITIVE:
        raise ConfigError(f"{_where(owner, field)} must be 0 or >= {MIN_POSITIVE:g}, "
                          f"got {value!r}")
    return out


def in_range(owner: str, field: str, value: Any, lo: float, hi: float) -> float:
    """Finite number in the half-open interval ``(lo, hi]``."""
    out = number(owner, field, value)
    if not lo < out <= hi:
        raise ConfigError(f"{_where(owner, field)} must be in ({lo}, {hi}], got {value!r}")
    return out


def positive_int(owner: str, field: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(
            f"{_where(owner, field)} must be an integer, got {value!r} ({type(value).__name__})"
        )
    if value < 1:
        raise ConfigError(f"{_where(owner, field)} must be >= 1, got {value!r}")
    return value


def boolean(owner: str, field: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(
            f"{_where(owner, field)} must be true or false, got {value!r} ({type(value).__name__})"
        )
    return value
