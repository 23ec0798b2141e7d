"""The drives' substep loops, compiled with numba: the drives process's per-tick hot path.

Why compiled: per 2.5 ms tick the 12 SEA drives run 25 substeps of their 10 kHz
torque loop and the 4 wheel drives 25 of their current loop. On Python floats that
was ~250 us per tick, the largest share of the drives' work, and the drives sit on
the lockstep critical path (plant -> drives -> plant). The loops are plain scalar
code, which numba compiles to the same IEEE double arithmetic (no fast-math: no
reassociation, no contraction), so the compiled and the Python versions agree
bitwise (a test holds them to it through ``.py_func``).

Signatures are given, so the kernels compile (or load from numba's cache next to
this file) when the module is imported, before any loop runs: the first tick of a
process is not stretched by a compilation.

Arrays are float64 (n,) unless said otherwise; the kernels write their outputs into
arrays the caller passes and update the drive state arrays in place.
"""

from __future__ import annotations

import math

import numba

_F = "float64"
_A = "float64[::1]"
_B = "boolean[::1]"


@numba.njit(f"UniTuple({_F}, 4)({', '.join([_F] * 10)})", cache=True, nogil=True)
def setpoint_band(tau_ff: float, kp: float, kd: float, q_des: float, dq_des: float,
                  q: float, dq: float, lim: float, vlim: float,
                  band: float) -> tuple[float, float, float, float]:
    """One drive's setpoint law over a tick.

    With the joint estimate q(t) = q + dq t the law tau_ff + kp (q_des - q(t)) +
    kd (dq_des - dq) is ``a0 + slope t``; it is clipped to [lo, hi]: the torque limit
    ``lim`` [N m], faded to zero in the direction of motion over ``band`` [rad/s] below
    the speed limit ``vlim`` [rad/s] (braking beyond it). Returns (a0, slope, lo, hi).
    """
    a0 = tau_ff + kp * (q_des - q) + kd * (dq_des - dq)
    x = (vlim - dq) / band
    hi = lim * (-1.0 if x < -1.0 else 1.0 if x > 1.0 else x)
    x = (vlim + dq) / band
    lo = -lim * (-1.0 if x < -1.0 else 1.0 if x > 1.0 else x)
    return a0, -kp * dq, lo, hi


@numba.njit("Tuple((float64, boolean))(float64, float64)", cache=True, nogil=True)
def saturate(x: float, limit: float) -> tuple[float, bool]:
    """x limited to [-limit, limit], and whether it was at the limit."""
    if x >= limit:
        return limit, True
    if x <= -limit:
        return -limit, True
    return x, False


@numba.njit("float64(float64, float64, float64)", cache=True, nogil=True)
def clip(x: float, lo: float, hi: float) -> float:
    """x limited to [lo, hi] (NaN stays NaN)."""
    x = lo if x < lo else x
    return hi if x > hi else x


@numba.njit(f"void({', '.join([_A] * 7)}, {_B}, {_A}, {_A}, {_A}, {_F}, {_F}, "
            f"{', '.join([_F] * 15)}, {', '.join([_A] * 6)})", cache=True, nogil=True)
