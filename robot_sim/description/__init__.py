"""Wheeled ANYmal description: ONE fixed, wheeled URDF feeding Pinocchio and MuJoCo.

Public API:

* :func:`load_description` -> :class:`RobotDescription` (cached record: joint names and
  order, limits, wheel parameters, mass, nominal stance and its base height).
* :func:`pin_model`, :func:`build_mjspec`, :func:`mj_model`, :func:`mjcf_xml`.
* :class:`WheelParams` (wheel radius, width, mass, inertia formula, limits).
* Conventions (``conventions``): :func:`q_pin_from_mj`, :func:`qpos_mj_from_pin`,
  :func:`v_pin_from_mj`, :func:`qvel_mj_from_pin`, :func:`T`.
* Contact: :func:`wheel_contact_point`, :func:`wheel_contact_from_pose`,
  :func:`wheel_contacts_pin`, :func:`wheel_contacts_mj`.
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
    rot_from_wxyz,
    tau_mj_from_pin,
    tau_pin_from_mj,
    v_pin_from_mj,
)
from .inertia_fix import InertiaFix, find_inertia_defects, fix_inertias, inertia_defect
from .mjcf import DEFAULT_TIMESTEP_S, compile_mjspec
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
from .robot import (
    RobotDescription,
    build_mjspec,
    load_description,
    mj_model,
    mjcf_xml,
    pin_model,
    wheel_contacts_mj,
    wheel_contacts_pin,
)
from .source import find_anymal_urdf, load_source_urdf

__all__ = [
    "DEFAULT_TIMESTEP_S",
    "DEFAULT_WHEEL",
    "IMU_SITE",
    "JOINT_NAMES",
    "LEGS",
    "LEG_JOINTS",
    "N_JOINTS",
    "InertiaFix",
    "RobotDescription",
    "T",
    "T_from_qpos_mj",
    "WheelParams",
    "build_mjspec",
    "compile_mjspec",
    "find_anymal_urdf",
    "find_inertia_defects",
    "fix_inertias",
    "inertia_defect",
    "load_description",
    "load_source_urdf",
    "mj_model",
    "mjcf_xml",
    "pin_model",
    "q_pin_from_mj",
    "qpos_mj_from_pin",
    "qvel_mj_from_pin",
    "rot_from_wxyz",
    "tau_mj_from_pin",
    "tau_pin_from_mj",
    "v_pin_from_mj",
    "wheel_contact_from_pose",
    "wheel_contact_point",
    "wheel_contacts_mj",
    "wheel_contacts_pin",
    "wheel_geom_name",
    "wheel_joint_name",
    "wheel_link_name",
    "wheel_site_name",
]
