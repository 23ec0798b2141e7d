"""Adding the four non-steerable wheels to the (inertia-fixed) URDF XML.

Per leg LEG in LF, RF, LH, RH, at the shank end link ``<LEG>_FOOT``:

* a revolute joint ``<LEG>_WHEEL`` (parent ``<LEG>_FOOT``, child ``<LEG>_WHEEL_L``) whose
  origin is the centre of the original foot collision sphere (z = +0.0225 m in the FOOT
  frame, read from the description) with the FOOT frame's orientation, and whose axis is
  the leg's KFE axis expressed in the FOOT frame (computed by chaining the fixed joints
  between the KFE joint and the FOOT link: the wheel axis is parallel to the KFE axis
  whatever the knee angle, because they are separated only by fixed joints);
* a link ``<LEG>_WHEEL_L`` with the wheel's mass and solid-cylinder inertia about its
  centre (see :class:`WheelParams`) and one cylinder collision named ``<LEG>_wheel``
  (radius, width, cylinder axis = wheel axis);
* the original foot sphere collision is removed (the wheel replaces it); the adapter
  cylinder collision and everything else of the foot is kept.

Limits written to the URDF: effort/velocity from :class:`WheelParams`. The wheel is
unlimited in position; URDF has no way to say so for a ``revolute`` joint (and a
``continuous`` joint would become a 2-dimensional cos/sin joint in Pinocchio, breaking
nq = 23), so a placeholder of +-WHEEL_POSITION_PLACEHOLDER rad is written and replaced
by +-inf in the Pinocchio model; the MuJoCo hinge is unlimited.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET

import numpy as np

from rwlink.errors import ModelError

from .geometry import fmt, frame_with_z_along, matrix_to_rpy, parse_origin
from .params import (
    LEGS,
    WheelParams,
    foot_link_name,
    wheel_geom_name,
    wheel_joint_name,
    wheel_link_name,
)

log = logging.getLogger(__name__)

WHEEL_POSITION_PLACEHOLDER = 1.0e6  # [rad], replaced by inf where the library allows it


def _joint_by_child(robot: ET.Element) -> dict[str, ET.Element]:
    return {j.find("child").get("link"): j for j in robot.findall("joint")}


def kfe_axis_in_foot(robot: ET.Element, leg: str) -> np.ndarray:
    """Unit KFE joint axis of ``leg`` expressed in its ``<LEG>_FOOT`` frame, shape (3,).

    Walks up from the FOOT link through fixed joints to the ``<LEG>_KFE`` joint.
    """
    by_child = _joint_by_child(robot)
    link = foot_link_name(leg)
    rot_child_in_kfe = np.eye(3)  # orientation of `link` relative to the KFE child frame
    while True:
        joint = by_child.get(link)
        if joint is None:
            raise ModelError(f"no {leg}_KFE joint above {foot_link_name(leg)}")
        if joint.get("name") == f"{leg}_KFE":
            axis = np.array([float(v) for v in joint.find("axis").get("xyz").split()])
            axis = axis / np.linalg.norm(axis)
            return rot_child_in_kfe.T @ axis
        if joint.get("type") != "fixed":
            raise ModelError(f"non-fixed joint {joint.get('name')!r} between KFE and FOOT")
        rot, _ = parse_origin(joint.find("origin"))
        rot_child_in_kfe = rot @ rot_child_in_kfe
        link = joint.find("parent").get("link")


def _foot_sphere(foot: ET.Element) -> tuple[ET.Element, np.ndarray]:
    spheres = [c for c in foot.findall("collision") if c.find("geometry/sphere") is not None]
    if len(spheres) != 1:
        raise ModelError(
            f"{foot.get('name')}: expected one foot sphere collision, got {len(spheres)}"
        )
    _, pos = parse_origin(spheres[0].find("origin"))
    return spheres[0], pos


def wheel_inertia_tensor(wheel: WheelParams, axis: np.ndarray) -> np.ndarray:
    """Solid-cylinder rotational inertia (3, 3) [kg m^2] about the centre, symmetric about ``axis``."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    aa = np.outer(a, a)
    return wheel.inertia_perp_kgm2 * (np.eye(3) - aa) + wheel.inertia_axis_kgm2 * aa


def add_wheels(robot: ET.Element, wheel: WheelParams) -> dict[str, np.ndarray]:
    """Add the wheels to the URDF ``<robot>`` in place (see module doc).

    Returns:
        {leg: unit wheel axis (3,) in the wheel link frame} (= the axis in the FOOT frame).
    """
    links = {lk.get("name"): lk for lk in robot.findall("link")}
    axes: dict[str, np.ndarray] = {}
    for leg in LEGS:
        foot = links.get(foot_link_name(leg))
        if foot is None:
            raise ModelError(f"link {foot_link_name(leg)!r} missing from the description")
        sphere, centre = _foot_sphere(foot)
        axis = kfe_axis_in_foot(robot, leg)
        foot.remove(sphere)
        log.info(
            "%s: removed foot sphere collision; wheel centre %s m in FOOT frame, axis %s",
            leg, centre, axis,
        )  # fmt: skip
        axes[leg] = axis

        joint = ET.SubElement(robot, "joint", name=wheel_joint_name(leg), type="revolute")
        ET.SubElement(joint, "parent", link=foot_link_name(leg))
        ET.SubElement(joint, "child", link=wheel_link_name(leg))
        ET.SubElement(joint, "origin", xyz=fmt(centre), rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz=fmt(axis))
        ET.SubElement(
            joint,
            "limit",
            effort=fmt(wheel.effort_limit_nm),
            velocity=fmt(wheel.velocity_limit_rad_s),
            lower=fmt(-WHEEL_POSITION_PLACEHOLDER),
            upper=fmt(WHEEL_POSITION_PLACEHOLDER),
        )
        ET.SubElement(joint, "dynamics", damping="0", friction="0")

        link = ET.SubElement(robot, "link", name=wheel_link_name(leg))
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=fmt(wheel.mass_kg))
        t = wheel_inertia_tensor(wheel, axis)
        ET.SubElement(
            inertial,
            "inertia",
            ixx=fmt(t[0, 0]), ixy=fmt(t[0, 1]), ixz=fmt(t[0, 2]),
            iyy=fmt(t[1, 1]), iyz=fmt(t[1, 2]), izz=fmt(t[2, 2]),
        )  # fmt: skip
        col = ET.SubElement(link, "collision", name=wheel_geom_name(leg))
        ET.SubElement(col, "origin", xyz="0 0 0", rpy=fmt(matrix_to_rpy(frame_with_z_along(axis))))
        geom = ET.SubElement(col, "geometry")
        ET.SubElement(geom, "cylinder", radius=fmt(wheel.radius_m), length=fmt(wheel.width_m))
    return axes
