"""Terrain of a mission as Rerun shapes (static), from ``plant.terrain`` of the mission.

Boxes and planes become ``rr.Boxes3D`` (a plane: a 2 cm slab under its surface, clamped to
``plane_half_extent_m`` so that the 3D view does not zoom out to a 200 m field), cylinders
(bumps) ``rr.Cylinders3D``. One entity per element: ``world/terrain/<index>_<kind>``.

Colours are the dashboard's, chosen to set the robot (light grey and black) apart: the
ground dark slate, obstacles a lighter blue-grey, alternating in shade from one element to
the next; mud and walls keep the plant's colours (they mean something).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

from robot_model.so3 import rot_from_wxyz
from robot_sim.terrain import Element, height_at, terrain_from_config

TERRAIN_ROOT = "world/terrain"
PLANE_SLAB_M = 0.02
GROUND_RGBA = (52, 62, 74, 255)
OBSTACLE_RGBA = ((104, 118, 134, 255), (124, 136, 150, 255))
#: Element kinds drawn in the plant's own colours.
OWN_COLOUR_KINDS = ("mud", "wall")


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


def _colour(kind: str, shape: str, rgba: tuple[float, float, float, float], obstacle: int,
            ) -> tuple[int, int, int, int]:
    if kind in OWN_COLOUR_KINDS:
        return _rgba(rgba)
    return GROUND_RGBA if shape == "plane" else OBSTACLE_RGBA[obstacle % 2]


def terrain_shapes(elements: Iterable[Element], plane_half_extent_m: float = 25.0,
                   ) -> list[TerrainShapes]:
    """The drawable shapes of each element (pure)."""
    out = []
    obstacle = -1
    for i, el in enumerate(elements):
        s = TerrainShapes(f"{TERRAIN_ROOT}/{i}_{el.kind}")
        prims = el.primitives()
        if any(q.shape != "plane" for q in prims):
            obstacle += 1
        for p in prims:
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
                s.cyl_colors.append(_colour(el.kind, p.shape, p.rgba, obstacle))
                continue
            else:  # an unknown shape is not drawn
                continue
            s.box_quats.append(_xyzw(p.quat))
            s.box_colors.append(_colour(el.kind, p.shape, p.rgba, obstacle))
            s.box_labels.append(p.part)
        out.append(s)
    return out


def elements_from_mission(mission: dict[str, Any] | None) -> tuple[Element, ...]:
    """Terrain elements of a resolved mission (``plant.terrain``); a flat floor if absent."""
    items = ((mission or {}).get("plant") or {}).get("terrain")
    if items is None:
        items = [{"type": "flat"}]
    return terrain_from_config(items)


def course_box(elements: Sequence[Element], path_xy: np.ndarray, start_xy: tuple[float, float],
               margin_m: tuple[float, float] = (1.0, 0.5),
               ) -> tuple[tuple[float, float], tuple[float, float], float]:
    """The course's (x, y) box: its features (every primitive but ground planes) and the
    path ``path_xy`` (n, 2) [m], ``margin_m`` (x, y) around; and the ground height at the
    start."""
    pts = [np.asarray(path_xy, dtype=float).reshape(-1, 2), np.array([start_xy], dtype=float)]
    for el in elements:
        for p in el.primitives():
            if p.shape == "plane":
                continue
            R = rot_from_wxyz(p.quat)
            if p.shape == "cylinder":  # radius and half length, the axis any way
                half = np.full(2, max(p.size[0], p.size[1]))
            else:
                half = np.asarray(p.size[:2], dtype=float)
            corners = np.array([[sx * half[0], sy * half[1], 0.0]
                                for sx in (-1, 1) for sy in (-1, 1)])
            pts.append((np.asarray(p.pos) + corners @ R.T)[:, :2])
    allp = np.concatenate(pts)
    lo = allp.min(0) - np.asarray(margin_m)
    hi = allp.max(0) + np.asarray(margin_m)
    z0 = height_at(tuple(elements), *start_xy) if elements else 0.0
    return (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])), (
        float(z0) if np.isfinite(z0) else 0.0)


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
