"""The plant's compiled joint torque law equals its numpy form, bitwise."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_sim.joint_law import apply_joint_law

N = 16


def _numpy_law(q, dq, tau_ff, kp, kd, q_des, dq_des, limit, vlimit):
    tau = tau_ff + kp * (q_des - q) + kd * (dq_des - dq)
    tau = np.clip(tau, -limit, limit)
    return np.where((np.abs(dq) >= vlimit) & (tau * dq > 0), 0.0, tau)


def _arr(data, scale, n=N):
    return np.array(data.draw(st.lists(st.floats(-1, 1), min_size=n, max_size=n))) * scale


@settings(max_examples=80, deadline=None)
@given(st.data())
def test_joint_law_equals_numpy_bitwise(data):
    nq, nv = N + 7, N + 6
    qpos, qvel = _arr(data, 3.0, nq), _arr(data, 20.0, nv)
    qadr, vadr = np.arange(7, nq, dtype=np.int64), np.arange(6, nv, dtype=np.int64)
    act = np.random.default_rng(0).permutation(N).astype(np.int64)
    tau_ff, q_des, dq_des = _arr(data, 200.0), _arr(data, 3.0), _arr(data, 20.0)
    kp, kd = np.abs(_arr(data, 500.0)), np.abs(_arr(data, 20.0))
    limit, vlimit = np.full(N, 80.0), np.full(N, 7.5)
    tau, ctrl = np.empty(N), np.zeros(N)
    ok = apply_joint_law(qpos, qvel, qadr, vadr, act, tau_ff, kp, kd, q_des, dq_des, limit,
                         vlimit, tau, ctrl)
    ref = _numpy_law(qpos[qadr], qvel[vadr], tau_ff, kp, kd, q_des, dq_des, limit, vlimit)
    assert ok
    assert np.array_equal(tau, ref)
    assert np.array_equal(ctrl[act], ref)
    assert np.abs(tau).max() <= 80.0


def test_joint_law_reports_a_nan_and_still_writes_ctrl():
    """The guard reads ctrl: a NaN torque must reach it, and the caller must not step."""
    qpos, qvel = np.zeros(N + 7), np.zeros(N + 6)
    qadr, vadr = np.arange(7, N + 7, dtype=np.int64), np.arange(6, N + 6, dtype=np.int64)
    act = np.arange(N, dtype=np.int64)
    z = np.zeros(N)
    tau_ff = z.copy()
    tau_ff[3] = np.nan
    tau, ctrl = np.empty(N), np.zeros(N)
    lim = np.full(N, 80.0)
    assert not apply_joint_law(qpos, qvel, qadr, vadr, act, tau_ff, z, z, z, z, lim, lim,
                               tau, ctrl)
    assert np.isnan(ctrl[3])
    qvel[0] = np.inf  # a bad state, finite torques
    assert not apply_joint_law(qpos, qvel, qadr, vadr, act, z, z, z, z, z, lim, lim, tau, ctrl)
