"""Gaits for the wheeled ANYmal: pattern library, contact scheduler, swing references.

Public API:

* :class:`Gait`, :data:`GAITS`, :data:`GAIT_ALIASES`, :func:`gait_by_name`,
  :func:`gait_names`, :data:`LEGS` (``library``).
* :class:`ContactScheduler`, :class:`ContactPlan`, :class:`GaitSegment`, :data:`TRANSITION`
  (``scheduler``).
* :func:`swing_height` -> :class:`SwingSample`, :func:`raibert_foothold`,
  :class:`FootholdGains`, :func:`hip_velocity_xy` (``swing``).

Pure: no I/O, no wall clock; time is always sim time passed in.
"""

from .library import GAIT_ALIASES, GAITS, LEGS, N_LEGS, Gait, gait_by_name, gait_names
from .scheduler import DEFAULT_MIN_STANCE_S, TRANSITION, ContactPlan, ContactScheduler, GaitSegment
from .swing import (
    DEFAULT_APEX_HEIGHT_M,
    FootholdGains,
    SwingSample,
    hip_velocity_xy,
    raibert_foothold,
    swing_height,
)

__all__ = [
    "DEFAULT_APEX_HEIGHT_M",
    "DEFAULT_MIN_STANCE_S",
    "GAITS",
    "GAIT_ALIASES",
    "LEGS",
    "N_LEGS",
    "TRANSITION",
    "ContactPlan",
    "ContactScheduler",
    "FootholdGains",
    "Gait",
    "GaitSegment",
    "SwingSample",
    "gait_by_name",
    "gait_names",
    "hip_velocity_xy",
    "raibert_foothold",
    "swing_height",
]
