"""The plant's depth sensors: ray casts against known geometry, slicing over the scan
period, seeded noise and dropouts, the robot's own geoms not seen."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from robot_model.sensor_mounts import SensorMount
from robot_model.so3 import quat_wxyz_from_rpy_deg
from robot_sim.sensors.depth_params import DepthCameraParams, LidarParams, slice_bounds
from robot_sim.sensors.ray_caster import DepthBank
from rwlink.errors import ConfigError

TICK_S = 0.0025
BOX_C, BOX_H = np.array([3.0, 0.0, 0.25]), np.array([0.5, 0.5, 0.25])
# A plane and a box in the terrain group (3); the "robot" is a body with a free joint
# whose own geom (group 0) encloses the sensor: a ray stopping on it would never leave.
SCENE = f"""<mujoco><worldbody>
<geom name="floor" type="plane" size="50 50 0.1" group="3"/>
<geom name="box" type="box" size="{BOX_H[0]} {BOX_H[1]} {BOX_H[2]}"
      pos="{BOX_C[0]} {BOX_C[1]} {BOX_C[2]}" group="3"/>
<body name="base" pos="0 0 1"><freejoint/><geom type="sphere" size="0.3" group="0"/></body>
</worldbody></mujoco>"""
AT_BASE = SensorMount("test", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), "none")


@pytest.fixture(scope="module")
def scene() -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjSpec.from_string(SCENE).compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def expected_range(origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Exact distance along each unit ray to the plane z = 0 or the box (inf: none)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_plane = np.where(dirs[:, 2] < 0, -origin[2] / dirs[:, 2], np.inf)
        hit_xy = origin[:2] + np.where(np.isfinite(t_plane), t_plane, 0.0)[:, None] * dirs[:, :2]
        t_plane = np.where((np.abs(hit_xy) <= 50).all(axis=1), t_plane, np.inf)  # 100 m square
        lo = (BOX_C - BOX_H - origin) / dirs
        hi = (BOX_C + BOX_H - origin) / dirs
    t_in = np.nanmax(np.minimum(lo, hi), axis=1)
    t_out = np.nanmin(np.maximum(lo, hi), axis=1)
    t_box = np.where((t_out >= t_in) & (t_in > 0), t_in, np.inf)
    return np.minimum(t_plane, t_box)


def bank(model, params, rng=None, sensor_mount=AT_BASE) -> DepthBank:
    return DepthBank(model, [params], TICK_S, rng or np.random.default_rng(0), [sensor_mount],
                     [0])


def scan(model, data, params, rng=None, ticks=None, sensor_mount=AT_BASE, start=0):
    b = bank(model, params, rng, sensor_mount)
    s = b.sensors[0]
    out = [x for k in range(start, start + (ticks or s.period_ticks)) for x in b.step(data, k)]
    return s, out


def test_lidar_hits_plane_and_box_where_the_geometry_says(scene) -> None:
    m, d = scene
    ideal = LidarParams(range_noise_std_m=0.0, dropout=0.0)
    s, (sc,) = scan(m, d, ideal)
    r_exp = expected_range(np.array([0.0, 0.0, 1.0]), s.dirs_S)
    want = np.isfinite(r_exp) & (r_exp >= ideal.min_range_m) & (r_exp <= ideal.max_range_m)
    pts = sc.points().astype(np.float64)
    assert sc.rays == s.rays == 16 * 900
    assert len(pts) == want.sum() > 0.4 * s.rays  # the downward half and the box
    # Each return lies along its ray at the exact distance (float32 points).
    assert np.allclose(np.linalg.norm(pts, axis=1), r_exp[want], rtol=1e-6, atol=1e-5)
    on_box = (np.abs(pts - (BOX_C - [0, 0, 1])) <= BOX_H + 1e-4).all(axis=1)
    assert on_box.sum() > 100 and np.allclose(pts[~on_box, 2], -1.0, atol=1e-5)


def test_lidar_noise_and_dropout_match_their_parameters(scene) -> None:
    m, d = scene
    p = LidarParams(range_noise_std_m=0.02, dropout=0.1)
    s, (sc,) = scan(m, d, p, np.random.default_rng(5))
    r_exp = expected_range(np.array([0.0, 0.0, 1.0]), s.dirs_S)
    hit = np.isfinite(r_exp)
    pts = sc.points().astype(np.float64)
    u = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    # Match each return to its ray by direction: rays are 0.4 deg apart.
    idx = np.argmax(u @ s.dirs_S[hit].T, axis=1)
    err = np.linalg.norm(pts, axis=1) - r_exp[hit][idx]
    assert abs(err.mean()) < 0.002 and 0.018 < err.std() < 0.022
    n = hit.sum()
    frac = 1 - len(pts) / n  # dropped: binomial(n, 0.1), 4 sigma
    assert abs(frac - 0.1) < 4 * np.sqrt(0.1 * 0.9 / n)


def test_noise_and_dropout_are_reproducible_from_the_seed(scene) -> None:
    m, d = scene
    p = LidarParams()
    a = scan(m, d, p, np.random.default_rng(11), ticks=80)[1]
    b = scan(m, d, p, np.random.default_rng(11), ticks=80)[1]
    c = scan(m, d, p, np.random.default_rng(12), ticks=80)[1]
    assert [x.points_S_m for x in a] == [x.points_S_m for x in b]
    assert a[0].points_S_m != c[0].points_S_m
    assert a[0].points_S_m != a[1].points_S_m  # fresh draws each period


def test_slices_cover_the_pattern_once_per_period_evenly(scene) -> None:
    m, d = scene
    p = LidarParams(range_noise_std_m=0.0, dropout=0.0)
    b = bank(m, p)
    s = b.sensors[0]
    assert s.period_ticks == 40
    widths = np.diff(s.bounds)
    assert s.bounds[0] == 0 and s.bounds[-1] == s.rays
    assert widths.min() >= 0 and widths.max() - widths.min() <= p.beams  # whole columns
    assert (widths % p.beams == 0).all()
    scans = [x for k in range(7, 7 + 3 * 40) for x in b.step(d, k)]
    # Started mid-period: the partial scan is not published; then one scan per period.
    assert [x.tick for x in scans] == [79, 119]
    for x in scans:
        assert np.allclose(np.diff(x.slice_times_s()), TICK_S)
        assert x.slice_times_s()[-1] == x.sim_time_s == x.tick * TICK_S
        assert len(x.slice_times_s()) == 40
    # Every ray of the pattern once: the directions of a full scan (in a closed room
    # every ray would hit; here the upward rays above the box miss) are unique and each
    # matches a pattern ray.
    u = scans[0].points() / np.linalg.norm(scans[0].points(), axis=1, keepdims=True)
    best = np.argmax(u @ s.dirs_S.T, axis=1)
    assert len(np.unique(best)) == len(best)
    assert (slice_bounds(10, 4) == [0, 2, 5, 7, 10]).all()


def test_robot_geoms_are_not_seen(scene) -> None:
    m, d = scene
    # The sensor sits inside the robot's sphere (radius 0.3): every downward ray still
    # reaches the floor 1 m below.
    s, (sc,) = scan(m, d, LidarParams(range_noise_std_m=0.0, dropout=0.0))
    assert np.linalg.norm(sc.points(), axis=1).min() > 0.99


def test_depth_camera_pattern_and_depth_cut(scene) -> None:
    m, d = scene
    p = DepthCameraParams(noise_a_m=0.0, noise_b_per_m=0.0, dropout=0.0)
    dirs = p.directions()
    assert dirs.shape == (40 * 64, 3)
    az = np.degrees(np.arctan2(dirs[:, 1], dirs[:, 0]))
    el = np.degrees(np.arctan2(dirs[:, 2], dirs[:, 0]))
    assert az.max() < 87 / 2 and az.max() > 87 / 2 - 1.4  # pixel centres inside the FOV
    assert el.max() < 58 / 2 and el.min() > -58 / 2
    assert el[0] > 0 and az[0] > 0  # the first pixel is top left (+y, +z)
    # Looking 40 deg down from 1 m: the floor from ~1.0 m ahead; depth cut at 4 m.
    down = SensorMount("cam", (0.0, 0.0, 0.0), quat_wxyz_from_rpy_deg(0, 40, 0), "none")
    s, (sc,) = scan(m, d, p, sensor_mount=down)
    pts = sc.points()
    assert pts.shape[0] > 0.5 * p.rays
    assert pts[:, 0].max() <= p.max_range_m + 1e-5 and pts[:, 0].min() >= p.min_range_m
    R = down.R_BS
    world = pts @ R.T + [0.0, 0.0, 1.0]
    floor = world[:, 2] < 0.01
    assert np.allclose(world[floor, 2], 0.0, atol=1e-4)
    assert sc.tick == 39 and len(sc.slice_times_s()) == 40  # a row per tick


def test_parameters_are_validated() -> None:
    with pytest.raises(ConfigError, match="rate_hz"):
        LidarParams(rate_hz=7.0).period_ticks(TICK_S)
    with pytest.raises(ConfigError, match="dropout"):
        LidarParams(dropout=1.0)
    with pytest.raises(ConfigError, match="divide 360"):
        LidarParams(azimuth_resolution_deg=0.7)
    with pytest.raises(ConfigError, match="beams"):
        LidarParams(beams=0)
    with pytest.raises(ConfigError, match="hfov_deg"):
        DepthCameraParams(hfov_deg=180.0)
    with pytest.raises(ConfigError, match="unknown sensor 'radar'"):
        from robot_model.sensor_mounts import mount
        mount("radar")
    assert dataclasses.replace(LidarParams(), azimuth_resolution_deg=0.2).columns == 1800


def test_on_the_robot_no_ray_stops_on_its_own_body() -> None:
    """The plant's model: from the ANYmal's mounts, returns lie on the terrain only (the
    rays start inside or next to the robot's collision geoms)."""
    from robot_sim.config import PlantConfig
    from robot_sim.plant import Plant
    from robot_sim.sensors.exteroception import Exteroception, ExteroceptionParams
    from robot_sim.sensors.ray_caster import base_pose

    plant = Plant(PlantConfig(), np.random.default_rng(0))
    ideal = (LidarParams(range_noise_std_m=0.0, dropout=0.0),
             DepthCameraParams(name="depth_front", noise_a_m=0.0, noise_b_per_m=0.0, dropout=0.0),
             DepthCameraParams(name="depth_rear", noise_a_m=0.0, noise_b_per_m=0.0, dropout=0.0))
    ex = Exteroception(plant.model, ExteroceptionParams(depth=ideal, detector=None), TICK_S,
                       np.random.default_rng(1))
    assert ex.rays_per_tick == 16 * 23 + 2 * 64  # 900 columns in 40 slices: 22 or 23
    per_tick = ex.depth.rays_by_tick()
    assert len(per_tick) == 40 and per_tick.max() - per_tick.min() == 16  # one column
    scans = [s for k in range(66) for s in ex.step(plant.data, k).scans]
    # Staggered: the LiDAR ends at 39, the cameras (started at 13 and 26) at 52 and 65.
    assert [(s.sensor, s.tick) for s in scans] == [
        ("lidar", 39), ("depth_front", 52), ("depth_rear", 65)]
    pos, R_WB = base_pose(plant.data)
    for s in scans:
        sensor = next(x for x in ex.depth.sensors if x.params.name == s.sensor)
        o, R = sensor.mount.world_pose(pos, R_WB)
        world = s.points() @ R.T + o
        assert len(world) > 500
        assert np.abs(world[:, 2]).max() < 1e-3, s.sensor  # flat ground only, z = 0
