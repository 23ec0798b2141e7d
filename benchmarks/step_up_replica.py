"""In-process replica of a launched MPC mission (mission.harness), for fast diagnosis.

The harness runs the plant, the locomotion loop and the planner in the launched run's
lockstep order with the launched nodes' generators; ``--can`` puts the drive emulators
and the drive master on in-process CAN between them. This script adds the figures of a
step crossing: the first stall the loop felt, all four wheels up (as report.json's
step_crossings judge it), the speed over the step, the base height on top.

    .venv/bin/python -m benchmarks.step_up_replica --seeds 0 1 2 3 [--can] [--set planner.x=y]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from mission.harness import ClosedLoop, HarnessConfig, Tick
from robot_sim.step_crossing import StepCrossings
from robot_sim.terrain import Step


def spin(dq: np.ndarray, omega_B: np.ndarray) -> np.ndarray:
    """(4,) wheel spin rate about the lateral axis, W-ish [rad/s] (diagnosis)."""
    d = np.asarray(dq).reshape(4, 4)
    return d[:, 1] + d[:, 2] + d[:, 3] + omega_B[1]


def run(mission: str = "step_up", seed: int = 0, sets: tuple[str, ...] = (),
        log_every_s: float = 0.0, until_s: float | None = None, can: bool = False,
        **cfg) -> dict:  # noqa: ANN003 - further HarnessConfig fields
    """One run's figures (see the module doc); ``cfg``: further HarnessConfig fields."""
    loop = ClosedLoop(HarnessConfig(mission, tuple(sets), seed=seed, duration_s=until_s,
                                    actuators="emulated" if can else "ideal", **cfg),
                      timer=time.perf_counter)
    plant, core, planner = loop.plant, loop.core, loop.planner
    dt = loop.tick_s
    pcfg = loop.mission.plant
    # "up": all four wheels on the (first) step ahead, as report.json's step_crossings
    # judge it (robot_sim.step_crossing); a mission without a step is never up, and its
    # speed is taken over x 1.5-3.5 m
    crossings = StepCrossings.for_terrain(pcfg.terrain, pcfg.start.x_m,
                                          plant.desc.wheel.radius_m, dt)
    step = next((e for e in pcfg.terrain if isinstance(e, Step)), None)
    edge_x = step.start_x_m if step is not None else 2.5
    log_k = int(round(log_every_s / dt)) if log_every_s > 0 else 0
    seen = dict(up_since=None, first_stall_t=None, last_stalls=0, fall_logged=0)
    t_wall = time.perf_counter()

    def on_tick(tick: Tick) -> None:
        t, o, tr = tick.input.t_s, tick.output, tick.truth
        if core.stalls != seen["last_stalls"]:
            if seen["first_stall_t"] is None:
                seen["first_stall_t"] = t
            if seen["last_stalls"] == 0 or log_k:
                print(f"stall felt by the loop at t={t:.4f}", flush=True)
            seen["last_stalls"] = core.stalls
        if crossings.active and seen["up_since"] is None:  # (it may drive on off the block later)
            crossings.update(t, tr.base_pos_m, tr.base_linvel_mps, plant.wheel_centres_m())
            seen["up_since"] = crossings.summary()[0]["all_up_s"]
        if log_k and loop.falls > seen["fall_logged"]:
            seen["fall_logged"] = loop.falls
            g = plant.data.contact.geom
            names = {mujoco.mj_id2name(plant.model, mujoco.mjtObj.mjOBJ_GEOM, int(i))
                     for i in g.ravel()}
            pos = [np.round(plant.data.contact.pos[j], 2).tolist() for j in range(len(g))]
            print(f"fall at t={t:.3f}: contacts {sorted(str(n) for n in names)} at {pos}",
                  flush=True)
        if log_k and tick.input.k % log_k == 0:
            _log(t, o, tr, plant, planner, tick.input.joint_vel_radps)

    traj = loop.run(on_tick)
    xs = np.column_stack([traj.t_s, traj.base_pos_m[:, 0]])
    z_at, vs = traj.base_pos_m[:, 2], traj.base_linvel_mps[:, 0]
    over = (xs[:, 1] > edge_x - 1.0) & (xs[:, 1] < edge_x + 1.0)
    speed = float(np.ptp(xs[over, 1]) / np.ptp(xs[over, 0])) if over.sum() > 2 else float("nan")
    cross = dict(cross_t0=float("nan"), cross_s=float("nan"), cross_vmin=float("nan"),
                 cross_vmean=float("nan"))
    first_stall_t, up_since = seen["first_stall_t"], seen["up_since"]
    if first_stall_t is not None and up_since is not None:
        w = (xs[:, 0] >= first_stall_t) & (xs[:, 0] <= up_since)
        if w.any():
            n_avg = max(int(round(0.1 / dt)), 1)  # 0.1 s moving average of the speed
            avg = np.convolve(vs[w], np.ones(n_avg) / n_avg, mode="valid")
            slow = avg < 0.02
            # the longest stretch with the 0.1 s mean speed below 0.02 m/s ("stopped") [s]
            run_, best = 0, 0
            for b in slow:
                run_ = run_ + 1 if b else 0
                best = max(best, run_)
            cross = dict(cross_t0=first_stall_t, cross_s=up_since - first_stall_t,
                         cross_vmin=float(vs[w].min()), cross_vmean=float(vs[w].mean()),
                         cross_vmin_avg=float(avg.min()) if avg.size else float("nan"),
                         cross_stopped_s=best * dt, cross_back_m=float(  # the most it rolled back [m]
                             (np.maximum.accumulate(xs[w, 1]) - xs[w, 1]).max()))
    solve_ms = planner.solve_ms if planner is not None else []
    return dict(fall_t=traj.first_fall_s, falls=traj.falls, x_end=float(xs[-1, 1]),
                t_end=float(xs[-1, 0]), z_end=float(plant.truth().base_pos_m[2]),
                # the base height 1 s after all four wheels were up (on top; a fast run
                # drives on off the block's far end, x 8.5 m, before the end)
                z_up=float(z_at[min(int(round((up_since + 1.0) / dt)), len(z_at) - 1)])
                if up_since is not None else float("nan"),
                speed_over_step=speed, **cross, statuses=dict(traj.planner_statuses),
                solve_p50=float(np.percentile(solve_ms, 50)) if solve_ms else float("nan"),
                wall_s=time.perf_counter() - t_wall)


