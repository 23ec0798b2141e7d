"""Closed-loop tests of the state estimator on the MuJoCo plant (tests may read truth).

The loop (mission.harness, ideal actuators applying the command over its own tick)
drives the plant with a joint impedance that holds the stance plus, for driving, a wheel
velocity PD (``tau = kd (omega_ref - omega)``); the estimator runs on the same sensor
sample of each tick and only ever sees ``plant.sense()``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from controller.config import ImpedanceGains
from controller.impedance import ImpedanceController
from estimator import EstimatorOutput, StateEstimator, accuracy
from mission.config import MissionConfig
from mission.harness import ClosedLoop, HarnessConfig, LoopInput
from robot_model.robot import load_description
from robot_sim.plant import JointTargets, Plant, Truth
from robot_sim.terrain import Flat, Mud

TICK_S = 0.0025
DESC = load_description()
RADIUS_M = DESC.wheel.radius_m


@dataclass
class Run:
    est: list[EstimatorOutput]  # one per tick, of the tick's sample
    truth: list[Truth]  # at the same instants
    plant: Plant

    def arrays(self, name: str) -> np.ndarray:
        return np.array([getattr(e, name) for e in self.est])

    def truth_arrays(self, name: str) -> np.ndarray:
        return np.array([getattr(t, name) for t in self.truth])

    def accuracy(self) -> dict[str, float]:
        return accuracy(self.arrays("base_pos_m"), self.arrays("base_quat_wxyz"),
                        self.arrays("base_linvel_mps"), self.truth_arrays("base_pos_m"),
                        self.truth_arrays("base_quat_wxyz"), self.truth_arrays("base_linvel_mps"))


Command = Callable[[float, JointTargets], JointTargets]


class StanceWithEstimator:
    """The stance impedance modified by ``command``; the estimator beside it on the same
    sample (initialized from the first)."""

    def __init__(self, command: Command, gains: ImpedanceGains | None) -> None:
        self.ctl = ImpedanceController(DESC, gains or ImpedanceGains())
        self.est = StateEstimator()
        self.command = command
        self.outs: list[EstimatorOutput] = []
        self.truths: list[Truth] = []

    def step(self, inp: LoopInput) -> JointTargets:
        s = inp.sensing
        if inp.k == 0:
            out = self.est.initialize(s.joint_pos_rad, s.imu_accel_mps2)
        else:
            out = self.est.step(inp.t_s, inp.dt_s, s.imu_accel_mps2, s.imu_gyro_radps,
                                s.joint_pos_rad, s.joint_vel_radps, s.joint_tau_nm)
        self.outs.append(out)
        self.truths.append(inp.truth)
        c = self.ctl.step(s.joint_pos_rad)
        u = JointTargets(c.q_des.copy(), c.dq_des.copy(), c.tau_ff.copy(), c.kp.copy(),
                         c.kd.copy())
        return self.command(inp.t_s, u)


def run(ticks: int, command: Command, seed: int, terrain=(Flat(),),
        gains: ImpedanceGains | None = None) -> Run:
    """Run the plant for ``ticks`` with the stance impedance modified by ``command``."""
    onboard = StanceWithEstimator(command, gains)
    cfg = HarnessConfig(MissionConfig("estimator_sim", seed=seed, duration_s=ticks * TICK_S),
                        terrain=tuple(terrain), actuators="ideal", command_latency_ticks=0,
                        stop_after_fall_s=None)
    loop = ClosedLoop(cfg, onboard=onboard, plant_rng=np.random.default_rng(seed))
    loop.run()
    return Run(onboard.outs, onboard.truths, loop.plant)


def stand(t: float, u: JointTargets) -> JointTargets:
    return u


def wheel_velocity(profile: Callable[[float], float], kd: float = 8.0) -> Command:
    """Wheel velocity PD to ``profile(t)`` [m/s] ground speed on every wheel."""

    def cmd(t: float, u: JointTargets) -> JointTargets:
        u.kp[3::4] = 0.0
        u.kd[3::4] = kd
        u.dq_des[3::4] = profile(t) / RADIUS_M
        return u

    return cmd


def assert_spd(P: np.ndarray) -> None:
    assert np.allclose(P, P.T, atol=1e-12), "covariance not symmetric"
    assert np.linalg.eigvalsh(P).min() > 0.0, "covariance not positive definite"


@pytest.fixture(scope="module")
def standing() -> Run:
    return run(4000, stand, seed=11)


def test_covariance_spd_long_run(standing: Run) -> None:
    for out in standing.est[::200] + [standing.est[-1]]:
        assert np.isfinite(out.covariance).all()
        assert_spd(out.covariance)


def test_biases_converge_standing(standing: Run) -> None:
    """After 10 s standing: accel z and gyro x, y biases within tolerance of the truth
    and at least 3x closer than the zero they start from."""
    out = standing.est[-1]
    ba, bg = standing.plant.imu.accel_bias, standing.plant.imu.gyro_bias
    err_a = abs(out.accel_bias_mps2[2] - ba[2])
    assert err_a < 3e-3 and err_a < abs(ba[2]) / 3 + 1e-3, (out.accel_bias_mps2, ba)
    err_g = np.abs(out.gyro_bias_radps[:2] - bg[:2])
    assert (err_g < 3e-4).all(), (out.gyro_bias_radps, bg)
    assert (err_g < np.abs(bg[:2]) / 3 + 1e-4).all(), (out.gyro_bias_radps, bg)


def test_standing_normal_forces_carry_the_weight(standing: Run) -> None:
    fz = standing.arrays("contact_force_n")[400:, :, 2].sum(axis=1)
    mg = DESC.total_mass_kg * 9.81
    assert np.abs(fz.mean() / mg - 1.0) < 0.03, fz.mean() / mg
    assert np.abs(fz / mg - 1.0).max() < 0.05
    assert standing.arrays("contact")[40:].all()


def test_standing_terrain_plane_is_the_ground(standing: Run) -> None:
    out = standing.est[-1]
    assert np.degrees(np.arccos(out.terrain_normal[2])) < 0.5
    assert abs(out.terrain_height_m - 0.0) < 0.01
    C = out.control_frame_rot
    assert np.allclose(C.T @ C, np.eye(3), atol=1e-9)
    assert np.allclose(C[:, 2], out.terrain_normal)


def lift_leg(leg: int, amp_rad: float = 0.4) -> Command:
    """Shift the base away from ``leg`` (HAA, HFE offsets), then lift and lower it
    (knee flexion) twice: statically stable on three wheels."""

    def cmd(t: float, u: JointTargets) -> JointTargets:
        shift = min(t / 0.4, 1.0)
        u.q_des[0::4] += 0.25 * shift
        u.q_des[1::4] -= 0.08 * shift
        tc = t % 2.0
        ph = float(np.clip((tc - 0.6) / 0.3, 0, 1) * np.clip((1.7 - tc) / 0.3, 0, 1))
        sgn = 1.0 if leg < 2 else -1.0
        u.q_des[4 * leg + 1] += sgn * ph * amp_rad
        u.q_des[4 * leg + 2] -= sgn * 2.0 * ph * amp_rad
        return u

    return cmd


def test_contact_detection_precision_recall() -> None:
    r = run(1600, lift_leg(0), seed=4,
            gains=ImpedanceGains(kp_leg_nm_per_rad=800, kd_leg_nms_per_rad=20,
                                 kp_wheel_nm_per_rad=200, kd_wheel_nms_per_rad=5))
    est, tru = r.arrays("contact")[40:], r.truth_arrays("wheel_contact")[40:]
    assert not r.truth[-1].body_contact
    assert (~tru[:, 0]).mean() > 0.3, "the harness should lift LF a good part of the run"
    tp = (est & tru).sum()
    precision, recall = tp / est.sum(), tp / tru.sum()
    print(f"contact precision {precision:.4f} recall {recall:.4f}")
    assert precision >= 0.95 and recall >= 0.95, (precision, recall)
    assert_spd(r.est[-1].covariance)


def test_low_friction_wheel_spin_velocity_bounded() -> None:
    """Wheels commanded to 2 m/s on a mu = 0.1 patch: they spin, the estimate stays close."""
    mud = Mud(start_x_m=-1.0, length_m=4.0, width_m=3.0, friction=0.1)
    r = run(1000, wheel_velocity(lambda t: 2.0 if t > 0.3 else 0.0), seed=3,
            terrain=(Flat(), mud))
    v_true = r.truth_arrays("base_linvel_mps")
    rim = RADIUS_M * r.truth_arrays("joint_vel_radps")[:, 3::4].mean(axis=1)
    assert (rim - v_true[:, 0]).max() > 1.0, "the wheels should spin"
    err = np.linalg.norm(r.arrays("base_linvel_mps") - v_true, axis=1)
    print(f"spin: max velocity error {err.max():.3f} m/s")
    assert err.max() < 0.5
    assert r.arrays("slipping").any(axis=0).all()


def test_driving_accuracy_goals() -> None:
    """Accelerate to 1.5 m/s on flat ground, IMU noise and bias on (plant defaults)."""
    r = run(2400, wheel_velocity(lambda t: 1.5 * float(np.clip((t - 0.5) / 2.0, 0, 1))),
            seed=2)
    acc = r.accuracy()
    print("driving accuracy", acc)
    assert r.truth[-1].base_pos_m[0] > 5.0
    assert acc["velocity_rmse_mps"] <= 0.05
    assert acc["roll_pitch_rmse_deg"] <= 0.5
    assert acc["position_drift_pct"] <= 2.0
    assert acc["yaw_drift_deg"] <= 2.0
    assert_spd(r.est[-1].covariance)
