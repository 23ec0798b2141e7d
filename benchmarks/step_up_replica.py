"""In-process replica of a launched MPC mission (ideal actuators), for fast diagnosis.

Plant + LocomotionCore + PlannerCore in the launched run's lockstep order: the
planner plans from the loop's state of tick k (k % period == 0) and its plan, through
the wire message, is used from tick k + latency; the joint command of tick k acts on
the plant over tick k + 1. The plant's generator is derived from the seed as the
plant node derives its own. Ground truth is only read for the diagnosis log.

    .venv/bin/python -m benchmarks.step_up_replica --seeds 0 1 2 3 [--set planner.x=y]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import yaml

from controller.loop_shell import core_from_mission, state_message
from mission.config import builtin_missions
from motion.plan_message import from_message, to_message
from planner.core import PlannerCore
from robot_sim.config import PlantConfig
from robot_sim.plant import JointTargets, Plant
from robot_sim.step_crossing import StepCrossings
from robot_sim.terrain import Step
from rwlink.config import from_dict


def _set(d: dict, dotted: str, value) -> None:  # noqa: ANN001
    *path, last = dotted.split(".")
    for p in path:
        d = d.setdefault(p, {})
    d[last] = value


def mission_dict(name: str, seed: int, sets: list[str] = ()) -> dict:
    data = yaml.safe_load(builtin_missions()[name].read_text())
    data["seed"] = seed
    for s in sets:
        k, v = s.split("=", 1)
        _set(data, k, yaml.safe_load(v))
    return data


def spin(dq: np.ndarray, omega_B: np.ndarray) -> np.ndarray:
    """(4,) wheel spin rate about the lateral axis, W-ish [rad/s] (diagnosis)."""
    d = np.asarray(dq).reshape(4, 4)
    return d[:, 1] + d[:, 2] + d[:, 3] + omega_B[1]


def plant_rng(seed: int) -> np.random.Generator:
    salt = int.from_bytes(b"plant".ljust(8, b"\0"), "little")
    return np.random.default_rng([seed, salt, 0])


def run(mission: dict, log_every_s: float = 0.0, until_s: float | None = None,
        can: bool = False) -> dict:
    from controller.config import ControllerConfig
    from planner.config import PlannerConfig

    pcfg = from_dict(PlantConfig, mission.get("plant"), "$.plant")
    plant = Plant(pcfg, plant_rng(int(mission.get("seed", 0))))
    core, ccfg = core_from_mission(mission)
    plcfg = from_dict(PlannerConfig, mission.get("planner"), "$.planner")
    ctl = from_dict(ControllerConfig, mission.get("controller"), "$.controller")
    planner = PlannerCore(plcfg, ctl.locomotion.limits, pcfg.tick_s)
    dt = pcfg.tick_s
    ticks = int(round(float(until_s or mission.get("duration_s", 10.0)) / dt))
    pending: dict[int, object] = {}
    targets = JointTargets.zero()
    fall_t = None
    falls = 0
    was_fallen = False
    solve_ms = []
    x_at = []
    z_at = []  # truth base height [m]
    vx_at = []  # (t, truth forward speed)
    first_stall_t = None
    # "up": all four wheels on the (first) step ahead, as report.json's step_crossings
    # judge it (robot_sim.step_crossing); a mission without a step is never up, and its
    # speed is taken over x 1.5-3.5 m
    crossings = StepCrossings.for_terrain(pcfg.terrain, pcfg.start.x_m,
                                          planner.desc.wheel.radius_m, dt)
    step = next((e for e in pcfg.terrain if isinstance(e, Step)), None)
    edge_x = step.start_x_m if step is not None else 2.5
    up_since = None
    t_wall = time.perf_counter()
    import mujoco
    log_k = int(round(log_every_s / dt)) if log_every_s > 0 else 0
    last_stalls = 0
    drives = None
    if can:  # the CAN path in process: drive emulators and master (tests/emulated_harness)
        import sys
        from pathlib import Path

        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
        from emulated_harness import InProcessDrives

        # The drives' generators as the launched drives node derives them (NodeContext.rng
        # of node "drives", stream = bus index): with another derivation the drive noise
        # differs, and on step_up seed 2 the replica passed where the launched run fell.
        seed = int(mission.get("seed", 0))
        salt = int.from_bytes(b"drives".ljust(8, b"\0"), "little")
        drives = InProcessDrives(plant, [np.random.default_rng([seed, salt, b]) for b in range(4)])
        drives.bring_up()
    outs = None
    for k in range(ticks):
        t = k * dt
        s = plant.sense()
        jq, jdq, jtau = s.joint_pos_rad, s.joint_vel_radps, s.joint_tau_nm
        if drives is not None:  # as InProcessDrives.run: STATE(k), then the loop
            tr0 = plant.truth()
            for i, dcore in enumerate(drives.cores.values()):
                j = slice(4 * i, 4 * i + 4)
                dcore.begin_tick(t, tr0.joint_pos_rad[j], tr0.joint_vel_radps[j], (k - 1) & 0xFF)
            drives._to_master(k & 0xFF, t)
            outs = [dcore.finish_tick() for dcore in drives.cores.values()]
            jq, jdq, jtau = drives.master.joint_state()
        if plcfg.enabled and k in pending:
            core.use_plan(from_message(pending.pop(k)))
        o = core.step(t, dt, s.imu_accel_mps2, s.imu_gyro_radps, jq, jdq, jtau)
        if plcfg.enabled and k % plcfg.period_ticks == 0:
            msg = state_message(o, k, t, core.unusable_steps, 0.0, jq, jdq)
            c0 = time.perf_counter()
            plan = planner.plan(msg)
            solve_ms.append((time.perf_counter() - c0) * 1e3)
            pending[k + plcfg.latency_ticks] = to_message(plan, k + plcfg.latency_ticks, k,
                                                          solve_ms[-1])
        if getattr(core, "stalls", 0) != last_stalls:
            if first_stall_t is None:
                first_stall_t = t
            if last_stalls == 0 or log_k:
                print(f"stall felt by the loop at t={t:.4f}", flush=True)
            last_stalls = core.stalls
        if drives is not None:
            drives._to_drives(k & 0xFF, "JOINT_PD", o.q_des, o.dq_des, o.tau_ff, o.kp, o.kd, t)
            plant.step(JointTargets(*(np.concatenate([getattr(x, f) for x in outs])
                                      for f in ("q_des", "dq_des", "tau_ff", "kp", "kd"))))
        else:
            plant.step(targets)
            targets = JointTargets(o.q_des, o.dq_des, o.tau_ff, o.kp, o.kd)
        tr = plant.truth()
        x_at.append((t, float(tr.base_pos_m[0])))
        z_at.append(float(tr.base_pos_m[2]))
        vx_at.append(float(tr.base_linvel_mps[0]))
        if crossings.active and up_since is None:  # (it may drive on off the block later)
            crossings.update(t, tr.base_pos_m, tr.base_linvel_mps, plant.wheel_centres_m())
            up_since = crossings.summary()[0]["all_up_s"]
        fallen = plant.fallen(tr)
        if fallen and not was_fallen:
            falls += 1
            if log_k:
                g = plant.data.contact.geom
                names = {mujoco.mj_id2name(plant.model, mujoco.mjtObj.mjOBJ_GEOM, int(i))
                         for i in g.ravel()}
                pos = [np.round(plant.data.contact.pos[j], 2).tolist() for j in range(len(g))]
                print(f"fall at t={t:.3f}: contacts {sorted(str(n) for n in names)} at {pos}",
                      flush=True)
            if fall_t is None:
                fall_t = t
        was_fallen = fallen
        if log_k and k % log_k == 0:
            wz = plant.wheel_centres_m()[:, [0, 2]]
            w_, x_, y_, z_ = tr.base_quat_wxyz
            pitch = np.degrees(np.arcsin(np.clip(2 * (w_ * y_ - z_ * x_), -1, 1)))
            print(f"t={t:5.2f} x={tr.base_pos_m[0]:5.2f} z={tr.base_pos_m[2]:4.2f} p={pitch:5.1f} "
                  f"n={np.round(o.estimate.terrain_normal[:2], 2).tolist()} "
                  f"vx={tr.base_linvel_mps[0]:5.2f} evx={o.estimate.base_linvel_mps[0]:5.2f} "
                  f"est={np.asarray(o.estimate.contact, int)} "
                  f"fz={np.round(np.asarray(o.estimate.contact_force_n)[:, 2]).astype(int).tolist()} "
                  + ("" if o.reference is None else
                     f"refz={np.round(np.asarray(o.reference.wheel_pos_W)[:, 2], 2).tolist()} ")
                  + f"plan={np.asarray(o.contact_plan, int)} truth={np.asarray(tr.wheel_contact, int)} "
                  f"{'' if wz is None else np.round(wz, 2).tolist()} {o.wbc_status} "
                  f"spin={np.round(spin(jdq, tr.base_angvel_radps), 1).tolist()}"
                  + ("" if planner.scheduler is None else
                     f" sched={planner.scheduler.at(t).contact.astype(int)}")
                  + ("" if planner.reflex is None else
                     f" leg={planner.reflex.leg} q={planner.reflex.queue}"),
                  flush=True)
        if fall_t is not None and t > fall_t + 0.3:
            break
    xs = np.array(x_at)
    over = (xs[:, 1] > edge_x - 1.0) & (xs[:, 1] < edge_x + 1.0)
    speed = float(np.ptp(xs[over, 1]) / np.ptp(xs[over, 0])) if over.sum() > 2 else float("nan")
    cross = dict(cross_t0=float("nan"), cross_s=float("nan"), cross_vmin=float("nan"),
                 cross_vmean=float("nan"))
    if first_stall_t is not None and up_since is not None:
        vs = np.array(vx_at)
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
    return dict(fall_t=fall_t, falls=falls, x_end=float(xs[-1, 1]), t_end=float(xs[-1, 0]),
                z_end=float(plant.truth().base_pos_m[2]),
                # the base height 1 s after all four wheels were up (on top; a fast run
                # drives on off the block's far end, x 8.5 m, before the end)
                z_up=float(z_at[min(int(round((up_since + 1.0) / dt)), len(z_at) - 1)])
                if up_since is not None else float("nan"),
                speed_over_step=speed, **cross, statuses=dict(planner.statuses),
                solve_p50=float(np.percentile(solve_ms, 50)) if solve_ms else float("nan"),
                wall_s=time.perf_counter() - t_wall)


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
        r = run(mission_dict(a.mission, seed, a.set), a.log, a.until, a.can)
        print(f"seed {seed}: " + " ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}"
                                          for k, v in r.items()), flush=True)


if __name__ == "__main__":
    main()
