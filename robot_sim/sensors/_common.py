"""Helpers shared by the sensor models (validation, generator snapshots)."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from rwlink.errors import ConfigError


def non_negative(owner: str, field: str, value: Any) -> float:
    """``value`` as a finite float >= 0, else :class:`ConfigError` naming the field."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{owner}.{field} must be a number, got {value!r}")
    try:
        out = float(value)
    except OverflowError:  # an int beyond float range
        out = math.inf
    if not (math.isfinite(out) and out >= 0.0):
        raise ConfigError(f"{owner}.{field} must be finite and >= 0, got {value!r}")
    return out


def positive(owner: str, field: str, value: Any) -> float:
    out = non_negative(owner, field, value)
    if out == 0.0:
        raise ConfigError(f"{owner}.{field} must be > 0, got {value!r}")
    return out


def vector(name: str, value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``value`` as a float64 array (a copy), checking its shape when given."""
    arr = np.array(value, dtype=np.float64)
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr


def check_dt(dt_s: float) -> float:
    dt = float(dt_s)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
    return dt


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    # Deep copy: the bit generator's state dict holds mutable members.
    return copy.deepcopy(rng.bit_generator.state)


def rng_state_copy(state: dict[str, Any]) -> dict[str, Any]:
    return copy.deepcopy(state)


def check_rng(rng: Any) -> np.random.Generator:
    # Explicit generators only: a seed or the legacy global RandomState would make runs
    # depend on hidden state.
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng
