"""Unit tests of the estimator parts: Jacobians by finite differences, plane fit,
hysteresis, accuracy figures, input rejection. No plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimator import EstimatorParams, StateEstimator, accuracy
from estimator.contact import ContactDetector
from estimator.ekf import (
    DIM,
    NominalState,
    kinematic_jacobian,
    kinematic_measurement,
    process_jacobian,
    propagate,
)
from estimator.kinematics import LegKinematics
from estimator.params import ContactDetectionParams, TerrainParams
from estimator.terrain_plane import (
    Plane,
    StepCrossing,
    TerrainPlaneEstimator,
    control_frame,
    fit_plane,
)
from robot_model import so3
from robot_model.robot import load_description, pin_model
from rwlink.errors import ConfigError

DESC = load_description()
G = np.array([0.0, 0.0, -9.81])


def random_state(rng: np.random.Generator) -> NominalState:
    return NominalState(rng.normal(size=3), rng.normal(size=3), so3.exp(rng.normal(size=3)),
                        0.1 * rng.normal(size=3), 0.01 * rng.normal(size=3),
                        rng.normal(size=(4, 3)))


def test_process_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(0)
    x = random_state(rng)
    acc, gyro = np.array([0.3, -0.2, 9.9]), np.array([0.4, -0.3, 0.8])
    u, dt = rng.normal(size=(4, 3)), 0.01
    gmap = 0.1 * rng.normal(size=(4, 3, 3))  # rolling velocity per unit base rate
    F = process_jacobian(x, acc, gyro, dt, u, gmap)
    f0 = propagate(x, acc, gyro, u, dt, G, gmap)
    eps = 1e-6
    F_fd = np.empty((DIM, DIM))
    for j in range(DIM):
        d = np.zeros(DIM)
        d[j] = eps
        fp = propagate(x.boxplus(d), acc, gyro, u, dt, G, gmap).boxminus(f0)
        fm = propagate(x.boxplus(-d), acc, gyro, u, dt, G, gmap).boxminus(f0)
        F_fd[:, j] = (fp - fm) / (2 * eps)
    np.testing.assert_allclose(F, F_fd, atol=1e-7)
    # The contact points' motion depends on the orientation (the base-frame rolling
    # velocity is rotated into W by R) and on the gyro bias (the wheel's absolute spin).
    assert np.abs(F[15:, 6:9]).max() > 1e-3 and np.abs(F[15:, 12:15]).max() > 1e-4


def test_predict_is_propagate_and_process_jacobian() -> None:
    """ErrorStateEkf.predict (its shared-term arithmetic, contact velocities given at the
    rate estimate) equals the model functions: propagate and F P F^T + Q."""
    from estimator.ekf import ErrorStateEkf

    rng = np.random.default_rng(9)
    x = random_state(rng)
    acc, gyro = np.array([0.3, -0.2, 9.9]), np.array([0.4, -0.3, 0.8])
    u, dt = rng.normal(size=(4, 3)), 0.01
    gmap = 0.1 * rng.normal(size=(4, 3, 3))
    A = rng.normal(size=(DIM, DIM))
    P0 = A @ A.T / DIM + 1e-3 * np.eye(DIM)
    Q = np.diag(rng.uniform(1e-6, 1e-3, DIM))
    for symmetrize in (True, False):
        ekf = ErrorStateEkf(x, P0)
        ekf.predict(acc, gyro, u + gmap @ (gyro - x.b_g), dt, G, Q, gmap, symmetrize=symmetrize)
        ref = propagate(x, acc, gyro, u, dt, G, gmap)
        np.testing.assert_allclose(ekf.x.boxminus(ref), 0.0, atol=1e-14)
        F = process_jacobian(x, acc, gyro, dt, u, gmap)
        np.testing.assert_allclose(ekf.P, F @ P0 @ F.T + Q, rtol=1e-12, atol=1e-15)
        if symmetrize:
            assert np.array_equal(ekf.P, ekf.P.T)


def test_rolling_gyro_map_is_the_derivative_in_the_base_rate(kin: LegKinematics) -> None:
    """rolling_vel_B is affine in the base angular rate with slope rolling_gyro_map_B
    (finite differences), and a pitching base rolls the wheels (the map is not zero)."""
    rng = np.random.default_rng(5)
    q = DESC.q_stand_joints + 0.05 * rng.normal(size=16)
    up = np.array([0.0, 0.0, 1.0])
    v = rng.normal(size=22)
    res = kin.compute(q, v, -9.81 * up, up)
    eps = 1e-6
    for j in range(3):
        dv = np.zeros(22)
        dv[3 + j] = eps
        fd = (kin.compute(q, v + dv, -9.81 * up, up).rolling_vel_B
              - kin.compute(q, v - dv, -9.81 * up, up).rolling_vel_B) / (2 * eps)
        np.testing.assert_allclose(fd, res.rolling_gyro_map_B[:, :, j], atol=1e-7)
    assert np.abs(res.rolling_gyro_map_B[:, 0, 1]).min() > 0.5 * DESC.wheel.radius_m


def test_kinematic_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(1)
    x = random_state(rng)
    legs = np.array([0, 2, 3])
    H = kinematic_jacobian(x, legs)
    eps = 1e-6
    H_fd = np.empty_like(H)
    for j in range(DIM):
        d = np.zeros(DIM)
        d[j] = eps
        hp = kinematic_measurement(x.boxplus(d))[legs].ravel()
        hm = kinematic_measurement(x.boxplus(-d))[legs].ravel()
        H_fd[:, j] = (hp - hm) / (2 * eps)
    np.testing.assert_allclose(H, H_fd, atol=1e-7)


def test_so3_round_trips() -> None:
    rng = np.random.default_rng(2)
    for _ in range(20):
        phi = rng.normal(size=3)
        phi *= min(1.0, 3.0 / np.linalg.norm(phi))
        R = so3.exp(phi)
        np.testing.assert_allclose(so3.log(R), phi, atol=1e-9)
        q = so3.quat_wxyz_from_rot(R)
        np.testing.assert_allclose(so3.rot_from_wxyz(q), R, atol=1e-12)
        d = 1e-6 * rng.normal(size=3)
        np.testing.assert_allclose(so3.exp(phi + d),
                                   R @ so3.exp(so3.right_jacobian(phi) @ d), atol=1e-11)


@pytest.fixture(scope="module")
def kin() -> LegKinematics:
    return LegKinematics(DESC, pin_model(DESC.wheel))


def test_contact_jacobian_matches_finite_differences(kin: LegKinematics) -> None:
    """J_c is the Jacobian of the wheel-body material point at the contact: finite
    differences of that body-fixed point over every joint (wheels included) match it."""
    rng = np.random.default_rng(3)
    q = DESC.q_stand_joints + 0.1 * rng.normal(size=16)
    n = np.array([0.05, -0.1, 1.0])
    n /= np.linalg.norm(n)
    g = -9.81 * n
    res = kin.compute(q, np.zeros(22), g, n)
    fids = kin._fids
    local = [kin.data.oMf[f].actInv(res.contact_B[i]) for i, f in enumerate(fids)]

    def body_points(qj: np.ndarray) -> np.ndarray:
        kin.compute(qj, np.zeros(22), g, n)
        return np.array([kin.data.oMf[f].act(local[i]) for i, f in enumerate(fids)])

    eps = 1e-6
    for j in range(16):
        dq = np.zeros(16)
        dq[j] = eps
        fd = (body_points(q + dq) - body_points(q - dq)) / (2 * eps)
        np.testing.assert_allclose(fd, res.contact_jac_B[:, :, 6 + j], atol=1e-7)


def test_rolling_velocity_without_slip_is_centre_velocity(kin: LegKinematics) -> None:
    """With a spinning wheel and a pitching base, the material contact point velocity
    J_c v minus the rolling velocity equals what the rest of the body adds; for a pure
    wheel spin on a fixed base it is exactly -(rolling velocity) (rim point moves back)."""
    q = DESC.q_stand_joints.copy()
    v = np.zeros(22)
    v[6 + 3::4] = 5.0  # every wheel spins at 5 rad/s, base and legs still
    up = np.array([0.0, 0.0, 1.0])
    res = kin.compute(q, v, -9.81 * up, up)
    slip = np.einsum("kij,j->ki", res.contact_jac_B, v)
    np.testing.assert_allclose(slip, -res.rolling_vel_B, atol=1e-9)
    np.testing.assert_allclose(res.contact_vel_B, slip, atol=1e-12)
    v_any = np.random.default_rng(5).normal(size=22)  # any motion: contact_vel_B is J_c v
    res_any = kin.compute(q, v_any, -9.81 * up, up)
    np.testing.assert_allclose(res_any.contact_vel_B, res_any.contact_jac_B @ v_any, atol=1e-12)
    np.testing.assert_allclose(res.rolling_vel_B[:, 0], 5.0 * DESC.wheel.radius_m, atol=1e-3)


def test_plane_fit_and_control_frame() -> None:
    rng = np.random.default_rng(4)
    n_true = np.array([math.sin(0.2), 0.0, math.cos(0.2)])
    xy = rng.uniform(-1, 1, size=(20, 2))
    z = (0.3 - n_true[0] * xy[:, 0]) / n_true[2]
    pts = np.column_stack([xy, z]) + 1e-4 * rng.normal(size=(20, 3))
    plane = fit_plane(pts, 0.05)
    assert plane is not None
    assert np.degrees(np.arccos(plane.normal @ n_true)) < 0.05
    assert abs(plane.height_at(0.0, 0.0) - 0.3 / n_true[2]) < 1e-3
    assert fit_plane(pts[:2], 0.05) is None
    line = np.column_stack([np.linspace(0, 1, 10), np.zeros(10), np.zeros(10)])
    assert fit_plane(line, 0.05) is None
    R = so3.rot_z(0.7) @ so3.exp(np.array([0.05, -0.02, 0.0]))
    C = control_frame(plane.normal, R)
    np.testing.assert_allclose(C.T @ C, np.eye(3), atol=1e-12)
    assert np.linalg.det(C) > 0
    np.testing.assert_allclose(C[:, 2], plane.normal)
    assert abs(C[:, 1] @ R[:, 0]) < 1e-12 or C[:, 0] @ R[:, 0] > 0.9  # heading kept
    est = TerrainPlaneEstimator(TerrainParams(buffer_size=8, push_every_ticks=1))
    for k in range(10):
        est.update(pts[(4 * k) % 20:(4 * k) % 20 + 4], np.ones(4, dtype=bool))
    assert np.degrees(np.arccos(est.plane.normal @ n_true)) < 0.1


def test_plane_fit_normal_is_the_last_singular_vector() -> None:
    """The closed-form normal equals the SVD's last right singular vector of the centred
    points, for point clouds from flat to thick, in any orientation."""
    rng = np.random.default_rng(12)
    for thickness in (1e-7, 1e-4, 1e-2, 0.05):
        for _ in range(20):
            pts = np.column_stack([rng.uniform(-0.5, 0.5, 32), rng.uniform(-0.3, 0.3, 32),
                                   thickness * rng.normal(size=32)])
            tilt = so3.exp(0.5 * rng.normal(size=3))
            pts = pts @ tilt.T + rng.normal(size=3)
            plane = fit_plane(pts, 0.05)
            vt = np.linalg.svd(pts - pts.mean(axis=0))[2]
            n_ref = vt[2] if vt[2, 2] > 0 else -vt[2]
            assert plane is not None
            np.testing.assert_allclose(plane.normal, n_ref, atol=1e-12)
            assert abs(plane.offset - n_ref @ pts.mean(axis=0)) < 1e-12


def test_contact_hysteresis() -> None:
    det = ContactDetector(ContactDetectionParams(on_threshold_n=30, off_threshold_n=10),
                          np.ones(4, dtype=bool))
    flags, td = det.update(np.array([100.0, 20.0, 5.0, np.nan]))
    assert flags.tolist() == [True, True, False, True] and not td.any()
    flags, td = det.update(np.array([100.0, 20.0, 20.0, 0.0]))
    assert flags.tolist() == [True, True, False, False]
    flags, td = det.update(np.array([100.0, 20.0, 31.0, 0.0]))
    assert flags.tolist() == [True, True, True, False] and td.tolist() == [0, 0, 1, 0]
    with pytest.raises(ConfigError, match="off_threshold_n"):
        ContactDetectionParams(on_threshold_n=10, off_threshold_n=20)


def test_accuracy_figures() -> None:
    T = 101
    t = np.linspace(0.0, 10.0, T)
    true_pos = np.column_stack([t, np.zeros(T), np.full(T, 0.6)])
    true_vel = np.tile([1.0, 0.0, 0.0], (T, 1))
    true_q = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    est_pos = true_pos + np.column_stack([0.01 * t, np.zeros(T), np.zeros(T)])
    est_vel = true_vel + [0.0, 0.03, 0.04]
    yaw = np.radians(0.1) * t  # 1 deg drift at the end
    roll = np.radians(0.2)
    est_q = np.column_stack([np.cos(yaw / 2), np.zeros(T), np.zeros(T), np.sin(yaw / 2)])
    # a constant roll of 0.2 deg on top (body frame): q = q_yaw * q_roll
    qr = np.array([math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0])
    w1, x1, y1, z1 = est_q.T
    w2, x2, y2, z2 = qr
    est_q = np.column_stack([w1 * w2 - z1 * z2 * 0 - x1 * x2, w1 * x2 + x1 * w2,
                             w1 * y2 + z1 * x2, z1 * w2 + w1 * z2 * 0 + 0 * x2])
    acc = accuracy(est_pos, est_q, est_vel, true_pos, true_q, true_vel)
    assert acc["velocity_rmse_mps"] == pytest.approx(0.05, rel=1e-9)
    assert acc["position_drift_pct"] == pytest.approx(1.0, rel=1e-6)
    assert acc["yaw_drift_deg"] == pytest.approx(1.0, rel=1e-3)
    assert acc["roll_pitch_rmse_deg"] == pytest.approx(0.2, rel=1e-2)
    with pytest.raises(ValueError, match="shape"):
        accuracy(est_pos[:, :2], est_q, est_vel, true_pos, true_q, true_vel)


def stand_inputs() -> tuple[np.ndarray, np.ndarray]:
    """Joint positions and the static weight-carrying torques of the nominal stance."""
    from controller.config import ImpedanceGains
    from controller.impedance import ImpedanceController

    ctl = ImpedanceController(DESC, ImpedanceGains())
    return DESC.q_stand_joints.copy(), ctl.tau_ff.copy()


def test_dropped_and_nan_imu_rejected_and_counted() -> None:
    rng = np.random.default_rng(5)
    q, tau = stand_inputs()
    est = StateEstimator(EstimatorParams.from_imu())
    acc0 = np.array([0.0, 0.0, 9.81])
    est.initialize(q, acc0)
    dq = np.zeros(16)
    bad = {50: (None, None), 51: (np.array([np.nan, 0, 9.81]), np.zeros(3)),
           52: (acc0, np.array([0.0, np.inf, 0.0])), 53: (np.zeros(2), np.zeros(3))}
    for k in range(400):
        a, g = bad.get(k, (acc0 + 0.01 * rng.normal(size=3), 1e-3 * rng.normal(size=3)))
        out = est.step(k * 0.0025, 0.0025, a, g, q, dq, tau)
        assert np.isfinite(out.base_pos_m).all() and np.isfinite(out.covariance).all()
    assert out.rejected_imu_samples == 4
    assert out.rejected_joint_samples == 0
    assert np.linalg.norm(out.base_linvel_mps) < 0.05
    assert np.linalg.eigvalsh(out.covariance).min() > 0
    out = est.step(1.0, 0.0025, acc0, np.zeros(3), np.full(16, np.nan), dq, tau)
    assert out.rejected_joint_samples == 1 and np.isfinite(out.base_pos_m).all()


def test_initialize_rest_pose_from_tilted_accel() -> None:
    q, _ = stand_inputs()
    est = StateEstimator()
    R_true = so3.exp(np.array([0.05, -0.03, 0.0]))
    out = est.initialize(q, R_true.T @ np.array([0.0, 0.0, 9.81]), yaw_rad=0.4,
                         position_xy=(1.0, 2.0), ground_height_m=0.5)
    R = so3.rot_from_wxyz(out.base_quat_wxyz)
    np.testing.assert_allclose(R.T @ [0, 0, 1], R_true.T @ [0, 0, 1], atol=1e-12)
    assert so3.yaw_of(R) == pytest.approx(0.4, abs=1e-9)
    np.testing.assert_allclose(out.base_pos_m[:2], [1.0, 2.0])
    assert out.contact_points_m[:, 2].mean() == pytest.approx(0.5, abs=1e-9)
    assert out.contact.all()
    with pytest.raises(ValueError, match="q_joints"):
        est.initialize(np.zeros(15))


def test_ekf_covariance_arithmetic_matches_filterpy() -> None:
    """The hand-written predict / Joseph update are filterpy's formulas."""
    from filterpy.kalman import predict as kf_predict
    from filterpy.kalman import update as kf_update

    from estimator.ekf import ErrorStateEkf

    rng = np.random.default_rng(4)
    x = random_state(rng)
    A = rng.normal(size=(DIM, DIM))
    P0 = A @ A.T / DIM + 1e-3 * np.eye(DIM)
    ekf = ErrorStateEkf(x, P0)
    Q = np.diag(rng.uniform(1e-6, 1e-3, DIM))
    acc, gyro, u, dt = np.array([0.3, -0.2, 9.9]), np.array([0.4, -0.3, 0.8]), np.zeros((4, 3)), 0.01
    ekf.predict(acc, gyro, u, dt, G, Q)
    _, P_ref = kf_predict(np.zeros(DIM), P0, process_jacobian(x, acc, gyro, dt), Q)
    np.testing.assert_allclose(ekf.P, 0.5 * (P_ref + P_ref.T), rtol=1e-12, atol=1e-15)
    legs = np.array([0, 1, 3])
    H = kinematic_jacobian(ekf.x, legs)
    res = 0.01 * rng.normal(size=9)
    Rn = 0.004 ** 2 * np.eye(9)
    P1 = ekf.P.copy()
    dx = ekf.update(res, H, Rn)
    dx_ref, P_ref = kf_update(np.zeros(DIM), P1, res, Rn, H)
    np.testing.assert_allclose(dx, dx_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ekf.P, 0.5 * (P_ref + P_ref.T), rtol=1e-9, atol=1e-12)
    assert np.allclose(ekf.P, ekf.P.T, atol=0) and np.linalg.eigvalsh(ekf.P).min() > 0


