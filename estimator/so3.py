"""Small SO(3) helpers on numpy arrays (rotation matrices, quaternions wxyz).

Conventions: ``R`` (3, 3) maps body to world; quaternions are (4,) ``[w, x, y, z]``;
``exp``/``log`` map between rotation vectors (3,) [rad] and rotation matrices.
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


def quat_wxyz_from_rot(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) wxyz of ``R`` (3, 3), with w >= 0."""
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


def rot_from_quat_wxyz(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of the quaternion ``q`` (4,) wxyz (normalized first)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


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
