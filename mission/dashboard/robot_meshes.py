"""The robot's visual meshes, loaded once, and their poses by Pinocchio forward kinematics.

The wheeled URDF (``robot_model``) names its visuals as
``package://example-robot-data/.../meshes/*.dae``; each is read with trimesh (pycollada
backend), its texture sampled into vertex colours, and its vertices expressed in the frame
of the *moving body* it rides on (the child link of one of the 17 joints: ``base``,
``<LEG>_HIP``, ``<LEG>_THIGH``, ``<LEG>_SHANK``, ``<LEG>_WHEEL_L``), fixed links merged in.
The wheels have no visual in the description: each gets a generated tyre (radius and width
from ``WheelParams``) with contrasting sectors so that rolling is visible.

So a recording logs the meshes once (static), and per time step only one rigid transform
per moving body (:meth:`RobotPoser.poses`).
"""

from __future__ import annotations

import functools
import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from robot_model import LEGS, find_anymal_urdf, wheel_contact_point, wheel_link_name
from robot_model.robot import load_description, pin_model

log = logging.getLogger(__name__)

PACKAGE_PREFIX = "package://example-robot-data/robots/anymal_c_simple_description/"
BASE_BODY = "base"
#: Colour of meshes without a texture or material colour (ANYmal grey), RGBA 0..255.
DEFAULT_RGBA = (170, 170, 170, 255)
TYRE_RGBA = (40, 40, 40, 255)
SECTOR_RGBA = (230, 160, 20, 255)


@dataclass(frozen=True, eq=False)
class VisualMesh:
    """One triangle mesh in the frame of the moving body ``body``.

    vertices (n, 3) float32 [m]; faces (m, 3) uint32; normals (n, 3) float32 or None;
    colors (n, 4) uint8 (per vertex).
    """

    name: str
    body: str
    source: str
    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    colors: np.ndarray


def _origin(el: ET.Element | None) -> pin.SE3:
    if el is None:
        return pin.SE3.Identity()
    xyz = np.array([float(v) for v in el.get("xyz", "0 0 0").split()])
    rpy = np.array([float(v) for v in el.get("rpy", "0 0 0").split()])
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def mesh_dir() -> Path:
    """Folder of the installed ANYmal C ``.dae`` meshes."""
    return _description_root() / "meshes"


@functools.lru_cache(maxsize=1)
def _description_root() -> Path:
    return find_anymal_urdf().parents[1]


def resolve_mesh(uri: str) -> Path:
    """Path of a ``package://example-robot-data/...`` mesh in the installed description."""
    if uri.startswith(PACKAGE_PREFIX):
        return _description_root() / uri[len(PACKAGE_PREFIX):]
    if uri.startswith("file://"):
        return Path(uri[len("file://"):])
    return Path(uri)


@functools.lru_cache(maxsize=64)
def _load_dae(path: str) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray], ...]:
    """The triangle meshes of one mesh file (node transforms applied), in its own frame."""
    import trimesh  # heavy import; only the dashboard needs it

    scene = trimesh.load(path, force="scene")
    out = []
    for geom in scene.dump(concatenate=False):
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        colors = None
        try:
            colors = _vertex_colors(geom)
        except Exception:  # a material trimesh cannot sample: fall back to grey
            log.debug("no colours for %s", path, exc_info=True)
        if colors is None:
            colors = np.tile(np.array(DEFAULT_RGBA, np.uint8), (len(geom.vertices), 1))
        normals = np.asarray(geom.vertex_normals, dtype=np.float64)
        out.append((np.asarray(geom.vertices, dtype=np.float64),
                    np.asarray(geom.faces, dtype=np.uint32), normals, colors))
    return tuple(out)


def _vertex_colors(geom) -> np.ndarray | None:  # noqa: ANN001 (a trimesh.Trimesh)
    """Per-vertex RGBA: texture sampled at the UVs, else the material's main colour."""
    n = len(geom.vertices)
    vis = geom.visual
    if vis.kind == "texture":
        mat = vis.material
        has_tex = vis.uv is not None and len(vis.uv) == n and (
            getattr(mat, "baseColorTexture", None) is not None or getattr(mat, "image", None) is not None)
        if has_tex:
            vc = np.asarray(vis.to_color().vertex_colors, dtype=np.uint8)
            if vc.shape == (n, 4):
                return vc
        main = np.asarray(getattr(mat, "main_color", DEFAULT_RGBA), dtype=np.uint8).reshape(-1)[:4]
        return np.tile(main, (n, 1))
    vc = np.asarray(vis.vertex_colors, dtype=np.uint8)
    return vc if vc.shape == (n, 4) else None


