"""Frozen parameter records of the whole-body controller (gains, limits, weights).

All gains act on task-space errors and give accelerations: ``kp`` [1/s^2], ``kd`` [1/s].
Joint gains of the command sent to the drives are in N m/rad and N m s/rad.
"""

from __future__ import annotations

from dataclasses import dataclass

from rwlink.config import positive_fields
from rwlink.errors import ConfigError


@dataclass(frozen=True)
class TaskGains:
    """PD gains of the operational-space tasks (accelerations from errors).

    base_*: base position [m] / orientation [rad] errors in world, priority 2.
    swing_*: wheel-centre tracking of swing legs (eq 3.11), priority 2.
    swing_wheel_kd: swing-wheel rotation damping (eq 3.12) [1/s], priority 2.
    ground_*: leg-fixed contact point tracking along the rolling direction (eq 3.13),
        priority 3. Stiff enough that a wheel stopped by an unseen 3 cm bump is pushed
        over by its leg rather than left behind by the base (measured: with kp 25 the
        front contact point lagged 0.2-0.44 m and the knee flipped; kp 400 / kd 40 ran
        the bumps on three seeds, with the knee guard).
    max_pos_error_m, max_rot_error_rad: PD errors are saturated at these values so a
        plan that ran away from the robot gives a bounded acceleration demand.
    """

    base_kp_lin: float = 60.0
    base_kd_lin: float = 16.0
    base_kp_ang: float = 100.0
    base_kd_ang: float = 20.0
    swing_kp: float = 200.0
    swing_kd: float = 28.0
    swing_wheel_kd: float = 5.0
    ground_kp: float = 400.0
    ground_kd: float = 40.0
    max_pos_error_m: float = 0.15
    max_rot_error_rad: float = 0.3

    def __post_init__(self) -> None:
        positive_fields(self, *self.__dict__, allow_zero=True)


@dataclass(frozen=True)
class JointGains:
    """Low joint PD gains sent with the feed-forward torque (the WBC torque does the work).

    The wheels get no position gain: a wheel angle target is meaningless while rolling.
    """

    kp_leg_nm_per_rad: float = 15.0
    kd_leg_nms_per_rad: float = 0.8
    kp_wheel_nm_per_rad: float = 0.0
    kd_wheel_nms_per_rad: float = 0.3

    def __post_init__(self) -> None:
        positive_fields(self, *self.__dict__, allow_zero=True)


@dataclass(frozen=True)
class WbcParams:
    """Whole-body controller parameters.

    Attributes:
        dt_s: control period [s] (integrates the joint targets sent with the torque).
        friction_mu: friction coefficient of the pyramid; its faces touch the cone of
            the same mu, its edges lie outside it (by sqrt 2): pick a conservative
            value (the plant's ground has 1.0).
        min_normal_force_n: lower bound of every contact's normal force [N].
        torque_margin: fraction of each drive's effort limit the WBC may command.
        force_weight: weight of the contact-force minimisation relative to the
            ground-leg tracking at priority 3 (small: it only picks internal forces).
        ground_weight: weight of the ground-leg rolling-direction tracking.
        fast_path: first solve the cascade without inequalities (closed-form
            null-space least squares) and accept it when it meets every inequality;
            this is exact (see :mod:`controller.wbc.hierarchy`). False: always QPs.
        rank_tol: relative singular-value threshold of the null-space bases.
        knee_min_bend_rad, knee_horizon_s: priority-1 knee guard (0 disables): each knee
            stays bent by at least this angle [rad], predicted knee_horizon_s [s] ahead
            (see :func:`controller.wbc.tasks.knee_bend`).
        joint_speed_max_radps, joint_speed_horizon_s: priority-1 leg-joint speed limit
            (0 disables), predicted joint_speed_horizon_s [s] ahead (see
            :func:`controller.wbc.tasks.joint_speed_limits`): 6.5 rad/s, where the
            drives' torque starts to fade (actuator_emulator SeaDriveParams: limit
            7.5 rad/s, band 1.0 rad/s).
        gains, joint_gains: see :class:`TaskGains`, :class:`JointGains`.
    """

    dt_s: float = 0.0025
    friction_mu: float = 0.6
    min_normal_force_n: float = 0.0
    torque_margin: float = 1.0
    force_weight: float = 1e-3
    ground_weight: float = 1.0
    fast_path: bool = True
    rank_tol: float = 1e-9
    knee_min_bend_rad: float = 0.26  # ~15 deg
    knee_horizon_s: float = 0.05
    joint_speed_max_radps: float = 6.5
    joint_speed_horizon_s: float = 0.01
    gains: TaskGains = TaskGains()
    joint_gains: JointGains = JointGains()

    def __post_init__(self) -> None:
        positive_fields(self, "dt_s", "friction_mu", "force_weight", "ground_weight", "rank_tol",
                        "knee_horizon_s", "joint_speed_horizon_s")
        positive_fields(self, "min_normal_force_n", "knee_min_bend_rad", "joint_speed_max_radps",
                        allow_zero=True)
        if not 0.0 < self.torque_margin <= 1.0:
            raise ConfigError(f"WbcParams.torque_margin={self.torque_margin} must be in (0, 1]")
