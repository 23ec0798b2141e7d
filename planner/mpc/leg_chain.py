"""Batched forward kinematics of the four legs (base at the origin, level), from Pinocchio's model.

The MPC linearises every node of its horizon, several times per solve: one Pinocchio
``computeJointJacobians`` call per node from Python cost ~20 us of call and copy
overhead each, ~4 ms per real-time iteration. The legs are serial chains of revolute
joints (HAA, HFE, KFE, then the wheel joint), so the same quantities follow from the
model's joint placements and axes with a few numpy operations on all nodes and legs at
once (Rodrigues' formula per joint). A test holds this to Pinocchio.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rwlink.errors import ModelError

_JOINTS = ("HAA", "HFE", "KFE", "WHEEL")


def _axis(joint: pin.JointModel) -> np.ndarray:
    """Unit axis (3,) of a revolute joint, in its own frame."""
    name = joint.shortname()
    fixed = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
             "JointModelRZ": (0.0, 0.0, 1.0)}
    if name in fixed:
        return np.array(fixed[name])
    if name == "JointModelRevoluteUnaligned":
        a = np.asarray(joint.extract().axis, dtype=float)
        return a / np.linalg.norm(a)
    raise ModelError(f"leg joint of type {name}: only revolute joints are supported")


def _skew(a: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices of a (..., 3)."""
    out = np.zeros((*a.shape, 3))
    out[..., 0, 1], out[..., 0, 2] = -a[..., 2], a[..., 1]
    out[..., 1, 0], out[..., 1, 2] = a[..., 2], -a[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -a[..., 1], a[..., 0]
    return out


@dataclass(frozen=True, eq=False)
class LegFrames:
    """Per node and leg (leading dims (K, 4)), everything in the base frame B [m]:

    z (K, 4, 3, 3): the leg joints' axes as columns (HAA, HFE, KFE).
    p (K, 4, 3, 3): the leg joints' origins as columns.
    a (K, 4, 3): the wheel joint's axis. c (K, 4, 3): the wheel joint's origin (the
    wheel centre).
    """

    z: np.ndarray
    p: np.ndarray
    a: np.ndarray
    c: np.ndarray


class LegChain:
    """The legs' joint placements and axes, evaluated for batches of joint positions."""

    def __init__(self, model: pin.Model, leg_names: tuple[str, ...]) -> None:
        place_R, place_t, axes = [], [], []
        for leg in leg_names:
            ids = [model.getJointId(f"{leg}_{j}") for j in _JOINTS]
            if any(i >= model.njoints for i in ids):
                raise ModelError(f"leg {leg}: joints {[f'{leg}_{j}' for j in _JOINTS]} not all found")
            for parent, child in zip(ids[:-1], ids[1:], strict=True):
                if model.parents[child] != parent:
                    raise ModelError(f"leg {leg}: {model.names[child]} is not a child of "
                                     f"{model.names[parent]}")
            if model.parents[ids[0]] != 1:
                raise ModelError(f"leg {leg}: {model.names[ids[0]]} is not on the base")
            place_R.append([model.jointPlacements[i].rotation.copy() for i in ids])
            place_t.append([model.jointPlacements[i].translation.copy() for i in ids])
            axes.append([_axis(model.joints[i]) for i in ids])
        self._R = np.array(place_R).transpose(1, 0, 2, 3)  # (joint, leg, 3, 3)
        self._t = np.array(place_t).transpose(1, 0, 2)      # (joint, leg, 3)
        ax = np.array(axes).transpose(1, 0, 2)               # (joint, leg, 3)
        self._axis_parent = np.einsum("jlab,jlb->jla", self._R, ax)  # axis in the parent frame
        K = _skew(ax)
        self._K = np.einsum("jlab,jlbc->jlac", self._R, K)  # placement R @ [a]x
        self._K2 = np.einsum("jlab,jlbc->jlac", self._K, K)  # placement R @ [a]x^2

    def frames(self, qj: np.ndarray) -> LegFrames:
        """Joint axes and origins in B for leg joint positions qj (K, 12) [rad]
        (LF, RF, LH, RH x HAA, HFE, KFE)."""
        q = np.asarray(qj, dtype=float).reshape(-1, 4, 3)
        s, c = np.sin(q), np.cos(q)
        n = q.shape[0]
        R = np.broadcast_to(np.eye(3), (n, 4, 3, 3))
        pos = np.zeros((n, 4, 3))
        z = np.empty((n, 4, 3, 3))
        p = np.empty((n, 4, 3, 3))
        for j in range(3):
            # joint j's frame: parent R, then its placement, then the rotation about its axis
            z[..., :, j] = np.einsum("klab,lb->kla", R, self._axis_parent[j])
            pos = pos + np.einsum("klab,lb->kla", R, self._t[j])
            p[..., :, j] = pos
            rot = (self._R[j] + s[..., j, None, None] * self._K[j]
                   + (1.0 - c[..., j, None, None]) * self._K2[j])  # placement R @ Rodrigues
            R = R @ rot
        a = np.einsum("klab,lb->kla", R, self._axis_parent[3])
        wheel = pos + np.einsum("klab,lb->kla", R, self._t[3])
        return LegFrames(z, p, a, wheel)
