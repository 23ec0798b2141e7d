"""Exact conversions between MuJoCo and Pinocchio free-flyer state conventions.

MuJoCo freejoint:  ``qpos = [p_W (3), quat_wxyz (4), joints]``,
                   ``qvel = [v_W (3): world-frame linear velocity of the body origin,
                   omega_B (3): body-frame angular velocity, joint rates]``.
Pinocchio free-flyer: ``q = [p_W (3), quat_xyzw (4), joints]``,
                   ``v = [v_B (3): body-frame linear velocity of the body origin,
                   omega_B (3), joint rates]``.

Hence ``v_mj = T(q) v_pin`` with ``T = blockdiag(R_WB, I_3, I_n)``; mass matrices and
Jacobians convert as ``M_pin = T^T M_mj T``, ``J_pin = J_mj T``, generalized forces as
``tau_pin = T^T tau_mj``. Joint parts are identical in both (same order, same signs).
Quaternions are normalized before use in rotations; their sign is kept (rotations:
:mod:`robot_model.so3`).
"""

from __future__ import annotations

import numpy as np

from .so3 import rot_from_wxyz


def rot_from_q_pin(q: np.ndarray) -> np.ndarray:
    """Base orientation R_WB (3, 3) from a Pinocchio configuration (nq,) (quat xyzw at 3:7)."""
    x, y, z, w = q[3:7]
    return rot_from_wxyz((w, x, y, z))


def rot_from_qpos_mj(qpos: np.ndarray) -> np.ndarray:
    """Base orientation R_WB (3, 3) from a MuJoCo qpos (nq,) (quat wxyz at 3:7)."""
    return rot_from_wxyz(qpos[3:7])


def q_pin_from_mj(qpos: np.ndarray) -> np.ndarray:
    """MuJoCo qpos (nq,) -> Pinocchio q (nq,): quaternion wxyz -> xyzw."""
    qpos = np.asarray(qpos, dtype=float)
    q = qpos.copy()
    q[3:6] = qpos[4:7]
    q[6] = qpos[3]
    return q


def qpos_mj_from_pin(q: np.ndarray) -> np.ndarray:
    """Pinocchio q (nq,) -> MuJoCo qpos (nq,): quaternion xyzw -> wxyz."""
    q = np.asarray(q, dtype=float)
    qpos = q.copy()
    qpos[3] = q[6]
    qpos[4:7] = q[3:6]
    return qpos


def T(q: np.ndarray) -> np.ndarray:
    """Velocity map (nv, nv) with ``v_mj = T(q) v_pin``, q = Pinocchio configuration (nq,)."""
    nv = len(q) - 1
    out = np.eye(nv)
    out[0:3, 0:3] = rot_from_q_pin(q)
    return out


def T_from_qpos_mj(qpos: np.ndarray) -> np.ndarray:
    """Same as :func:`T` but from a MuJoCo qpos (nq,)."""
    return T(q_pin_from_mj(qpos))


def v_pin_from_mj(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """MuJoCo (qpos (nq,), qvel (nv,)) -> Pinocchio v (nv,): linear part R^T v_W."""
    v = np.array(qvel, dtype=float, copy=True)
    v[0:3] = rot_from_qpos_mj(qpos).T @ v[0:3]
    return v


def qvel_mj_from_pin(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Pinocchio (q (nq,), v (nv,)) -> MuJoCo qvel (nv,): linear part R v_B."""
    qvel = np.array(v, dtype=float, copy=True)
    qvel[0:3] = rot_from_q_pin(q) @ qvel[0:3]
    return qvel


def tau_pin_from_mj(q: np.ndarray, tau_mj: np.ndarray) -> np.ndarray:
    """Generalized force (nv,) in MuJoCo coordinates -> Pinocchio's: ``T^T tau_mj`` (same power)."""
    return T(q).T @ np.asarray(tau_mj, dtype=float)


def tau_mj_from_pin(q: np.ndarray, tau_pin: np.ndarray) -> np.ndarray:
    """Generalized force (nv,) in Pinocchio coordinates -> MuJoCo's: ``T^{-T} tau_pin``."""
    return T(q) @ np.asarray(tau_pin, dtype=float)  # T is orthogonal: T^{-T} = T
