"""Timing of the whole-body MPC's real-time iteration (linearise + build QP + piqp + plan).

``bench()`` runs ~200 RTI steps of a hybrid trot at a 1 m/s command (50 Hz planner, plan
applied for 0.02 s and the state propagated by the MPC's own model) and times
``WholeBodyMpc.solve`` only. Run: ``python -m benchmarks.mpc_bench``.
"""

from __future__ import annotations

import json
import time

import numpy as np

from motion.gait import ContactScheduler, gait_by_name
from motion.plan import predicted_com
from motion.plan_frame import DriveLimits, PlanState, VelocityCommand, advance_plan
from planner.config import MpcParams
from planner.mpc import WholeBodyMpc, reference_from_command
from planner.mpc.qp_build import node_normal_B

PERIOD_S = 0.02
PREDICT_S = 0.8


def bench(steps: int = 200, warmup: int = 10, gait: str = "trot", speed_mps: float = 1.0,
          params: MpcParams = MpcParams()) -> dict:
    """RTI solve-time percentiles [ms] and plan figures of the closed-loop scenario."""
    mpc = WholeBodyMpc(params)
    m, p = mpc.model, mpc.params
    up = np.array([0.0, 0.0, 1.0])
    sched = ContactScheduler(gait_by_name(gait))
    cmd = VelocityCommand(speed_mps, 0.0)
    x = m.nominal_state((0.0, 0.0, m.const.base_height_m))
    plan_state = PlanState(np.zeros(3), 0.0)
    times, statuses, predictions, pred_err = [], {}, {}, []
    contact_vel, defects = [], []
    n_steps = int(round(PREDICT_S / PERIOD_S))
    for k in range(warmup + steps):
        t = k * PERIOD_S
        ref = reference_from_command(plan_state, cmd, m.const, mpc.N, p.dt_s, t)
        contact = sched.horizon(t, p.horizon_s, p.dt_s)
        t0 = time.perf_counter()
        plan = mpc.solve(x, t, ref, contact, up)
        t1 = time.perf_counter()
        statuses[plan.status] = statuses.get(plan.status, 0) + 1
        if k >= warmup:
            times.append((t1 - t0) * 1e3)
            contact_vel.append(plan.max_contact_vel)
            defects.append(plan.max_defect)
        predictions[k] = predicted_com(plan, PREDICT_S)
        if k - n_steps in predictions and k - n_steps >= warmup:
            pred_err.append(float(np.linalg.norm(predictions.pop(k - n_steps) - x[3:6])))
        # the plan's first input over the planner period, integrated by the MPC's own model
        x = m.step(x, plan.u[0], node_normal_B(x, up), PERIOD_S, p.integrator)[0]
        plan_state = advance_plan(plan_state, cmd, DriveLimits(), PERIOD_S, up).plan
    arr = np.array(times)
    return {
        "scenario": f"{gait} {speed_mps} m/s, {steps} RTI steps at {1 / PERIOD_S:.0f} Hz",
        "n_intervals": mpc.N,
        "dt_s": p.dt_s,
        "solve_ms_p50": float(np.percentile(arr, 50)),
        "solve_ms_p99": float(np.percentile(arr, 99)),
        "solve_ms_max": float(arr.max()),
        "statuses": statuses,
        "max_contact_vel_mps_p99": float(np.percentile(contact_vel, 99)),
        "max_defect_p99": float(np.percentile(defects, 99)),
        "prediction_error_m_mean": float(np.mean(pred_err)) if pred_err else None,
        "final_speed_mps": float(x[9]),
    }


if __name__ == "__main__":
    print(json.dumps(bench(), indent=2))
