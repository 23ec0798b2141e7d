"""Terrain elements: frozen, validated parameter records with their geometry.

Conventions (all elements):

* The robot drives along world +x starting near x = 0; path elements are centred on
  y = 0 and span ``|y| <= width_m / 2``.
* The ground is z = 0 (a :class:`Flat`). Elements only ever *raise* the surface, so the
  terrain surface is the maximum over elements (see :func:`height_at`).
* A **step down** is the far edge of a raised :class:`Step` (or :class:`Stairs` descent):
  to start a run with a step down, put a ``Step`` under the start, e.g.
  ``Step(start_x_m=-2.0, height_m=0.15, length_m=4.0, width_m=3.0)`` drops 0.15 m at
  x = 2 m; place the robot with ``height_at`` so it starts on the block. Pits (surface
  below z = 0) are not expressible: the ground plane cannot be holed.
* Each element validates its fields at construction and raises
  :class:`~rwlink.errors.ConfigError` naming the field and the bad value.
* :meth:`Element.height` returns ``-inf`` where the element has no surface.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, ClassVar

from rwlink.errors import ConfigError

from . import _validate as v
from .primitives import Prim, aabb_box, quat_about

NO_SURFACE = -math.inf

# Thickness of the tilted ramp boxes (m); any value works for angles <= 45 deg (the box
# end faces then stay below the neighbouring surfaces), this one keeps contacts robust.
_RAMP_THICKNESS_M = 0.2
# Largest ramp angle: above 45 deg the ramp box's end face could poke through the
# opposite ramp when plateau_m = 0.
_MAX_ANGLE_DEG = 45.0
# Upper bound on generated geoms per element, so a typo cannot make a million boxes.
_MAX_PARTS = 1000
# Thickness of the mud patch box (m): thick enough that nothing tunnels through it.
_MUD_THICKNESS_M = 0.05

# Geom priority of mud patches: high so the patch wins against robot geoms that set a small
# priority of their own.
MUD_PRIORITY = 10

_GREY = (0.62, 0.62, 0.60, 1.0)
_STONE = (0.55, 0.50, 0.45, 1.0)
_MUD = (0.35, 0.22, 0.10, 1.0)
_WALL = (0.70, 0.70, 0.75, 0.6)


def _set(obj: object, name: str, value: Any) -> None:
    # Normalise validated values (e.g. int -> float) on a frozen dataclass.
    object.__setattr__(obj, name, value)


def _in_strip(y: float, width_m: float) -> bool:
    return abs(y) <= width_m / 2


class Element:
    """Base of all terrain elements (see the module docstring for conventions)."""

    kind: ClassVar[str]

    def primitives(self) -> tuple[Prim, ...]:
        """The static geoms making up this element."""
        raise NotImplementedError

    def height(self, x: float, y: float) -> float:
        """Surface height (m) of this element at world ``(x, y)`` (m), ``-inf`` if none."""
        raise NotImplementedError


@dataclass(frozen=True)
class Flat(Element):
    """Ground plane at z = 0, ``size_m`` x ``size_m`` centred on the origin."""

    kind: ClassVar[str] = "flat"
    friction: float = 1.0
    size_m: float = 200.0

    def __post_init__(self) -> None:
        _set(self, "friction", v.positive("flat", "friction", self.friction))
        _set(self, "size_m", v.positive("flat", "size_m", self.size_m))

    def primitives(self) -> tuple[Prim, ...]:
        half = self.size_m / 2
        # Third plane size is the rendering grid spacing (m).
        return (Prim("plane", "plane", (half, half, 0.5), (0.0, 0.0, 0.0),
                     friction=self.friction, rgba=_GREY),)

    def height(self, x: float, y: float) -> float:
        half = self.size_m / 2
        return 0.0 if abs(x) <= half and abs(y) <= half else NO_SURFACE


@dataclass(frozen=True)
class Incline(Element):
    """Ramp up at ``angle_deg`` over ``length_m`` (horizontal), a plateau, a ramp back down.

    Profile along x from ``start_x_m``: up over ``length_m`` to height
    ``length_m * tan(angle_deg)``, flat for ``plateau_m`` (may be 0), down over ``length_m``.
    ``0 < angle_deg <= 45``.
    """

    kind: ClassVar[str] = "incline"
    start_x_m: float
    length_m: float
    angle_deg: float
    plateau_m: float
    width_m: float

    def __post_init__(self) -> None:
        _set(self, "start_x_m", v.number("incline", "start_x_m", self.start_x_m))
        _set(self, "length_m", v.positive("incline", "length_m", self.length_m))
        _set(self, "angle_deg",
             v.in_range("incline", "angle_deg", self.angle_deg, 0.0, _MAX_ANGLE_DEG))
        _set(self, "plateau_m", v.zero_or_size("incline", "plateau_m", self.plateau_m))
        _set(self, "width_m", v.positive("incline", "width_m", self.width_m))

    @property
    def top_m(self) -> float:
        """Plateau height (m)."""
        return self.length_m * math.tan(math.radians(self.angle_deg))

    def primitives(self) -> tuple[Prim, ...]:
        a = math.radians(self.angle_deg)
        h, half_w, t = self.top_m, self.width_m / 2, _RAMP_THICKNESS_M
        size = (self.length_m / math.cos(a) / 2, half_w, t / 2)
        x_top = self.start_x_m + self.length_m  # where the plateau starts
        x_down = x_top + self.plateau_m  # where the descent starts
        # Box centre = centre of the sloped top face moved t/2 along the inward normal.
        up = Prim("ramp_up", "box", size,
                  (self.start_x_m + self.length_m / 2 + t / 2 * math.sin(a), 0.0,
                   h / 2 - t / 2 * math.cos(a)),
                  quat_about("y", -a), rgba=_STONE)
        down = Prim("ramp_down", "box", size,
                    (x_down + self.length_m / 2 - t / 2 * math.sin(a), 0.0,
                     h / 2 - t / 2 * math.cos(a)),
                    quat_about("y", a), rgba=_STONE)
        parts = [up, down]
        if self.plateau_m > 0:
            parts.insert(1, aabb_box("plateau", (x_top, x_down), (-half_w, half_w), (0.0, h),
                                     rgba=_STONE))
        return tuple(parts)

    def height(self, x: float, y: float) -> float:
        if not _in_strip(y, self.width_m):
            return NO_SURFACE
        u = x - self.start_x_m
        slope = math.tan(math.radians(self.angle_deg))
        total = 2 * self.length_m + self.plateau_m
        if u < 0 or u > total:
            return NO_SURFACE
        if u <= self.length_m:
            return u * slope
        if u <= self.length_m + self.plateau_m:
            return self.top_m
        return (total - u) * slope


@dataclass(frozen=True)
class Step(Element):
    """Raised block: a step up of ``height_m`` at ``start_x_m``, a step down at its far end.

    Start the robot on a block (``start_x_m`` behind it) to get a step down first.
    """

    kind: ClassVar[str] = "step"
    start_x_m: float
    height_m: float
    length_m: float
    width_m: float

    def __post_init__(self) -> None:
        _set(self, "start_x_m", v.number("step", "start_x_m", self.start_x_m))
        if v.number("step", "height_m", self.height_m) <= 0:
            raise ConfigError(
                f"step.height_m must be > 0, got {self.height_m!r}; model a step down as the "
                "far edge of a raised step the robot starts on (start_x_m behind the robot)"
            )
        _set(self, "height_m", float(self.height_m))
        _set(self, "length_m", v.positive("step", "length_m", self.length_m))
        _set(self, "width_m", v.positive("step", "width_m", self.width_m))

    def primitives(self) -> tuple[Prim, ...]:
        hw = self.width_m / 2
        return (aabb_box("block", (self.start_x_m, self.start_x_m + self.length_m), (-hw, hw),
                         (0.0, self.height_m), rgba=_STONE),)

    def height(self, x: float, y: float) -> float:
        inside = self.start_x_m <= x <= self.start_x_m + self.length_m
        return self.height_m if inside and _in_strip(y, self.width_m) else NO_SURFACE


@dataclass(frozen=True)
class Stairs(Element):
    """``count`` ascending steps (``rise_m`` high, ``run_m`` deep), a top landing, a descent.

    Step ``i`` (0-based) spans x in ``[start_x_m + i*run_m, start_x_m + (i+1)*run_m]`` at
    height ``(i+1)*rise_m``; the top step is lengthened by ``landing_m``. With
    ``descend=True`` the same steps mirror down to the ground after the landing; with
    ``descend=False`` the landing ends in a drop of ``count*rise_m``.
    """

    kind: ClassVar[str] = "stairs"
    start_x_m: float
    rise_m: float
    run_m: float
    count: int
    width_m: float
    landing_m: float = 1.0
    descend: bool = True

    def __post_init__(self) -> None:
        _set(self, "start_x_m", v.number("stairs", "start_x_m", self.start_x_m))
        _set(self, "rise_m", v.positive("stairs", "rise_m", self.rise_m))
        _set(self, "run_m", v.positive("stairs", "run_m", self.run_m))
        count = v.positive_int("stairs", "count", self.count)
        if count > _MAX_PARTS // 2:
            raise ConfigError(f"stairs.count must be <= {_MAX_PARTS // 2}, got {count!r}")
        _set(self, "width_m", v.positive("stairs", "width_m", self.width_m))
        _set(self, "landing_m", v.non_negative("stairs", "landing_m", self.landing_m))
        v.boolean("stairs", "descend", self.descend)

    def _treads(self) -> list[tuple[float, float, float]]:
        """``(x_start_m, x_end_m, top_m)`` of each tread, in order along +x."""
        x0, run, n = self.start_x_m, self.run_m, self.count
        treads = [(x0 + i * run, x0 + (i + 1) * run, (i + 1) * self.rise_m) for i in range(n)]
        last = treads[-1]
        treads[-1] = (last[0], last[1] + self.landing_m, last[2])
        if self.descend:
            xd = treads[-1][1]
            treads += [(xd + j * run, xd + (j + 1) * run, (n - 1 - j) * self.rise_m)
                       for j in range(n - 1)]
        return treads

    def primitives(self) -> tuple[Prim, ...]:
        hw = self.width_m / 2
        return tuple(aabb_box(f"tread{i}", (a, b), (-hw, hw), (0.0, top), rgba=_STONE)
                     for i, (a, b, top) in enumerate(self._treads()))

    def height(self, x: float, y: float) -> float:
        if not _in_strip(y, self.width_m):
            return NO_SURFACE
        # max() so a shared edge reports the higher tread.
        return max((top for a, b, top in self._treads() if a <= x <= b), default=NO_SURFACE)


@dataclass(frozen=True)
class Bumps(Element):
    """Half-cylinders of radius ``height_m`` lying across the path (axis along y).

    The first bump's foot is at ``start_x_m``; centres are ``spacing_m`` apart and every bump
    lies fully within ``[start_x_m, start_x_m + length_m]`` (see :attr:`centers_x_m`).
    """

    kind: ClassVar[str] = "bumps"
    start_x_m: float
    length_m: float
    height_m: float
    spacing_m: float
    width_m: float

    def __post_init__(self) -> None:
        _set(self, "start_x_m", v.number("bumps", "start_x_m", self.start_x_m))
        _set(self, "length_m", v.positive("bumps", "length_m", self.length_m))
        _set(self, "height_m", v.positive("bumps", "height_m", self.height_m))
        _set(self, "spacing_m", v.positive("bumps", "spacing_m", self.spacing_m))
        _set(self, "width_m", v.positive("bumps", "width_m", self.width_m))
        if self.length_m < 2 * self.height_m:
            raise ConfigError(
                f"bumps.length_m must be >= 2 * height_m = {2 * self.height_m!r} to hold one "
                f"bump, got {self.length_m!r}"
            )
        n = (self.length_m - 2 * self.height_m) / self.spacing_m + 1
        if n > _MAX_PARTS:
            raise ConfigError(
                f"bumps.spacing_m={self.spacing_m!r} gives {int(n)} bumps, more than {_MAX_PARTS}"
            )

    @property
    def centers_x_m(self) -> tuple[float, ...]:
        """x (m) of each bump's axis."""
        r = self.height_m
        n = math.floor((self.length_m - 2 * r) / self.spacing_m + 1e-9) + 1
        return tuple(self.start_x_m + r + k * self.spacing_m for k in range(n))

    def primitives(self) -> tuple[Prim, ...]:
        # A cylinder's axis is its local z; rotate +90 deg about x to lay it along y.
        # Its axis is at z = 0, so only the upper half is above ground.
        q = quat_about("x", math.pi / 2)
        return tuple(Prim(f"bump{k}", "cylinder", (self.height_m, self.width_m / 2, 0.0),
                          (xc, 0.0, 0.0), q, rgba=_STONE)
                     for k, xc in enumerate(self.centers_x_m))

    def height(self, x: float, y: float) -> float:
        if not _in_strip(y, self.width_m):
            return NO_SURFACE
        r2 = self.height_m**2
        best = NO_SURFACE
        for xc in self.centers_x_m:
            d2 = (x - xc) ** 2
            if d2 <= r2:
                best = max(best, math.sqrt(r2 - d2))
        return best


