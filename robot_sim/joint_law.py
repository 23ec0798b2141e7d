"""The joint torque law the plant applies at every physics substep, compiled with numba.

``tau = tau_ff + kp (q_des - q) + kd (dq_des - dq)``, clipped to the effort limits,
zero where a joint at its speed limit would be pushed further. As numpy it was ~10
array operations and three finiteness reductions per 0.5 ms substep, ~25 us each
substep, a quarter of a plant tick; in one compiled call it is ~1 us. Same IEEE
operations in the same order as the numpy form, so the result is bitwise the same
(a test holds the two to it).
"""

from __future__ import annotations

import math

import numba

_A = "float64[::1]"
_I = "int64[::1]"


@numba.njit(f"boolean({_A}, {_A}, {_I}, {_I}, {_I}, {', '.join([_A] * 9)})",
            cache=True, nogil=True)
def apply_joint_law(qpos, qvel, qadr, vadr, act, tau_ff, kp, kd, q_des, dq_des, limit,
                    vlimit, tau, ctrl):  # pragma: no cover - compiled
    """Write the law's torque [N m] of joint i into ``tau[i]`` and ``ctrl[act[i]]``.

    ``qpos``, ``qvel``: MuJoCo's state; ``qadr``, ``vadr`` (n,) the joints' addresses in
    them; ``act`` (n,) their actuators; targets (n,) rad, rad/s, N m, N m/rad, N m s/rad;
    ``limit`` (n,) N m, ``vlimit`` (n,) rad/s. Returns False if a torque or the state
    is not finite: the caller must not step then (MuJoCo would silently zero a bad ctrl
    or reset a bad state, hiding the NaN from the guard, which reads ctrl).
    """
    n = qadr.shape[0]
    ok = True
    for i in range(n):
        q = qpos[qadr[i]]
        dq = qvel[vadr[i]]
        t = tau_ff[i] + kp[i] * (q_des[i] - q) + kd[i] * (dq_des[i] - dq)
        lo, hi = -limit[i], limit[i]
        t = lo if t < lo else (hi if t > hi else t)
        if abs(dq) >= vlimit[i] and t * dq > 0:
            t = 0.0
        tau[i] = t
        ok = ok and math.isfinite(t)
    for x in qpos:
        ok = ok and math.isfinite(x)
    for x in qvel:
        ok = ok and math.isfinite(x)
    for i in range(n):
        ctrl[act[i]] = tau[i]
    return ok
