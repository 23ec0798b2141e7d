"""The elevation map: fusion converges to known terrain with shrinking variance, outliers
and overhangs are kept out, the map moves with the robot, traversability, the query."""

from __future__ import annotations

import numpy as np
import pytest

from perception.elevation_map import ElevationMap, ElevationMapParams
from perception.grid import LayeredGrid
from perception.traversability import TraversabilityParams, traversability
from rwlink.codec import Codec, encode
from rwlink.errors import ConfigError
from rwlink.grid_map import GridMapView
from rwlink.messages import ElevationMapMsg

SIGMA = 0.02
STEP_X, STEP_H = 1.0, 0.3


def terrain(x: np.ndarray) -> np.ndarray:
    return np.where(x >= STEP_X, STEP_H, 0.0)


def noisy_scan(rng: np.random.Generator, n: int = 20000, half: float = 3.0) -> np.ndarray:
    xy = rng.uniform(-half, half, (n, 2))
    return np.c_[xy, terrain(xy[:, 0]) + rng.normal(0.0, SIGMA, n)]


def cell_truth(m: ElevationMap) -> np.ndarray:
    x, _ = m.grid.cell_centres()
    return np.broadcast_to(terrain(x)[:, None], m.grid.shape)


def test_fusion_converges_to_flat_and_step_with_variance_decreasing() -> None:
    m = ElevationMap(ElevationMapParams(drift_variance_per_m_m2=0.0))
    rng = np.random.default_rng(1)
    x, _ = m.grid.cell_centres()
    away = np.abs(x - STEP_X) > 0.1  # cells straddling the edge keep the top (2.5D)
    sel = np.zeros(m.grid.shape, bool)
    sel[(np.abs(x) < 2.8) & away, 10:-10] = True
    sel[:, :] &= (np.abs(m.grid.cell_centres()[1]) < 2.8)[None, :]
    errs, vars_ = [], []
    for k in range(15):
        m.fuse(noisy_scan(rng), np.full(20000, SIGMA**2), 0.1 * k)
        e = m["elevation"][sel] - cell_truth(m)[sel]
        errs.append(float(np.sqrt(np.nanmean(e**2))))
        vars_.append(float(np.nanmean(m["variance"][sel])))
    assert np.isfinite(m["elevation"][sel]).mean() > 0.99
    assert errs[-1] < 0.006 and errs[-1] < errs[0] / 2
    assert all(b < a for a, b in zip(vars_, vars_[1:], strict=False))  # strictly shrinking
    # Information adds up: ~n points of variance s^2 give s^2 / n.
    n_per_cell = 15 * 20000 / (6.0 / 0.04) ** 2
    assert vars_[-1] == pytest.approx(SIGMA**2 / n_per_cell, rel=0.35)
    # The error is what the variance says (within sampling).
    e = (m["elevation"] - cell_truth(m))[sel]
    assert np.nanstd(e) == pytest.approx(np.sqrt(vars_[-1]), rel=0.35)


def test_outliers_and_overhangs_do_not_move_the_surface() -> None:
    m = ElevationMap()
    rng = np.random.default_rng(2)
    flat = np.c_[rng.uniform(-1, 1, (20000, 2)), rng.normal(0, SIGMA, 20000)]
    m.fuse(flat, np.full(20000, SIGMA**2), 0.0, base_z_m=0.5)
    before = m["elevation"].copy()
    v_before = m["variance"].copy()
    spikes = np.c_[rng.uniform(-1, 1, (500, 2)), rng.uniform(0.2, 0.5, 500)]
    ceiling = np.c_[rng.uniform(-1, 1, (500, 2)), np.full(500, 1.5)]
    st = m.fuse(np.r_[spikes, ceiling], np.full(1000, SIGMA**2), 1.0, base_z_m=0.5)
    assert st.overhang == 500 and st.rejected == 500 and st.fused == 0
    known = np.isfinite(before)
    assert np.array_equal(m["elevation"][known], before[known])
    hit = m["variance"][known] > v_before[known]  # an outlier makes its cell less certain
    assert hit.sum() > 300


def test_a_new_cell_keeps_its_highest_surface() -> None:
    m = ElevationMap()
    # A wall cell: points from its foot to its top in one scan.
    z = np.linspace(0.0, 0.5, 26)
    pts = np.c_[np.full(26, 1.0), np.full(26, 0.0), z]
    m.fuse(pts, np.full(26, SIGMA**2), 0.0)
    h, _ = m.view().height_at(np.array([[1.0, 0.0]]))
    assert h[0] == pytest.approx(0.5, abs=2 * SIGMA)


def test_map_moves_with_the_robot_keeping_cells() -> None:
    m = ElevationMap(ElevationMapParams(length_m=4.0, drift_variance_per_m_m2=0.0))
    rng = np.random.default_rng(3)
    pts = np.c_[rng.uniform(-2, 2, (40000, 2)), np.zeros(40000)]
    pts[:, 2] = 0.1 * pts[:, 0] + 0.05 * pts[:, 1]  # a tilted plane: each cell its own value
    m.fuse(pts, np.full(40000, SIGMA**2), 0.0)
    probe = np.array([[0.5, 0.3], [1.2, -0.7], [-0.4, 0.9]])
    h0, v0 = m.view().height_at(probe)
    assert np.isfinite(h0).all()
    m.move(np.array([0.0, 0.0, 0.5]))
    m.move(np.array([0.83, -0.37, 0.5]))  # not a whole number of cells
    # The robot's cell (lattice 21, -9) is the middle one, (rows - 1) // 2 = 49.
    assert m.grid.start_cell == (21 - 49, -9 - 49)
    h1, v1 = m.view().height_at(probe)
    assert np.array_equal(h0, h1) and np.array_equal(v0, v1)
    # Cells that moved in are unknown; those that left are gone.
    h_new, _ = m.view().height_at(np.array([[2.7, -0.4], [-1.6, 0.0]]))
    assert np.isnan(h_new).all()
    # Far away: nothing survives.
    m.move(np.array([100.0, 0.0, 0.5]))
    assert np.isnan(m["elevation"]).all()


