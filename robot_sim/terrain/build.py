"""Add terrain elements to a ``mujoco.MjSpec`` as static world-body geoms.

Geoms are named ``terrain/<index>_<type>/<part>`` (index = position in the element
sequence; a geom with a body of its own, an artifact, names its body the same) and placed
in geom group :data:`TERRAIN_GROUP` so a dashboard (and the plant's ray casts) can find
them. They keep MuJoCo's default ``contype = conaffinity = 1``, so they collide with every
robot geom using the defaults; being static (the world body, or static bodies of their
own), they never collide with each other.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable

import mujoco

from .elements import Element
from .primitives import Prim

log = logging.getLogger(__name__)

TERRAIN_GROUP = 3
"""Geom group of every terrain geom."""

GEOM_PREFIX = "terrain/"
"""Prefix of every terrain geom name."""

_SHAPES = {
    "plane": mujoco.mjtGeom.mjGEOM_PLANE,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
}


def geom_name(index: int, element: Element, part: str) -> str:
    """Name of the geom for ``part`` of the ``index``-th element."""
    return f"{GEOM_PREFIX}{index}_{element.kind}/{part}"


def add_terrain(spec: mujoco.MjSpec, elements: Iterable[Element]) -> None:
    """Add every element's geoms to ``spec.worldbody`` (in place).

    Call once per spec: indices restart at 0, so a second call would duplicate names and
    the spec would fail to compile.
    """
    count = 0
    for index, element in enumerate(elements):
        for prim in element.primitives():
            _add(spec, geom_name(index, element, prim.part), prim)
            count += 1
    log.debug("added %d terrain geoms", count)


def _add(spec: mujoco.MjSpec, name: str, p: Prim) -> None:
    parent, pos, quat = spec.worldbody, list(p.pos), list(p.quat)
    if p.own_body:  # a static body (no joint) holding the geom at its origin
        parent = spec.worldbody.add_body(name=name, pos=pos, quat=quat)
        pos, quat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    parent.add_geom(
        name=name,
        type=_SHAPES[p.shape],
        size=list(p.size),
        pos=pos,
        quat=quat,
        friction=list(p.friction3),
        priority=p.priority,
        rgba=list(p.rgba),
        group=TERRAIN_GROUP,
        contype=1,
        conaffinity=1,
    )
