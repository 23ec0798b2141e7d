"""Fixed parameters of the wheeled ANYmal: names, orderings, wheel parameters.

Joint order everywhere (Pinocchio ``q[7:]``/``v[6:]``, MuJoCo ``qpos[7:]``/``qvel[6:]``,
actuators, every per-joint array of :class:`RobotDescription`):
legs LF, RF, LH, RH; within a leg HAA, HFE, KFE, WHEEL (16 actuated joints).
"""

from __future__ import annotations

from dataclasses import dataclass

from rwlink.config import positive_fields
from rwlink.errors import ConfigError

LEGS: tuple[str, ...] = ("LF", "RF", "LH", "RH")
LEG_JOINTS: tuple[str, ...] = ("HAA", "HFE", "KFE", "WHEEL")
JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEGS for j in LEG_JOINTS)
N_JOINTS = len(JOINT_NAMES)  # 16

BASE_LINK = "base"
ROOT_JOINT_PIN = "root_joint"  # Pinocchio's free-flyer joint name
ROOT_JOINT_MJ = "root"  # MuJoCo freejoint name
IMU_SITE = "imu"


def wheel_joint_name(leg: str) -> str:
    """Name of the wheel's revolute joint, e.g. ``"LF_WHEEL"``."""
    return f"{leg}_WHEEL"


def wheel_link_name(leg: str) -> str:
    """Name of the wheel link / MuJoCo body / Pinocchio body frame, e.g. ``"LF_WHEEL_L"``."""
    return f"{leg}_WHEEL_L"


def wheel_site_name(leg: str) -> str:
    """Name of the MuJoCo site (and Pinocchio frame) at the wheel centre, e.g. ``"LF_wheel_center"``."""
    return f"{leg}_wheel_center"


def wheel_geom_name(leg: str) -> str:
    """Name of the wheel's cylinder collision geom, e.g. ``"LF_wheel"``."""
    return f"{leg}_wheel"


def foot_link_name(leg: str) -> str:
    """The original description's shank-end link, e.g. ``"LF_FOOT"``."""
    return f"{leg}_FOOT"


@dataclass(frozen=True)
class WheelParams:
    """Parameters of the (non-steerable) wheel mounted at each shank end.

    The thesis describing the geared wheeled ANYmal gives no wheel radius; these are our
    documented parameters, approximately the thesis-era geared ANYmal wheel.

    Inertia: a *solid* cylinder of uniform density about its centre,
    ``I_axis = m r^2 / 2`` about the wheel axis and ``I_perp = m (3 r^2 + w^2) / 12``
    about any diameter (r = radius_m, w = width_m, m = mass_kg).

    Attributes:
        radius_m: wheel (tyre) radius [m].
        width_m: wheel width along its axis [m].
        mass_kg: wheel mass [kg] (added to the robot; the foot keeps its own mass).
        effort_limit_nm: wheel drive torque limit [N m] (the thesis' geared wheel drive).
        max_speed_mps: rolling speed the wheel must allow [m/s] at ``radius_m``.
        speed_margin: factor on ``max_speed_mps / radius_m`` giving the velocity limit [-].
    """

    radius_m: float = 0.10
    width_m: float = 0.04
    mass_kg: float = 1.0
    effort_limit_nm: float = 32.0
    max_speed_mps: float = 4.0
    speed_margin: float = 1.25

    def __post_init__(self) -> None:
        positive_fields(self, "radius_m", "width_m", "mass_kg", "effort_limit_nm", "max_speed_mps")
        if not self.speed_margin >= 1.0:
            raise ConfigError(f"WheelParams.speed_margin must be >= 1, got {self.speed_margin!r}")

    @property
    def inertia_axis_kgm2(self) -> float:
        """Moment of inertia about the wheel axis [kg m^2]: ``m r^2 / 2``."""
        return 0.5 * self.mass_kg * self.radius_m**2

    @property
    def inertia_perp_kgm2(self) -> float:
        """Moment of inertia about a diameter through the centre [kg m^2]: ``m (3r^2+w^2)/12``."""
        return self.mass_kg * (3.0 * self.radius_m**2 + self.width_m**2) / 12.0

    @property
    def velocity_limit_rad_s(self) -> float:
        """Wheel joint velocity limit [rad/s]: ``speed_margin * max_speed_mps / radius_m``
        (50 rad/s for the defaults: 4 m/s at 0.1 m is 40 rad/s, +25 %)."""
        return self.speed_margin * self.max_speed_mps / self.radius_m


DEFAULT_WHEEL = WheelParams()  # the documented default wheel
