"""The perception core end to end, in process: the plant's depth sensors over a step,
scans fused with the EKF pose per slice, maps published at their rates."""

from __future__ import annotations

import subprocess
import sys

import mujoco
import numpy as np
import pytest

from perception.core import PerceptionConfig, PerceptionCore, PerceptionInputs
from robot_sim.sensors.exteroception import Exteroception, ExteroceptionParams
from robot_sim.terrain import terrain_from_config
from robot_sim.terrain.build import add_terrain
from rwlink.errors import ConfigError
from rwlink.grid_map import GridMapView
from rwlink.messages import DepthScan, LocomotionState

TICK_S = 0.0025
STEP_X, STEP_H = 2.5, 0.18
BASE = """<mujoco><worldbody><body name="base" pos="0 0 0.55"><freejoint/>
<geom type="box" size="0.5 0.3 0.15" group="0"/></body></worldbody></mujoco>"""


def pose(k: int, pos) -> LocomotionState:
    return LocomotionState(k, k * TICK_S, list(map(float, pos)), [1.0, 0.0, 0.0, 0.0],
                           [0.0] * 3, [0.0] * 3, [True] * 4, [0.0] * 12, [0.0, 0.0, 1.0],
                           0.0, 0.0, [0.0] * 3, 0.0, "wbc", 0, 0.0)


def drive(ticks: int, odom_offset=(0.0, 0.0, 0.0), speed=0.5):
    spec = mujoco.MjSpec.from_string(BASE)
    add_terrain(spec, terrain_from_config([
        {"type": "flat"},
        {"type": "step", "start_x_m": STEP_X, "height_m": STEP_H, "length_m": 3, "width_m": 4}]))
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    ex = Exteroception(m, ExteroceptionParams(detector=None), TICK_S, np.random.default_rng(7))
    core = PerceptionCore()
    maps, var_trace = [], []
    for k in range(1, ticks + 1):
        d.qpos[0] = speed * k * TICK_S
        out = ex.step(d, k)
        poses = (pose(k, d.qpos[0:3] + odom_offset),) if k % 4 == 0 else ()
        res = core.step(PerceptionInputs(k, k * TICK_S, poses, out.scans))
        if res.local_map is not None:
            maps.append(res.local_map)
            v = GridMapView.from_msg(res.local_map).height_at(np.array([[3.5, 0.0]]))[1][0]
            var_trace.append(v)
    return core, maps, var_trace


@pytest.fixture(scope="module")
def run():
    return drive(1600)  # 4 s, 0 -> 2 m


def test_map_converges_to_the_step_with_its_variance_falling(run) -> None:
    core, maps, var_trace = run
    view = GridMapView.from_msg(maps[-1])
    xs = np.arange(2.0, 4.6, 0.1)
    xy = np.c_[xs, np.zeros_like(xs)]
    h, v = view.height_at(xy)
    want = np.where(xs >= STEP_X, STEP_H, 0.0)
    near_edge = np.abs(xs - STEP_X) < 0.1
    known = np.isfinite(h)
    assert known[~near_edge].mean() > 0.8
    assert np.abs(h - want)[known & ~near_edge].max() < 0.03
    assert (np.sqrt(v[known]) < 0.03).all()
    tr = view.sample("traversability", xy)
    assert np.nanmax(tr[np.abs(xs - STEP_X) < 0.05]) < 0.6  # the riser costs
    assert np.nanmin(tr[(xs > 3.0) & (xs < 4.0)]) > 0.8  # the top is open
    seen = np.array([x for x in var_trace if np.isfinite(x)])
    assert len(seen) > 5 and seen[-1] < 0.5 * seen[0]
    c = core.counters
    assert c.scans_fused >= 3 * 39 and c.scans_dropped_no_pose == 0
    assert c.points_nonfinite == 0 and c.points_fused > 0.8 * (c.points_in - c.points_outside_map)


