"""The state estimator: one :meth:`StateEstimator.step` per 2.5 ms tick.

Composes the error-state EKF (:mod:`.ekf`), the leg kinematics and dynamics terms
(:mod:`.kinematics`), the momentum observer and per-leg contact forces
(:mod:`.momentum_observer`), contact detection (:mod:`.contact`) and the terrain plane
(:mod:`.terrain_plane`). Pure library: time comes in with the inputs, no wall clock, no
middleware, and never ground truth.

Per tick:
 1. validate the IMU sample (None, wrong shape or non-finite -> rejected and counted;
    the propagation then holds the last accepted sample) and the joint readings;
 2. kinematics and dynamics terms at the current estimate (one Pinocchio pass);
 3. momentum observer -> contact forces -> contact flags (hysteresis);
 4. EKF prediction with the rolling velocities of the legs in contact;
 5. touch-down legs: contact point re-initialized at its kinematic position;
 6. EKF update with the kinematic base->contact vectors of the legs in contact;
 7. terrain plane through recent contact points; control frame. While the wheels
    straddle a step the wheels' contact model keeps the plane from before it
    (:class:`.terrain_plane.StepCrossing`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_model import so3
from robot_model.robot import RobotDescription, load_description, pin_model

from .contact import ContactDetector, SlipDetector
from .ekf import (
    BA_,
    BG_,
    DIM,
    P_,
    TH_,
    V_,
    ErrorStateEkf,
    NominalState,
    _kinematic_jacobian_world,
)
from .kinematics import KinematicsResult, LegKinematics
from .momentum_observer import MomentumObserver, leg_contact_forces
from .params import EstimatorParams
from .terrain_plane import (
    Plane,
    StepCrossing,
    TerrainPlaneEstimator,
    control_frame,
    fit_plane,
)

N_JOINTS = 16
_EYE3 = np.eye(3)
_LEG_JOINTS = np.array([j for j in range(N_JOINTS) if j % 4 != 3])  # HAA, HFE, KFE
_ALL_LEGS = np.arange(4)
_ALL_USED = np.ones(4, dtype=bool)
_ALL_USED.setflags(write=False)
# Flat positions in a (27, 27) matrix of the diagonal of the velocity block and of the
# four 3x3 contact blocks (row-major, leg by leg): written without per-block slicing.
_V_DIAG = np.array([3, 4, 5]) * (DIM + 1)
_CONTACT_BLOCKS = np.array([(15 + 3 * i + r) * DIM + 15 + 3 * i + c
                            for i in range(4) for r in range(3) for c in range(3)])


@dataclass(frozen=True)
class EstimatorOutput:
    """The estimate after one tick (arrays are fresh copies).

    time_s: sim time of the inputs [s].
    base_pos_m: (3,) W. base_quat_wxyz: (4,) body -> world. base_linvel_mps: (3,) W.
    base_angvel_radps: (3,) base frame (gyro minus estimated bias).
    accel_bias_mps2, gyro_bias_radps: (3,) IMU frame.
    covariance: (27, 27) error-state covariance (order: p, v, theta (world, left),
        b_a, b_g, c_LF, c_RF, c_LH, c_RH), symmetric.
    contact: (4,) bool (momentum observer). slipping: (4,) bool, legs in contact whose
        wheel slips (not used by the filter meanwhile).
    contact_force_n: (4, 3) W, the ground's force on each wheel.
    contact_points_m: (4, 3) W: the filter's contact points for legs it uses, the
        kinematic ones for legs in the air or slipping.
    terrain_normal: (3,) W unit. terrain_height_m: plane height under the base [m].
    control_frame_rot: (3, 3) control frame C in W (columns x, y, z; thesis 3.3.2).
    control_frame_origin_m: (3,) footprint centre projected onto the plane.
    rejected_imu_samples, rejected_joint_samples: counters since initialization.
    step_normal: (3,) W unit or None: while the wheels straddle a step the plane's
        normal tilts (~15 deg over a 0.20 m step); the normal from before the step, that
        the filter's contact model holds then (:class:`.terrain_plane.StepCrossing`).
    """

    time_s: float
    base_pos_m: np.ndarray
    base_quat_wxyz: np.ndarray
    base_linvel_mps: np.ndarray
    base_angvel_radps: np.ndarray
    accel_bias_mps2: np.ndarray
    gyro_bias_radps: np.ndarray
    covariance: np.ndarray
    contact: np.ndarray
    slipping: np.ndarray
    contact_force_n: np.ndarray
    contact_points_m: np.ndarray
    terrain_normal: np.ndarray
    terrain_height_m: float
    control_frame_rot: np.ndarray
    control_frame_origin_m: np.ndarray
    rejected_imu_samples: int
    rejected_joint_samples: int
    step_normal: np.ndarray | None = None


def level_from_accel(accel: np.ndarray | None, yaw_rad: float = 0.0) -> np.ndarray:
    """Base orientation R_WB (3, 3) at rest from the accelerometer (3,) [m/s^2]: at rest
    the specific force points along body-frame "up"; yaw (unobservable) is given.
    ``accel`` None or degenerate: level."""
    a = None if accel is None else np.asarray(accel, dtype=float)
    if a is None or a.shape != (3,) or not np.isfinite(a).all() or np.linalg.norm(a) < 1.0:
        return so3.rot_z(yaw_rad)
    u = a / np.linalg.norm(a)
    roll = math.atan2(u[1], u[2])
    pitch = math.atan2(-u[0], math.hypot(u[1], u[2]))
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return so3.rot_z(yaw_rad) @ Ry @ Rx


def rest_pose_state(contact_B: np.ndarray, R: np.ndarray, position_xy: tuple[float, float],
                    ground_height_m: float) -> NominalState:
    """Nominal state of a robot standing at rest (pure).

    Args:
        contact_B: (4, 3) kinematic base->contact vectors [m], base frame.
        R: (3, 3) base orientation.
        position_xy: base (x, y) [m] W.
        ground_height_m: terrain height [m] the wheels stand on (their mean height).
    """
    rel_W = contact_B @ R.T
    p = np.array([position_xy[0], position_xy[1], ground_height_m - rel_W[:, 2].mean()])
    return NominalState(p, np.zeros(3), R, np.zeros(3), np.zeros(3), p + rel_W)


class StateEstimator:
    """EKF state estimator of the wheeled ANYmal (module doc).

    Args:
        params: tuning (default: :meth:`EstimatorParams.from_imu` with the default IMU).
        desc: robot description (default: :func:`load_description`).
    """

    def __init__(self, params: EstimatorParams | None = None,
                 desc: RobotDescription | None = None) -> None:
        self.params = params or EstimatorParams.from_imu()
        self.desc = desc or load_description()
        self.kin = LegKinematics(self.desc, pin_model(self.desc.wheel))
        self.gravity_W = np.array([0.0, 0.0, -self.params.gravity_mps2])
        self._minus_g = -self.params.gravity_mps2  # R^T g_W = -g R[2] (g_W along -z)
        self.ekf: ErrorStateEkf | None = None
        n = self.params.noise
        q = np.zeros(DIM)
        q[P_] = n.position_noise ** 2
        q[V_] = n.accel_noise ** 2
        q[TH_] = n.gyro_noise ** 2
        q[BA_] = n.accel_bias_walk ** 2
        q[BG_] = n.gyro_bias_walk ** 2
        self._q_rate = np.diag(q)  # process noise per second, contact blocks excluded
        self._noise_cache: dict[float, tuple] = {}

    # ------------------------------------------------------------------ initialization
    def initialize(self, q_joints: np.ndarray, accel: np.ndarray | None = None,
                   position_xy: tuple[float, float] = (0.0, 0.0), yaw_rad: float = 0.0,
                   ground_height_m: float = 0.0, time_s: float = 0.0) -> EstimatorOutput:
        """(Re)start from a standing rest pose: level from the accelerometer, base at the
        kinematic height above the wheels, all legs in contact, biases zero.

        Args:
            q_joints: (16,) joint positions [rad].
            accel: (3,) accelerometer sample [m/s^2] (None: assume level).
            position_xy: base (x, y) [m]; yaw_rad: heading [rad]; ground_height_m: [m].
            time_s: sim time [s].
        """
        p = self.params
        q = np.asarray(q_joints, dtype=float)
        if q.shape != (N_JOINTS,) or not np.isfinite(q).all():
            raise ValueError(f"q_joints must be finite with shape (16,), got {q!r}")
        R = level_from_accel(accel, yaw_rad)
        up_B = R.T @ np.array([0.0, 0.0, 1.0])
        kin = self.kin.compute(q, np.zeros(22), -p.gravity_mps2 * up_B, up_B)
        x0 = rest_pose_state(kin.contact_B, R, position_xy, ground_height_m)
        s = p.initial
        diag = np.concatenate([
            np.full(3, s.position_m ** 2), np.full(3, s.velocity_mps ** 2),
            [s.tilt_rad ** 2, s.tilt_rad ** 2, s.yaw_rad ** 2],
            np.full(3, s.accel_bias_mps2 ** 2), np.full(3, s.gyro_bias_radps ** 2),
            np.full(12, s.contact_m ** 2)])
        self.ekf = ErrorStateEkf(x0, np.diag(diag))
        self.observer = MomentumObserver(p.momentum.gain_1ps)
        self.detector = ContactDetector(p.contact, np.ones(4, dtype=bool))
        self.slip = SlipDetector(p.slip)
        self._used = [True] * 4  # the legs the filter used at the last tick
        plane = fit_plane(x0.c, 1e-3) or Plane(np.array([0.0, 0.0, 1.0]), ground_height_m)
        self.terrain = TerrainPlaneEstimator(p.terrain, plane)
        self.terrain.reset(x0.c, plane)
        self._steps = StepCrossing(p.terrain)
        self._last_imu: tuple[np.ndarray, np.ndarray] | None = None
        self._forces_W = np.zeros((4, 3))
        self._forces_W[:, 2] = self.desc.total_mass_kg * p.gravity_mps2 / 4.0
        self._contact_pts = x0.c.copy()
        self._omega_B = np.zeros(3)
        self.rejected_imu = 0
        self._ticks = 0
        self.rejected_joints = 0
        self._q_last = q.copy()
        self._dq_last = np.zeros(N_JOINTS)
        self._tau_last = np.zeros(N_JOINTS)
        return self._output(time_s)

    # ------------------------------------------------------------------ one tick
    def step(self, time_s: float, dt_s: float, accel: np.ndarray | None,
             gyro: np.ndarray | None, q: np.ndarray, dq: np.ndarray,
             tau: np.ndarray) -> EstimatorOutput:
        """One tick.

        Args:
            time_s: sim time of the samples [s]; dt_s: time since the previous tick [s].
            accel: (3,) specific force [m/s^2], IMU frame, or None (dropped).
            gyro: (3,) angular rate [rad/s], IMU frame, or None (dropped).
            q, dq, tau: (16,) joint positions [rad], rates [rad/s], drive torques [N m].

        Returns:
            the estimate after this tick.
        """
        if self.ekf is None:
            raise RuntimeError("call initialize() before step()")
        dt = float(dt_s)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
        dt = min(dt, self.params.max_dt_s)
        imu = self._accept_imu(accel, gyro)
        (qj, dqj, tauj), joints_fresh = self._accept_joints(q, dq, tau)
        kin, v_pin, n_W, n_B = self._leg_kinematics(imu, qj, dqj)
        flags = self._contact_flags(kin, v_pin, tauj, n_W, dt)
        self._detect_steps(time_s, dt, flags, kin)
        used_l, touchdown = self._legs_used(kin, flags, n_B)
        all_used = all(used_l)
        used = _ALL_USED if all_used else np.array(used_l, dtype=bool)
        update = joints_fresh and any(used_l)
        if imu is not None:
            self._predict(imu, kin, used, all_used, dqj, dt, symmetrize=not update)
        if any(touchdown):
            self._reset_touchdowns(touchdown, kin)
        if update:
            self._kinematic_update(kin, used, all_used)
        self._track_contact_points(kin, used, all_used)
        return self._output(time_s)

    # ------------------------------------------------------------------ the tick's steps
    def _accept_imu(self, accel: np.ndarray | None,
                    gyro: np.ndarray | None) -> tuple[np.ndarray, np.ndarray] | None:
        """The IMU sample (accel, gyro) if valid, else the last accepted one held (None
        before the first)."""
        imu = _valid_imu(accel, gyro)
        if imu is None:
            self.rejected_imu += 1
            return self._last_imu  # zero-order hold of the last accepted sample
        self._last_imu = imu
        return imu

    def _accept_joints(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray
                       ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], bool]:
        """The joint sample (q, dq, tau) if valid, else the last accepted one held; and
        whether it is fresh (a held sample feeds no kinematic update)."""
        joints = _valid_joints(q, dq, tau)
        if joints is None:
            self.rejected_joints += 1
            return (self._q_last, self._dq_last, self._tau_last), False
        self._q_last, self._dq_last, self._tau_last = joints
        return joints, True

    def _leg_kinematics(self, imu: tuple[np.ndarray, np.ndarray] | None, qj: np.ndarray,
                        dqj: np.ndarray
                        ) -> tuple[KinematicsResult, np.ndarray, np.ndarray, np.ndarray]:
        """The legs' kinematics and dynamics at the predicted state: ``(kin, v_pin, n_W,
        n_B)`` with the generalized velocity (22,) and the ground normal (3,) in W and B
        (the step detector's while it holds one, else the terrain plane's)."""
        x = self.ekf.x
        R = x.R
        omega_B = (imu[1] - x.b_g) if imu is not None else self._omega_B
        self._omega_B = omega_B
        n_W = self._steps.normal if self._steps.normal is not None else self.terrain.plane.normal
        n_B = n_W @ R  # R^T n_W
        v_pin = np.concatenate([x.v @ R, omega_B, dqj])
        kin = self.kin.compute(qj, v_pin, self._minus_g * R[2], n_B)  # R^T g_W
        return kin, v_pin, n_W, n_B

    def _contact_flags(self, kin: KinematicsResult, v_pin: np.ndarray, tauj: np.ndarray,
                       n_W: np.ndarray, dt: float) -> list[bool]:
        """Contact forces (W) from the momentum observer and the contact flags (4 bools)
        from their normal parts."""
        residual = self.observer.step(kin.M, kin.nle, v_pin, tauj, dt)
        # tau_ext = J^T f_ext with f_ext the ground's force on the robot.
        f_W = leg_contact_forces(residual, kin.contact_jac_B) @ self.ekf.x.R.T
        self._forces_W = f_W
        if self._ticks * dt < self.params.momentum.settle_s:
            fn = [math.nan] * 4  # observer still converging: keep the flags
        else:
            fn = (f_W @ n_W).tolist()
        self._ticks += 1
        return self.detector.update_list(fn)

    def _detect_steps(self, time_s: float, dt: float, flags: list[bool],
                      kin: KinematicsResult) -> None:
        """The step detector's tick, with the kinematic contact points at the predicted
        state (taken only at a landing)."""
        x = self.ekf.x
        self._steps.update(time_s, dt, flags, lambda: x.p + kin.contact_B @ x.R.T,
                           self.terrain.plane)

    def _legs_used(self, kin: KinematicsResult, flags: list[bool],
                   n_B: np.ndarray) -> tuple[list[bool], list[bool]]:
        """The legs the filter uses this tick (4 bools: in contact and not slipping) and
        those that start to be used (touch-downs).

        A slipping wheel's contact point does not follow the rolling model: the filter
        treats it like a leg in the air until it rolls again (then re-initializes it).
        Only the tangential part is slip: a wheel on the ground cannot move along the
        normal, so the normal part of J_c v is the estimate's own (mostly vertical base
        velocity) error, common to all legs; counting it would drop every leg at once."""
        slipping = self.slip.update_list(_tangential_speeds(kin.contact_vel_B, n_B), flags)
        used_l = [f and not s for f, s in zip(flags, slipping, strict=True)]
        touchdown = [u and not was for u, was in zip(used_l, self._used, strict=True)]
        self._used = used_l
        return used_l, touchdown

    def _predict(self, imu: tuple[np.ndarray, np.ndarray], kin: KinematicsResult, used: np.ndarray,
                 all_used: bool, dqj: np.ndarray, dt: float, symmetrize: bool) -> None:
        """The EKF prediction over dt with the IMU sample and the used legs' rolling."""
        R = self.ekf.x.R
        # The rolling velocities at the rate estimate and their derivative in it (the
        # filter propagates the contact points with gyro - b_g, ekf module doc).
        if all_used:  # the common case: no masking needed
            gmap, u_B = kin.rolling_gyro_map_B, kin.rolling_vel_B
        else:
            gmap = np.where(used[:, None, None], kin.rolling_gyro_map_B, 0.0)
            u_B = np.where(used[:, None], kin.rolling_vel_B, 0.0)
        Q = self._process_noise(dt, used, kin.rolling_dir_B @ R.T, dqj, all_used)
        self.ekf.predict(imu[0], imu[1], u_B, dt, self.gravity_W, Q, gmap,
                         symmetrize=symmetrize)

    def _reset_touchdowns(self, touchdown: list[bool], kin: KinematicsResult) -> None:
        """A touch-down's contact point restarts at its kinematic position."""
        x = self.ekf.x
        kin_W = x.p + kin.contact_B @ x.R.T
        for i in np.flatnonzero(touchdown).tolist():
            self.ekf.reset_contact(i, kin_W[i], self.params.noise.touchdown_std_m)

    def _kinematic_update(self, kin: KinematicsResult, used: np.ndarray, all_used: bool) -> None:
        """The EKF update with the kinematic positions of the used legs' contact points."""
        x = self.ekf.x
        legs = _ALL_LEGS if all_used else np.flatnonzero(used)
        if all_used:  # no gather needed
            w, s_kin = x.c - x.p, kin.contact_B
        else:
            w, s_kin = x.c[legs] - x.p, kin.contact_B[legs]
        # measured - predicted R^T (c_i - p), rotated into W with its Jacobian (the
        # same update for the isotropic noise r I, one product fewer).
        res = (s_kin @ x.R.T - w).ravel()
        H = _kinematic_jacobian_world(w, legs)
        self.ekf.update(res, H, self.params.noise.kinematics_std_m ** 2)  # R = r I

    def _track_contact_points(self, kin: KinematicsResult, used: np.ndarray,
                              all_used: bool) -> None:
        """The contact points of the output (the filter's for the used legs, kinematic for
        the others) and the terrain plane through the filter's."""
        x = self.ekf.x
        if all_used:
            self._contact_pts = x.c
        else:
            kin_W = x.p + kin.contact_B @ x.R.T
            self._contact_pts = np.where(used[:, None], x.c, kin_W)
        self.terrain.update(x.c, used)

    # ------------------------------------------------------------------ helpers
    def _process_noise(self, dt: float, flags: np.ndarray, roll_dir_W: np.ndarray,
                       dq: np.ndarray, all_used: bool = False) -> np.ndarray:
        """Discrete process noise Q (27, 27) over dt [s]: flags (4,) bool, the legs the
        filter uses (``all_used``: all of them), their rolling directions (4, 3) W, the
        joint rates dq (16,) [rad/s]."""
        n = self.params.noise
        Q_base, lat_eye, swing_eye, extra = self._noise_terms(dt)
        Q = Q_base.copy()
        Qf = Q.reshape(-1)  # a view, for the flat positions _V_DIAG, _CONTACT_BLOCKS
        # Specific-force error that grows with leg motion (EkfNoise.accel_motion_noise).
        if n.accel_motion_noise > 0.0:  # (zero by default: skip the joint rates)
            dq_legs = dq[_LEG_JOINTS]
            rate2 = float(dq_legs @ dq_legs)
            Qf[_V_DIAG] += n.accel_motion_noise ** 2 * rate2 * dt
        blocks = roll_dir_W[:, :, None] * (extra * roll_dir_W)[:, None, :]
        blocks += lat_eye
        if not all_used:
            blocks = np.where(flags[:, None, None], blocks, swing_eye)
        Qf[_CONTACT_BLOCKS] = blocks.reshape(-1)
        return Q

    def _noise_terms(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The parts of :meth:`_process_noise` that depend on dt [s] only (cached: dt is
        the same every tick): the base and bias part of Q (27, 27), the contact blocks'
        lateral part and a swinging leg's block (3, 3), the rolling direction's extra
        variance."""
        terms = self._noise_cache.get(dt)
        if terms is None:
            n = self.params.noise
            if len(self._noise_cache) > 64:
                self._noise_cache.clear()
            terms = self._noise_cache[dt] = (
                self._q_rate * dt, n.contact_slip_lateral ** 2 * dt * _EYE3,
                n.contact_swing ** 2 * dt * _EYE3,
                (n.contact_slip_rolling ** 2 - n.contact_slip_lateral ** 2) * dt)
            for a in terms[:3]:
                a.setflags(write=False)
        return terms

    def _output(self, time_s: float) -> EstimatorOutput:
        x = self.ekf.x
        plane = self.terrain.plane
        pts = self._contact_pts
        # Footprint centre projected onto the plane, and the plane's height under the base:
        # Python floats (3-vectors: numpy's per-call cost would be most of the time).
        (ax, ay, az), (bx, by, bz), (cx, cy, cz), (dx, dy, dz) = pts.tolist()
        mx, my, mz = (ax + bx + cx + dx) / 4.0, (ay + by + cy + dy) / 4.0, (az + bz + cz + dz) / 4.0
        nx, ny, nz = plane.normal.tolist()
        h = nx * mx + ny * my + nz * mz - plane.offset
        px, py, _ = x.p.tolist()
        return EstimatorOutput(
            time_s=float(time_s), base_pos_m=x.p.copy(),
            base_quat_wxyz=so3.quat_wxyz_from_rot(x.R), base_linvel_mps=x.v.copy(),
            base_angvel_radps=self._omega_B.copy(), accel_bias_mps2=x.b_a.copy(),
            gyro_bias_radps=x.b_g.copy(), covariance=self.ekf.P.copy(),
            contact=self.detector.flags.copy(), slipping=self.slip.flags.copy(),
            contact_force_n=self._forces_W.copy(), contact_points_m=pts.copy(),
            terrain_normal=plane.normal.copy(),
            terrain_height_m=(plane.offset - nx * px - ny * py) / nz,
            control_frame_rot=control_frame(plane.normal, x.R),
            control_frame_origin_m=np.array([mx - h * nx, my - h * ny, mz - h * nz]),
            rejected_imu_samples=self.rejected_imu, rejected_joint_samples=self.rejected_joints,
            step_normal=None if self._steps.normal is None else self._steps.normal.copy())


def _tangential_speeds(vel: np.ndarray, normal: np.ndarray) -> list[float]:
    """Norms (k,) of the rows of vel (k, 3) without their component along the unit normal
    (3,), in Python floats (four 3-vectors: numpy's per-call cost would be most of the
    time)."""
    nx, ny, nz = normal.tolist()
    out = []
    for vx, vy, vz in vel.tolist():
        vn = vx * nx + vy * ny + vz * nz
        tx, ty, tz = vx - vn * nx, vy - vn * ny, vz - vn * nz
        out.append(math.sqrt(tx * tx + ty * ty + tz * tz))
    return out


def _finite(a: np.ndarray) -> bool:
    # A finite sum proves every element finite (NaN and inf propagate); only an
    # overflowing sum needs the elementwise check. Summed as Python floats: ~3x cheaper
    # than ndarray.sum() and ~5x than isfinite().all() at these sizes.
    return math.isfinite(sum(a.tolist())) or bool(np.isfinite(a).all())


def _valid_imu(accel, gyro) -> tuple[np.ndarray, np.ndarray] | None:
    if accel is None or gyro is None:
        return None
    a = np.asarray(accel, dtype=float)
    g = np.asarray(gyro, dtype=float)
    if a.shape != (3,) or g.shape != (3,) or not (_finite(a) and _finite(g)):
        return None
    return a, g


def _valid_joints(q, dq, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    arrs = q, dq, tau = (np.asarray(q, dtype=float), np.asarray(dq, dtype=float),
                         np.asarray(tau, dtype=float))
    if q.shape != (N_JOINTS,) or dq.shape != (N_JOINTS,) or tau.shape != (N_JOINTS,):
        return None
    # One finite sum for the three (see _finite); elementwise only if it is not.
    if not (math.isfinite(sum(q.tolist()) + sum(dq.tolist()) + sum(tau.tolist()))
            or all(bool(np.isfinite(a).all()) for a in arrs)):
        return None
    return arrs
