"""Online gait sequence generation from kinematic leg utilities (thesis sec. 5.5.2)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from planner.gait_generation import (
    NEIGHBOURS,
    GaitGenerationParams,
    GaitGenerator,
    GaitState,
    derive_leg_reach,
    extrapolate_offsets,
    gait_step,
    kinematic_utility,
    nominal_offsets_from_description,
    plan_frame_offsets,
    plan_sequence,
)
from rwlink.errors import ConfigError

PARAMS = GaitGenerationParams()
LA, LP = PARAMS.half_axis_along_m, PARAMS.half_axis_lateral_m
NOM = PARAMS.nominal_P
NEIGHBOUR_PAIRS = [(0, 1), (0, 2), (1, 3), (2, 3)]  # LF-RF, LF-LH, RF-RH, LH-RH


# --- kinematic plant for the closed-loop tests -----------------------------------------------


@dataclasses.dataclass
class Run:
    times_s: np.ndarray  # (K,)
    contact: np.ndarray  # (K, 4) bool
    utility: np.ndarray  # (K, 4)
    offsets_P: np.ndarray  # (K, 4, 2)


def drive(
    twist_P,
    duration_s: float,
    dt_s: float = 0.01,
    held_leg: int | None = None,
    params: GaitGenerationParams = PARAMS,
) -> Run:
    """Close the loop with a kinematic wheel model.

    A wheel in contact rolls along P's x at its hip's speed and cannot slide sideways;
    a held (braked) wheel stays fixed in the world. A swinging wheel moves linearly
    back to its nominal foothold, which it reaches at touch-down. Offsets in P [m].
    """
    gen = GaitGenerator(params)
    v = np.asarray(twist_P[:2], dtype=float)
    wz = float(twist_P[2])
    p = NOM.copy()
    lift_pos = p.copy()
    n = int(round(duration_s / dt_s))
    out = Run(np.arange(n) * dt_s, np.zeros((n, 4), bool), np.zeros((n, 4)), np.zeros((n, 4, 2)))
    for k, t in enumerate(out.times_s):
        d = gen.step(t, p, twist_P)
        out.contact[k], out.utility[k], out.offsets_P[k] = d.contact, d.utilities, p
        for i in range(4):
            if d.contact[i]:
                hip_vel = v + wz * np.array([-p[i, 1], p[i, 0]])  # v + w x p, in P
                p[i] -= hip_vel * dt_s if i == held_leg else np.array([0.0, hip_vel[1]]) * dt_s
                lift_pos[i] = p[i]
            else:
                s = min(1.0, (t + dt_s - d.state.liftoff_s[i]) / params.swing_duration_s)
                p[i] = lift_pos[i] + (NOM[i] - lift_pos[i]) * s
    return out


def liftoffs(contact: np.ndarray) -> np.ndarray:
    """(M, 2) (sample index, leg) of every lift-off in a (K, 4) contact history."""
    return np.argwhere(contact[:-1] & ~contact[1:]) + np.array([1, 0])


def touchdowns(contact: np.ndarray) -> np.ndarray:
    return np.argwhere(~contact[:-1] & contact[1:]) + np.array([1, 0])


def assert_no_neighbours_swing(contact: np.ndarray) -> None:
    for a, b in NEIGHBOUR_PAIRS:
        both = ~contact[:, a] & ~contact[:, b]
        assert not both.any(), f"legs {a} and {b} swing together at samples {np.flatnonzero(both)[:5]}"


# --- utility --------------------------------------------------------------------------------


def test_utility_is_one_at_foothold_zero_on_and_beyond_the_ellipse() -> None:
    assert kinematic_utility(np.zeros(2), LA, LP) == 1.0
    ang = np.linspace(0.0, 2.0 * np.pi, 73)
    rim = np.stack([LA * np.cos(ang), LP * np.sin(ang)], axis=-1)
    np.testing.assert_allclose(kinematic_utility(rim, LA, LP), 0.0, atol=1e-12)
    assert (kinematic_utility(1.5 * rim, LA, LP) == 0.0).all()


def test_utility_decreases_monotonically_along_every_ray() -> None:
    s = np.linspace(0.0, 1.3, 1301)[:, None, None]
    ang = np.linspace(0.0, 2.0 * np.pi, 37)
    rays = s * np.stack([LA * np.cos(ang), LP * np.sin(ang)], axis=-1)[None]  # (1301, 37, 2)
    u = kinematic_utility(rays, LA, LP)
    du = np.diff(u, axis=0)
    assert (du <= 1e-15).all()
    inside = s[1:, 0, 0] < 1.0
    assert (du[inside] < 0).all()  # strictly decreasing inside the ellipse
    np.testing.assert_allclose(u[:, 0], np.clip(1.0 - s[:, 0, 0], 0.0, 1.0), atol=1e-12)


def test_utility_decays_faster_laterally_and_follows_the_rolling_direction() -> None:
    d = 0.1
    u_along = float(kinematic_utility(np.array([d, 0.0]), LA, LP))
    u_lat = float(kinematic_utility(np.array([0.0, d]), LA, LP))
    assert u_along == pytest.approx(1.0 - d / LA)
    assert u_lat == pytest.approx(1.0 - d / LP)
    assert u_lat < u_along  # lambda_perp < lambda_par
    # A wheel rolling along P's y sees the same error as lateral-becomes-along.
    turned = float(kinematic_utility(np.array([0.0, d]), LA, LP, rolling_dir_P=np.array([0.0, 2.0])))
    assert turned == pytest.approx(u_along)


# --- parameters -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "key, value",
    [
        ("half_axis_along_m", 0.0),
        ("half_axis_along_m", math.nan),
        ("half_axis_lateral_m", -0.1),
        ("half_axis_lateral_m", math.inf),
        ("utility_threshold", 0.0),
        ("utility_threshold", 1.0),
        ("utility_threshold", 1.5),
        ("swing_duration_s", 0.0),
        ("settle_s", -0.01),
        ("dt_s", 0.0),
        ("horizon_s", 0.001),
        ("nominal_offsets_P", ((0.3, 0.3),) * 3),
        ("nominal_offsets_P", ((0.3, math.nan),) * 4),
    ],
)
def test_bad_parameters_raise_config_error_naming_the_key(key: str, value: object) -> None:
    with pytest.raises(ConfigError, match=key):
        GaitGenerationParams(**{key: value})


def test_default_parameters_match_the_robot_description() -> None:
    reach = derive_leg_reach()
    # Rolling direction limited by the stretching leg (both ways, the stance is under the HFE);
    # lateral by stretching outwards; inwards the mid-plane strip binds first.
    assert reach.forward_m == pytest.approx(0.284, abs=0.004)
    assert reach.backward_m == pytest.approx(0.284, abs=0.004)
    assert reach.outward_m == pytest.approx(0.172, abs=0.004)
    assert reach.inward_m > reach.outward_m
    assert PARAMS.half_axis_along_m == pytest.approx(reach.half_axis_along_m, abs=0.01)
    assert PARAMS.half_axis_lateral_m == pytest.approx(reach.half_axis_lateral_m, abs=0.01)
    assert PARAMS.half_axis_along_m <= reach.half_axis_along_m  # rounded inwards: stays reachable
    assert PARAMS.half_axis_lateral_m <= reach.half_axis_lateral_m
    np.testing.assert_allclose(NOM, nominal_offsets_from_description(), atol=5e-4)


def test_a_larger_knee_margin_shrinks_the_reach() -> None:
    a, b = derive_leg_reach(knee_margin_rad=0.5), derive_leg_reach(knee_margin_rad=0.8)
    assert b.half_axis_along_m < a.half_axis_along_m - 0.02
    assert b.half_axis_lateral_m < a.half_axis_lateral_m - 0.01


# --- prediction -----------------------------------------------------------------------------


def test_extrapolation_matches_integrated_rolling_constraint() -> None:
    rng = np.random.default_rng(7)
    p0 = NOM + rng.normal(0.0, 0.03, NOM.shape)
    twist = np.array([0.8, 0.1, -0.6])
    dt, n = 1e-4, 10_000  # 1 s
    p = p0.copy()
    e = np.array([1.0, 0.0])
    for _ in range(n):
        hip_vel = twist[:2] + twist[2] * np.stack([-p[:, 1], p[:, 0]], axis=1)
        p -= (hip_vel - np.outer(hip_vel @ e, e)) * dt  # dp/dt = -(I - e e^T)(v + w x p)
    np.testing.assert_allclose(extrapolate_offsets(p0, twist, np.array([1.0]))[0], p, atol=1e-9)


def test_plan_frame_offsets_undo_a_world_yaw_and_translation() -> None:
    yaw, base = 0.7, np.array([1.0, -2.0, 0.6])
    c, s = math.cos(yaw), math.sin(yaw)
    world = base + np.c_[NOM @ np.array([[c, s], [-s, c]]), np.zeros(4)]
    np.testing.assert_allclose(plan_frame_offsets(world, base, yaw), NOM, atol=1e-12)


# --- closed loop ----------------------------------------------------------------------------


def test_straight_driving_for_ten_seconds_never_steps() -> None:
    run = drive((1.0, 0.0, 0.0), duration_s=10.0)
    assert run.contact.all()
    np.testing.assert_allclose(run.utility, 1.0, atol=1e-12)
    # The horizon plan agrees: pure driving.
    pred = extrapolate_offsets(NOM, (1.0, 0.0, 0.0), PARAMS.dt_s * np.arange(PARAMS.n_horizon))
    assert GaitGenerator().sequence(0.0, pred).all()


def test_turning_at_low_speed_makes_every_leg_step_without_neighbours_swinging() -> None:
    run = drive((0.5, 0.0, 0.5), duration_s=10.0)
    assert_no_neighbours_swing(run.contact)
    steps = np.bincount(liftoffs(run.contact)[:, 1], minlength=4)
    assert (steps >= 8).all(), steps  # ~11 each in 10 s: a hybrid trot emerges
    # Legs in contact stay inside their workspace ellipse.
    assert run.utility[run.contact].min() > 0.05
    # Every touch-down restores the utility.
    for k, i in touchdowns(run.contact):
        assert run.utility[k, i] > 0.95
    # Only diagonal pairs ever swing together.
    swinging = ~run.contact
    assert swinging.sum(axis=1).max() == 2
    both = swinging[swinging.sum(axis=1) == 2]
    assert all(row[[0, 3]].all() or row[[1, 2]].all() for row in both)


def test_first_liftoffs_when_turning_follow_threshold_and_postponement() -> None:
    dt = 0.01
    run = drive((0.5, 0.0, 0.5), duration_s=1.5, dt_s=dt)
    lo = {int(i): run.times_s[k] for k, i in liftoffs(run.contact)[::-1]}  # first per leg
    # Front/hind wheels drift sideways at w * |x| relative to their hips.
    t_star = (1.0 - PARAMS.utility_threshold) * LP / (0.5 * abs(NOM[0, 0]))
    assert lo[0] == pytest.approx(t_star, abs=dt + 1e-9)  # LF first (tie broken by order) ...
    assert lo[3] == pytest.approx(lo[0])  # ... with its diagonal RH
    # RF and LH are below the threshold too but wait for LF / RH to touch down and settle.
    postponed = lo[0] + PARAMS.swing_duration_s + PARAMS.settle_s
    assert lo[1] == pytest.approx(postponed, abs=dt + 1e-9)
    assert lo[2] == pytest.approx(lo[1])
    assert run.utility[int(round(postponed / dt)) - 1, 1] < PARAMS.utility_threshold


def test_a_wheel_held_back_steps_at_its_rolling_direction_limit() -> None:
    dt = 0.01
    run = drive((0.5, 0.0, 0.0), duration_s=3.0, dt_s=dt, held_leg=2)  # LH braked
    lo = liftoffs(run.contact)
    assert set(lo[:, 1]) == {2}  # only LH steps
    assert len(lo) >= 3  # and again after every touch-down while it stays braked
    k0 = lo[0, 0]
    dx = NOM[2, 0] - run.offsets_P[k0, 2, 0]  # left behind along the rolling direction
    assert dx == pytest.approx((1.0 - PARAMS.utility_threshold) * LA, abs=0.5 * dt + 1e-9)
    assert run.offsets_P[k0, 2, 1] == pytest.approx(NOM[2, 1])
    for k, i in touchdowns(run.contact):
        assert run.utility[k, i] > 0.95


# --- horizon planning -----------------------------------------------------------------------


def test_horizon_plan_predicts_the_online_liftoffs() -> None:
    twist = (0.5, 0.0, 0.5)
    p = dataclasses.replace(PARAMS, horizon_s=1.5)
    pred = extrapolate_offsets(NOM, twist, p.dt_s * np.arange(p.n_horizon))
    seq = plan_sequence(p, GaitState(), 0.0, pred)
    assert_no_neighbours_swing(seq.contact)
    run = drive(twist, duration_s=1.5, dt_s=p.dt_s, params=p)
    lo_online = {int(i): run.times_s[k] for k, i in liftoffs(run.contact)[::-1]}
    np.testing.assert_allclose(seq.liftoff_s, [lo_online[i] for i in range(4)], atol=1e-9)
    assert np.isnan(seq.utility[~seq.contact]).all()
    assert (seq.utility[seq.contact] >= 0.0).all()


def test_lowest_utility_goes_first_and_its_neighbour_waits() -> None:
    n = PARAMS.n_horizon
    P = np.broadcast_to(NOM, (n, 4, 2)).copy()
    P[:, 0, 1] += 0.10  # LF: u = 1 - 0.10 / 0.17 = 0.41
    P[:, 1, 1] -= 0.12  # RF: u = 0.29, lowest
    seq = plan_sequence(PARAMS, GaitState(), 2.0, P)
    assert seq.liftoff_s[1] == pytest.approx(2.0)
    expected = 2.0 + PARAMS.swing_duration_s + PARAMS.settle_s
    k = int(np.argmax(seq.times_s >= expected - 1e-9))
    assert seq.liftoff_s[0] == pytest.approx(seq.times_s[k])
    assert np.isinf(seq.liftoff_s[[2, 3]]).all()  # LH, RH at their footholds: keep driving


def test_an_ongoing_swing_blocks_neighbours_and_reanchors_at_touchdown() -> None:
    n = PARAMS.n_horizon
    P = np.broadcast_to(NOM, (n, 4, 2)).copy()
    P[:, 0, 1] += 0.3 + 0.05 * PARAMS.dt_s * np.arange(n)  # LF far out (but swinging), drifting
    P[:, 1, 1] -= 0.12  # RF wants to step
    state = GaitState(np.array([-0.3, -np.inf, -np.inf, -np.inf]), np.array([0.1, -np.inf, -np.inf, -np.inf]))
    seq = plan_sequence(PARAMS, state, 0.0, P)
    k_td = int(round(0.1 / PARAMS.dt_s))
    assert not seq.contact[:k_td, 0].any() and seq.contact[k_td:, 0].all()
    # After touch-down LF's error is only its drift since then: it does not step again.
    assert seq.utility[k_td, 0] == pytest.approx(1.0)
    assert np.nanmin(seq.utility[:, 0]) > 0.5
    assert seq.liftoff_s[1] == pytest.approx(0.1 + PARAMS.settle_s, abs=PARAMS.dt_s)


def test_neighbours_are_same_side_and_same_end() -> None:
    legs = ("LF", "RF", "LH", "RH")
    for i, nb in enumerate(NEIGHBOURS):
        names = {legs[j] for j in nb}
        same_end = next(n for n in legs if n != legs[i] and n[1] == legs[i][1])
        same_side = next(n for n in legs if n != legs[i] and n[0] == legs[i][0])
        assert names == {same_end, same_side}


def test_gait_step_is_pure_and_deterministic() -> None:
    state = GaitState()
    p = NOM + np.array([[0.0, 0.15], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    a = gait_step(PARAMS, state, 1.0, p, (0.5, 0.0, 0.5))
    b = gait_step(PARAMS, state, 1.0, p, (0.5, 0.0, 0.5))
    assert np.isinf(state.liftoff_s).all()  # input state untouched
    assert not a.contact[0] and a.contact[1:].all()
    assert a.swing_until_s[0] == pytest.approx(1.0 + PARAMS.swing_duration_s)
    np.testing.assert_array_equal(a.sequence.contact, b.sequence.contact)
    np.testing.assert_array_equal(a.state.touchdown_s, b.state.touchdown_s)
    with pytest.raises(ValueError):
        a.state.liftoff_s[0] = 0.0