def test_maps_are_published_at_their_rates_and_follow_the_robot(run) -> None:
    core, maps, _ = run
    t = np.array([mm.sim_time_s for mm in maps])
    assert np.allclose(np.diff(t[1:]), 0.2) and t[1] == pytest.approx(0.2)  # 5 Hz
    assert maps[0].kind == "local" and maps[0].layers == ["elevation", "variance", "traversability"]
    centre = [mm.origin_m[0] + (mm.rows - 1) / 2 * mm.resolution_m for mm in maps]
    robot = [0.5 * mm.sim_time_s for mm in maps]
    assert np.abs(np.array(centre) - np.array(robot)).max() < 0.04 + 0.5 * 0.01
    g = core.global_map.to_msg(0, 4.0)
    gv = GridMapView.from_msg(g)
    assert g.resolution_m == 0.2
    assert gv.height_at(np.array([[3.6, 0.0]]))[0][0] == pytest.approx(STEP_H, abs=0.03)


def test_the_map_lives_in_the_ekf_frame() -> None:
    """A drifted EKF moves the mapped step with it: the map is built from the estimate."""
    core, maps, _ = drive(800, odom_offset=(0.3, 0.0, 0.05))
    view = GridMapView.from_msg(maps[-1])
    gx, gy = np.meshgrid(np.arange(1.5, 4.5, 0.04), np.arange(-1.0, 1.0, 0.04), indexing="ij")
    xy = np.c_[gx.ravel(), gy.ravel()]
    h, _ = view.height_at(xy)
    edge = STEP_X + 0.3  # the step's foot, as the drifted estimate sees it
    ok = np.isfinite(h) & (np.abs(xy[:, 0] - edge) > 0.1)
    want = 0.05 + np.where(xy[:, 0] >= edge, STEP_H, 0.0)
    assert ok.sum() > 200 and (xy[ok, 0] > edge).sum() > 50
    assert np.abs(h[ok] - want[ok]).max() < 0.04


def test_scans_wait_for_poses_and_stale_or_foreign_ones_are_counted() -> None:
    core = PerceptionCore(PerceptionConfig(pose_history_s=0.5))
    pts = np.array([[2.0, 0.0, -0.6]])
    scan = DepthScan.from_arrays("lidar", 0, 40, 0.1, 1, np.array([0.1]), np.array([1]), pts)
    core.step(PerceptionInputs(40, 0.1, (pose(36, [0, 0, 0.55]),), (scan,)))
    assert core.counters.scans_fused == 0 and core.stats()["pending_scans"] == 1
    core.step(PerceptionInputs(41, 0.1025, (pose(40, [0, 0, 0.55]),)))
    assert core.counters.scans_fused == 1
    core.step(PerceptionInputs(600, 1.5, (pose(600, [0, 0, 0.55]),), (scan,)))
    assert core.counters.scans_dropped_no_pose == 1
    radar = DepthScan.from_arrays("radar", 0, 600, 1.5, 1, np.array([1.5]), np.array([1]), pts)
    core.step(PerceptionInputs(600, 1.5, (), (radar,)))
    assert core.counters.scans_dropped_unknown_sensor == 1
    with pytest.raises(ConfigError, match="no mount"):
        PerceptionConfig(sensors={"radar": PerceptionConfig().sensors["lidar"]})


def test_perception_imports_no_mujoco_and_no_plant() -> None:
    code = ("import sys, perception.core, perception.tracker, rwlink.grid_map, "
            "robot_model.sensor_mounts; bad = [m for m in sys.modules if m == 'mujoco' or "
            "m.startswith('robot_sim') or m.startswith('mission')]; print(bad); "
            "sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr


def test_onboard_noise_models_default_to_the_plant_sensors_figures() -> None:
    from perception.sensor_models import DepthCameraNoise, LidarNoise
    from robot_sim.sensors.depth_params import DepthCameraParams, LidarParams
    from robot_sim.sensors.ray_caster import DepthSensor

    lp, ln = LidarParams(), LidarNoise()
    assert (ln.range_std_m, ln.min_range_m, ln.max_range_m) == (
        lp.range_noise_std_m, lp.min_range_m, lp.max_range_m)
    cp, cn = DepthCameraParams(), DepthCameraNoise()
    assert (cn.a_m, cn.b_per_m, cn.c_m, cn.min_range_m) == (
        cp.noise_a_m, cp.noise_b_per_m, cp.noise_c_m, cp.min_range_m)
    # The onboard range cut passes every return the camera can make (its corner rays).
    assert cn.max_range_m == pytest.approx(DepthSensor(cp, TICK_S).cutoff_m, rel=0.02)
    assert cn.max_range_m >= DepthSensor(cp, TICK_S).cutoff_m
