"""The compiled substep loops of the drives equal their Python source, bitwise.

numba compiles the loops without fast-math, so every operation is the same IEEE double
operation as in Python; a difference would mean a reordered or contracted expression
(and lockstep runs that depend on whether numba compiled the kernel).
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from actuator_emulator.drives import SeaDriveBank, SeaParams, WheelDriveBank, WheelDriveParams
from actuator_emulator.drives.kernels import sea_substeps, wheel_substeps

N = 6
_f = st.floats(-1.0, 1.0, allow_nan=False)


def _vec(data, scale: float) -> np.ndarray:
    return np.array(data.draw(st.lists(_f, min_size=N, max_size=N)), float) * scale


def _inputs(data):
    """Joint state, a setpoint law and power flags spanning rest to saturation."""
    q, dq = _vec(data, 2.0), _vec(data, 12.0)  # rad, rad/s (beyond the speed limits)
    tau_ff, q_des, dq_des = _vec(data, 150.0), _vec(data, 2.0), _vec(data, 12.0)
    kp, kd = np.abs(_vec(data, 400.0)), np.abs(_vec(data, 10.0))
    kp[data.draw(st.integers(0, N - 1))] = 0.0  # a constant setpoint (slope 0) too
    powered = np.array(data.draw(st.lists(st.booleans(), min_size=N, max_size=N)))
    return q, dq, tau_ff, q_des, dq_des, kp, kd, powered


def _both(kernel, args: list, outputs: int, state: tuple[int, ...]):
    """Run the compiled kernel and its Python source on copies; return both results."""
    results = []
    for fn in (kernel, kernel.py_func):
        a = [x.copy() if isinstance(x, np.ndarray) else x for x in args]
        outs = [np.full(len(args[0]), np.nan) for _ in range(outputs)]
        fn(*a, *outs)
        results.append([a[i] for i in state] + outs)
    return results


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_sea_kernel_equals_python_bitwise(data):
    bank = SeaDriveBank(N, SeaParams())
    (h, k, d, kpt, kdt, hj, lim, tm, fc, eps, b, vlim, band, a_brake, dmax) = bank._constants()
    q, dq, tau_ff, q_des, dq_des, kp, kd, powered = _inputs(data)
    theta, dtheta = q + _vec(data, 0.03), dq + _vec(data, 5.0)
    args = [q, dq, tau_ff, q_des, dq_des, kp, kd, powered, theta, dtheta, bank._t,
            bank._plant_mean_t, bank._kt_n, h, k, d, kpt, kdt, hj, lim, tm, fc, eps, b,
            vlim, band, a_brake, dmax]
    compiled, python = _both(sea_substeps, args, 6, (8, 9))
    for c, p in zip(compiled, python, strict=True):
        assert np.array_equal(c, p), (c, p)
    assert np.isfinite(compiled[0]).all()


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_wheel_kernel_equals_python_bitwise(data):
    p = WheelDriveParams()
    bank = WheelDriveBank(N, p)
    q, dq, tau_ff, q_des, dq_des, kp, kd, powered = _inputs(data)
    dq = dq * 5.0  # wheels spin up to and past 50 rad/s
    tau_m = _vec(data, 40.0)
    args = [q, dq, tau_ff, q_des, dq_des, kp, kd, powered, tau_m, bank._t, bank._alpha,
            bank._kt_n, p.torque_limit_nm, p.motor_peak_torque_nm, p.speed_limit_radps,
            p.speed_limit_band_radps, p.coulomb_friction_nm, p.friction_smoothing_radps,
            p.viscous_friction_nms_per_rad]
    compiled, python = _both(wheel_substeps, args, 5, (8,))
    for c, p_ in zip(compiled, python, strict=True):
        assert np.array_equal(c, p_), (c, p_)


def test_kernels_saturate_where_the_python_source_does():
    """A case with every branch taken: current limit, deflection guard, limp, fade."""
    bank = SeaDriveBank(3, SeaParams())
    consts = bank._constants()
    q, dq = np.array([0.0, 0.1, -0.1]), np.array([0.0, 7.2, -9.0])
    law = [np.array([80.0, -80.0, 20.0]), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3)]
    powered = np.array([True, True, False])
    args = [q, dq, *law, powered, q + 0.05, dq - 20.0, bank._t, bank._plant_mean_t,
            bank._kt_n, *consts]
    compiled, python = _both(sea_substeps, args, 6, (8, 9))
    sat = compiled[-1]
    assert sat[0] > 0 and sat[2] == 0.0  # saturated while powered; limp never counts
    for c, p in zip(compiled, python, strict=True):
        assert np.array_equal(c, p)
