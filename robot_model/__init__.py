"""The wheeled ANYmal as the onboard software sees it: ONE fixed, wheeled URDF and its
Pinocchio model, with the names, orderings, conventions and datasheet records every
package shares. No MuJoCo: the plant's MJCF is generated from this description by
``robot_sim.description``.

This namespace imports no Pinocchio (a mission file that names an IMU or a wheel can be
parsed without it). The Pinocchio side is :mod:`robot_model.robot`:
:func:`~robot_model.robot.load_description` -> :class:`~robot_model.robot.RobotDescription`
(cached record: joint names and order, limits, wheel parameters, mass, nominal stance and
its base height), :func:`~robot_model.robot.pin_model`,
:func:`~robot_model.robot.wheel_contacts_pin`.

Here:

* Names and orderings (``params``): :data:`LEGS`, :data:`JOINT_NAMES`, wheel joint, link,
  site and geom names; :class:`WheelParams` (radius, width, mass, inertia formula, limits).
* Conventions (``conventions``): :func:`q_pin_from_mj`, :func:`qpos_mj_from_pin`,
  :func:`v_pin_from_mj`, :func:`qvel_mj_from_pin`, :func:`T`, ...
* Rotations and quaternions: :mod:`robot_model.so3`.
* Contact: :func:`wheel_contact_point`, :func:`wheel_contact_from_pose`.
* The IMU's datasheet record: :class:`ImuParams` (``imu``).
* Source inspection: :func:`find_anymal_urdf`, :func:`load_source_urdf`,
  :func:`find_inertia_defects`, :func:`fix_inertias`, :class:`InertiaFix`.

Naming: wheel joint ``<LEG>_WHEEL``, wheel link/body ``<LEG>_WHEEL_L``, wheel-centre
site/frame ``<LEG>_wheel_center``, wheel geom ``<LEG>_wheel``, base body ``base``,
MuJoCo freejoint ``root`` (Pinocchio ``root_joint``), IMU site/frame ``imu``.
"""

from .contact import wheel_contact_from_pose, wheel_contact_point
from .conventions import (
    T,
    T_from_qpos_mj,
    q_pin_from_mj,
    qpos_mj_from_pin,
    qvel_mj_from_pin,
    tau_mj_from_pin,
    tau_pin_from_mj,
    v_pin_from_mj,
)
from .imu import ImuParams
from .inertia_fix import InertiaFix, find_inertia_defects, fix_inertias, inertia_defect
from .params import (
    DEFAULT_WHEEL,
    IMU_SITE,
    JOINT_NAMES,
    LEG_JOINTS,
    LEGS,
    N_JOINTS,
    WheelParams,
    wheel_geom_name,
    wheel_joint_name,
    wheel_link_name,
    wheel_site_name,
)
from .source import find_anymal_urdf, load_source_urdf

__all__ = [
    "DEFAULT_WHEEL",
    "IMU_SITE",
    "JOINT_NAMES",
    "LEGS",
    "LEG_JOINTS",
    "N_JOINTS",
    "ImuParams",
    "InertiaFix",
    "T",
    "T_from_qpos_mj",
    "WheelParams",
    "find_anymal_urdf",
    "find_inertia_defects",
    "fix_inertias",
    "inertia_defect",
    "load_source_urdf",
    "q_pin_from_mj",
    "qpos_mj_from_pin",
    "qvel_mj_from_pin",
    "tau_mj_from_pin",
    "tau_pin_from_mj",
    "v_pin_from_mj",
    "wheel_contact_from_pose",
    "wheel_contact_point",
    "wheel_geom_name",
    "wheel_joint_name",
    "wheel_link_name",
    "wheel_site_name",
]