@dataclass(frozen=True)
class Mud(Element):
    """Low-friction patch: a box whose top is ``height_m`` (default 1 mm) above the ground.

    The patch has geom ``priority`` :data:`MUD_PRIORITY`, so in a contact with a robot geom
    of lower priority MuJoCo uses the *patch's* friction (and its solref/solimp/condim)
    instead of the default element-wise maximum of both geoms' friction. It sits slightly
    above the ground so the robot touches the patch, not the ground plane under it;
    ``height_m`` must exceed the steady contact penetration (about 0.2 mm with MuJoCo's
    default solref/solimp, independent of load).
    """

    kind: ClassVar[str] = "mud"
    start_x_m: float
    length_m: float
    width_m: float
    friction: float = 0.2
    height_m: float = 0.001

    def __post_init__(self) -> None:
        _set(self, "start_x_m", v.number("mud", "start_x_m", self.start_x_m))
        _set(self, "length_m", v.positive("mud", "length_m", self.length_m))
        _set(self, "width_m", v.positive("mud", "width_m", self.width_m))
        _set(self, "friction", v.positive("mud", "friction", self.friction))
        _set(self, "height_m", v.positive("mud", "height_m", self.height_m))

    def primitives(self) -> tuple[Prim, ...]:
        hw = self.width_m / 2
        return (aabb_box("patch", (self.start_x_m, self.start_x_m + self.length_m), (-hw, hw),
                         (self.height_m - _MUD_THICKNESS_M, self.height_m),
                         friction=self.friction, priority=MUD_PRIORITY, rgba=_MUD),)

    def height(self, x: float, y: float) -> float:
        inside = self.start_x_m <= x <= self.start_x_m + self.length_m
        return self.height_m if inside and _in_strip(y, self.width_m) else NO_SURFACE