def test_ekf_update_scalar_noise_is_r_times_identity() -> None:
    """update(res, H, r) (the estimator's cheaper path) equals update(res, H, r I)."""
    from estimator.ekf import ErrorStateEkf

    rng = np.random.default_rng(6)
    x = random_state(rng)
    A = rng.normal(size=(DIM, DIM))
    P0 = A @ A.T / DIM + 1e-3 * np.eye(DIM)
    legs = np.array([0, 2, 3])
    H = kinematic_jacobian(x, legs)
    res = 0.01 * rng.normal(size=9)
    a, b = ErrorStateEkf(x, P0), ErrorStateEkf(x, P0)
    dx_a = a.update(res, H, 0.004 ** 2)
    dx_b = b.update(res, H, 0.004 ** 2 * np.eye(9))
    np.testing.assert_allclose(dx_a, dx_b, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-12, atol=1e-15)
    assert np.array_equal(a.P, a.P.T)


def test_momentum_observer_converges_to_the_external_force() -> None:
    """On M dv = S^T tau + tau_ext - nle over each tick (M constant: the discrete
    observer is exact there; tau is the torque applied over the tick that ends with v)
    the residual follows r+ = (1 - K dt) r + K dt tau_ext: after 1 s at K = 60 /s it is
    tau_ext; a step in tau_ext is followed with the observer's first-order lag."""
    from estimator.momentum_observer import MomentumObserver

    rng = np.random.default_rng(8)
    A = rng.normal(size=(22, 22))
    M = A @ A.T / 22 + np.eye(22)
    nle, tau_ext = rng.normal(size=22), rng.normal(size=22)
    obs, dt, gain = MomentumObserver(60.0), 0.0025, 60.0
    v = rng.normal(size=22)
    obs.step(M, nle, v, np.zeros(16), dt)  # the first call only records v

    def tick(ext: np.ndarray) -> np.ndarray:
        nonlocal v
        tau = rng.normal(size=16)
        drive = ext - nle
        drive[6:] += tau
        v = v + np.linalg.solve(M, drive) * dt
        return obs.step(M, nle, v, tau, dt)

    for _ in range(400):
        r = tick(tau_ext)
    np.testing.assert_allclose(r, tau_ext, atol=1e-9)
    step = 0.5 * rng.normal(size=22)
    for _ in range(12):
        r = tick(tau_ext + step)
    np.testing.assert_allclose(r, tau_ext + (1.0 - (1.0 - gain * dt) ** 12) * step, atol=1e-9)


