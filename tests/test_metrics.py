"""TruthMetrics: cost of transport (thesis eq. 2.5), distance/speeds, height RMSE, falls, digest."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_sim.falls import UP_AFTER_S
from robot_sim.metrics import COT_MIN_SPEED_MPS, G_MPS2, TruthMetrics

M_KG = 50.0
TICK_S = 0.0025
QUAT = np.array([1.0, 0.0, 0.0, 0.0])
Z16 = np.zeros(16)


def _feed(m: TruthMetrics, n: int, *, v=(0.0, 0.0, 0.0), tau=Z16, dq=Z16, z=0.5,
          h_ref: float | None = 0.5, fallen=(), start_tick=0, pos0=(0.0, 0.0)) -> None:
    v = np.asarray(v, dtype=float)
    for k in range(n):
        t = (start_tick + k) * TICK_S
        pos = np.array([pos0[0] + v[0] * t, pos0[1] + v[1] * t, z])
        f = fallen[k] if k < len(fallen) else False
        m.update(start_tick + k, pos, QUAT, v, tau, dq, h_ref, f)


def test_cot_mech_closed_form():
    # Constant power on two joints, 30 W and 10 W, at v = 0.8 m/s: every sample has
    # sum_j max(tau qdot, 0) = 40 W, so eq. 2.5 = n * 40 / (n m g v) = 40 / (m g v).
    tau = np.zeros(16)
    dq = np.zeros(16)
    tau[1], dq[1] = 10.0, 3.0    # +30 W
    tau[5], dq[5] = -5.0, -2.0   # +10 W
    tau[6], dq[6] = 7.0, -4.0    # -28 W: braking, ignored by max(., 0)
    m = TruthMetrics(M_KG, TICK_S)
    _feed(m, 400, v=(0.8, 0.0, 0.0), tau=tau, dq=dq)
    assert m.cot_mech == pytest.approx(40.0 / (M_KG * G_MPS2 * 0.8), rel=1e-12)


def test_cot_mech_negative_power_only_is_zero():
    tau = np.full(16, 2.0)
    dq = np.full(16, -1.0)
    m = TruthMetrics(M_KG, TICK_S)
    _feed(m, 100, v=(0.0, 1.0, 0.0), tau=tau, dq=dq)
    assert m.cot_mech == 0.0


def test_cot_mech_undefined_below_min_speed():
    tau = np.full(16, 1.0)
    m = TruthMetrics(M_KG, TICK_S)
    assert m.cot_mech is None  # no samples
    _feed(m, 100, v=(0.9 * COT_MIN_SPEED_MPS, 0.0, 0.0), tau=tau, dq=tau)
    assert m.cot_mech is None
    m2 = TruthMetrics(M_KG, TICK_S)
    _feed(m2, 100, v=(1.1 * COT_MIN_SPEED_MPS, 0.0, 0.0), tau=tau, dq=tau)
    assert m2.cot_mech == pytest.approx(16.0 / (M_KG * G_MPS2 * 1.1 * COT_MIN_SPEED_MPS))


def test_distance_and_speeds_straight_line():
    v = (0.6, -0.8, 0.3)  # horizontal speed 1.0; vertical ignored
    n = 401
    m = TruthMetrics(M_KG, TICK_S)
    _feed(m, n, v=v)
    assert m.distance_m == pytest.approx(1.0 * (n - 1) * TICK_S, rel=1e-9)
    assert m.mean_speed_mps == pytest.approx(1.0, rel=1e-12)
    assert m.max_speed_mps == pytest.approx(1.0, rel=1e-12)
    s = m.summary()
    assert s["distance_m"] == m.distance_m and s["falls"] == 0
    t_end = (n - 1) * TICK_S
    assert s["final_base_pos_m"] == pytest.approx([0.6 * t_end, -0.8 * t_end, 0.5], abs=1e-12)
    assert TruthMetrics(M_KG, TICK_S).summary()["final_base_pos_m"] is None


def test_max_and_mean_speed_differ_for_a_speed_step():
    m = TruthMetrics(M_KG, TICK_S)
    _feed(m, 100, v=(0.5, 0.0, 0.0))
    _feed(m, 100, v=(1.5, 0.0, 0.0), start_tick=100)
    assert m.mean_speed_mps == pytest.approx(1.0, rel=1e-12)
    assert m.max_speed_mps == pytest.approx(1.5, rel=1e-12)


def test_base_height_rmse_closed_form():
    # heights alternate ref + a and ref - 2a: RMSE = a sqrt((1 + 4) / 2)
    a, ref = 0.01, 0.6
    m = TruthMetrics(M_KG, TICK_S)
    for k in range(200):
        z = ref + (a if k % 2 == 0 else -2 * a)
        m.update(k, np.array([0.0, 0.0, z]), QUAT, np.zeros(3), Z16, Z16, ref, False)
    # ticks without a reference do not count
    m.update(200, np.array([0.0, 0.0, 5.0]), QUAT, np.zeros(3), Z16, Z16, None, False)
    assert m.base_height_rmse_m == pytest.approx(a * math.sqrt(2.5), rel=1e-9)
    assert TruthMetrics(M_KG, TICK_S).base_height_rmse_m is None


def test_a_fall_is_counted_once_until_the_robot_is_up_again():
    m = TruthMetrics(M_KG, TICK_S)
    _feed(m, 4, fallen=(True, True, False, True))  # not up again in between
    assert m.falls == 1
    up = int(round(UP_AFTER_S / TICK_S))
    m1 = TruthMetrics(M_KG, TICK_S)
    _feed(m1, 2 * up + 4, fallen=(True,) + (False,) * (up + 1) + (True,))
    assert m1.falls == 2
    m2 = TruthMetrics(M_KG, TICK_S)
    _feed(m2, 50, fallen=(False,) * 10 + (True,) * 40)
    assert m2.falls == 1


def _digest(poses: list[np.ndarray], every: int = 40) -> str:
    m = TruthMetrics(M_KG, TICK_S, digest_every_ticks=every)
    for k, p in enumerate(poses):
        m.update(k, p[:3], p[3:], np.zeros(3), Z16, Z16, None, False)
    return m.digest


def _trajectory(seed: int, n: int = 200) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = rng.standard_normal(4)
        out.append(np.concatenate([rng.uniform(-2, 2, 3), q / np.linalg.norm(q)]))
    return out


def test_digest_identical_sequences_identical():
    assert _digest(_trajectory(3)) == _digest(_trajectory(3))
    assert _digest(_trajectory(3)) != _digest(_trajectory(4))


def test_digest_resolution_1e9():
    base = _trajectory(5)
    # a value far from a rounding boundary, so that 1e-12 cannot cross one
    base[80][0] = 0.1234567891234
    big = [p.copy() for p in base]
    big[80][0] += 1e-6  # tick 80 is sampled (80 % 40 == 0)
    tiny = [p.copy() for p in base]
    tiny[80][0] += 1e-12
    assert _digest(big) != _digest(base)
    assert _digest(tiny) == _digest(base)


def test_digest_negative_zero_equals_zero():
    a = _trajectory(6)
    b = [p.copy() for p in a]
    a[40][1] = 0.0
    b[40][1] = -0.0
    a[0][4] = 1e-12   # rounds to +0.0
    b[0][4] = -1e-12  # rounds to -0.0, must be folded
    assert _digest(a) == _digest(b)


def test_digest_ignores_non_sampled_ticks():
    a = _trajectory(7)
    b = [p.copy() for p in a]
    b[41][:3] += 1.0
    b[79][3:] = (0.0, 1.0, 0.0, 0.0)
    assert _digest(a) == _digest(b)
    c = [p.copy() for p in a]
    c[120][2] += 1.0
    assert _digest(a) != _digest(c)
