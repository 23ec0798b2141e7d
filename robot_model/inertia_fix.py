"""The ONE place where the source description's degenerate inertias are fixed.

The installed ANYmal C URDF has inertial data that MuJoCo rejects (and that is
physically impossible). :func:`fix_inertias` repairs the parsed URDF XML *in place*,
before the description is turned into the Pinocchio and the MuJoCo models, so both
libraries consume the same repaired data. Exactly these fixes are made:

1. **Massless fixed leaf links are dropped** together with their fixed joint: a link
   whose ``<inertial>`` is missing or has mass 0 and all-zero inertia, that has no
   ``<collision>``, no child joint and hangs on a ``fixed`` joint carries nothing
   (it is a pure sensor frame: ``*_camera_parent``, ``*_optical_frame``,
   ``*_color_frame`` of the depth/wide-angle cameras). Dropping is repeated until no
   such leaf is left, so chains of frames disappear entirely.
2. **Invalid rotational inertias are replaced by the nearest valid one.** A tensor is
   valid when it is symmetric positive definite and its principal moments satisfy the
   triangle inequality ``A + B >= C``. An invalid tensor ``I = V diag(l) V^T``
   (eigenvalues ``l`` ascending) keeps its principal axes ``V``; ``l`` is projected
   (Euclidean, i.e. nearest in Frobenius norm for fixed axes) onto the half-space
   ``l0 + l1 >= (1 + TRIANGLE_MARGIN) l2`` and then clipped to ``>= MIN_MOMENT_KGM2``.
   Mass and centre of mass are kept. In the installed description this hits the four
   ``depth_camera_*_camera`` links (moments 8.7e-6, 6.7e-4, 1.37e-3 kg m^2: triangle
   violated by 7.0e-4) and ``hatch`` (all six entries 0.001: moments 0, 0, 0.003,
   singular). See the log / :class:`InertiaFix` records for the new values.

A link with an ``<inertial>`` of mass <= 0 that is not a droppable leaf cannot be fixed
meaningfully and raises :class:`ModelError`. Links without ``<inertial>`` (``base``)
are left alone: their fixed children's inertia is merged into them by the model builders.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from rwlink.errors import ModelError

from .geometry import fmt

log = logging.getLogger(__name__)

TRIANGLE_MARGIN = 1e-3  # relative: l0 + l1 >= (1 + margin) * l2 after the fix
MIN_MOMENT_KGM2 = 1e-9  # smallest principal moment allowed after the fix [kg m^2]
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


@dataclass(frozen=True)
class InertiaFix:
    """One fix applied by :func:`fix_inertias`.

    Attributes:
        link: URDF link name.
        action: ``"dropped"`` (massless fixed leaf removed) or ``"inertia_replaced"``.
        old_moments: principal moments before [kg m^2], shape (3,), ascending.
        new_moments: principal moments after [kg m^2], shape (3,); zeros when dropped.
        new_tensor: the new rotational inertia about the COM in the inertial frame,
            (ixx, ixy, ixz, iyy, iyz, izz) [kg m^2]; ``None`` when dropped.
    """

    link: str
    action: str
    old_moments: tuple[float, float, float]
    new_moments: tuple[float, float, float]
    new_tensor: tuple[float, ...] | None = None


def read_inertial(link: ET.Element) -> tuple[float, np.ndarray] | None:
    """(mass [kg], rotational inertia (3, 3) [kg m^2]) of a URDF link, ``None`` if no ``<inertial>``."""
    inertial = link.find("inertial")
    if inertial is None:
        return None
    mass_el = inertial.find("mass")
    mass = float(mass_el.get("value", "0")) if mass_el is not None else 0.0
    ie = inertial.find("inertia")
    a = {k: float(ie.get(k, "0")) if ie is not None else 0.0 for k in _INERTIA_KEYS}
    tensor = np.array(
        [
            [a["ixx"], a["ixy"], a["ixz"]],
            [a["ixy"], a["iyy"], a["iyz"]],
            [a["ixz"], a["iyz"], a["izz"]],
        ]
    )
    return mass, tensor


def inertia_defect(mass: float, tensor: np.ndarray, rtol: float = 0.0) -> str | None:
    """Why (mass, tensor (3, 3)) is not a physical rigid-body inertia, or ``None`` if it is.

    Physical: mass > 0, symmetric, principal moments > 0 and ``A + B >= C (1 - rtol)``.
    """
    if not mass > 0.0:
        return f"mass {mass} <= 0"
    if not np.allclose(tensor, tensor.T, rtol=0.0, atol=1e-15):
        return "not symmetric"
    lam = np.linalg.eigvalsh(tensor)
    if lam[0] <= 0.0:
        return f"not positive definite (principal moments {lam})"
    if lam[0] + lam[1] < lam[2] * (1.0 - rtol):
        return f"triangle inequality violated (principal moments {lam})"
    return None


def find_inertia_defects(robot: ET.Element) -> dict[str, str]:
    """Every link with an ``<inertial>`` whose inertia is not physical: {link name: reason}."""
    out: dict[str, str] = {}
    for link in robot.findall("link"):
        data = read_inertial(link)
        if data is None:
            continue
        reason = inertia_defect(*data)
        if reason is not None:
            out[link.get("name")] = reason
    return out


def nearest_valid_moments(lam: np.ndarray) -> np.ndarray:
    """Project ascending principal moments (3,) [kg m^2] onto the valid set (see module doc)."""
    lam = np.sort(np.asarray(lam, dtype=float))
    n = np.array([1.0, 1.0, -(1.0 + TRIANGLE_MARGIN)])
    deficit = -float(n @ lam)
    if deficit > 0.0:
        lam = lam + deficit / float(n @ n) * n
    return np.maximum(lam, MIN_MOMENT_KGM2)


def _is_droppable_leaf(link: ET.Element, child_joints: dict, parent_joint: dict) -> bool:
    name = link.get("name")
    data = read_inertial(link)
    massless = data is None or (data[0] == 0.0 and not np.any(data[1]))
    joint = parent_joint.get(name)
    return (
        massless
        and joint is not None
        and joint.get("type") == "fixed"
        and not child_joints.get(name)
        and link.find("collision") is None
    )


def fix_inertias(robot: ET.Element) -> list[InertiaFix]:
    """Repair the URDF ``<robot>`` element in place; return the fixes made (each is logged).

    Raises:
        ModelError: a link has an unfixable inertia (mass <= 0 on a non-droppable link),
            or a tensor is still invalid after the fix.
    """
    fixes: list[InertiaFix] = []
    # 1. drop massless fixed leaves, repeatedly (chains of frames)
    while True:
        joints = robot.findall("joint")
        parent_joint = {j.find("child").get("link"): j for j in joints}
        child_joints: dict[str, list] = {}
        for j in joints:
            child_joints.setdefault(j.find("parent").get("link"), []).append(j)
        leaves = [
            lk for lk in robot.findall("link") if _is_droppable_leaf(lk, child_joints, parent_joint)
        ]
        if not leaves:
            break
        for lk in leaves:
            name = lk.get("name")
            robot.remove(parent_joint[name])
            robot.remove(lk)
            log.info("inertia fix: dropped massless fixed leaf link %r (and its fixed joint)", name)
            fixes.append(InertiaFix(name, "dropped", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    # 2. replace invalid tensors by the nearest valid one
    for lk in robot.findall("link"):
        data = read_inertial(lk)
        if data is None:
            continue
        mass, tensor = data
        name = lk.get("name")
        reason = inertia_defect(mass, tensor)
        if reason is None:
            continue
        if not mass > 0.0:
            raise ModelError(f"link {name!r}: mass {mass} <= 0 on a link that cannot be dropped")
        sym = 0.5 * (tensor + tensor.T)
        lam, vec = np.linalg.eigh(sym)
        new_lam = nearest_valid_moments(lam)
        new_tensor = vec @ np.diag(new_lam) @ vec.T
        new_tensor = 0.5 * (new_tensor + new_tensor.T)
        if inertia_defect(mass, new_tensor) is not None:
            raise ModelError(f"link {name!r}: inertia still invalid after fix: {new_tensor}")
        values = (
            new_tensor[0, 0], new_tensor[0, 1], new_tensor[0, 2],
            new_tensor[1, 1], new_tensor[1, 2], new_tensor[2, 2],
        )  # fmt: skip
        ie = lk.find("inertial").find("inertia")
        if ie is None:
            ie = ET.SubElement(lk.find("inertial"), "inertia")
        for key, val in zip(_INERTIA_KEYS, values, strict=True):
            ie.set(key, fmt(val))
        log.info(
            "inertia fix: link %r (%s): principal moments %s -> %s kg m^2; "
            "new (ixx, ixy, ixz, iyy, iyz, izz) = %s",
            name, reason, np.array2string(lam, precision=6), np.array2string(new_lam, precision=6),
            ", ".join(f"{v:.9g}" for v in values),
        )  # fmt: skip
        fixes.append(
            InertiaFix(
                name,
                "inertia_replaced",
                tuple(float(v) for v in lam),
                tuple(float(v) for v in new_lam),
                tuple(float(v) for v in values),
            )
        )
    return fixes
