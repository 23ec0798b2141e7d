"""Plant core: config validation, reset/start pose, torque limits, NaN guard, wheel
rolling/slip physics, sensors in the loop, determinism, mud."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from controller.config import ImpedanceGains
from controller.impedance import ImpedanceController
from robot_model import LEGS, wheel_site_name
from robot_model.imu import ImuParams
from robot_model.robot import load_description
from robot_sim.config import PlantConfig, StartPose
from robot_sim.description import wheel_contacts_mj
from robot_sim.plant import DROP_CLEARANCE_M, JointTargets, Plant, tilt_rad
from robot_sim.sensors import EncoderParams
from robot_sim.terrain import Flat, Incline, Mud, Step
from rwlink.errors import ConfigError, SimulationError

G = 9.81
EZ = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def desc():
    return load_description()


def _plant(seed: int = 0, dump_dir=None, **cfg) -> Plant:
    return Plant(PlantConfig(**cfg), np.random.default_rng(seed), dump_dir)


def _hold(plant: Plant, gains: ImpedanceGains | None = None, wheel_tau: float = 0.0):
    """A function giving the impedance-controller command for the current plant state."""
    c = ImpedanceController(plant.desc, gains or ImpedanceGains())

    def u() -> JointTargets:
        o = c.step(plant.sense().joint_pos_rad)
        tau = o.tau_ff.copy()
        tau[3::4] += wheel_tau
        return JointTargets(o.q_des, o.dq_des, tau, o.kp, o.kd)
    return u


def _run(plant: Plant, u, seconds: float, each=None) -> None:
    for _ in range(int(round(seconds / plant.cfg.tick_s))):
        plant.step(u())
        if each is not None:
            each()


# --- configuration -------------------------------------------------------------------

def test_physics_dt_above_1ms_rejected():
    with pytest.raises(ConfigError, match="physics_dt_s"):
        PlantConfig(physics_dt_s=0.002, tick_s=0.004)
    PlantConfig(physics_dt_s=0.001, tick_s=0.003)  # the limit itself is fine


@pytest.mark.parametrize("tick", [0.0026, 0.0004, 0.0])
def test_tick_not_a_multiple_of_physics_dt_rejected(tick):
    with pytest.raises(ConfigError, match="tick_s"):
        PlantConfig(physics_dt_s=0.0005, tick_s=tick)


def test_substeps():
    assert PlantConfig(physics_dt_s=0.0005, tick_s=0.0025).substeps == 5


# --- reset / start pose --------------------------------------------------------------

def test_reset_start_pose_and_wheels_touch(desc):
    p = _plant(start=StartPose(x_m=0.7, y_m=-0.4, yaw_deg=30.0))
    tr = p.truth()
    np.testing.assert_allclose(tr.base_pos_m[:2], (0.7, -0.4), atol=1e-12)
    w, _, _, z = tr.base_quat_wxyz
    assert math.degrees(2 * math.atan2(z, w)) == pytest.approx(30.0, abs=1e-9)
    # The joint jitter moves the wheels; the lowest one starts DROP_CLEARANCE_M up.
    assert min(wheel_contacts_mj(p.model, p.data, desc)[:, 2]) == pytest.approx(
        DROP_CLEARANCE_M, abs=1e-9)
    assert tr.base_pos_m[2] == pytest.approx(desc.stand_base_height_m, abs=0.01)
    _run(p, _hold(p), 0.1)
    tr = p.truth()
    assert tr.wheel_contact.all()
    assert not tr.body_contact
    np.testing.assert_allclose(tr.base_pos_m[:2], (0.7, -0.4), atol=0.005)


@pytest.mark.parametrize("terrain, x, top", [
    ((Flat(), Step(start_x_m=-2.0, height_m=0.15, length_m=4.0, width_m=3.0)), 0.0, 0.15),
    ((Flat(), Incline(start_x_m=-3.0, length_m=2.0, angle_deg=5.0, plateau_m=3.0,
                      width_m=3.0)), 0.5, 2.0 * math.tan(math.radians(5.0))),
])
def test_reset_places_robot_on_top_of_raised_terrain(desc, terrain, x, top):
    p = _plant(terrain=terrain, start=StartPose(x_m=x))
    assert min(wheel_contacts_mj(p.model, p.data, desc)[:, 2]) == pytest.approx(
        top + DROP_CLEARANCE_M, abs=1e-9)
    _run(p, _hold(p), 0.2)
    tr = p.truth()
    assert tr.wheel_contact.all() and not tr.body_contact
    # settled on the top surface: within 1 cm of the stand height above it
    assert tr.base_pos_m[2] - top == pytest.approx(desc.stand_base_height_m, abs=0.01)
    assert p.start_height_m == pytest.approx(desc.stand_base_height_m, abs=0.01)


# --- torque limits -------------------------------------------------------------------

def test_torque_limits_never_exceeded(desc):
    p = _plant()
    rng = np.random.default_rng(5)
    lim = desc.effort_limits
    assert np.all(lim[3::4] == 32.0) and np.all(np.delete(lim, np.s_[3::4]) == 80.0)
    saturated = np.zeros(16, dtype=bool)
    for k in range(200):
        u = JointTargets(q_des=rng.uniform(-3, 3, 16), dq_des=rng.uniform(-50, 50, 16),
                         tau_ff=rng.choice([-1e4, 1e4], 16), kp=np.full(16, 1e5),
                         kd=np.full(16, 1e3))
        p.step(u)
        tau = p.truth().joint_tau_nm
        ctrl = p.data.ctrl[p._act]
        assert np.all(np.abs(tau) <= lim + 1e-12), k
        assert np.all(np.abs(ctrl) <= lim + 1e-12), k
        assert np.all(np.abs(p.data.actuator_force[p._act]) <= lim + 1e-9), k
        np.testing.assert_array_equal(tau, p.sense().joint_tau_nm)
        saturated |= np.isclose(np.abs(tau), lim)
    assert saturated.all()  # the command really was beyond the limits on every joint


# --- NaN guard -----------------------------------------------------------------------

@pytest.mark.parametrize("where", ["qvel", "tau_ff"])
def test_nan_guard_raises_and_dumps(tmp_path, where):
    history = 50
    p = _plant(dump_dir=tmp_path, nan_history_ticks=history)
    u = _hold(p)
    _run(p, u, 80 * p.cfg.tick_s)
    bad = u()
    if where == "qvel":
        p.data.qvel[8] = np.nan
    else:
        bad.tau_ff[5] = np.nan
    with pytest.raises(SimulationError, match="non-finite") as err:
        p.step(bad)
    assert "tick 81" in str(err.value) and "nan_dump.npz" in str(err.value)
    assert "t = 0.2025 s" in str(err.value)
    dump = np.load(tmp_path / "nan_dump.npz")
    n = len(dump["tick"])
    assert 1 <= n <= history
    assert dump["qpos"].shape == (n, 23) and dump["qvel"].shape == (n, 22)
    assert dump["ctrl"].shape[0] == n
    np.testing.assert_array_equal(dump["tick"], np.arange(81 - n + 1, 82))
    last = np.concatenate([dump["qpos"][-1], dump["qvel"][-1], dump["ctrl"][-1]])
    assert not np.isfinite(last).all()
    assert np.isfinite(dump["qpos"][:-1]).all() and np.isfinite(dump["qvel"][:-1]).all()


# --- wheel rolling and slip ----------------------------------------------------------

def _wheel_frames(p: Plant, i: int):
    s = p.data.site(wheel_site_name(LEGS[i]))
    axis = s.xmat.reshape(3, 3) @ p.desc.wheel_axes_local[i]
    roll = np.cross(axis, EZ)
    return axis / np.linalg.norm(axis), roll / np.linalg.norm(roll)


def _contact_material_velocity(p: Plant) -> np.ndarray:
    """(4, 2): per wheel, velocity of the wheel's material point at its terrain contact
    (mean MuJoCo contact position) along the wheel axis (lateral slip) and along the
    rolling direction (longitudinal slip), m/s; NaN if the wheel has no contact."""
    m, d = p.model, p.data
    out = np.full((4, 2), np.nan)
    for i in range(4):
        g = p._wheel_geoms[i]
        pts = [c.pos for c in d.contact[: d.ncon] if g in (c.geom1, c.geom2)]
        if not pts:
            continue
        jac = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jac, None, np.mean(pts, axis=0), m.geom_bodyid[g])
        v = jac @ d.qvel
        axis, roll = _wheel_frames(p, i)
        out[i] = v @ axis, v @ roll
    return out


def _launch(p: Plant, vx: float) -> None:
    """Base forward velocity vx (world) and wheel spins that make every contact roll."""
    m, d = p.model, p.data
    d.qvel[0] = vx
    mujoco.mj_forward(m, d)
    cps = wheel_contacts_mj(m, d, p.desc)
    for i in range(4):
        k = p._vadr[4 * i + 3]
        jac = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jac, None, cps[i], m.geom_bodyid[p._wheel_geoms[i]])
        _, roll = _wheel_frames(p, i)
        d.qvel[k] = 0.0
        d.qvel[k] = -(jac @ d.qvel) @ roll / (jac[:, k] @ roll)
    mujoco.mj_forward(m, d)


FREE_WHEELS = ImpedanceGains(kp_wheel_nm_per_rad=0.0, kd_wheel_nms_per_rad=0.0)


def _roll(vx: float, seconds: float, push_y_n: float = 0.0, seed: int = 1):
    p = _plant(seed)
    u = _hold(p, FREE_WHEELS)
    _run(p, u, 0.1)  # settle on the wheels
    _launch(p, vx)
    x0 = p.truth().base_pos_m.copy()
    slip = []
    base = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_BODY, "base")

    def each():
        slip.append(_contact_material_velocity(p))
    p.data.xfrc_applied[base, 1] = push_y_n
    _run(p, u, seconds, each)
    return p, np.array(slip), p.truth().base_pos_m - x0


def test_wheels_roll_without_lateral_slip():
    """Measured (seed 1, 1 m/s, 1 s): mean |lateral slip| 1.1-1.2 mm/s per wheel (max 1.7
    mm/s), mean |longitudinal slip| 0.08-0.2 mm/s, travelled 0.996 m. A wheel that does
    not roll (wrong cylinder axis, braked wheel) slips ~1 m/s; bound 5 mm/s."""
    p, slip, dx = _roll(1.0, 1.0)
    assert not np.isnan(slip).any(), "a wheel lost contact"
    lat = np.abs(slip[:, :, 0]).mean(axis=0)
    lon = np.abs(slip[:, :, 1]).mean(axis=0)
    print(f"rolling: mean |lateral slip| {np.round(lat * 1e3, 2)} mm/s, "
          f"mean |longitudinal slip| {np.round(lon * 1e3, 2)} mm/s, dx {np.round(dx, 3)} m")
    assert lat.max() < 0.005
    assert lon.max() < 0.005
    assert dx[0] > 0.5
    assert abs(dx[1]) < 0.01
    assert not p.fallen(p.truth())


def test_lateral_push_does_not_slide_robot_sideways():
    """0.1 m g sideways on the base (friction 1: far below mu m g) while rolling freely at
    1 m/s for 1 s. Measured: lateral displacement 15 mm (mostly leg compliance), mean
    lateral contact slip <= 4.3 mm/s (soft-contact creep). Without lateral friction the
    base would slide 0.5 g t^2 = 0.49 m."""
    mg = load_description().total_mass_kg * G
    p, slip, dx = _roll(1.0, 1.0, push_y_n=0.1 * mg)
    lat = np.abs(slip[:, :, 0]).mean(axis=0)
    print(f"pushed: dy {dx[1] * 1e3:.1f} mm, mean |lateral slip| {np.round(lat * 1e3, 2)} mm/s")
    assert not np.isnan(slip).any()
    assert abs(dx[1]) < 0.03
    assert lat.max() < 0.01
    assert dx[0] > 0.5
    assert not p.fallen(p.truth())


# --- sensors in the loop -------------------------------------------------------------

def test_imu_standing_reads_gravity():
    """Default (noisy, biased) IMU, 1 s standing after a 0.2 s settle: mean accel = R^T
    (0, 0, g) + bias within 0.05 m/s^2, mean gyro = bias within 0.005 rad/s."""
    p = _plant(seed=3)
    u = _hold(p)
    _run(p, u, 0.2)
    acc, gyr, gB = [], [], []

    def each():
        s = p.sense()
        acc.append(s.imu_accel_mps2)
        gyr.append(s.imu_gyro_radps)
        gB.append(p.data.site("imu").xmat.reshape(3, 3).T @ (G * EZ))
    _run(p, u, 1.0, each)
    acc_m, gyr_m = np.mean(acc, axis=0), np.mean(gyr, axis=0)
    assert np.abs(acc_m - p.imu.accel_bias - np.mean(gB, axis=0)).max() < 0.05
    assert acc_m[2] == pytest.approx(G, abs=0.05 + 5 * p.cfg.imu.initial_accel_bias_std)
    assert np.abs(acc_m[:2]).max() < 0.05 + 5 * p.cfg.imu.initial_accel_bias_std + 0.1
    assert np.abs(gyr_m - p.imu.gyro_bias).max() < 0.005
    assert np.abs(gyr_m).max() < 0.005 + 5 * p.cfg.imu.initial_gyro_bias_std


def test_ideal_sensors_equal_truth():
    imu = dataclasses.replace(ImuParams.ideal(), sampling="last")
    p = _plant(imu=imu, encoders=EncoderParams.ideal())
    u = _hold(p)
    for _ in range(50):
        p.step(u())
        s, tr = p.sense(), p.truth()
        np.testing.assert_array_equal(s.joint_pos_rad, tr.joint_pos_rad)
        np.testing.assert_array_equal(s.joint_vel_radps, tr.joint_vel_radps)
        np.testing.assert_array_equal(s.imu_gyro_radps, p.data.sensordata[p._gyr_adr:][:3])


def test_tick_mean_imu_is_the_mean_over_the_physics_steps(monkeypatch):
    """The default IMU sample (ImuParams.sampling "tick_mean") is the mean of the
    accelerometer and gyro over the tick's physics steps, through a landing impact."""
    p = _plant(imu=ImuParams.ideal(), encoders=EncoderParams.ideal())
    assert p.cfg.imu.sampling == "tick_mean"
    seen: list[np.ndarray] = []
    step = mujoco.mj_step

    def recording(m, d):
        step(m, d)
        seen.append(d.sensordata[p._acc_adr:p._acc_adr + 3].copy())
        seen.append(d.sensordata[p._gyr_adr:p._gyr_adr + 3].copy())

    monkeypatch.setattr("robot_sim.plant.mujoco.mj_step", recording)
    u = _hold(p)
    spread = 0.0
    for _ in range(120):  # the drop from DROP_CLEARANCE_M lands within these ticks
        seen.clear()
        p.step(u())
        acc, gyr = np.array(seen[0::2]), np.array(seen[1::2])
        assert len(acc) == p.cfg.substeps
        s = p.sense()
        np.testing.assert_allclose(s.imu_accel_mps2, acc.mean(axis=0), rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.imu_gyro_radps, gyr.mean(axis=0), rtol=0, atol=1e-12)
        spread = max(spread, float(np.ptp(acc, axis=0).max()))
    assert spread > 1.0  # the impact varies within a tick: the mean is not the last step