def tyre_mesh(radius_m: float, width_m: float, axis: np.ndarray, sectors: int = 16,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed cylinder about ``axis`` through the origin: (vertices, faces, colors).

    Side faces alternate colour every ``sectors / 4`` segments on the hub discs, so that the
    wheel's rotation reads in the viewer. Flat-shaded (no shared vertices between segments).
    """
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    u = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 0, 1.0])
    u /= np.linalg.norm(u)
    w = np.cross(a, u)
    h = width_m / 2
    verts, faces, cols = [], [], []
    n = 4 * sectors
    for i in range(n):
        t0, t1 = 2 * np.pi * i / n, 2 * np.pi * (i + 1) / n
        p0 = radius_m * (np.cos(t0) * u + np.sin(t0) * w)
        p1 = radius_m * (np.cos(t1) * u + np.sin(t1) * w)
        hub = SECTOR_RGBA if (i // sectors) % 2 == 0 else TYRE_RGBA
        base = len(verts)
        # tread quad
        verts += [p0 - h * a, p1 - h * a, p1 + h * a, p0 + h * a]
        cols += [TYRE_RGBA] * 4
        faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
        # two side triangles (hub discs)
        for s in (-1.0, 1.0):
            b = len(verts)
            verts += [s * h * a, p0 + s * h * a, p1 + s * h * a]
            cols += [hub] * 3
            faces.append((b, b + 1, b + 2) if s > 0 else (b, b + 2, b + 1))
    return (np.array(verts, np.float64), np.array(faces, np.uint32), np.array(cols, np.uint8))


def _moving_bodies(model: pin.Model, child_of: dict[str, str]) -> tuple[str, ...]:
    """Body (link) name per joint 1..njoints-1: the child link of each actuated joint."""
    names = []
    for j in range(1, model.njoints):
        jn = model.names[j]
        names.append(BASE_BODY if jn == "root_joint" else child_of[jn])
    return tuple(names)


@dataclass(frozen=True, eq=False)
class RobotVisual:
    """The robot's visuals: the moving bodies (17, order of Pinocchio joints 1..17) and
    every mesh, in the frame of its body."""

    bodies: tuple[str, ...]
    meshes: tuple[VisualMesh, ...]

    def meshes_of(self, body: str) -> list[VisualMesh]:
        return [m for m in self.meshes if m.body == body]


@functools.lru_cache(maxsize=2)
def load_robot_visual(with_tyres: bool = True) -> RobotVisual:
    """Read every visual of the wheeled URDF once (cached per process)."""
    desc = load_description()
    model = pin_model()
    root = ET.fromstring(desc.urdf_xml)
    child_of = {j.get("name"): j.find("child").get("link") for j in root.findall("joint")}
    bodies = _moving_bodies(model, child_of)
    joint_of_body = {b: j for j, b in enumerate(bodies, start=1)}
    meshes: list[VisualMesh] = []
    for link in root.findall("link"):
        lname = link.get("name")
        fid = model.getFrameId(lname, pin.BODY)
        if fid >= len(model.frames):
            log.warning("link %s has no Pinocchio frame; its visuals are skipped", lname)
            continue
        frame = model.frames[fid]
        body = bodies[frame.parentJoint - 1] if frame.parentJoint > 0 else None
        if body is None:
            continue
        body_frame = model.frames[model.getFrameId(body, pin.BODY)]
        # joint -> body frame and joint -> link frame: visual pose in the body frame
        b_M_link = body_frame.placement.inverse() * frame.placement
        for k, vis in enumerate(link.findall("visual")):
            geom = vis.find("geometry")
            if geom is None or len(geom) == 0:
                continue
            M = b_M_link * _origin(vis.find("origin"))
            R, p = M.rotation, M.translation
            g = geom[0]
            if g.tag == "mesh":
                path = resolve_mesh(g.get("filename", ""))
                scale = np.array([float(v) for v in g.get("scale", "1 1 1").split()])
                try:
                    parts = _load_dae(str(path))
                except Exception as e:
                    log.warning("cannot load mesh %s of %s: %s", path, lname, e)
                    continue
                for i, (v, f, nrm, c) in enumerate(parts):
                    vv = (v * scale) @ R.T + p
                    nn = None
                    if nrm is not None and np.all(scale == scale[0]):
                        nn = (nrm @ R.T).astype(np.float32)
                    meshes.append(VisualMesh(f"{lname}_{k}_{i}", body, path.name,
                                             vv.astype(np.float32), f, nn, c))
            elif g.tag == "box":
                size = np.array([float(v) for v in g.get("size").split()])
                import trimesh

                b = trimesh.creation.box(extents=size)
                vv = np.asarray(b.vertices) @ R.T + p
                meshes.append(VisualMesh(f"{lname}_{k}", body, "box", vv.astype(np.float32),
                                         np.asarray(b.faces, np.uint32), None,
                                         np.tile(np.array(DEFAULT_RGBA, np.uint8), (len(vv), 1))))
    if with_tyres:
        for i, leg in enumerate(LEGS):
            body = wheel_link_name(leg)
            if body not in joint_of_body:
                continue
            v, f, c = tyre_mesh(desc.wheel.radius_m, desc.wheel.width_m, desc.wheel_axes_local[i])
            meshes.append(VisualMesh(f"{body}_tyre", body, "tyre", v.astype(np.float32), f, None, c))
    return RobotVisual(bodies, tuple(meshes))


class RobotPoser:
    """Forward kinematics of the moving bodies and wheel contacts from a base pose and the
    16 joint positions (Pinocchio, one ``framesForwardKinematics`` per sample)."""

    def __init__(self, bodies: tuple[str, ...] | None = None) -> None:
        self.desc = load_description()
        self.model = pin_model()
        self.data = self.model.createData()
        if bodies is None:
            root = ET.fromstring(self.desc.urdf_xml)
            child_of = {j.get("name"): j.find("child").get("link") for j in root.findall("joint")}
            bodies = _moving_bodies(self.model, child_of)
        self.bodies = bodies
        self.frame_ids = [self.model.getFrameId(b, pin.BODY) for b in bodies]
        self.wheel_frame_ids = [self.model.getFrameId(wheel_link_name(leg), pin.BODY)
                                for leg in LEGS]
        self.q = pin.neutral(self.model)

    def configuration(self, base_pos: np.ndarray, base_quat_wxyz: np.ndarray,
                      joint_pos: np.ndarray) -> np.ndarray:
        """Pinocchio q (23,): position, quaternion (x, y, z, w), joints."""
        q = self.q
        q[0:3] = base_pos
        w, x, y, z = base_quat_wxyz
        n = np.sqrt(w * w + x * x + y * y + z * z) or 1.0
        q[3:7] = (x / n, y / n, z / n, w / n)
        q[7:] = joint_pos
        return q

    def poses(self, base_pos, base_quat_wxyz, joint_pos) -> tuple[np.ndarray, np.ndarray]:
        """World poses of the bodies: translations (nb, 3), rotation matrices (nb, 3, 3)."""
        pin.framesForwardKinematics(self.model, self.data,
                                    self.configuration(base_pos, base_quat_wxyz, joint_pos))
        oMf = self.data.oMf
        Ms = [oMf[fid] for fid in self.frame_ids]
        return (np.array([M.translation for M in Ms]), np.array([M.rotation for M in Ms]))

    def wheels(self, normal=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """After :meth:`poses`: wheel centres (4, 3), axes in W (4, 3), contact points (4, 3)."""
        c = np.empty((4, 3))
        a = np.empty((4, 3))
        for i, fid in enumerate(self.wheel_frame_ids):
            M = self.data.oMf[fid]
            c[i] = M.translation
            a[i] = M.rotation @ self.desc.wheel_axes_local[i]
        return c, a, wheel_contact_point(c, a, self.desc.wheel.radius_m, np.asarray(normal))

    def nominal_stance_B(self) -> np.ndarray:
        """Wheel contact points (4, 3) in the base frame at the nominal stance [m]: where
        estimated and planned forces are drawn from (neither carries contact points)."""
        self.poses(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), self.desc.q_stand_joints)
        return self.wheels()[2].copy()
