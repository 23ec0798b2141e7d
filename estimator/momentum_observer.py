"""Generalized-momentum observer (De Luca & Mattone 2005) and per-leg contact forces.

With the generalized momentum ``p = M(q) v``, the rigid-body dynamics
``M dv + C v + g = S^T tau + tau_ext`` give ``dp = S^T tau + C^T v - g + tau_ext``
(using ``dM = C + C^T``). The residual

    r(t) = K ( p(t) - p(0) - int_0^t (S^T tau + C^T v - g + r) ds )

obeys ``dr = K (tau_ext - r)``: a first-order filtered estimate of the external
generalized force, with no joint accelerations needed.

Discretization: ``p - int C^T v`` is written as ``p(0) + int (M dv + C v)`` (again with
``dM = C + C^T``), so that

    r(t) = K int_0^t (M dv + nle - S^T tau - r) ds,    nle = C v + g,

and the integral is a sum over the ticks of ``M_k (v_k - v_{k-1}) + (nle_k - S^T tau_k
- r_{k-1}) dt`` (stable for ``K dt < 1``). Only M and nle are needed (one crba and one
rnea pass): no Coriolis matrix, and ``M dv`` is a sum of velocity increments, not a
differentiated signal (no joint accelerations). The error against the continuous form is
first order in dt, as for the rectangle rule of the ``C^T v`` form.

Per leg, the contact force f_i (3,) follows from the leg's rows of ``tau_ext = sum_i
J_ci^T f_i``: its four joints (HAA, HFE, KFE, WHEEL) give four equations
``J_ci,leg^T f_i = r_leg`` in three unknowns, solved in the least-squares sense. The
wheel row carries the traction force; the base rows are not used (they would tie every
leg to the base velocity estimate).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dposv

NV = 22
# Flat indices into a (4, 3, 22) Jacobian stack of leg i's columns of its own joints
# 6 + 4 i ... 9 + 4 i: (4, 3, 4).
_LEG_BLOCKS = (np.arange(4)[:, None, None] * 3 * NV + np.arange(3)[None, :, None] * NV
               + 6 + 4 * np.arange(4)[:, None, None] + np.arange(4)[None, None, :])
# Flat positions in a (12, 12) matrix of its four 3x3 diagonal blocks, row-major, leg by leg.
_BLOCK_DIAG = np.array([(3 * i + r) * 12 + 3 * i + c
                        for i in range(4) for r in range(3) for c in range(3)])


class MomentumObserver:
    """Discrete generalized-momentum observer (module doc).

    Args:
        gain_1ps: observer gain K [1/s] (same on every coordinate).
    """

    def __init__(self, gain_1ps: float) -> None:
        self.gain = float(gain_1ps)
        self.residual = np.zeros(NV)
        self._integral = np.zeros(NV)
        self._v_prev: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the history: the next :meth:`step` starts from zero residual."""
        self.residual = np.zeros(NV)
        self._integral = np.zeros(NV)
        self._v_prev = None

    def step(self, M: np.ndarray, nle: np.ndarray, v: np.ndarray, tau_joints: np.ndarray,
             dt: float) -> np.ndarray:
        """Update with M (22, 22), nle = C v + g (22,), v (22,), the measured joint torques
        (16,) [N m] and dt [s]; returns the residual r (22,) ~ tau_ext."""
        v_prev = self._v_prev
        self._v_prev = np.array(v, dtype=float)
        if v_prev is None:
            return self.residual
        drive = nle - self.residual
        drive[6:] -= tau_joints
        drive *= dt
        drive += M @ (self._v_prev - v_prev)
        self._integral += drive
        self.residual = self.gain * self._integral
        return self.residual


def leg_contact_forces(residual: np.ndarray, contact_jac: np.ndarray) -> np.ndarray:
    """Contact forces (4, 3) from the observer residual (22,) and the contact Jacobians
    (4, 3, 22), in the frame the Jacobians are expressed in.

    Per leg i: least squares of ``J_i[:, leg joints]^T f = residual[leg joints]``.
    """
    A = contact_jac.reshape(-1).take(_LEG_BLOCKS)  # (4, 3, 4), see _LEG_BLOCKS
    # Normal equations of J_leg^T f = b, (J J^T) f = J b, as one block-diagonal (12, 12)
    # Cholesky solve: one LAPACK call costs less than numpy's batched solve.
    N = np.zeros((12, 12))
    N.reshape(-1)[_BLOCK_DIAG] = (A @ A.transpose(0, 2, 1)).reshape(-1)
    y = (A @ residual[6:].reshape(4, 4, 1)).reshape(12)
    _, f, info = dposv(N, y)
    if info != 0:  # a singular leg Jacobian: least squares of the normal equations
        f = np.linalg.lstsq(N, y, rcond=None)[0]
    return f.reshape(4, 3)
