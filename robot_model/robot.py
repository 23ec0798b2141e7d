"""The robot description record and the Pinocchio model (the public entry points).

Pipeline (one source feeds both libraries)::

    installed ANYmal C URDF --parse--> XML --fix_inertias--> --add_wheels--> wheeled URDF string
        wheeled URDF string --pin.buildModelFromXML + reorder--> Pinocchio model

The plant's MuJoCo model is generated from this Pinocchio model and the same URDF by
``robot_sim.description`` (the MJCF builder), which this package never imports.
Everything is cached per :class:`WheelParams`; model factories return fresh copies.
"""

from __future__ import annotations

import functools
import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rwlink.errors import ModelError

from .contact import wheel_contact_from_pose
from .conventions import qpos_mj_from_pin
from .inertia_fix import InertiaFix, fix_inertias
from .params import DEFAULT_WHEEL, JOINT_NAMES, LEGS, WheelParams, wheel_site_name
from .pinocchio_model import build_pin_model, joint_axis_local
from .source import load_source_urdf
from .wheels import add_wheels

log = logging.getLogger(__name__)

# Nominal "x" stance (knees inward, "><": front knees point backwards, hind knees
# forwards): front HFE +, KFE -, hind legs mirrored, HAA = wheel = 0. KFE = -0.85 rad puts
# the wheel centres under the HFE axes in x (2.3 mm ahead; the often-quoted
# (0.6, -1.2) would put them 9 cm ahead of the HFE, 15 cm ahead of the HAA, because the
# ANYmal C shank is angled forward at KFE = 0). Base height then 0.619 m.
STAND_HFE_RAD = 0.6
STAND_KFE_RAD = -0.85


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class RobotDescription:
    """Everything the plant, estimator and controllers need to know about the robot.

    All per-joint arrays are (16,) in :data:`JOINT_NAMES` order (read-only numpy arrays).

    Attributes:
        joint_names: the 16 actuated joints, LF, RF, LH, RH x HAA, HFE, KFE, WHEEL.
        leg_names: ("LF", "RF", "LH", "RH").
        nq, nv: 23, 22 in both libraries.
        effort_limits: [N m] (80 legs from the URDF, ``wheel.effort_limit_nm`` wheels).
        velocity_limits: [rad/s] (7.5 legs from the URDF, ``wheel.velocity_limit_rad_s``).
        position_lower, position_upper: [rad] the URDF's; wheels -inf/+inf.
        wheel: the wheel parameters.
        wheel_axes_local: (4, 3) unit wheel axis of each leg in its wheel frame.
        total_mass_kg: [kg] (fixed description + 4 wheels).
        q_stand_joints: nominal standing joint configuration [rad].
        stand_base_height_m: base height [m] at which all four wheels touch z = 0 in
            ``q_stand_joints`` with the base level.
        inertia_fixes: what :func:`fix_inertias` changed on the source description.
        urdf_xml: the fixed wheeled URDF (the one source of both models).
    """

    joint_names: tuple[str, ...]
    leg_names: tuple[str, ...]
    nq: int
    nv: int
    effort_limits: np.ndarray
    velocity_limits: np.ndarray
    position_lower: np.ndarray
    position_upper: np.ndarray
    wheel: WheelParams
    wheel_axes_local: np.ndarray
    total_mass_kg: float
    q_stand_joints: np.ndarray
    stand_base_height_m: float
    inertia_fixes: tuple[InertiaFix, ...]
    urdf_xml: str

    def q_stand_pin(self) -> np.ndarray:
        """Pinocchio configuration (23,) of the nominal stance: base level at stand height."""
        q = np.zeros(self.nq)
        q[2] = self.stand_base_height_m
        q[6] = 1.0
        q[7:] = self.q_stand_joints
        return q

    def qpos_stand_mj(self) -> np.ndarray:
        """MuJoCo qpos (23,) of the nominal stance."""
        return qpos_mj_from_pin(self.q_stand_pin())


@dataclass(frozen=True)
class _Built:
    urdf_xml: str
    fixes: tuple[InertiaFix, ...]
    pin_model: pin.Model
    axes: dict


