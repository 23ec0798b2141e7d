"""The plant's MuJoCo model of the robot, generated from the Pinocchio description.

Pipeline::

    robot_model: wheeled URDF string --> Pinocchio model
    Pinocchio model + the URDF's primitive collisions --mjcf_from_pin--> MJCF --> MjSpec --> MjModel

Cached per :class:`~robot_model.params.WheelParams`; model factories return fresh objects.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from robot_model import DEFAULT_WHEEL, LEGS, WheelParams, wheel_contact_from_pose, wheel_site_name
from robot_model.robot import RobotDescription, pin_model, wheeled_urdf_xml

from .mjcf import (
    DEFAULT_TIMESTEP_S,
    Collision,
    compile_mjspec,
    mjcf_from_pin,
    mjspec_from_xml,
    urdf_collisions,
)


@functools.lru_cache(maxsize=8)
def _urdf_parts(wheel: WheelParams) -> tuple[dict[str, str], tuple[Collision, ...]]:
    """{joint name: URDF child link} and the primitive collisions of the wheeled URDF."""
    robot = ET.fromstring(wheeled_urdf_xml(wheel))
    child = {j.get("name"): j.find("child").get("link") for j in robot.findall("joint")}
    return child, tuple(urdf_collisions(robot))


def mjcf_xml(
    wheel: WheelParams = DEFAULT_WHEEL,
    timestep_s: float = DEFAULT_TIMESTEP_S,
    imu_sensors: bool = True,
) -> str:
    """The generated MJCF (robot only, no ground) as an XML string."""
    child, collisions = _urdf_parts(wheel)
    return mjcf_from_pin(
        pin_model(wheel), child, list(collisions), timestep_s=timestep_s, imu_sensors=imu_sensors,
    )  # fmt: skip


def build_mjspec(
    wheel: WheelParams = DEFAULT_WHEEL,
    timestep_s: float = DEFAULT_TIMESTEP_S,
    imu_sensors: bool = True,
) -> mujoco.MjSpec:
    """Editable MuJoCo spec of the robot, no ground: the plant adds terrain (and more sensors).

    Args:
        wheel: wheel parameters.
        timestep_s: MuJoCo timestep [s].
        imu_sensors: include ``imu_acc`` (accelerometer) and ``imu_gyro`` on site ``imu``.
    """
    return mjspec_from_xml(mjcf_xml(wheel, timestep_s, imu_sensors))


def mj_model(
    wheel: WheelParams = DEFAULT_WHEEL,
    timestep_s: float = DEFAULT_TIMESTEP_S,
    imu_sensors: bool = True,
) -> mujoco.MjModel:
    """Compiled MuJoCo model of the robot alone (no ground), a fresh object per call."""
    return compile_mjspec(build_mjspec(wheel, timestep_s, imu_sensors))


def wheel_contacts_mj(
    model: mujoco.MjModel, data: mujoco.MjData, desc: RobotDescription, normal=(0, 0, 1)
) -> np.ndarray:
    """Wheel contact points (4, 3) [m] in LEGS order from MuJoCo sites (after mj_kinematics)."""
    out = np.empty((len(LEGS), 3))
    for i, leg in enumerate(LEGS):
        s = data.site(wheel_site_name(leg))
        out[i] = wheel_contact_from_pose(
            s.xpos, s.xmat.reshape(3, 3), desc.wheel_axes_local[i], desc.wheel.radius_m, normal
        )
    return out
