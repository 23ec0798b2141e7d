"""Estimator update time: p50/p99 of ``StateEstimator.step`` over recorded plant samples.

The plant runs first (standing, then driving, IMU noise on) to record realistic inputs;
only the estimator steps are timed (``time.perf_counter``, benchmark code, not the core).
"""

from __future__ import annotations

import time

import numpy as np


def bench(steps: int = 2000, seed: int = 0) -> dict:
    """Returns {"steps", "update_ms_p50", "update_ms_p99", "update_ms_max"}."""
    from controller.config import ImpedanceGains
    from controller.impedance import ImpedanceController
    from estimator import StateEstimator
    from robot_model.robot import load_description
    from robot_sim.config import PlantConfig
    from robot_sim.plant import JointTargets, Plant

    desc = load_description()
    plant = Plant(PlantConfig(), np.random.default_rng(seed))
    ctl = ImpedanceController(desc, ImpedanceGains())
    samples = []
    for k in range(steps):
        c = ctl.step(plant.sense().joint_pos_rad)
        kp, kd, dq_des = c.kp.copy(), c.kd.copy(), c.dq_des.copy()
        kp[3::4], kd[3::4] = 0.0, 8.0
        dq_des[3::4] = min(max(k * 0.0025 - 0.5, 0.0), 1.0) / desc.wheel.radius_m
        plant.step(JointTargets(c.q_des, dq_des, c.tau_ff, kp, kd))
        samples.append(plant.sense())
    est = StateEstimator()
    s0 = samples[0]
    est.initialize(s0.joint_pos_rad, s0.imu_accel_mps2)
    times = np.empty(steps)
    for k, s in enumerate(samples):
        t0 = time.perf_counter()
        est.step(k * 0.0025, 0.0025, s.imu_accel_mps2, s.imu_gyro_radps, s.joint_pos_rad,
                 s.joint_vel_radps, s.joint_tau_nm)
        times[k] = time.perf_counter() - t0
    ms = times * 1e3
    return {"steps": steps, "update_ms_p50": float(np.percentile(ms, 50)),
            "update_ms_p99": float(np.percentile(ms, 99)), "update_ms_max": float(ms.max())}


if __name__ == "__main__":
    import json

    print(json.dumps(bench(), indent=2))
