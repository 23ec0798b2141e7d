"""IMU and encoder models: noise statistics, bias random walk, reproducibility, bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_model.imu import ImuParams
from robot_sim.sensors import EncoderModel, EncoderParams, ImuModel
from rwlink.errors import ConfigError

DT = 1.0 / 400.0
A_TRUE = np.array([0.3, -0.2, 9.81])
W_TRUE = np.array([0.01, 0.5, -0.3])


def _noise_only(**kw) -> ImuParams:
    base = {"accel_bias_random_walk": 0.0, "gyro_bias_random_walk": 0.0,
            "initial_accel_bias_std": 0.0, "initial_gyro_bias_std": 0.0}
    return ImuParams(**{**base, **kw})


def test_defaults_are_the_documented_datasheet_class():
    p = ImuParams()
    assert p.gyro_noise_density == pytest.approx(math.radians(0.01))
    assert p.accel_noise_density == pytest.approx(60e-6 * 9.80665)
    assert p.rate_hz == 400.0 and p.period_s == pytest.approx(DT)


def test_white_noise_std_matches_density_over_sqrt_dt():
    p = _noise_only()
    imu = ImuModel(p, np.random.default_rng(1))
    samples = [imu.measure(A_TRUE, W_TRUE, DT) for _ in range(20000)]
    accel = np.array([s[0] for s in samples]) - A_TRUE
    gyro = np.array([s[1] for s in samples]) - W_TRUE
    np.testing.assert_allclose(accel.std(axis=0), p.accel_noise_density / math.sqrt(DT),
                               rtol=0.05)
    np.testing.assert_allclose(gyro.std(axis=0), p.gyro_noise_density / math.sqrt(DT),
                               rtol=0.05)
    # Unbiased: the mean error is within a few standard errors of zero.
    assert np.all(np.abs(accel.mean(axis=0)) < 5 * accel.std(axis=0) / math.sqrt(len(accel)))


def test_bias_random_walk_variance_grows_linearly_in_time():
    p = ImuParams(initial_accel_bias_std=0.0, initial_gyro_bias_std=0.0)
    runs, steps = 500, 200
    rng = np.random.default_rng(2)
    # Bias at step 100 and 200 of each run, normalised by the walk's density so the 3 accel
    # and 3 gyro axes pool into 6 independent unit walks per run.
    scale = np.r_[[p.accel_bias_random_walk] * 3, [p.gyro_bias_random_walk] * 3]
    half, full = [], []
    for _ in range(runs):
        imu = ImuModel(p, rng)
        for k in range(1, steps + 1):
            imu.measure(A_TRUE, W_TRUE, DT)
            if k == steps // 2:
                half.append(np.r_[imu.accel_bias, imu.gyro_bias] / scale)
        full.append(np.r_[imu.accel_bias, imu.gyro_bias] / scale)
    for biases, t in ((half, steps // 2 * DT), (full, steps * DT)):
        var = np.mean(np.square(biases))  # zero-mean walk started at 0
        assert var == pytest.approx(t, rel=0.10)


def test_initial_bias_spread():
    p = ImuParams()
    rng = np.random.default_rng(3)
    b = np.array([ImuModel(p, rng).gyro_bias for _ in range(4000)])
    assert b.std() == pytest.approx(p.initial_gyro_bias_std, rel=0.05)


def test_measurement_includes_the_current_bias():
    p = ImuParams(accel_noise_density=0.0, gyro_noise_density=0.0)
    imu = ImuModel(p, np.random.default_rng(4))
    accel, gyro = imu.measure(A_TRUE, W_TRUE, DT)
    np.testing.assert_allclose(accel, A_TRUE + imu.accel_bias, rtol=0, atol=1e-15)
    np.testing.assert_allclose(gyro, W_TRUE + imu.gyro_bias, rtol=0, atol=1e-15)


def _imu_run(seed: int, n: int = 50) -> np.ndarray:
    imu = ImuModel(ImuParams(), np.random.default_rng(seed))
    return np.array([np.r_[imu.measure(A_TRUE, W_TRUE, DT)] for _ in range(n)])


def test_same_seed_same_samples_different_seed_different():
    np.testing.assert_array_equal(_imu_run(7), _imu_run(7))
    assert not np.any(_imu_run(7) == _imu_run(8))
    enc = [EncoderModel(EncoderParams(position_noise_std_rad=1e-3), np.random.default_rng(s))
           for s in (7, 7, 8)]
    q, dq = np.linspace(-1, 1, 12), np.zeros(12)
    out = [np.r_[e.measure(q, dq)] for e in enc]
    np.testing.assert_array_equal(out[0], out[1])
    assert not np.array_equal(out[0], out[2])


def test_state_snapshot_replays_exactly():
    imu = ImuModel(ImuParams(), np.random.default_rng(9))
    for _ in range(10):
        imu.measure(A_TRUE, W_TRUE, DT)
    snap = imu.state()
    first = [np.r_[imu.measure(A_TRUE, W_TRUE, DT)] for _ in range(20)]
    imu.set_state(snap)
    again = [np.r_[imu.measure(A_TRUE, W_TRUE, DT)] for _ in range(20)]
    np.testing.assert_array_equal(first, again)

    enc = EncoderModel(EncoderParams(position_noise_std_rad=1e-3), np.random.default_rng(9))
    snap = enc.state()
    a = enc.measure(np.zeros(3), np.zeros(3))
    enc.set_state(snap)
    b = enc.measure(np.zeros(3), np.zeros(3))
    np.testing.assert_array_equal(np.r_[a], np.r_[b])


def test_zero_noise_is_exact_pass_through():
    imu = ImuModel(ImuParams.ideal(), np.random.default_rng(0))
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, w = rng.normal(size=3), rng.normal(size=3)
        accel, gyro = imu.measure(a, w, DT)
        np.testing.assert_array_equal(accel, a)
        np.testing.assert_array_equal(gyro, w)
    enc = EncoderModel(EncoderParams.ideal(), np.random.default_rng(0))
    q, dq = rng.normal(size=12), rng.normal(size=12)
    q_meas, dq_meas = enc.measure(q, dq)
    np.testing.assert_array_equal(q_meas, q)
    np.testing.assert_array_equal(dq_meas, dq)


def test_quantization_error_is_bounded_by_half_a_step():
    p = EncoderParams(position_noise_std_rad=0.0, velocity_noise_std_radps=0.0)
    res = p.position_resolution_rad
    assert res == pytest.approx(2 * math.pi / 2**18)
    enc = EncoderModel(p, np.random.default_rng(0))
    q = np.random.default_rng(1).uniform(-4 * math.pi, 4 * math.pi, 100000)
    q_meas, _ = enc.measure(q, np.zeros_like(q))
    err = np.abs(q_meas - q)
    assert err.max() <= res / 2 * (1 + 1e-9)
    assert err.max() > 0.45 * res  # really quantized, not passed through
    steps = q_meas / res
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)


def test_encoder_velocity_noise_std():
    p = EncoderParams(velocity_noise_std_radps=0.02)
    enc = EncoderModel(p, np.random.default_rng(5))
    _, dq = enc.measure(np.zeros(50000), np.ones(50000))
    assert (dq - 1.0).std() == pytest.approx(0.02, rel=0.05)


@pytest.mark.parametrize("field", ["accel_noise_density", "accel_bias_random_walk",
                                   "gyro_noise_density", "gyro_bias_random_walk",
                                   "initial_accel_bias_std", "initial_gyro_bias_std",
                                   "rate_hz"])
@pytest.mark.parametrize("bad", [-1e-3, float("nan"), float("inf"), "1", True])
def test_bad_imu_params_raise_config_error_naming_field(field, bad):
    with pytest.raises(ConfigError, match=field):
        ImuParams(**{field: bad})


def test_zero_rate_and_bad_encoder_params():
    with pytest.raises(ConfigError, match="rate_hz"):
        ImuParams(rate_hz=0.0)
    for field in ("position_resolution_rad", "position_noise_std_rad",
                  "velocity_noise_std_radps"):
        with pytest.raises(ConfigError, match=field):
            EncoderParams(**{field: -1.0})


def test_bad_inputs_raise():
    imu = ImuModel(ImuParams(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="true_accel_B"):
        imu.measure(np.zeros(2), np.zeros(3), DT)
    with pytest.raises(ValueError, match="dt_s"):
        imu.measure(np.zeros(3), np.zeros(3), 0.0)
    enc = EncoderModel(EncoderParams(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="dq"):
        enc.measure(np.zeros(3), np.zeros(4))
    with pytest.raises(TypeError, match="Generator"):
        ImuModel(ImuParams(), 0)  # type: ignore[arg-type]
