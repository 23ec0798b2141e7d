"""Terrain of a mission as Rerun shapes (static), from ``plant.terrain`` of the mission.

Boxes and planes become ``rr.Boxes3D`` (a plane: a 2 cm slab under its surface, clamped to
``plane_half_extent_m`` so that the 3D view does not zoom out to a 200 m field), cylinders
(bumps) ``rr.Cylinders3D``. One entity per element: ``world/terrain/<index>_<kind>``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

from robot_model.so3 import rot_from_wxyz
from robot_sim.terrain import Element, terrain_from_config

TERRAIN_ROOT = "world/terrain"
PLANE_SLAB_M = 0.02


@dataclass
class TerrainShapes:
    """Shapes of one element, in world coordinates; quaternions (x, y, z, w)."""

    path: str
    box_centers: list[tuple[float, float, float]] = field(default_factory=list)
    box_half_sizes: list[tuple[float, float, float]] = field(default_factory=list)
    box_quats: list[tuple[float, float, float, float]] = field(default_factory=list)
    box_colors: list[tuple[int, int, int, int]] = field(default_factory=list)
    box_labels: list[str] = field(default_factory=list)
    cyl_centers: list[tuple[float, float, float]] = field(default_factory=list)
    cyl_radii: list[float] = field(default_factory=list)
    cyl_lengths: list[float] = field(default_factory=list)
    cyl_quats: list[tuple[float, float, float, float]] = field(default_factory=list)
    cyl_colors: list[tuple[int, int, int, int]] = field(default_factory=list)


def _rgba(c: tuple[float, float, float, float]) -> tuple[int, int, int, int]:
    return tuple(int(round(255 * min(max(v, 0.0), 1.0))) for v in c)  # type: ignore[return-value]


def _xyzw(q_wxyz: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    w, x, y, z = q_wxyz
    return (x, y, z, w)


def terrain_shapes(elements: Iterable[Element], plane_half_extent_m: float = 25.0,
                   ) -> list[TerrainShapes]:
    """The drawable shapes of each element (pure)."""
    out = []
    for i, el in enumerate(elements):
        s = TerrainShapes(f"{TERRAIN_ROOT}/{i}_{el.kind}")
        for p in el.primitives():
            if p.shape == "plane":
                hx = min(p.size[0] or plane_half_extent_m, plane_half_extent_m)
                hy = min(p.size[1] or plane_half_extent_m, plane_half_extent_m)
                # slab below the surface: the plane's normal is its local z
                R = rot_from_wxyz(p.quat)
                c = np.asarray(p.pos) - R[:, 2] * PLANE_SLAB_M / 2
                s.box_centers.append(tuple(c))
                s.box_half_sizes.append((hx, hy, PLANE_SLAB_M / 2))
            elif p.shape == "box":
                s.box_centers.append(tuple(p.pos))
                s.box_half_sizes.append(tuple(p.size))
            elif p.shape == "cylinder":
                s.cyl_centers.append(tuple(p.pos))
                s.cyl_radii.append(p.size[0])
                s.cyl_lengths.append(2 * p.size[1])
                s.cyl_quats.append(_xyzw(p.quat))
                s.cyl_colors.append(_rgba(p.rgba))
                continue
            else:  # an unknown shape is not drawn
                continue
            s.box_quats.append(_xyzw(p.quat))
            s.box_colors.append(_rgba(p.rgba))
            s.box_labels.append(p.part)
        out.append(s)
    return out


def elements_from_mission(mission: dict[str, Any] | None) -> tuple[Element, ...]:
    """Terrain elements of a resolved mission (``plant.terrain``); a flat floor if absent."""
    items = ((mission or {}).get("plant") or {}).get("terrain")
    if items is None:
        items = [{"type": "flat"}]
    return terrain_from_config(items)


def log_terrain(rec: rr.RecordingStream, elements: Iterable[Element],
                plane_half_extent_m: float = 25.0) -> list[str]:
    """Log the terrain as static shapes; return the entity paths logged."""
    paths = []
    for s in terrain_shapes(elements, plane_half_extent_m):
        if s.box_centers:
            rec.log(s.path, rr.Boxes3D(centers=s.box_centers, half_sizes=s.box_half_sizes,
                                       quaternions=s.box_quats, colors=s.box_colors,
                                       fill_mode="solid", labels=s.box_labels,
                                       show_labels=False), static=True)
            paths.append(s.path)
        if s.cyl_centers:
            p = s.path if not s.box_centers else f"{s.path}/cylinders"
            rec.log(p, rr.Cylinders3D(centers=s.cyl_centers, radii=s.cyl_radii,
                                      lengths=s.cyl_lengths, quaternions=s.cyl_quats,
                                      colors=s.cyl_colors, fill_mode="solid"), static=True)
            paths.append(p)
    return paths
