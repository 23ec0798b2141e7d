"""Perception figures, in process: the plant's tick with and without the exteroceptive
sensors, and the perception core's map update per scan (p50, p99).

1. The plant stands on the drive_course terrain (with artifacts and a corridor) under
   the impedance hold; blocks of ticks alternate sensors off and on, so load from other
   work falls on both alike. Timed: the physics step and the sensors' step.
2. The base is moved kinematically along the course at 1 m/s (the physics is not
   stepped) while the sensors cast, recording scans and base poses; then the perception
   core fuses them, each scan timed, and publishes its 5 Hz map, timed too.

``python -m benchmarks.perception_bench`` prints JSON.
"""

from __future__ import annotations

import dataclasses
import time

import mujoco
import numpy as np

EXTRA_TERRAIN = [
    {"type": "corridor", "start_x_m": 14.0, "length_m": 6.0, "width_m": 2.5, "height_m": 1.5},
    {"type": "artifact", "artifact_class": "backpack", "x_m": 6.0, "y_m": 1.0},
    {"type": "artifact", "artifact_class": "survivor", "x_m": 16.0, "y_m": -0.8},
    {"type": "artifact", "artifact_class": "extinguisher", "x_m": 11.0, "y_m": 1.3, "z_m": 0.53},
]


def _plant_cfg():  # noqa: ANN202
    from mission.config import load_mission
    from robot_sim.terrain import terrain_from_config

    cfg = load_mission("drive_course").plant
    items = [{"type": e.kind, **dataclasses.asdict(e)} for e in cfg.terrain]
    return dataclasses.replace(cfg, terrain=terrain_from_config(items + EXTRA_TERRAIN))


def _pct(a: list[float] | np.ndarray) -> dict[str, float]:
    us = np.asarray(a) * 1e6
    return {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "max_us": float(us.max())}


def plant_tick(blocks: int = 10, block_ticks: int = 200) -> dict:
    from controller.impedance import ImpedanceController, ImpedanceGains
    from robot_sim.plant import JointTargets, Plant
    from robot_sim.sensors.exteroception import Exteroception, ExteroceptionParams

    cfg = _plant_cfg()
    plant = Plant(cfg, np.random.default_rng(0))
    ex = Exteroception(plant.model, ExteroceptionParams(), cfg.tick_s, np.random.default_rng(1))
    ctrl = ImpedanceController(plant.desc, ImpedanceGains())
    off, on_step, on_sense = [], [], []
    for b in range(2 * blocks):
        sensors = b % 2 == 1
        for _ in range(block_ticks):
            o = ctrl.step(plant.sense().joint_pos_rad)
            t0 = time.perf_counter()
            plant.step(JointTargets(o.q_des, o.dq_des, o.tau_ff, o.kp, o.kd))
            t1 = time.perf_counter()
            if sensors:
                ex.step(plant.data, plant.tick)
                t2 = time.perf_counter()
                on_step.append(t1 - t0)
                on_sense.append(t2 - t1)
            else:
                off.append(t1 - t0)
    total = np.asarray(on_step) + np.asarray(on_sense)
    # mj_multiRay alone on one LiDAR slice, for the rays/s figure on this terrain.
    lidar = ex.depth.sensors[0]
    n = int(lidar.bounds[1])
    vec = np.ascontiguousarray(lidar.dirs_S[:n]).reshape(-1)
    gid, dist = np.empty(n, np.int32), np.empty(n)
    from robot_sim.sensors.ray_caster import RAY_GEOMGROUP
    origin = plant.data.qpos[0:3] + [0.0, 0.0, 0.2]
    t0 = time.perf_counter()
    for _ in range(2000):
        mujoco.mj_multiRay(plant.model, plant.data, origin, vec, RAY_GEOMGROUP, 1, -1, gid,
                           dist, None, n, 100.0)
    ray_s = (time.perf_counter() - t0) / 2000
    return {"ticks_each": blocks * block_ticks, "rays_per_tick_max": ex.rays_per_tick,
            "plant_tick_without_sensors": _pct(off), "plant_tick_with_sensors": _pct(total),
            "sensors_step": _pct(on_sense),
            "tick_cost_ratio_p50": float(np.median(total) / np.median(off)),
            "mj_multiRay_rays_per_s": n / ray_s, "terrain_geoms": int(plant.model.ngeom)}


def map_update(seconds: float = 12.0, speed_mps: float = 1.0) -> dict:
    from perception.core import PerceptionCore, PerceptionInputs
    from robot_sim.plant import Plant
    from robot_sim.sensors.exteroception import Exteroception, ExteroceptionParams
    from robot_sim.terrain import height_at
    from rwlink.messages import LocomotionState

    cfg = _plant_cfg()
    plant = Plant(cfg, np.random.default_rng(0))
    ex = Exteroception(plant.model, ExteroceptionParams(), cfg.tick_s, np.random.default_rng(1))
    d, z0 = plant.data, plant.start_height_m
    steps = []
    for k in range(1, int(seconds / cfg.tick_s) + 1):
        x = speed_mps * k * cfg.tick_s
        d.qpos[0] = x
        d.qpos[2] = max(height_at(cfg.terrain, x, 0.0), 0.0) + z0
        out = ex.step(d, k)
        pose = None
        if k % 4 == 0:
            pose = LocomotionState(k, k * cfg.tick_s, d.qpos[0:3].tolist(), d.qpos[3:7].tolist(),
                                   [0.0] * 3, [0.0] * 3, [True] * 4, [0.0] * 12, [0, 0, 1.0],
                                   0.0, 0.0, [0.0] * 3, 0.0, "wbc", 0, 0.0)
        steps.append((k, pose, out.scans, out.detections))
    core = PerceptionCore()
    per_sensor: dict[str, list[float]] = {}
    publish, pending = [], []
    for k, pose, scans, dets in steps:
        t_s = k * cfg.tick_s
        # The step fuses no scan here (they are fused and timed one by one below); a step
        # that publishes the 5 Hz local map (traversability and the message) is timed.
        t0 = time.perf_counter()
        out = core.step(PerceptionInputs(k, t_s, (pose,) if pose else (), (), dets))
        if out.local_map is not None:
            publish.append(time.perf_counter() - t0)
        pending.extend(scans)
        still = []
        for s in pending:
            t0 = time.perf_counter()
            done = core.fuse_scan(s)
            dt = time.perf_counter() - t0
            if done:
                per_sensor.setdefault(s.sensor, []).append(dt)
            else:
                still.append(s)
        pending = still
    c = core.counters
    ms = lambda a: {"p50_ms": float(np.percentile(a, 50) * 1e3),  # noqa: E731
                    "p99_ms": float(np.percentile(a, 99) * 1e3), "n": len(a)}
    return {"map_cells": int(core.map.grid.shape[0] * core.map.grid.shape[1]),
            "scan_fuse": {s: ms(v) for s, v in per_sensor.items()},
            "points_per_scan": c.points_in / max(1, sum(len(v) for v in per_sensor.values())),
            "local_map_publish": ms(publish), "artifacts_confirmed": core.stats()["artifacts_confirmed"],
            "counters": {k: v for k, v in vars(c).items() if v}}


def bench() -> dict:
    return {"plant": plant_tick(), "map": map_update()}


if __name__ == "__main__":
    import json

    print(json.dumps(bench(), indent=2))