def sea_substeps(q, dq, tau_ff, q_des, dq_des, kp, kd, powered, theta, dtheta, ts,
                 plant_mean_t, kt_n,
                 h, k, d, kpt, kdt, hj, lim, tm, fc, eps, b, vlim, band, a_brake, dmax,
                 q_out, dq_out, torque, current, i2_out, sat_out):  # pragma: no cover - compiled
    """One tick of n SEA drives (see :mod:`.sea` for the model).

    In: joint state ``q`` rad, ``dq`` rad/s at the tick start; the setpoint law
    (``tau_ff`` Nm, ``q_des`` rad, ``dq_des`` rad/s, ``kp`` Nm/rad, ``kd`` Nm s/rad);
    ``powered`` (n,) bool (False: limp); ``ts`` (m,) substep start times in the tick, s;
    ``plant_mean_t`` mean of the plant's q sample times in the tick, s; ``kt_n`` output
    torque per motor ampere, Nm/A. Constants: substep ``h`` s, spring ``k`` Nm/rad and
    ``d`` Nm s/rad, torque-loop gains ``kpt``, ``kdt`` Nm s/rad, ``hj`` = h / J, torque
    limit ``lim`` Nm, motor peak ``tm`` Nm, friction ``fc`` Nm / ``eps`` rad/s / ``b``
    Nm s/rad, speed limit ``vlim`` and fade ``band`` rad/s, the deflection guard's
    ``a_brake`` rad/s^2 and ``dmax`` rad.
    In/out: spring motor end ``theta`` rad, ``dtheta`` rad/s.
    Out: coupling ``q_out`` rad, ``dq_out`` rad/s; measured joint torque at the tick end
    ``torque`` Nm; motor ``current`` A; ``i2_out`` mean squared current A^2;
    ``sat_out`` fraction of substeps at the current limit.
    """
    m = ts.shape[0]
    mtm = -tm
    t_end = m * h
    i2_den = m * kt_n ** 2
    for j in range(q.shape[0]):
        qj, dqj = q[j], dq[j]
        a0, slope, lo, hi = setpoint_band(tau_ff[j], kp[j], kd[j], q_des[j], dq_des[j],
                                          qj, dqj, lim, vlim, band)
        vary = slope != 0.0
        tau_set = 0.0 if vary else clip(a0, lo, hi)
        pw = powered[j]
        th, w = theta[j], dtheta[j]
        sum_dlt = 0.0
        sum_w = 0.0
        i2 = 0.0
        nsat = 0
        tau_m = 0.0
        for i in range(m):
            t = ts[i]
            if vary:
                tau_set = clip(a0 + slope * t, lo, hi)
            rel = w - dqj
            dlt = th - (qj + dqj * t)
            tau_s = k * dlt + d * rel
            tau_m = tau_set + kpt * (tau_set - tau_s) - kdt * rel
            sum_dlt += dlt
            sum_w += w
            # Deflection guard: above the motor speed from which full braking still
            # stops the spring end before the torque limit, brake at full current.
            if rel > 0.0:
                x = dmax - dlt
                if x <= 0.0 or rel > math.sqrt(a_brake * x):
                    tau_m = mtm
            elif rel < 0.0:
                x = dmax + dlt
                if x <= 0.0 or -rel > math.sqrt(a_brake * x):
                    tau_m = tm
            tau_m, at_limit = saturate(tau_m, tm)
            if at_limit and pw:
                nsat += 1
            if not pw:  # limp
                tau_m = tau_m * 0.0
            i2 += tau_m * tau_m
            w = w + hj * (tau_m - tau_s - fc * math.tanh(w / eps) - b * w)
            th = th + h * w
        theta[j], dtheta[j] = th, w
        torque[j] = k * (th - (qj + dqj * t_end)) + d * (w - dqj)
        current[j] = tau_m / kt_n
        # Momentum-consistent anchor (see .coupling): q_des = mean deflection + q at the
        # mean of the plant's sample times; dq_des = mean dtheta.
        q_out[j] = sum_dlt / m + qj + dqj * plant_mean_t
        dq_out[j] = sum_w / m
        i2_out[j] = i2 / i2_den
        sat_out[j] = nsat / m


@numba.njit(f"void({', '.join([_A] * 7)}, {_B}, {_A}, {_A}, {', '.join([_F] * 9)}, "
            f"{', '.join([_A] * 5)})", cache=True, nogil=True)
