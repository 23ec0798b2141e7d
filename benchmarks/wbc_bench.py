"""Timing of the whole-body controller step (model update + task build + cascade).

``bench()`` drives the in-process plant at 2 m/s with the WBC in the loop (ground-truth
state) and times ``WholeBodyController.step`` only, once with the exact closed-form
fast path enabled (the default) and once without it (the cascade level by level; a
level whose closed-form step meets the limits still takes it, so on flat ground this
solves no QP either). The QP path proper is timed on the 30 drive_course steps whose
limits were active (``tests/data/wbc_qp_path_problems.npz``: the 0.20 m step, bumps,
incline), each stepped 20 times.
Run: ``python -m benchmarks.wbc_bench``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from controller.wbc import (
    StanceGeometry,
    WbcInput,
    WbcParams,
    WbcReference,
    WholeBodyController,
    drive_reference,
)
from motion.plan_frame import DriveLimits, PlanState, VelocityCommand
from robot_model import q_pin_from_mj, v_pin_from_mj
from robot_model.robot import load_description, pin_model
from robot_sim.config import PlantConfig
from robot_sim.plant import JointTargets, Plant

DT = 0.0025
RECORDED = Path(__file__).resolve().parents[1] / "tests" / "data" / "wbc_qp_path_problems.npz"


def _state(tr) -> tuple[np.ndarray, np.ndarray]:
    qpos = np.concatenate([tr.base_pos_m, tr.base_quat_wxyz, tr.joint_pos_rad])
    qvel = np.concatenate([tr.base_linvel_mps, tr.base_angvel_radps, tr.joint_vel_radps])
    return q_pin_from_mj(qpos), v_pin_from_mj(qpos, qvel)


def _run(params: WbcParams, steps: int, warmup: int) -> dict:
    desc = load_description()
    plant = Plant(PlantConfig(), np.random.default_rng(0))
    wbc = WholeBodyController(params, desc)
    geo = StanceGeometry.from_description(desc, pin_model())
    q, _ = _state(plant.truth())
    plan = PlanState(np.array([q[0], q[1], 0.0]), 0.0)
    limits = DriveLimits(max_accel_mps2=2.0)
    times, qp_steps, not_ok = [], 0, 0
    for k in range(warmup + steps):
        plan, ref = drive_reference(plan, VelocityCommand(2.0, 0.0), limits, geo, DT)
        q, v = _state(plant.truth())
        inp = WbcInput(q, v, np.ones(4, bool), np.array([0.0, 0.0, 1.0]), ref)
        t0 = time.perf_counter()
        cmd = wbc.step(inp)
        t1 = time.perf_counter()
        plant.step(JointTargets(cmd.q_des, cmd.dq_des, cmd.tau_ff, cmd.kp, cmd.kd))
        if k >= warmup:
            times.append((t1 - t0) * 1e3)
            qp_steps += cmd.path == "qp"
            not_ok += not cmd.ok
    t = np.array(times)
    return {"p50_ms": float(np.percentile(t, 50)), "p99_ms": float(np.percentile(t, 99)),
            "max_ms": float(t.max()), "steps": steps, "qp_path_steps": qp_steps,
            "not_ok_steps": not_ok}


def _recorded(reps: int) -> dict:
    d = np.load(RECORDED)
    fields = [f for f in WbcReference.__dataclass_fields__ if "ref_" + f in d]
    inputs = [WbcInput(d["q"][k], d["v"][k], d["contact"][k], d["normal"][k],
                       WbcReference(**{f: d["ref_" + f][k] for f in fields}))
              for k in range(len(d["tick"]))]
    wbc = WholeBodyController(WbcParams())
    for inp in inputs:  # warm-up: one solver per QP shape is set up on first use
        wbc.step(inp)
    times, qp_steps, not_ok = [], 0, 0
    for _ in range(reps):
        for inp in inputs:
            t0 = time.perf_counter()
            cmd = wbc.step(inp)
            times.append((time.perf_counter() - t0) * 1e3)
            qp_steps += cmd.path == "qp"
            not_ok += not cmd.ok
    t = np.array(times)
    return {"p50_ms": float(np.percentile(t, 50)), "p99_ms": float(np.percentile(t, 99)),
            "max_ms": float(t.max()), "steps": len(times), "qp_path_steps": qp_steps,
            "not_ok_steps": not_ok}


def bench(steps: int = 1000, warmup: int = 200, recorded_reps: int = 20) -> dict:
    """p50/p99 [ms] of the full WBC step on a 2 m/s driving state, and on the recorded
    limit-active drive_course steps.

    Returns {"wbc_step": {...}, "wbc_step_qp_only": {...}, "wbc_step_qp_path_recorded":
    {...}}, each with p50_ms, p99_ms, max_ms, steps, qp_path_steps, not_ok_steps.
    """
    return {"wbc_step": _run(WbcParams(), steps, warmup),
            "wbc_step_qp_only": _run(WbcParams(fast_path=False), steps, warmup),
            "wbc_step_qp_path_recorded": _recorded(recorded_reps)}


if __name__ == "__main__":
    print(json.dumps(bench(), indent=2))