@dataclass(frozen=True)
class Wall(Element):
    """Upright box centred at ``(x_m, y_m)``, ``length_m`` along heading ``yaw_deg``."""

    kind: ClassVar[str] = "wall"
    x_m: float
    y_m: float
    length_m: float
    yaw_deg: float
    height_m: float
    thickness_m: float

    def __post_init__(self) -> None:
        _set(self, "x_m", v.number("wall", "x_m", self.x_m))
        _set(self, "y_m", v.number("wall", "y_m", self.y_m))
        _set(self, "length_m", v.positive("wall", "length_m", self.length_m))
        _set(self, "yaw_deg", v.number("wall", "yaw_deg", self.yaw_deg))
        _set(self, "height_m", v.positive("wall", "height_m", self.height_m))
        _set(self, "thickness_m", v.positive("wall", "thickness_m", self.thickness_m))

    def primitives(self) -> tuple[Prim, ...]:
        return (_wall_prim("wall", self.x_m, self.y_m, self.length_m, self.yaw_deg,
                           self.height_m, self.thickness_m),)

    def height(self, x: float, y: float) -> float:
        return _wall_height(x, y, self.x_m, self.y_m, self.length_m, self.yaw_deg,
                            self.height_m, self.thickness_m)


def _wall_prim(part: str, xc: float, yc: float, length: float, yaw_deg: float, height: float,
               thickness: float) -> Prim:
    return Prim(part, "box", (length / 2, thickness / 2, height / 2), (xc, yc, height / 2),
                quat_about("z", math.radians(yaw_deg)), rgba=_WALL)


