"""Parameterized terrain for the MuJoCo plant.

Build elements directly or from a mission file, add them to a spec, and query the analytic
surface height::

    elements = terrain_from_config([{"type": "flat"}, {"type": "step", ...}])
    add_terrain(spec, elements)
    z0 = height_at(elements, 0.0, 0.0)

See :mod:`.elements` for conventions (step down, mud friction) and :mod:`.build` for geom
names and groups.
"""

from .build import GEOM_PREFIX, TERRAIN_GROUP, add_terrain, geom_name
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
    "GEOM_PREFIX",
    "MUD_PRIORITY",
    "TERRAIN_GROUP",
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
    "add_terrain",
    "element_from_config",
    "geom_name",
    "height_at",
    "terrain_from_config",
    "valid_keys",
]
