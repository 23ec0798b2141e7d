"""MuJoCo-free description of the static shapes a terrain element is made of.

Elements describe themselves as :class:`Prim` records; :mod:`.build` turns them into
``MjSpec`` geoms. Keeping this layer free of MuJoCo lets the geometry be inspected (and
``height_at`` be reasoned about) without compiling a model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

Shape = Literal["plane", "box", "cylinder"]

# Sliding, torsional, rolling: MuJoCo's default torsional/rolling coefficients.
_TORSIONAL = 0.005
_ROLLING = 0.0001


@dataclass(frozen=True)
class Prim:
    """One static geom.

    ``size`` follows MuJoCo's convention for the shape (half extents in m for a box,
    ``(radius_m, half_length_m, 0)`` for a cylinder, ``(half_x_m, half_y_m, grid_m)`` for a
    plane). ``pos`` is in m in the world frame, ``quat`` is ``(w, x, y, z)``. ``own_body``:
    the geom gets a static body of its own (of the same name) at ``pos``/``quat``, so that
    it can be told apart as an object (an artifact), not only as a surface.
    """

    part: str
    shape: Shape
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    friction: float = 1.0
    priority: int = 0
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)
    own_body: bool = False

    @property
    def friction3(self) -> tuple[float, float, float]:
        """MuJoCo friction triple (sliding, torsional, rolling)."""
        return (self.friction, _TORSIONAL, _ROLLING)


def aabb_box(
    part: str,
    x: tuple[float, float],
    y: tuple[float, float],
    z: tuple[float, float],
    **kw: object,
) -> Prim:
    """Axis-aligned box spanning the closed intervals ``x``, ``y``, ``z`` (m)."""
    return Prim(
        part=part,
        shape="box",
        size=((x[1] - x[0]) / 2, (y[1] - y[0]) / 2, (z[1] - z[0]) / 2),
        pos=((x[0] + x[1]) / 2, (y[0] + y[1]) / 2, (z[0] + z[1]) / 2),
        **kw,  # type: ignore[arg-type]
    )


def quat_about(axis: Literal["x", "y", "z"], angle_rad: float) -> tuple[float, float, float, float]:
    """Unit quaternion ``(w, x, y, z)`` for a rotation of ``angle_rad`` about a world axis."""
    c, s = math.cos(angle_rad / 2), math.sin(angle_rad / 2)
    return {"x": (c, s, 0.0, 0.0), "y": (c, 0.0, s, 0.0), "z": (c, 0.0, 0.0, s)}[axis]