def test_imu_sampling_is_checked():
    with pytest.raises(ConfigError, match="sampling"):
        ImuParams(sampling="median")


def test_default_encoders_within_quantization():
    p = _plant(encoders=EncoderParams(velocity_noise_std_radps=0.0))
    res = p.cfg.encoders.position_resolution_rad
    u = _hold(p)
    for _ in range(50):
        p.step(u())
        err = p.sense().joint_pos_rad - p.truth().joint_pos_rad
        assert np.abs(err).max() <= res / 2 + 1e-12


# --- determinism ---------------------------------------------------------------------

def _trajectory_end(seed: int) -> np.ndarray:
    p = _plant(seed)
    u = _hold(p)
    rng = np.random.default_rng(99)  # the command sequence, the same for every plant
    for _ in range(400):
        cmd = u()
        cmd.tau_ff[3::4] += rng.uniform(-2.0, 2.0, 4)
        p.step(cmd)
    return p.data.qpos.copy()


def test_same_seed_bit_identical_different_seed_differs():
    a, b, c = _trajectory_end(7), _trajectory_end(7), _trajectory_end(8)
    assert a.tobytes() == b.tobytes()
    assert np.abs(a - c).max() > 1e-6


# --- mud -----------------------------------------------------------------------------

def _drive_slip(terrain) -> float:
    """Mean longitudinal slip ratio |v_contact| / (r |omega|) under a 4 N m wheel drive
    (about 0.29 of the normal load as traction on the wheels: holds on friction 1,
    exceeds mud's 0.2), 0.3 s."""
    p = _plant(terrain=terrain)
    _run(p, _hold(p, FREE_WHEELS), 0.1)
    u = _hold(p, FREE_WHEELS, wheel_tau=4.0)
    slip, surf = [], []
    r = p.desc.wheel.radius_m

    def each():
        slip.append(_contact_material_velocity(p)[:, 1])
        surf.append(r * np.abs(p.data.qvel[p._vadr[3::4]]))
    _run(p, u, 0.3, each)
    assert tilt_rad(p.truth().base_quat_wxyz) < math.radians(20)
    return float(np.nanmean(np.abs(slip)) / np.mean(surf))


def test_mud_slips_more_than_normal_ground():
    normal = _drive_slip((Flat(),))
    mud = _drive_slip((Flat(), Mud(start_x_m=-2.0, length_m=6.0, width_m=4.0)))
    # measured: normal 0.046, mud 0.306
    print(f"drive slip ratio: normal {normal:.3f}, mud {mud:.3f}")
    assert normal < 0.1
    assert mud > 0.2
    assert mud > 3 * normal