@functools.lru_cache(maxsize=8)
def _build(wheel: WheelParams) -> _Built:
    robot = load_source_urdf()
    fixes = fix_inertias(robot)
    axes = add_wheels(robot, wheel)
    urdf_xml = ET.tostring(robot, encoding="unicode")
    return _Built(urdf_xml, tuple(fixes), build_pin_model(urdf_xml), axes)


def wheeled_urdf_xml(wheel: WheelParams = DEFAULT_WHEEL) -> str:
    """The fixed, wheeled URDF (string) both models are built from."""
    return _build(wheel).urdf_xml


def pin_model(wheel: WheelParams = DEFAULT_WHEEL) -> pin.Model:
    """A fresh copy of the Pinocchio model (free-flyer root, nq 23, nv 22)."""
    return pin.Model(_build(wheel).pin_model)


def wheel_contacts_pin(
    model: pin.Model, data: pin.Data, desc: RobotDescription, normal=(0, 0, 1)
) -> np.ndarray:
    """Wheel contact points (4, 3) [m] in LEGS order from Pinocchio frame placements.

    Requires ``pin.framesForwardKinematics`` (or forwardKinematics + updateFramePlacements).
    """
    out = np.empty((len(LEGS), 3))
    for i, leg in enumerate(LEGS):
        m = data.oMf[model.getFrameId(wheel_site_name(leg))]
        out[i] = wheel_contact_from_pose(
            m.translation, m.rotation, desc.wheel_axes_local[i], desc.wheel.radius_m, normal
        )
    return out


def _stand_joints() -> np.ndarray:
    q = np.zeros(len(JOINT_NAMES))
    for i, leg in enumerate(LEGS):
        sign = 1.0 if leg.endswith("F") else -1.0  # hind legs mirrored: knees point inward
        q[4 * i + 1] = sign * STAND_HFE_RAD
        q[4 * i + 2] = sign * STAND_KFE_RAD
    return q


@functools.lru_cache(maxsize=8)
def load_description(wheel: WheelParams = DEFAULT_WHEEL) -> RobotDescription:
    """Build (once per wheel parameter set) and return the robot description record.

    Raises:
        ModelError: the source description is missing or inconsistent.
    """
    b = _build(wheel)
    model = b.pin_model
    data = model.createData()
    idx = [model.joints[model.getJointId(n)] for n in JOINT_NAMES]
    effort = np.array([model.effortLimit[j.idx_v] for j in idx])
    vel = np.array([model.velocityLimit[j.idx_v] for j in idx])
    lower = np.array([model.lowerPositionLimit[j.idx_q] for j in idx])
    upper = np.array([model.upperPositionLimit[j.idx_q] for j in idx])
    axes = np.array(
        [joint_axis_local(model.joints[model.getJointId(f"{leg}_WHEEL")]) for leg in LEGS]
    )
    q_joints = _stand_joints()

    # stand height: contact points of the level base at the origin, shifted to z = 0
    q = pin.neutral(model)
    q[7:] = q_joints
    pin.framesForwardKinematics(model, data, q)
    z = []
    for i, leg in enumerate(LEGS):
        m = data.oMf[model.getFrameId(wheel_site_name(leg))]
        z.append(wheel_contact_from_pose(m.translation, m.rotation, axes[i], wheel.radius_m)[2])
    z = np.array(z)
    if np.ptp(z) > 1e-9:
        raise ModelError(f"stance is not symmetric: wheel bottoms at z = {z} (base at 0)")
    height = -float(np.mean(z))

    desc = RobotDescription(
        joint_names=JOINT_NAMES,
        leg_names=LEGS,
        nq=model.nq,
        nv=model.nv,
        effort_limits=_ro(effort),
        velocity_limits=_ro(vel),
        position_lower=_ro(lower),
        position_upper=_ro(upper),
        wheel=wheel,
        wheel_axes_local=_ro(axes),
        total_mass_kg=float(pin.computeTotalMass(model)),
        q_stand_joints=_ro(q_joints),
        stand_base_height_m=height,
        inertia_fixes=b.fixes,
        urdf_xml=b.urdf_xml,
    )
    log.info(
        "robot description: mass %.3f kg, stand height %.4f m, %d inertia fixes",
        desc.total_mass_kg, height, len(b.fixes),
    )  # fmt: skip
    return desc
