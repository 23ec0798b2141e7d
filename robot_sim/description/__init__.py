"""The plant's MuJoCo model of the wheeled ANYmal, generated from ``robot_model``.

``robot_model`` is the one description (the fixed, wheeled URDF and its Pinocchio model);
this package writes the MJCF from it, for the plant only.

Public API: :func:`build_mjspec`, :func:`mj_model`, :func:`mjcf_xml`,
:func:`compile_mjspec`, :func:`wheel_contacts_mj`, :data:`DEFAULT_TIMESTEP_S`.

Naming: MuJoCo freejoint ``root`` (Pinocchio ``root_joint``), base body ``base``, wheel
body ``<LEG>_WHEEL_L``, wheel-centre site ``<LEG>_wheel_center``, wheel geom
``<LEG>_wheel``, IMU site ``imu`` (see ``robot_model.params``).
"""

from .mjcf import DEFAULT_TIMESTEP_S, compile_mjspec
from .mujoco_model import build_mjspec, mj_model, mjcf_xml, wheel_contacts_mj

__all__ = [
    "DEFAULT_TIMESTEP_S",
    "build_mjspec",
    "compile_mjspec",
    "mj_model",
    "mjcf_xml",
    "wheel_contacts_mj",
]