def wheel_substeps(q, dq, tau_ff, q_des, dq_des, kp, kd, powered, tau_m_state, ts,
                   alpha, kt_n, lim, tmax, vlim, band, fc, eps, b,
                   tau_out, torque, current, i2_out, sat_out):  # pragma: no cover - compiled
    """One tick of n wheel drives (see :mod:`.wheel_drive` for the model).

    In: as :func:`sea_substeps`; ``alpha`` the current loop's per-substep lag factor,
    ``lim`` joint torque limit Nm, ``tmax`` motor peak Nm. In/out: ``tau_m_state`` motor
    torque Nm. Out: ``tau_out`` tick-mean output torque Nm, ``torque`` output torque at
    the tick end Nm, ``current`` A, ``i2_out`` A^2, ``sat_out``.
    """
    m = ts.shape[0]
    mlim = -lim
    i2_den = m * kt_n ** 2
    for j in range(q.shape[0]):
        qj, dqj = q[j], dq[j]
        a0, slope, lo, hi = setpoint_band(tau_ff[j], kp[j], kd[j], q_des[j], dq_des[j],
                                          qj, dqj, lim, vlim, band)
        fric = fc * math.tanh(dqj / eps) + b * dqj
        vary = slope != 0.0
        tau_set = 0.0 if vary else clip(a0, lo, hi)
        pw = powered[j]
        on = 1.0 if pw else 0.0
        tau_m = tau_m_state[j]
        acc = 0.0
        i2 = 0.0
        nsat = 0
        for i in range(m):
            if vary:
                tau_set = clip(a0 + slope * ts[i], lo, hi)
            tau_m = (tau_m + alpha * (tau_set - tau_m)) * on
            tau_m, at_limit = saturate(tau_m, tmax)
            if at_limit and pw:
                nsat += 1
            i2 += tau_m * tau_m
            x = tau_m - fric
            acc += mlim if x < mlim else lim if x > lim else x
        tau_m_state[j] = tau_m
        tau_out[j] = acc / m
        x = tau_m - fric
        torque[j] = mlim if x < mlim else lim if x > lim else x
        current[j] = tau_m / kt_n
        i2_out[j] = i2 / i2_den
        sat_out[j] = nsat / m


@numba.njit("void(int64[::1], float64[:, ::1], int64[::1], float64[:, ::1], boolean[::1], "
            "boolean[::1], boolean[::1])", cache=True, nogil=True)
def take_commands(mode, cmd, new_mode, new_cmd, new_valid, supported,
                  valid):  # pragma: no cover - compiled
    """Validate fresh commands and keep the valid ones.

    In/out: the last valid command of each drive, ``mode`` int64 (n,) and ``cmd``
    (5, n) rows tau_ff Nm, q rad, dq rad/s, kp Nm/rad, kd Nm s/rad. In: the fresh ones
    (``new_mode``, ``new_cmd``, ``new_valid`` bool: one arrived); ``supported`` bool (5,)
    by mode. Out: ``valid`` bool (n,): arrived, a supported mode, finite, gains >= 0.
    """
    for i in range(mode.shape[0]):
        m = new_mode[i]
        ok = new_valid[i] and 0 <= m < supported.shape[0] and supported[m]
        for r in range(5):
            ok = ok and math.isfinite(new_cmd[r, i])
        ok = ok and new_cmd[3, i] >= 0 and new_cmd[4, i] >= 0
        valid[i] = ok
        if ok:
            mode[i] = m
            for r in range(5):
                cmd[r, i] = new_cmd[r, i]


@numba.njit("void(float64[::1], int64[::1], float64[:, ::1], boolean[::1], boolean[::1], "
            "float64[::1], boolean[::1], float64, float64, float64, float64, float64[:, ::1])",
            cache=True, nogil=True)
def setpoint_law(q, mode, cmd, freeze, damping, hold_q, freezing, freeze_kp, freeze_kd,
                 damping_kd, velocity_gain, law):  # pragma: no cover - compiled
    """The law each drive applies this tick, ``law`` (5, n) rows tau_ff, q_des, dq_des,
    kp, kd: the safe reactions (FREEZE at the position on entry, DAMPING) or the
    command's mode (TORQUE: no gains; VELOCITY: the velocity gain; JOINT_PD: as sent).
    In/out: ``hold_q`` rad and ``freezing`` bool, the FREEZE entry bookkeeping."""
    for i in range(q.shape[0]):
        fr = freeze[i]
        if fr and not freezing[i]:
            hold_q[i] = q[i]
        freezing[i] = fr
        if fr:
            law[0, i], law[1, i], law[2, i], law[3, i], law[4, i] = (
                0.0, hold_q[i], 0.0, freeze_kp, freeze_kd)
            continue
        law[1, i] = cmd[1, i]
        if damping[i]:
            law[0, i], law[2, i], law[3, i], law[4, i] = 0.0, 0.0, 0.0, damping_kd
            continue
        law[0, i], law[2, i] = cmd[0, i], cmd[2, i]
        if mode[i] == 1:  # TORQUE
            law[3, i], law[4, i] = 0.0, 0.0
        elif mode[i] == 3:  # VELOCITY
            law[3, i], law[4, i] = 0.0, velocity_gain
        else:
            law[3, i], law[4, i] = cmd[3, i], cmd[4, i]
