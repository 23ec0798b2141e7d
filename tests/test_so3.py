"""robot_model.so3: the one rotation module. Its quaternion conversions compute what
Pinocchio (Eigen) computes, bit for bit, where the loops used Pinocchio before (lockstep
runs stay bit-identical), and they are rotations: orthonormal, round trips, layouts."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from robot_model import so3


def _quats(n: int, seed: int) -> np.ndarray:
    """(n, 4) quaternions: unit (to round-off), slightly off unit, and far from unit."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    a, b = n // 3, 2 * n // 3
    q[a:b] *= 1.0 + 1e-9 * rng.normal(size=(b - a, 1))
    q[b:] *= rng.uniform(0.1, 10.0, size=(n - b, 1))
    return q


def _rotations(n: int, seed: int) -> list[np.ndarray]:
    """Rotations from Pinocchio, a third of them perturbed off SO(3) by 1e-9 (round-off
    as an integrator leaves it); both trace signs are well represented."""
    rng = np.random.default_rng(seed)
    out = []
    for q in _quats(n, seed):
        R = pin.Quaternion(q / np.linalg.norm(q)).toRotationMatrix()
        if rng.random() < 0.3:
            R = R + 1e-9 * rng.normal(size=(3, 3))
        out.append(R)
    return out


def test_rot_from_xyzw_is_pinocchios_bit_for_bit():
    for q in _quats(3000, 1):
        x, y, z, w = q.tolist()
        s = math.sqrt(x * x + y * y + z * z + w * w)
        ref = pin.Quaternion(w / s, x / s, y / s, z / s).toRotationMatrix()
        assert np.array_equal(so3.rot_from_xyzw(q), ref)
        # normalized by numpy, as the MPC's state conversion did
        assert np.array_equal(so3.rot_from_xyzw(q), pin.Quaternion(q / np.linalg.norm(q)).toRotationMatrix())
        u = q / np.linalg.norm(q)  # a unit quaternion taken as it is (the plan tracker's)
        assert np.array_equal(so3.rot_from_xyzw(u, normalize=False),
                              pin.Quaternion(u[3], *u[:3]).toRotationMatrix())


def test_quat_xyzw_from_rot_is_pinocchios_bit_for_bit():
    rots = _rotations(3000, 2)
    assert any(np.trace(R) > 0 for R in rots) and any(np.trace(R) <= 0 for R in rots)
    for R in rots:
        assert np.array_equal(so3.quat_xyzw_from_rot(R), pin.Quaternion(R).coeffs())
        assert np.array_equal(so3.normalized_xyzw(so3.quat_xyzw_from_rot(R)),
                              pin.Quaternion(R).normalized().coeffs())


def test_rot_from_wxyz_is_a_rotation_of_either_layout():
    for q in _quats(500, 3):
        R = so3.rot_from_wxyz(q)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(R, so3.rot_from_xyzw(q[[1, 2, 3, 0]]), atol=1e-15)
        np.testing.assert_allclose(R, so3.rot_from_wxyz(-q), atol=0)  # the sign is free


def test_matrix_to_quaternion_round_trips():
    for R in _rotations(500, 4):
        R = so3.orthonormalize(R)
        qw = so3.quat_wxyz_from_rot(R)
        assert qw[0] >= 0.0 and np.linalg.norm(qw) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(so3.rot_from_wxyz(qw), R, atol=1e-14)
        qx = so3.quat_xyzw_from_rot(R)
        np.testing.assert_allclose(so3.rot_from_xyzw(qx), R, atol=1e-14)
        # the two layouts name one rotation: equal up to the sign
        np.testing.assert_allclose(abs(qx[[3, 0, 1, 2]] @ qw), 1.0, atol=1e-14)


def test_yaw_and_batches_agree_with_the_single_conversions():
    q = _quats(300, 5)
    Rb = so3.rot_from_wxyz_batch(q)
    assert Rb.shape == (300, 3, 3)
    for k in range(len(q)):
        R = so3.rot_from_wxyz(q[k])
        np.testing.assert_allclose(Rb[k], R, atol=1e-15)
        u = q[k] / np.linalg.norm(q[k])
        assert so3.yaw_from_wxyz(*u) == pytest.approx(so3.yaw_of(R), abs=1e-12)
    assert so3.rot_from_wxyz_batch(q.reshape(3, 100, 4)).shape == (3, 100, 3, 3)
    qb = so3.quat_xyzw_from_rot_batch(Rb)  # unit, w >= 0: the input up to its sign and norm
    u = q[:, [1, 2, 3, 0]] / np.linalg.norm(q, axis=1, keepdims=True)
    assert np.all(qb[:, 3] >= 0.0)
    np.testing.assert_allclose(qb, u * np.sign(u[:, 3:4]), atol=1e-14)
    phi = np.random.default_rng(6).normal(size=(200, 3))
    phi *= np.minimum(1.0, 3.0 / np.linalg.norm(phi, axis=1))[:, None]  # angles below pi
    R = np.array([so3.exp(p) for p in phi])
    np.testing.assert_allclose(so3.log_batch(R), phi, atol=1e-9)