def _wall_height(x: float, y: float, xc: float, yc: float, length: float, yaw_deg: float,
                 height: float, thickness: float) -> float:
    yaw = math.radians(yaw_deg)
    dx, dy = x - xc, y - yc
    u = math.cos(yaw) * dx + math.sin(yaw) * dy  # along the wall
    w = -math.sin(yaw) * dx + math.cos(yaw) * dy  # across it
    return height if abs(u) <= length / 2 and abs(w) <= thickness / 2 else NO_SURFACE


@dataclass(frozen=True)
class Corridor(Element):
    """Two walls along +x from ``start_x_m`` leaving a clear width ``width_m`` around y = 0."""

    kind: ClassVar[str] = "corridor"
    start_x_m: float
    length_m: float
    width_m: float
    height_m: float
    thickness_m: float = 0.1

    def __post_init__(self) -> None:
        _set(self, "start_x_m", v.number("corridor", "start_x_m", self.start_x_m))
        _set(self, "length_m", v.positive("corridor", "length_m", self.length_m))
        _set(self, "width_m", v.positive("corridor", "width_m", self.width_m))
        _set(self, "height_m", v.positive("corridor", "height_m", self.height_m))
        _set(self, "thickness_m", v.positive("corridor", "thickness_m", self.thickness_m))

    def _walls(self) -> tuple[tuple[str, float, float, float, float, float, float], ...]:
        """``(part, x, y, length, yaw_deg, height, thickness)`` of the left and right wall."""
        xc = self.start_x_m + self.length_m / 2
        yc = (self.width_m + self.thickness_m) / 2
        return tuple((part, xc, s * yc, self.length_m, 0.0, self.height_m, self.thickness_m)
                     for part, s in (("left", 1.0), ("right", -1.0)))

    def primitives(self) -> tuple[Prim, ...]:
        return tuple(_wall_prim(*w) for w in self._walls())

    def height(self, x: float, y: float) -> float:
        return max(_wall_height(x, y, *w[1:]) for w in self._walls())


