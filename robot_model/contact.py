"""Wheel/plane contact point, one implementation usable with either library's wheel pose."""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def wheel_contact_point(
    center: np.ndarray, axis_world: np.ndarray, radius_m: float, normal: np.ndarray = (0, 0, 1)
) -> np.ndarray:
    """Point of the wheel rim closest to a plane of (outward) normal ``normal``.

    ``p = c - r * d``, ``d = normalize(n - (n.a) a)``: the rim point in the wheel plane
    furthest along -n. Broadcasts over leading dimensions.

    Args:
        center: wheel centre(s) in world [m], shape (3,) or (k, 3).
        axis_world: wheel axis/axes in world, shape (3,) or (k, 3) (need not be unit).
        radius_m: wheel radius [m].
        normal: plane normal in world, shape (3,) or (k, 3) (need not be unit).

    Returns:
        contact point(s) [m], shape of the broadcast of the inputs.

    Raises:
        ValueError: the wheel axis is parallel to the normal (wheel lying flat; no unique point).
    """
    c = np.asarray(center, dtype=float)
    a = np.asarray(axis_world, dtype=float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    d = n - np.sum(n * a, axis=-1, keepdims=True) * a
    dn = np.linalg.norm(d, axis=-1, keepdims=True)
    if np.any(dn < _EPS):
        raise ValueError("wheel axis parallel to the plane normal: contact point undefined")
    return c - radius_m * d / dn


def wheel_contact_from_pose(
    center: np.ndarray,
    rot: np.ndarray,
    axis_local: np.ndarray,
    radius_m: float,
    normal: np.ndarray = (0, 0, 1),
) -> np.ndarray:
    """:func:`wheel_contact_point` from a wheel-centre pose.

    Args:
        center: wheel centre in world (3,) [m] (MuJoCo ``data.site_xpos``, Pinocchio
            ``data.oMf[...].translation``).
        rot: wheel frame orientation in world (3, 3) (``site_xmat.reshape(3, 3)``,
            ``oMf[...].rotation``).
        axis_local: wheel axis in the wheel frame (3,) (``RobotDescription.wheel_axes_local``).
        radius_m: wheel radius [m].
        normal: plane normal in world (3,).
    """
    return wheel_contact_point(center, np.asarray(rot) @ np.asarray(axis_local), radius_m, normal)
