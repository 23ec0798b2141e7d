"""Rotations, the one place: rotation matrices, quaternions (wxyz and xyzw), rotation
vectors, the SO(3) exponential and logarithm and their Jacobians.

Why here, in ``robot_model``: the two quaternion layouts are the description's own
conventions (MuJoCo's ``qpos`` stores w, x, y, z; Pinocchio's ``q`` stores x, y, z, w:
``robot_model.conventions``), and every side needs them: the estimator, controller and
planner, the plant and the mission's evaluation. ``motion`` sits beside this package
and uses it; it imports nothing of Pinocchio or MuJoCo.

Conventions: ``R`` (3, 3) maps body to world; a quaternion is (4,) in the layout its
name says (``wxyz`` or ``xyzw``); ``exp``/``log`` map between rotation vectors (3,) [rad]
and rotation matrices. Quaternions are normalized before use in rotations unless said
otherwise; their sign is kept.

The arithmetic is part of the contract: lockstep runs are bit-identical from a seed, so
each conversion computes exactly what its callers computed when they used Pinocchio's
(Eigen's) quaternions: :func:`rot_from_xyzw` and :func:`quat_xyzw_from_rot` equal
``pin.Quaternion(...).toRotationMatrix()`` and ``pin.Quaternion(R).coeffs()`` bit for bit
(tests/test_so3.py holds them to it). Scalar code on Python floats: numpy's per-call cost
dominates on 3- and 4-vectors.
"""

from __future__ import annotations

import math

import numpy as np

_SMALL = 1e-9


def skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrix (3, 3) of ``w`` (3,): ``skew(w) @ x == cross(w, x)``."""
    x, y, z = w.tolist() if isinstance(w, np.ndarray) else w  # floats: no numpy scalars
    return np.array([0.0, -z, y, z, 0.0, -x, -y, x, 0.0]).reshape(3, 3)


def exp(phi: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of the rotation vector ``phi`` (3,) [rad] (Rodrigues)."""
    x, y, z = phi.tolist() if isinstance(phi, np.ndarray) else phi
    th2 = x * x + y * y + z * z
    th = math.sqrt(th2)
    if th < _SMALL:
        a, b = 1.0, 0.5
    else:
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    # I + a K + b K^2 with K^2 = phi phi^T - |phi|^2 I, written out (scalar arithmetic).
    bxy, bxz, byz = b * x * y, b * x * z, b * y * z
    return np.array([  # flat, then reshaped: numpy converts a flat list faster
        1.0 - b * (y * y + z * z), bxy - a * z, bxz + a * y,
        bxy + a * z, 1.0 - b * (x * x + z * z), byz - a * x,
        bxz - a * y, byz + a * x, 1.0 - b * (x * x + y * y),
    ]).reshape(3, 3)