#: Outer size (length along the artifact's heading, width, height) [m] of each artifact
#: class: approximate bounding boxes of the SubT virtual competition's artifact models
#: (osrf/subt), rounded, not quoted figures. The survivor is seated; the phone stands on
#: its edge; the gas source is drawn as a canister (a gas sensor is not modelled, so it
#: is found by sight like the others).
ARTIFACT_SIZES_M: dict[str, tuple[float, float, float]] = {
    "backpack": (0.35, 0.20, 0.50),
    "drill": (0.25, 0.10, 0.25),
    "extinguisher": (0.15, 0.15, 0.55),
    "phone": (0.08, 0.02, 0.16),
    "rope": (0.45, 0.45, 0.12),
    "helmet": (0.30, 0.25, 0.20),
    "survivor": (0.70, 0.50, 0.90),
    "vent": (0.60, 0.06, 0.40),
    "gas": (0.25, 0.25, 0.40),
    "cube": (0.15, 0.15, 0.15),
}
_ARTIFACT = (0.95, 0.45, 0.05, 1.0)


@dataclass(frozen=True)
class Artifact(Element):
    """An object of a SubT artifact class to be found: a box of the class's size
    (:data:`ARTIFACT_SIZES_M`) standing at ``(x_m, y_m)`` on height ``z_m`` (the surface
    under it: 0 on the ground, the step's height on a step), turned by ``yaw_deg``.

    It is a static body of its own, named like its geom
    (``terrain/<index>_artifact/<class>``), so the plant's detector can tell which object
    a ray hit. It collides like the terrain: an artifact is an obstacle.
    """

    kind: ClassVar[str] = "artifact"
    artifact_class: str
    x_m: float
    y_m: float
    z_m: float = 0.0
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.artifact_class, str) or self.artifact_class not in ARTIFACT_SIZES_M:
            raise ConfigError(f"artifact.artifact_class {self.artifact_class!r} is unknown; "
                              f"valid classes: {', '.join(ARTIFACT_SIZES_M)}")
        _set(self, "x_m", v.number("artifact", "x_m", self.x_m))
        _set(self, "y_m", v.number("artifact", "y_m", self.y_m))
        _set(self, "z_m", v.non_negative("artifact", "z_m", self.z_m))
        _set(self, "yaw_deg", v.number("artifact", "yaw_deg", self.yaw_deg))

    @property
    def size_m(self) -> tuple[float, float, float]:
        return ARTIFACT_SIZES_M[self.artifact_class]

    @property
    def centre_m(self) -> tuple[float, float, float]:
        """The box centre in W [m]."""
        return (self.x_m, self.y_m, self.z_m + self.size_m[2] / 2)

    def primitives(self) -> tuple[Prim, ...]:
        lx, ly, lz = self.size_m
        return (Prim(self.artifact_class, "box", (lx / 2, ly / 2, lz / 2), self.centre_m,
                     quat_about("z", math.radians(self.yaw_deg)), rgba=_ARTIFACT,
                     own_body=True),)

    def height(self, x: float, y: float) -> float:
        lx, ly, lz = self.size_m
        return _wall_height(x, y, self.x_m, self.y_m, lx, self.yaw_deg, self.z_m + lz, ly)


ELEMENT_TYPES: dict[str, type[Element]] = {
    cls.kind: cls for cls in (Flat, Incline, Step, Stairs, Bumps, Mud, Wall, Corridor, Artifact)
}
"""Mission-file ``type`` name -> element class."""


def height_at(elements: Iterable[Element], x: float, y: float) -> float:
    """Analytic terrain surface height (m) at world ``(x, y)`` (m).

    The maximum over the elements' surfaces, walls included (inside a wall's footprint this
    is the wall top); ``-inf`` where no element has a surface (e.g. beyond the edge of the
    :class:`Flat` ground, or no ground at all). Matches a downward MuJoCo ray cast onto the
    built geoms to floating-point accuracy away from edges.
    """
    return max((e.height(float(x), float(y)) for e in elements), default=NO_SURFACE)
