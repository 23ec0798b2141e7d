"""Swing height profile and Raibert foothold heuristic."""

from __future__ import annotations

import numpy as np
import pytest

from motion.gait import FootholdGains, hip_velocity_xy, raibert_foothold, swing_height
from rwlink.errors import ConfigError

T_SW = 0.4  # [s]
H = 0.1  # [m]


def test_zero_velocity_and_acceleration_at_liftoff_and_touchdown() -> None:
    s = swing_height(np.array([0.0, 1.0]), T_SW, H)
    np.testing.assert_array_equal(s.pos_m, 0.0)
    np.testing.assert_array_equal(s.vel_mps, 0.0)
    np.testing.assert_array_equal(s.acc_mps2, 0.0)


def test_apex_reached_at_mid_swing() -> None:
    assert abs(float(swing_height(0.5, T_SW, H).pos_m) - H) < 1e-9
    assert abs(float(swing_height(0.5, T_SW, H).vel_mps)) < 1e-12
    p = np.linspace(0.0, 1.0, 100_001)
    z = swing_height(p, T_SW, H).pos_m
    assert z.max() <= H + 1e-12
    assert p[np.argmax(z)] == pytest.approx(0.5, abs=1e-5)
    assert (z[1:-1] > 0).all()  # above the terrain during the whole swing


def test_profile_is_continuous_including_the_ground_outside() -> None:
    p = np.linspace(-0.2, 1.2, 140_001)
    dp = p[1] - p[0]
    s = swing_height(p, T_SW, H)
    # Lipschitz bounds from the largest derivative: no jumps in position or velocity.
    assert np.abs(np.diff(s.pos_m)).max() <= np.abs(s.vel_mps).max() * T_SW * dp * 1.001
    assert np.abs(np.diff(s.vel_mps)).max() <= np.abs(s.acc_mps2).max() * T_SW * dp * 1.001
    outside = (p < 0) | (p > 1)
    assert not s.pos_m[outside].any() and not s.vel_mps[outside].any()


def test_finite_differences_match_velocity_and_acceleration() -> None:
    # Time-domain central differences, z(t) = z(t / T_sw): checks the 1/T_sw and 1/T_sw^2 scaling too.
    t = np.linspace(0.01, T_SW - 0.01, 397)

    def z(tt: np.ndarray):
        return swing_height(tt / T_SW, T_SW, H)

    s = z(t)
    h1 = 1e-6  # [s]: truncation ~h^2 |z'''| ~ 1e-10 m/s, rounding ~eps z / h ~ 1e-11 m/s
    fd_vel = (z(t + h1).pos_m - z(t - h1).pos_m) / (2 * h1)
    np.testing.assert_allclose(fd_vel, s.vel_mps, rtol=0, atol=1e-6)  # vs |v| up to ~0.56 m/s
    h2 = 1e-4  # [s]: truncation ~h^2 |z''''| / 12 ~ 1e-4 m/s^2, rounding ~eps z / h^2 ~ 1e-9
    fd_acc = (z(t + h2).pos_m - 2 * s.pos_m + z(t - h2).pos_m) / h2**2
    np.testing.assert_allclose(fd_acc, s.acc_mps2, rtol=0, atol=1e-3)  # vs |a| up to ~15 m/s^2
    fd_acc_v = (z(t + h1).vel_mps - z(t - h1).vel_mps) / (2 * h1)
    np.testing.assert_allclose(fd_acc_v, s.acc_mps2, rtol=0, atol=1e-5)


def test_shorter_swing_is_faster() -> None:
    p = np.array([0.25])
    assert swing_height(p, 0.2, H).vel_mps == pytest.approx(2 * swing_height(p, 0.4, H).vel_mps)
    assert swing_height(p, 0.4, 0.2).pos_m == pytest.approx(2 * swing_height(p, 0.4, 0.1).pos_m)


@pytest.mark.parametrize("args", [(0.5, 0.0, H), (0.5, -1.0, H), (0.5, T_SW, -0.1), (0.5, float("inf"), H)])
def test_swing_rejects_bad_parameters(args: tuple) -> None:
    with pytest.raises(ConfigError):
        swing_height(*args)


def test_foothold_at_rest_is_under_the_hip() -> None:
    hip = np.array([[0.3, 0.2], [0.3, -0.2], [-0.3, 0.2], [-0.3, -0.2]])
    zero = np.zeros((4, 2))
    np.testing.assert_allclose(raibert_foothold(hip, zero, zero, 0.425, 0.5), hip)


def test_foothold_feedforward_is_half_the_stance_displacement() -> None:
    v = np.array([1.0, -0.5])
    r = raibert_foothold(np.zeros(2), v, v, 0.425, 0.5)
    np.testing.assert_allclose(r, v * 0.425 / 2, atol=1e-15)


def test_foothold_feedback_steps_ahead_when_too_fast() -> None:
    v_ref = np.array([1.0, 0.0])
    v = np.array([1.5, 0.0])
    k, h, g = 0.3, 0.5, 9.81
    r = raibert_foothold(np.zeros(2), v, v_ref, 0.4, h, FootholdGains(k_feedback=k), g)
    np.testing.assert_allclose(r, v * 0.2 + k * np.sqrt(h / g) * (v - v_ref), atol=1e-15)
    assert r[0] > raibert_foothold(np.zeros(2), v, v, 0.4, h)[0]  # stabilising sign


def test_foothold_broadcasts_per_leg_stance_durations() -> None:
    v = np.tile([1.0, 0.0], (4, 1))
    r = raibert_foothold(np.zeros((4, 2)), v, v, np.array([0.2, 0.4, 0.6, 0.8]), 0.5)
    np.testing.assert_allclose(r[:, 0], [0.1, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(r[:, 1], 0.0)


def test_hip_velocity_adds_yaw_rate_cross_offset() -> None:
    v = hip_velocity_xy(np.array([1.0, 0.0]), 2.0, np.array([[0.3, 0.2], [-0.3, -0.2]]))
    np.testing.assert_allclose(v, [[1.0 - 0.4, 0.6], [1.0 + 0.4, -0.6]])


def test_foothold_rejects_bad_parameters() -> None:
    with pytest.raises(ConfigError):
        raibert_foothold(np.zeros(2), np.zeros(2), np.zeros(2), 0.4, 0.0)
    with pytest.raises(ConfigError):
        FootholdGains(k_feedback=-1.0)