def log(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) [rad] of ``R`` (3, 3), angle in [0, pi]."""
    c = max(-1.0, min(1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    th = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-6:
        return 0.5 * v
    if math.pi - th < 1e-6:
        # Near pi the antisymmetric part vanishes: take the axis from the symmetric part.
        k = int(np.argmax(np.diag(R)))
        axis = (R[:, k] + np.eye(3)[k]) / math.sqrt(2.0 * (1.0 + R[k, k]))
        return th * axis
    return th / (2.0 * math.sin(th)) * v


def right_jacobian(phi: np.ndarray) -> np.ndarray:
    """Right Jacobian (3, 3) of exp: ``exp(phi + d) ~= exp(phi) exp(Jr(phi) d)``."""
    x, y, z = phi.tolist() if isinstance(phi, np.ndarray) else phi
    th2 = x * x + y * y + z * z
    th = math.sqrt(th2)
    if th < 1e-6:
        a, b = 0.5, 1.0 / 6.0
    else:
        a, b = (1.0 - math.cos(th)) / th2, (th - math.sin(th)) / (th2 * th)
    # I - a K + b K^2, K^2 = phi phi^T - |phi|^2 I.
    bxy, bxz, byz = b * x * y, b * x * z, b * y * z
    return np.array([
        1.0 - b * (y * y + z * z), bxy + a * z, bxz - a * y,
        bxy - a * z, 1.0 - b * (x * x + z * z), byz + a * x,
        bxz + a * y, byz - a * x, 1.0 - b * (x * x + y * y),
    ]).reshape(3, 3)


def exp_and_left_jacobian(phi: np.ndarray, scale: float) -> np.ndarray:
    """(2, 3, 3): ``exp(phi)`` and ``scale * Jl(phi)``, with the left Jacobian
    ``Jl(phi) = exp(phi) Jr(phi) = Jr(phi)^T`` (one array: a product with both costs one
    call)."""
    x, y, z = phi.tolist() if isinstance(phi, np.ndarray) else phi
    th2 = x * x + y * y + z * z
    th = math.sqrt(th2)
    # The coefficients of :func:`exp` and :func:`right_jacobian`, same thresholds.
    s, co = math.sin(th), math.cos(th)
    a, b = (1.0, 0.5) if th < _SMALL else (s / th, (1.0 - co) / th2)
    c, d = (0.5, 1.0 / 6.0) if th < 1e-6 else ((1.0 - co) / th2, (th - s) / (th2 * th))
    # I + a K + b K^2 (exp) and I + c K + d K^2 (Jl), K^2 = phi phi^T - |phi|^2 I.
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    k = scale
    return np.array([  # flat, then reshaped: numpy converts a flat list faster
        1.0 - b * (yy + zz), b * xy - a * z, b * xz + a * y,
        b * xy + a * z, 1.0 - b * (xx + zz), b * yz - a * x,
        b * xz - a * y, b * yz + a * x, 1.0 - b * (xx + yy),
        k * (1.0 - d * (yy + zz)), k * (d * xy - c * z), k * (d * xz + c * y),
        k * (d * xy + c * z), k * (1.0 - d * (xx + zz)), k * (d * yz - c * x),
        k * (d * xz - c * y), k * (d * yz + c * x), k * (1.0 - d * (xx + yy)),
    ]).reshape(2, 3, 3)


def _rot(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation (3, 3) of a unit quaternion given by its components (not normalized here)."""
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rot_from_wxyz(quat_wxyz) -> np.ndarray:  # noqa: ANN001 - any 4-sequence
    """Rotation (3, 3) of a quaternion wxyz (4,), normalized first (|q|^2 summed w, x, y, z)."""
    w, x, y, z = (float(c) for c in quat_wxyz)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return _rot(w / n, x / n, y / n, z / n)


def rot_from_xyzw(quat_xyzw, normalize: bool = True) -> np.ndarray:  # noqa: ANN001 - any 4-sequence
    """Rotation (3, 3) of a quaternion xyzw (4,) (Pinocchio's layout).

    normalize: divide by the norm first (|q|^2 summed x, y, z, w); False for a quaternion
    that is unit already (then the rotation is exactly Pinocchio's ``toRotationMatrix``).
    """
    x, y, z, w = (float(c) for c in quat_xyzw)
    if normalize:
        n = math.sqrt(x * x + y * y + z * z + w * w)
        x, y, z, w = x / n, y / n, z / n, w / n
    return _rot(w, x, y, z)


def quat_xyzw_from_rot(R: np.ndarray) -> np.ndarray:
    """Quaternion (4,) xyzw of a rotation ``R`` (3, 3), as Pinocchio's ``Quaternion(R)``
    gives it (Shepperd's method, Eigen's branches; w takes the sign it falls on, and the
    result is unit up to round-off, not normalized)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = np.asarray(R, dtype=float).tolist()
    t = m00 + (m11 + m22)
    if t > 0.0:
        t = math.sqrt(t + 1.0)
        w = 0.5 * t
        t = 0.5 / t
        return np.array([(m21 - m12) * t, (m02 - m20) * t, (m10 - m01) * t, w])
    m = ((m00, m01, m02), (m10, m11, m12), (m20, m21, m22))
    i = 0
    if m11 > m00:
        i = 1
    if m22 > m[i][i]:
        i = 2
    j, k = (i + 1) % 3, (i + 2) % 3
    t = math.sqrt(m[i][i] - m[j][j] - m[k][k] + 1.0)
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = 0.5 * t
    t = 0.5 / t
    q[3] = (m[k][j] - m[j][k]) * t
    q[j] = (m[j][i] + m[i][j]) * t
    q[k] = (m[k][i] + m[i][k]) * t
    return np.array(q)


def normalized_xyzw(quat_xyzw) -> np.ndarray:  # noqa: ANN001 - any 4-sequence
    """The quaternion xyzw (4,) divided by its norm, |q|^2 summed in pairs
    ((x^2 + z^2) + (y^2 + w^2)) as Pinocchio's ``Quaternion.normalized()`` sums it: the
    MJCF written from it does not depend on which of the two normalized."""
    x, y, z, w = (float(c) for c in quat_xyzw)
    n = math.sqrt((x * x + z * z) + (y * y + w * w))
    return np.array([x / n, y / n, z / n, w / n])


def quat_wxyz_from_rot(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) wxyz of ``R`` (3, 3), with w >= 0 (the estimator's)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()  # floats: cheaper
    tr = r00 + r11 + r22
    if tr > 0.0:  # (w > 0.5: no sign flip; normalized in Python floats)
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
        k = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
        return np.array([w * k, x * k, y * k, z * k])
    else:
        i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-300))
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= math.sqrt(float(q @ q))
    return q if q[0] >= 0.0 else -q


def yaw_from_wxyz(w: float, x: float, y: float, z: float) -> float:
    """Yaw [rad] of a unit quaternion (heading of the body x axis about world z)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_of(R: np.ndarray) -> float:
    """Heading [rad] of the body x axis in the world xy plane (ZYX yaw)."""
    return math.atan2(R[1, 0], R[0, 0])


