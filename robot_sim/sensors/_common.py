"""Helpers shared by the sensor models (argument checks, generator snapshots)."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np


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