def test_drift_grows_variance_until_cells_are_forgotten() -> None:
    p = ElevationMapParams(length_m=40.0, resolution_m=0.1, drift_variance_per_m_m2=1e-3)
    m = ElevationMap(p)
    m.fuse(np.array([[0.0, 0.0, 0.0]]), np.array([1e-4]), 0.0)
    m.move(np.zeros(3))
    m.move(np.array([2.0, 0.0, 0.0]))
    _, v = m.view().height_at(np.array([[0.0, 0.0]]))
    assert v[0] == pytest.approx(1e-4 + 2e-3)
    m.move(np.array([12.0, 0.0, 0.0]))  # 0.0121 > max variance 0.01
    assert np.isnan(m.view().height_at(np.array([[0.0, 0.0]]))[0][0])


def test_grid_move_is_an_exact_shift() -> None:
    g = LayeredGrid(0.5, (4, 5), (10, 20))
    a = g.add("a")
    a[:] = np.arange(20.0).reshape(4, 5)
    assert g.origin_m == (5.0, 10.0)
    before = {(10 + i, 20 + j): a[i, j] for i in range(4) for j in range(5)}
    g.move_to((6.4, 10.6))  # centre lattice cell (13, 21)
    assert g.start_cell == (12, 19)
    for i in range(4):
        for j in range(5):
            key = (12 + i, 19 + j)
            want = before.get(key, np.nan)
            assert g["a"][i, j] == want or (np.isnan(want) and np.isnan(g["a"][i, j]))
    with pytest.raises(ConfigError, match="exists"):
        g.add("a")
    with pytest.raises(KeyError, match="layers: a"):
        g["b"]


def test_traversability_marks_a_step_and_a_steep_slope() -> None:
    res = 0.04
    x = (np.arange(100) - 50) * res
    flat = np.zeros((100, 60))
    step = np.where(x >= 0.0, 0.25, 0.0)[:, None] + flat
    low_step = np.where(x >= 0.0, 0.08, 0.0)[:, None] + flat
    steep = np.tan(np.radians(40)) * x[:, None] + flat
    mild = np.tan(np.radians(10)) * x[:, None] + flat
    p = TraversabilityParams()
    t_flat = traversability(flat, res, p).traversability
    t_step = traversability(step, res, p)
    assert np.nanmin(t_flat) > 0.99
    edge = slice(47, 53)
    assert (t_step.traversability[edge, 10:-10] == 0).all()
    assert t_step.step_height_m[50, 30] == pytest.approx(0.25)
    assert t_step.traversability[20, 30] > 0.99 and t_step.traversability[80, 30] > 0.99
    t_low = traversability(low_step, res, p).traversability
    assert 0.3 < t_low[50, 30] < 0.95  # a riser the robot climbs: worse, not forbidden
    assert (traversability(steep, res, p).traversability[10:-10, 10:-10] == 0).all()
    t_mild = traversability(mild, res, p)
    assert np.degrees(t_mild.slope_rad[50, 30]) == pytest.approx(10, abs=0.5)
    # Less the slope's share and its rise over the step window (9 cells), as a step.
    rise = np.tan(np.radians(10)) * 8 * res
    assert t_mild.traversability[50, 30] == pytest.approx(
        1 - p.weight_slope * 10 / 30 - p.weight_step * rise / p.step_critical_m, abs=0.02)
    holes = step.copy()
    holes[:40] = np.nan
    th = traversability(holes, res, p)
    assert np.isnan(th.traversability[:40]).all() and np.isfinite(th.traversability[40:]).all()
    with pytest.raises(ConfigError, match="sum to 1"):
        TraversabilityParams(weight_slope=0.5)


def test_map_query_for_locomotion_from_the_message() -> None:
    m = ElevationMap(ElevationMapParams(length_m=4.0))
    rng = np.random.default_rng(4)
    pts = noisy_scan(rng, 40000, 1.9)
    pts[:, 2] = terrain(pts[:, 0])  # exact heights
    m.fuse(pts, np.full(len(pts), SIGMA**2), 0.0)
    msg = m.grid.to_msg(7, 0.5, "local", ("elevation", "variance", "traversability"))
    view = GridMapView.from_msg(Codec(ElevationMapMsg).decode(encode(msg)))
    h, v = view.height_at(np.array([[0.5, 0.2], [1.5, -0.3], [9.0, 0.0], [np.nan, 0.0]]))
    assert h[:2] == pytest.approx([0.0, STEP_H], abs=1e-6)
    assert (v[:2] > 0).all() and (v[:2] < SIGMA**2).all()
    assert np.isnan(h[2:]).all() and np.isnan(v[2:]).all()
    # A wheel's track ahead: flat, then the step at x = 1.
    s, xy, hp, vp = view.path_profile(np.array([0.0, 0.4]), 0.0, 1.8, 0.1)
    assert s[-1] == pytest.approx(1.8) and xy[:, 1] == pytest.approx(0.4)
    assert hp == pytest.approx(terrain(xy[:, 0]), abs=1e-6)
    # The same query straight on the core's map.
    assert m.view().height_at(np.array([[1.5, -0.3]]))[0][0] == pytest.approx(STEP_H, abs=1e-6)
    with pytest.raises(ValueError, match="step_m"):
        view.path_profile(np.zeros(2), 0.0, 1.0, 0.0)