def rot_z(yaw_rad: float) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def orthonormalize(R: np.ndarray) -> np.ndarray:
    """Nearest rotation (3, 3) to ``R`` (SVD), to remove round-off drift."""
    U, _, Vt = np.linalg.svd(R)
    D = np.diag([1.0, 1.0, np.linalg.det(U @ Vt)])
    return U @ D @ Vt


# --- batches (..., 4) / (..., 3, 3): evaluation and dashboard, not the loops -------------


def rot_from_wxyz_batch(q: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) of quaternions wxyz (..., 4) (normalized here)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def quat_xyzw_from_rot_batch(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) x, y, z, w of rotation matrices (..., 3, 3) (w >= 0)."""
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    q = np.empty(R.shape[:-2] + (4,))
    # Shepperd: pick the largest of 4w^2, 4x^2, 4y^2, 4z^2 for stability
    cand = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22,
                     1 - m00 - m11 + m22], -1)
    k = np.argmax(cand, axis=-1)
    s = 2.0 * np.sqrt(np.maximum(np.take_along_axis(cand, k[..., None], -1)[..., 0], 1e-300))
    r21_12 = R[..., 2, 1] - R[..., 1, 2]
    r02_20 = R[..., 0, 2] - R[..., 2, 0]
    r10_01 = R[..., 1, 0] - R[..., 0, 1]
    r01_10 = R[..., 0, 1] + R[..., 1, 0]
    r02_20p = R[..., 0, 2] + R[..., 2, 0]
    r12_21 = R[..., 1, 2] + R[..., 2, 1]
    w = np.select([k == 0, k == 1, k == 2, k == 3], [s / 4, r21_12 / s, r02_20 / s, r10_01 / s])
    x = np.select([k == 0, k == 1, k == 2, k == 3], [r21_12 / s, s / 4, r01_10 / s, r02_20p / s])
    y = np.select([k == 0, k == 1, k == 2, k == 3], [r02_20 / s, r01_10 / s, s / 4, r12_21 / s])
    z = np.select([k == 0, k == 1, k == 2, k == 3], [r10_01 / s, r02_20p / s, r12_21 / s, s / 4])
    q[..., 0], q[..., 1], q[..., 2], q[..., 3] = x, y, z, w
    q *= np.where(q[..., 3:4] < 0, -1.0, 1.0)
    return q


def log_batch(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (n, 3) [rad] of rotations (n, 3, 3) (angle in [0, pi]; near pi the
    axis is not recovered: for error figures, not for the filter)."""
    c = np.clip(0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0), -1.0, 1.0)
    th = np.arccos(c)
    v = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], -1)
    s = np.sin(th)
    scale = np.where(s > 1e-9, th / np.maximum(2.0 * s, 1e-300), 0.5)
    return v * scale[:, None]


def quat_wxyz_from_rpy_deg(roll_deg: float, pitch_deg: float, yaw_deg: float) -> tuple[float, ...]:
    """Unit quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll) (URDF ``rpy``)."""
    r, p, y = (math.radians(a) / 2 for a in (roll_deg, pitch_deg, yaw_deg))
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
