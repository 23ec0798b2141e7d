"""Pinocchio model (free-flyer root) from the fixed, wheeled URDF XML string.

``pin.buildModelFromXML`` orders sibling subtrees by the URDF parser's internal map
(alphabetical joint names: LF, LH, RF, RH), not ours. :func:`build_pin_model` therefore
rebuilds the model with the joints in the canonical order (root, then LF, RF, LH, RH ×
HAA, HFE, KFE, WHEEL), copying joint models, placements, limits and the merged link
inertias verbatim, and re-parenting every frame. It then sets the wheel position limits
to +-inf and adds operational frames ``imu`` (base origin) and ``<LEG>_wheel_center``
(wheel joint origin, rotating with the wheel; same pose as the MuJoCo sites).
"""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin

from rwlink.errors import ModelError

from .params import IMU_SITE, JOINT_NAMES, LEGS, ROOT_JOINT_PIN, wheel_joint_name, wheel_site_name

log = logging.getLogger(__name__)


def _reordered(old: pin.Model, order: list[str]) -> pin.Model:
    """Copy of ``old`` with its joints added in ``order`` (names, parents before children)."""
    new = pin.Model()
    new.name = old.name
    new.gravity = old.gravity
    jmap = {0: 0}
    for name in order:
        oid = old.getJointId(name)
        if oid >= old.njoints:
            raise ModelError(f"joint {name!r} missing from the Pinocchio model")
        if old.parents[oid] not in jmap:
            raise ModelError(f"joint {name!r} ordered before its parent")
        j = old.joints[oid]
        iq, nq, iv, nv = j.idx_q, j.nq, j.idx_v, j.nv
        nid = new.addJoint(
            jmap[old.parents[oid]],
            j,
            old.jointPlacements[oid],
            name,
            old.effortLimit[iv : iv + nv],
            old.velocityLimit[iv : iv + nv],
            old.lowerPositionLimit[iq : iq + nq],
            old.upperPositionLimit[iq : iq + nq],
        )
        new.inertias[nid] = old.inertias[oid]
        jmap[oid] = nid
        nj = new.joints[nid]
        for field in ("armature", "damping", "friction", "rotorInertia", "rotorGearRatio"):
            arr = getattr(new, field).copy()
            arr[nj.idx_v : nj.idx_v + nv] = getattr(old, field)[iv : iv + nv]
            setattr(new, field, arr)
    if len(jmap) != old.njoints:
        raise ModelError(f"reordering dropped joints: {set(old.names) - set(order)}")
    fmap = {0: 0}
    for fid in range(1, old.nframes):
        f = old.frames[fid]
        nf = pin.Frame(
            f.name, jmap[f.parentJoint], fmap[f.parentFrame], f.placement, f.type, f.inertia
        )
        fmap[fid] = new.addFrame(nf, False)  # inertias already merged into the joints
    return new


def build_pin_model(urdf_xml: str) -> pin.Model:
    """Pinocchio model of the wheeled ANYmal from the fixed wheeled URDF (string).

    Returns:
        model with nq = 23 (q = [p_W (3), quat xyzw (4), joints (16)]), nv = 22, joints in
        :data:`JOINT_NAMES` order.
    """
    raw = pin.buildModelFromXML(urdf_xml, pin.JointModelFreeFlyer())
    log.debug("Pinocchio URDF order: %s", list(raw.names))
    model = _reordered(raw, [ROOT_JOINT_PIN, *JOINT_NAMES])
    for leg in LEGS:
        j = model.joints[model.getJointId(wheel_joint_name(leg))]
        lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        lo[j.idx_q], hi[j.idx_q] = -np.inf, np.inf
        model.lowerPositionLimit, model.upperPositionLimit = lo, hi
        wid = model.getJointId(wheel_joint_name(leg))
        parent_frame = model.getFrameId(wheel_joint_name(leg), pin.JOINT)
        model.addFrame(
            pin.Frame(wheel_site_name(leg), wid, parent_frame, pin.SE3.Identity(), pin.OP_FRAME),
            False,
        )
    root = model.getJointId(ROOT_JOINT_PIN)
    model.addFrame(
        pin.Frame(
            IMU_SITE, root, model.getFrameId(ROOT_JOINT_PIN, pin.JOINT), pin.SE3.Identity(),
            pin.OP_FRAME,
        ),
        False,
    )  # fmt: skip
    names = list(model.names)[2:]
    if names != list(JOINT_NAMES) or model.nq != 23 or model.nv != 22:
        raise ModelError(f"unexpected Pinocchio model: nq={model.nq} nv={model.nv} joints={names}")
    return model


def joint_axis_local(jmodel) -> np.ndarray:
    """Unit axis (3,) of a 1-dof revolute Pinocchio joint model, in its joint frame."""
    short = jmodel.shortname()
    unit = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
    if short in unit:
        return np.eye(3)[unit[short]]
    if short == "JointModelRevoluteUnaligned":
        inner = jmodel.extract() if hasattr(jmodel, "extract") else jmodel
        return np.asarray(inner.axis, dtype=float).copy()
    raise ModelError(f"unsupported joint model {short} (expected a revolute joint)")
