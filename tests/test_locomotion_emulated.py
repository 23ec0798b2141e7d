"""The locomotion loop (EKF -> WBC) through the emulated series-elastic drives, in process.

The drive_flat mission's command (accelerate to 4 m/s at 1.5 m/s^2, hold, brake to a
stop) runs through :class:`tests.emulated_harness.InProcessDrives`: plant, the four
buses' drive emulators and the drive master exchanging encoded CAN frames. The loop
sees only the IMU sample and the drives' STATE frames; the test compares its estimate
with ground truth.

Why this is a test of the estimator: under the series-elastic drives the plant's base
acceleration varies within each tick (the coupled spring torque follows the joint
through the tick). An accelerometer sample that is one instant of it is off the
tick-mean acceleration by ~0.1 m/s^2 while the legs move at ~0.15 rad/s; an estimator
trusting it read a rising base as sinking and the robot fell at ~2.4 s. The plant's IMU
now gives the tick mean (ImuParams.sampling), as an IMU's decimation filter does, and
the EKF trusts it (EkfNoise.accel_motion_noise 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from emulated_harness import InProcessDrives

from controller.locomotion_core import LocomotionCore
from mission.config import load_mission
from robot_model.robot import load_description
from robot_sim.config import PlantConfig
from robot_sim.plant import Plant

pytestmark = pytest.mark.timeout(240)

END_S = 10.0  # the brake ends at 9.7 s
STAND_S = 0.5
VEL_RMSE_MPS = 0.05
Z_ERR_TO_2MPS_M = 0.03  # |z error| while accelerating 0 -> 2 m/s (t <= 2.4 s)
Z_ERR_RUN_M = 0.10  # |z error| over the whole run (drifts at 4 m/s, see the report)


@dataclass
class Run:
    t_s: np.ndarray  # (n,)
    vel_err_mps: np.ndarray  # (n, 3) truth - estimate, W
    z_err_m: np.ndarray  # (n,)
    speed_mps: np.ndarray  # (n,) true forward speed
    slipping: np.ndarray  # (n, 4) bool
    modes: list[str]
    ticks: int
    planned: int


@pytest.fixture(scope="module")
def drive_flat() -> Run:
    mission = load_mission("drive_flat")
    plant = Plant(PlantConfig(), np.random.default_rng(mission.seed))
    drives = InProcessDrives(plant, np.random.default_rng(1))
    drives.bring_up()
    ctl = mission.controller
    core = LocomotionCore(load_description(), ctl.gains, ctl.command, params=ctl.locomotion)
    tick_s = plant.cfg.tick_s
    rows, slips, modes = [], [], []

    def loop(k, t, sensing, q, dq, tau):
        out = core.step(t, tick_s, sensing.imu_accel_mps2, sensing.imu_gyro_radps, q, dq, tau)
        truth, est = plant.truth(), out.estimate
        rows.append((t, *(truth.base_linvel_mps - est.base_linvel_mps),
                     truth.base_pos_m[2] - est.base_pos_m[2], truth.base_linvel_mps[0]))
        slips.append(est.slipping.copy())
        modes.append(out.mode)
        return out.q_des, out.dq_des, out.tau_ff, out.kp, out.kd

    planned = int(round(END_S / tick_s))
    ticks = drives.run(planned, loop, lambda k, truth: plant.fallen(truth))
    a = np.array(rows)
    return Run(a[:, 0], a[:, 1:4], a[:, 4], a[:, 5], np.array(slips), modes, ticks, planned)


def test_drives_the_mission_without_falling(drive_flat: Run) -> None:
    r = drive_flat
    assert r.ticks == r.planned, f"fell at t = {r.ticks * 0.0025:.2f} s"
    assert r.speed_mps.max() > 3.8, "should reach 4 m/s"
    assert abs(r.speed_mps[-1]) < 0.2, "should brake to a stop"
    assert "fallback" not in r.modes


def test_velocity_rmse_against_truth(drive_flat: Run) -> None:
    r = drive_flat
    m = r.t_s >= STAND_S
    rmse = float(np.sqrt((r.vel_err_mps[m] ** 2).sum(axis=1).mean()))
    print(f"velocity RMSE {rmse:.4f} m/s, max |dv| {np.abs(r.vel_err_mps[m]).max(axis=0)}")
    assert rmse <= VEL_RMSE_MPS


def test_height_error_bounded(drive_flat: Run) -> None:
    r = drive_flat
    m = r.t_s >= STAND_S
    early = m & (r.t_s <= 2.4)
    print(f"|z error| max: to 2 m/s {np.abs(r.z_err_m[early]).max():.4f} m, "
          f"run {np.abs(r.z_err_m[m]).max():.4f} m")
    assert np.abs(r.z_err_m[early]).max() <= Z_ERR_TO_2MPS_M
    assert np.abs(r.z_err_m[m]).max() <= Z_ERR_RUN_M


def test_no_common_mode_slip_while_rolling(drive_flat: Run) -> None:
    """The wheels roll on mu = 1 ground: never all four flagged slipping at once (the
    filter would lose every leg measurement)."""
    r = drive_flat
    m = r.t_s >= STAND_S
    assert not r.slipping[m].all(axis=1).any()