def test_kinematic_update_in_world_frame_is_the_same_update() -> None:
    """With isotropic noise r I, the update with the measurement rotated into W
    (residual R r_B, Jacobian R H_B) gives the same correction and covariance."""
    from estimator.ekf import ErrorStateEkf, _kinematic_jacobian_world

    rng = np.random.default_rng(10)
    x = random_state(rng)
    A = rng.normal(size=(DIM, DIM))
    P0 = A @ A.T / DIM + 1e-3 * np.eye(DIM)
    legs = np.array([0, 1, 3])
    res_B = 0.01 * rng.normal(size=(3, 3))
    H_W = _kinematic_jacobian_world(x.c[legs] - x.p, legs)
    np.testing.assert_allclose(np.kron(np.eye(3), x.R.T) @ H_W, kinematic_jacobian(x, legs),
                               atol=1e-15)
    a, b = ErrorStateEkf(x, P0), ErrorStateEkf(x, P0)
    dx_a = a.update(res_B.ravel(), kinematic_jacobian(x, legs), 0.004 ** 2)
    dx_b = b.update((res_B @ x.R.T).ravel(), H_W, 0.004 ** 2)
    np.testing.assert_allclose(dx_b, dx_a, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(b.P, a.P, rtol=1e-9, atol=1e-15)


def test_leg_contact_forces_are_per_leg_least_squares() -> None:
    """The batched block-diagonal solve equals a least-squares solve leg by leg."""
    from estimator.momentum_observer import leg_contact_forces

    rng = np.random.default_rng(7)
    J = rng.normal(size=(4, 3, 22))
    r = rng.normal(size=22)
    f = leg_contact_forces(r, J)
    for i in range(4):
        cols = slice(6 + 4 * i, 10 + 4 * i)
        ref = np.linalg.lstsq(J[i][:, cols].T, r[cols], rcond=None)[0]
        np.testing.assert_allclose(f[i], ref, rtol=1e-10, atol=1e-12)


def _crossing_run(events, params: TerrainParams | None = None, dt: float = 0.0025,
                  tilt_after_s: float = 1.0):
    """Drive a StepCrossing through ``events``: a list of (t_s, contact (4,), heights (4,))
    held until the next event; the plane is the level z = 0 before ``tilt_after_s`` and
    a tilted one after (what the fit gives while straddling). Returns {t: normal or None}."""
    flat = Plane(np.array([0.0, 0.0, 1.0]), 0.0)
    n = np.array([0.25, 0.0, 1.0]) / math.hypot(0.25, 1.0)
    tilted = Plane(n, -0.1)
    sc = StepCrossing(params or TerrainParams())
    seen = {}
    for (t0, contact, z), (t1, _, _) in zip(events, events[1:] + [(events[-1][0] + dt, None, None)],
                                            strict=True):
        t = t0
        while t < t1 - 1e-12:
            pts = np.column_stack([np.zeros(4), np.zeros(4), np.asarray(z, dtype=float)])
            sc.update(t, dt, [bool(c) for c in contact], lambda pts=pts: pts,
                      flat if t < tilt_after_s else tilted)
            seen[round(t, 4)] = None if sc.normal is None else sc.normal.copy()
            t += dt
    return seen


def test_step_crossing_holds_the_normal_from_before_a_step() -> None:
    """Front pair off an edge (0.1 s flight, lands 0.2 m down), then the hind pair: the
    normal at lift-off is held from the front landing until 0.3 s after the hind one,
    whatever the (tilted) plane says meanwhile; a hop that lands back on the plane, or
    a short flight, holds nothing."""
    on, front_air, hind_air = [1, 1, 1, 1], [0, 0, 1, 1], [1, 1, 0, 0]
    seen = _crossing_run([(0.0, on, [0, 0, 0, 0]), (0.9, front_air, [0, 0, 0, 0]),
                          (1.0, on, [-0.2, -0.2, 0, 0]), (1.6, hind_air, [-0.2, -0.2, 0, 0]),
                          (1.7, on, [-0.2, -0.2, -0.2, -0.2]), (2.5, on, [-0.2] * 4)])
    assert seen[0.95] is None  # in the air: nothing detected yet
    for t in (1.0, 1.3, 1.69, 1.99):
        np.testing.assert_allclose(seen[t], [0.0, 0.0, 1.0], atol=1e-12)  # held, level
    assert seen[2.0025] is None  # released 0.3 s after the hind landing
    hop = _crossing_run([(0.0, on, [0] * 4), (0.9, front_air, [0] * 4), (1.0, on, [0.01] * 4),
                         (1.5, on, [0] * 4)], tilt_after_s=math.inf)
    assert all(v is None for v in hop.values())
    short = _crossing_run([(0.0, on, [0] * 4), (0.98, front_air, [0] * 4),
                           (1.0, on, [-0.2, -0.2, 0, 0]), (1.5, on, [-0.2, -0.2, 0, 0])],
                          tilt_after_s=math.inf)
    assert all(v is None for v in short.values())


def test_step_crossing_times_out() -> None:
    """Only one pair ever goes over (the robot stops astride): released after the timeout."""
    on, front_air = [1, 1, 1, 1], [0, 0, 1, 1]
    p = TerrainParams(step_timeout_s=0.5)
    seen = _crossing_run([(0.0, on, [0] * 4), (0.9, front_air, [0] * 4),
                          (1.0, on, [-0.2, -0.2, 0, 0]), (2.0, on, [-0.2, -0.2, 0, 0])], p)
    assert seen[1.49] is not None and seen[1.5025] is None


@pytest.mark.parametrize("key", ["step_detect_m", "step_flight_s", "step_settle_s",
                                 "step_timeout_s"])
def test_step_crossing_params_validated(key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        TerrainParams(**{key: 0.0})
