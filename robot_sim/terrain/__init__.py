"""Parameterized terrain for the MuJoCo plant.

Build elements directly or from a mission file, add them to a spec, and query the analytic
surface height::

    elements = terrain_from_config([{"type": "flat"}, {"type": "step", ...}])
    add_terrain(spec, elements)  # robot_sim.terrain.build
    z0 = height_at(elements, 0.0, 0.0)

See :mod:`.elements` for conventions (step down, mud friction) and :mod:`.build` for geom
names and groups. This namespace (elements, parsing, heights) imports no MuJoCo: a
mission's terrain is parsed without it; only :mod:`.build` adds it to a MuJoCo spec.
"""

from .elements import (
    ARTIFACT_SIZES_M,
    ELEMENT_TYPES,
    MUD_PRIORITY,
    Artifact,
    Bumps,
    Corridor,
    Element,
    Flat,
    Incline,
    Mud,
    Stairs,
    Step,
    Wall,
    height_at,
)
from .parse import element_from_config, terrain_from_config, valid_keys

__all__ = [
    "ARTIFACT_SIZES_M",
    "ELEMENT_TYPES",
    "MUD_PRIORITY",
    "Artifact",
    "Bumps",
    "Corridor",
    "Element",
    "Flat",
    "Incline",
    "Mud",
    "Stairs",
    "Step",
    "Wall",
    "element_from_config",
    "height_at",
    "terrain_from_config",
    "valid_keys",
]
