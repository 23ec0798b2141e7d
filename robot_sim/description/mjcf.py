"""MJCF for MuJoCo, generated from the Pinocchio model (plus the URDF's primitive collisions).

Why generate MJCF from the Pinocchio model rather than let MuJoCo load the URDF: the
Pinocchio model already holds the kinematic tree with fixed links merged (joint
placements, merged spatial inertias, joint axes, limits) in the canonical joint order.
Writing exactly those numbers into MJCF makes both models agree *by construction* on
kinematics and inertia (the consistency test checks it to ~1e-12); MuJoCo's own URDF
import would merge fixed links and order bodies by its own rules, and rejects this URDF.

Mapping: one MuJoCo body per Pinocchio joint (body pos/quat = ``jointPlacements``, body
name = the URDF child link of that joint, ``base`` for the root), ``<inertial>`` with
``fullinertia`` = the merged inertia about its COM, a ``hinge`` (axis, range; the wheel is
unlimited) or, for the root, a ``freejoint`` named ``root``. Collision geoms come from the
URDF primitive ``<collision>`` shapes (box, cylinder, sphere; meshes skipped), placed via
the Pinocchio body frame of their link; each wheel has a cylinder geom ``<LEG>_wheel``.
Robot geoms use ``contype=2, conaffinity=1``: they never collide with each other (no
self-collision) but collide with any geom of default ``contype=conaffinity=1`` (terrain).
Sites: ``imu`` at the base origin, ``<LEG>_wheel_center`` at each wheel centre. One
``motor`` per actuated joint (name = joint name, gear 1, ctrlrange = +-effort limit).
Sensors (optional): ``imu_acc`` accelerometer and ``imu_gyro`` gyro on the ``imu`` site.

There are **no visual meshes**: the description's meshes are COLLADA (.dae), which
MuJoCo cannot load. Armature, joint damping and friction loss are 0 (as in Pinocchio;
drive dynamics belong to the drive emulators).
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from robot_model.geometry import fmt, parse_origin
from robot_model.params import (
    BASE_LINK,
    IMU_SITE,
    JOINT_NAMES,
    LEGS,
    ROOT_JOINT_MJ,
    ROOT_JOINT_PIN,
    wheel_joint_name,
    wheel_site_name,
)
from robot_model.pinocchio_model import joint_axis_local
from robot_model.so3 import normalized_xyzw, quat_xyzw_from_rot
from rwlink.errors import ModelError

log = logging.getLogger(__name__)

DEFAULT_TIMESTEP_S = 0.0005
GRAVITY_MPS2 = 9.81
ROBOT_CONTYPE = 2
ROBOT_CONAFFINITY = 1


@dataclass(frozen=True)
class Collision:
    """A primitive URDF collision shape.

    Attributes:
        link: URDF link it belongs to.
        name: geom name for MJCF.
        kind: ``"box"``, ``"cylinder"`` or ``"sphere"``.
        size: MuJoCo size: box half-extents (3,), cylinder (radius, half-length), sphere (radius,) [m].
        rot: orientation in the link frame (3, 3); cylinders along its z.
        pos: position in the link frame (3,) [m].
    """

    link: str
    name: str
    kind: str
    size: tuple[float, ...]
    rot: np.ndarray
    pos: np.ndarray


def urdf_collisions(robot: ET.Element) -> list[Collision]:
    """All primitive collision shapes of the URDF ``<robot>`` (mesh collisions are skipped)."""
    out: list[Collision] = []
    for link in robot.findall("link"):
        lname = link.get("name")
        for k, col in enumerate(link.findall("collision")):
            geom = col.find("geometry")
            shape = geom[0] if geom is not None and len(geom) else None
            if shape is None:
                continue
            if shape.tag == "box":
                size = tuple(0.5 * float(v) for v in shape.get("size").split())
            elif shape.tag == "cylinder":
                size = (float(shape.get("radius")), 0.5 * float(shape.get("length")))
            elif shape.tag == "sphere":
                size = (float(shape.get("radius")),)
            else:
                log.debug("%s: skipping %s collision (only primitives are used)", lname, shape.tag)
                continue
            rot, pos = parse_origin(col.find("origin"))
            out.append(
                Collision(lname, col.get("name") or f"{lname}_col{k}", shape.tag, size, rot, pos)
            )
    return out


def _quat_wxyz(rot: np.ndarray) -> np.ndarray:
    x, y, z, w = normalized_xyzw(quat_xyzw_from_rot(rot))
    return np.array([w, x, y, z])


def mjcf_from_pin(
    model: pin.Model,
    joint_child_link: dict[str, str],
    collisions: list[Collision],
    *,
    timestep_s: float = DEFAULT_TIMESTEP_S,
    imu_sensors: bool = True,
) -> str:
    """MJCF XML string of the robot (no ground) from the Pinocchio model (see module doc).

    Args:
        model: from :func:`build_pin_model` (canonical joint order).
        joint_child_link: {pin joint name: URDF child link name} (body names).
        collisions: from :func:`urdf_collisions` on the same URDF.
        timestep_s: MuJoCo timestep [s].
        imu_sensors: add accelerometer ``imu_acc`` and gyro ``imu_gyro`` on the ``imu`` site.
    """
    root = ET.Element("mujoco", model="anymal_wheeled")
    ET.SubElement(
        root, "compiler", angle="radian", autolimits="true", inertiafromgeom="false",
        balanceinertia="false", boundmass="0", boundinertia="0",
    )  # fmt: skip
    ET.SubElement(
        root, "option", timestep=fmt(timestep_s), gravity=fmt([0.0, 0.0, -GRAVITY_MPS2]),
        integrator="implicitfast", cone="elliptic",
    )  # fmt: skip
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "joint", armature="0", damping="0", frictionloss="0")
    # contype/conaffinity are set on each robot geom, not in the default class: geoms the
    # plant adds through the spec (terrain) get MuJoCo's defaults (1, 1) and collide.
    world = ET.SubElement(root, "worldbody")

    by_link: dict[str, list[Collision]] = {}
    for c in collisions:
        by_link.setdefault(c.link, []).append(c)

    bodies: dict[int, ET.Element] = {}
    for jid in range(1, model.njoints):
        jname = model.names[jid]
        parent = world if model.parents[jid] == 0 else bodies[model.parents[jid]]
        placement = model.jointPlacements[jid]
        bname = BASE_LINK if jname == ROOT_JOINT_PIN else joint_child_link[jname]
        body = ET.SubElement(
            parent, "body", name=bname, pos=fmt(placement.translation),
            quat=fmt(_quat_wxyz(placement.rotation)),
        )  # fmt: skip
        bodies[jid] = body
        inertia = model.inertias[jid]
        ii = inertia.inertia
        ET.SubElement(
            body, "inertial", pos=fmt(inertia.lever), mass=fmt(inertia.mass),
            fullinertia=fmt([ii[0, 0], ii[1, 1], ii[2, 2], ii[0, 1], ii[0, 2], ii[1, 2]]),
        )  # fmt: skip
        jm = model.joints[jid]
        if jname == ROOT_JOINT_PIN:
            ET.SubElement(body, "freejoint", name=ROOT_JOINT_MJ)
        else:
            lo = model.lowerPositionLimit[jm.idx_q]
            hi = model.upperPositionLimit[jm.idx_q]
            attrs = {"name": jname, "type": "hinge", "axis": fmt(joint_axis_local(jm))}
            if np.isfinite(lo) and np.isfinite(hi):
                attrs.update(limited="true", range=fmt([lo, hi]))
            else:
                attrs["limited"] = "false"
            ET.SubElement(body, "joint", attrs)
    # collision geoms on the body that Pinocchio merged each link into
    for link, cols in by_link.items():
        if not model.existFrame(link, pin.BODY):
            raise ModelError(f"collision link {link!r} has no Pinocchio body frame")
        frame = model.frames[model.getFrameId(link, pin.BODY)]
        for c in cols:
            place = frame.placement * pin.SE3(c.rot, c.pos)
            ET.SubElement(
                bodies[frame.parentJoint], "geom", name=c.name, type=c.kind, size=fmt(c.size),
                pos=fmt(place.translation), quat=fmt(_quat_wxyz(place.rotation)),
                contype=str(ROBOT_CONTYPE), conaffinity=str(ROBOT_CONAFFINITY),
            )  # fmt: skip
    root_id = model.getJointId(ROOT_JOINT_PIN)
    ET.SubElement(bodies[root_id], "site", name=IMU_SITE, pos="0 0 0")
    for leg in LEGS:
        wid = model.getJointId(wheel_joint_name(leg))
        ET.SubElement(bodies[wid], "site", name=wheel_site_name(leg), pos="0 0 0")

    act = ET.SubElement(root, "actuator")
    for name in JOINT_NAMES:
        jm = model.joints[model.getJointId(name)]
        eff = float(model.effortLimit[jm.idx_v])
        ET.SubElement(
            act, "motor", name=name, joint=name, gear="1", ctrllimited="true",
            ctrlrange=fmt([-eff, eff]),
        )  # fmt: skip
    if imu_sensors:
        sens = ET.SubElement(root, "sensor")
        ET.SubElement(sens, "accelerometer", name="imu_acc", site=IMU_SITE)
        ET.SubElement(sens, "gyro", name="imu_gyro", site=IMU_SITE)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def mjspec_from_xml(mjcf_xml: str) -> mujoco.MjSpec:
    """Parse MJCF XML into an editable :class:`mujoco.MjSpec`."""
    try:
        return mujoco.MjSpec.from_string(mjcf_xml)
    except Exception as e:  # mujoco raises ValueError with the parser message
        raise ModelError(f"generated MJCF rejected by MuJoCo: {e}") from e


def compile_mjspec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile a spec; MuJoCo compiler errors become :class:`ModelError`."""
    try:
        return spec.compile()
    except Exception as e:
        raise ModelError(f"MuJoCo failed to compile the robot model: {e}") from e