def _log(t, o, tr, plant, planner, jdq) -> None:  # noqa: ANN001
    """One diagnosis line: truth, estimate, contacts, references and the planner's state."""
    wz = plant.wheel_centres_m()[:, [0, 2]]
    w_, x_, y_, z_ = tr.base_quat_wxyz
    pitch = np.degrees(np.arcsin(np.clip(2 * (w_ * y_ - z_ * x_), -1, 1)))
    pc = planner.core if planner is not None else None
    print(f"t={t:5.2f} x={tr.base_pos_m[0]:5.2f} z={tr.base_pos_m[2]:4.2f} p={pitch:5.1f} "
          f"n={np.round(o.estimate.terrain_normal[:2], 2).tolist()} "
          f"vx={tr.base_linvel_mps[0]:5.2f} evx={o.estimate.base_linvel_mps[0]:5.2f} "
          f"est={np.asarray(o.estimate.contact, int)} "
          f"fz={np.round(np.asarray(o.estimate.contact_force_n)[:, 2]).astype(int).tolist()} "
          + ("" if o.reference is None else
             f"refz={np.round(np.asarray(o.reference.wheel_pos_W)[:, 2], 2).tolist()} ")
          + f"plan={np.asarray(o.contact_plan, int)} truth={np.asarray(tr.wheel_contact, int)} "
          f"{np.round(wz, 2).tolist()} {o.wbc_status} "
          f"spin={np.round(spin(jdq, tr.base_angvel_radps), 1).tolist()}"
          + ("" if pc is None or pc.scheduler is None else
             f" sched={pc.scheduler.at(t).contact.astype(int)}")
          + ("" if pc is None or pc.reflex is None else
             f" leg={pc.reflex.leg} q={pc.reflex.queue}"),
          flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mission", default="step_up")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--log", type=float, default=0.0)
    ap.add_argument("--until", type=float, default=None)
    ap.add_argument("--can", action="store_true", help="emulated drives on in-process CAN")
    a = ap.parse_args()
    for seed in a.seeds:
        r = run(a.mission, seed, tuple(a.set), a.log, a.until, a.can)
        print(f"seed {seed}: " + " ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}"
                                          for k, v in r.items()), flush=True)


if __name__ == "__main__":
    main()
