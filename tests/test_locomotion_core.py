"""The locomotion core: modes, the safe fallback, command sources (in-process plant)."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from controller.command_profile import CommandProfile, Keyframe
from controller.config import ImpedanceGains, LocomotionParams
from controller.locomotion_core import LocomotionCore, pin_state
from controller.wbc.references import WbcReference
from robot_model.robot import load_description
from robot_sim.config import PlantConfig
from robot_sim.plant import JointTargets, Plant
from rwlink.errors import ConfigError

DT = 0.0025


def _loop(core: LocomotionCore, plant: Plant, ticks: int, teleop=None, t0: int = 0):
    outs = []
    for k in range(t0, t0 + ticks):
        s = plant.sense()
        o = core.step(k * DT, DT, s.imu_accel_mps2, s.imu_gyro_radps, s.joint_pos_rad,
                      s.joint_vel_radps, s.joint_tau_nm, teleop)
        plant.step(JointTargets(o.q_des, o.dq_des, o.tau_ff, o.kp, o.kd))
        outs.append(o)
    return outs


def _setup(profile=CommandProfile(), **params):
    desc = load_description()
    plant = Plant(PlantConfig(), np.random.default_rng(3))
    core = LocomotionCore(desc, ImpedanceGains(), profile, LocomotionParams(**params))
    return core, plant


def test_stand_then_wbc_and_the_scripted_command_moves_the_robot():
    core, plant = _setup(CommandProfile((Keyframe(0.3, 0.0), Keyframe(0.8, 0.5))), stand_s=0.2)
    outs = _loop(core, plant, 480)  # 1.2 s
    assert [o.mode for o in outs[:80]] == ["stand"] * 80
    assert all(o.mode == "wbc" for o in outs[80:]), {o.mode for o in outs[80:]}
    assert outs[-1].command == (0.5, 0.0)
    v = plant.truth().base_linvel_mps[0]
    assert 0.35 < v < 0.65, v  # following the 0.5 m/s command (rate-limited ramp)
    assert not plant.fallen(plant.truth())


def test_teleop_overrides_the_script():
    core, plant = _setup(CommandProfile((Keyframe(0.0, 1.0),)), stand_s=0.1)
    outs = _loop(core, plant, 200, teleop=(0.0, 0.2))
    assert outs[-1].command == (0.0, 0.2)
    assert abs(plant.truth().base_linvel_mps[0]) < 0.1


def test_unusable_wbc_steps_hold_the_robot_and_latch_the_fallback():
    core, plant = _setup(stand_s=0.1, max_consecutive_failures=5)
    _loop(core, plant, 80)
    assert core.mode == "wbc"
    real = core.wbc.step

    def failing(inp):  # a solver that gives up, as piqp may
        return dataclasses.replace(real(inp), status="failed")

    core.wbc.step = failing
    outs = _loop(core, plant, 100, t0=80)
    assert [o.mode for o in outs[:5]] == ["fallback"] * 5 and core.mode == "fallback"
    assert core.unusable_steps == 5  # latched after five: the WBC is not asked again
    hold = core.hold.step(plant.sense().joint_pos_rad)
    assert np.allclose(outs[-1].kp, hold.kp)  # the impedance hold's gains
    assert not plant.fallen(plant.truth())
    assert abs(plant.truth().base_pos_m[2] - load_description().stand_base_height_m) < 0.03


def test_nan_sensor_samples_never_raise():
    core, plant = _setup(stand_s=0.05)
    _loop(core, plant, 40)
    s = plant.sense()
    nan3 = np.full(3, np.nan)
    o = core.step(40 * DT, DT, nan3, nan3, s.joint_pos_rad, s.joint_vel_radps, s.joint_tau_nm)
    assert np.isfinite(o.tau_ff).all() and o.mode == "wbc"
    assert core.estimator.rejected_imu == 1


def test_pin_state_round_trip():
    core, plant = _setup()
    _loop(core, plant, 10)
    o = _loop(core, plant, 1, t0=10)[0]
    q, v = pin_state(o.estimate, plant.sense().joint_pos_rad, plant.sense().joint_vel_radps)
    assert q.shape == (23,) and v.shape == (22,)
    assert np.isclose(np.linalg.norm(q[3:7]), 1.0)


def test_bad_parameters_are_rejected_naming_the_key():
    with pytest.raises(ConfigError, match="gait"):
        LocomotionParams(gait="gallop")
    with pytest.raises(ConfigError, match="stand_s"):
        LocomotionParams(stand_s=-1.0)


def _ref(base_x: float = 1.0, v: float = 1.0) -> WbcReference:
    z3, z43 = np.zeros(3), np.zeros((4, 3))
    wheels = np.array([[base_x + 0.37, 0.3, 0.1], [base_x + 0.37, -0.3, 0.1],
                       [base_x - 0.41, 0.3, 0.1], [base_x - 0.41, -0.3, 0.1]])
    return WbcReference(np.array([base_x, 0.0, 0.6]), np.array([0.0, 0.0, 0.0, 1.0]),
                        np.array([v, 0.1, 0.0]), z3, np.array([2.0, 0.0, 0.0]), z3,
                        wheels, np.tile([v, 0.0, 0.0], (4, 1)), z43, wheels - [0, 0, 0.1],
                        np.tile([v, 0.0, 0.0], (4, 1)), z43)


def test_stopping_while_stepping_holds_the_base_along_the_heading_only():
    """Standing still when the legs begin to step, the plan moves with the base's lag along
    the heading (base, wheels, contacts), with no velocity or acceleration along it;
    across the heading and along the normal the base reference is unchanged."""
    core = LocomotionCore(load_description(), ImpedanceGains())
    qp = np.zeros(23)
    qp[:3], qp[6] = (0.8, 0.05, 0.58), 1.0  # base behind its reference, level, yaw 0
    out = core.step_hold.stopped_along_heading(_ref(), qp, np.zeros(22), np.array([0.0, 0.0, 1.0]), 0.0025)
    assert np.allclose(out.base_pos_W, [0.8, 0.0, 0.6])
    assert np.allclose(out.base_linvel_W, [0.0, 0.1, 0.0])
    assert np.allclose(out.base_linacc_W, 0.0)
    assert np.allclose(out.wheel_pos_W, _ref().wheel_pos_W - [0.2, 0.0, 0.0])
    assert np.allclose(out.contact_pos_W, _ref().contact_pos_W - [0.2, 0.0, 0.0])
    assert np.allclose(out.contact_vel_W, 0.0) and np.allclose(out.wheel_vel_W, 0.0)


def test_stopping_from_speed_brakes_at_the_set_deceleration():
    """Driving at 1 m/s when the legs begin to step, the held reference brakes at
    brake_mps2 from where the base is to a standstill 1 / (2 a) further on."""
    core = LocomotionCore(load_description(), ImpedanceGains())
    a, dt = core.params.brake_mps2, 0.0025
    qp, vp = np.zeros(23), np.zeros(22)
    qp[:3], qp[6], vp[0] = (0.8, 0.0, 0.6), 1.0, 1.0
    n = np.array([0.0, 0.0, 1.0])
    out = core.step_hold.stopped_along_heading(_ref(), qp, vp, n, dt)
    assert out.base_linvel_W[0] == pytest.approx(1.0 - a * dt)
    assert out.base_linacc_W[0] == pytest.approx(-a)
    for _ in range(int(1.0 / (a * dt)) + 10):
        out = core.step_hold.stopped_along_heading(_ref(), qp, vp, n, dt)
    assert out.base_linvel_W[0] == 0.0 and out.base_linacc_W[0] == 0.0
    assert out.base_pos_W[0] == pytest.approx(0.8 + 1.0 / (2 * a), abs=0.005)


def test_the_base_waits_inside_the_triangle_of_the_three_legs_that_stay_down():
    """While LF steps, the base stands support_margin_m inside the triangle RF-LH-RH, as
    close as that allows to where it was asked to be; a place already inside is kept."""
    from controller.step_hold import _support_centre

    cp = np.array([[0.4, 0.3, 0.0], [0.4, -0.3, 0.0], [-0.4, 0.3, 0.0], [-0.4, -0.3, 0.0]])
    p = _support_centre(0, cp, np.array([0.0, 0.0]), 0.06)
    a, b, d = cp[1, :2], cp[2, :2], cp[3, :2]

    def dist(q, u, w):  # distance of q from the line u-w
        e = w - u
        return abs(e[0] * (q[1] - u[1]) - e[1] * (q[0] - u[0])) / np.linalg.norm(e)

    assert min(dist(p, a, b), dist(p, b, d), dist(p, d, a)) == pytest.approx(0.06, abs=1e-6)
    assert p[0] < 0.0 and p[1] < 0.0  # moved away from LF, towards the others
    assert np.linalg.norm(p) < 0.1  # ... not to the incentre (-0.13, -0.1)
    inside = np.array([-0.2, -0.1])
    assert np.allclose(_support_centre(0, cp, inside, 0.06), inside)


def test_plans_without_a_swing_apex_leave_the_references_alone():
    """The stepping swing shapes only plans that carry an apex (a step reflex stepping)."""
    core = LocomotionCore(load_description(), ImpedanceGains())
    core.use_plan(object())  # any plan: builds the tracker
    qp = np.zeros(23)
    qp[2], qp[6] = 0.6, 1.0
    qp[7:] = core.desc.q_stand_joints
    ref = _ref()

    class Plan:  # no swing_apex_m
        pass

    planned = np.array([False, True, True, False])
    out = core.step_hold.with_step_swing(ref, Plan(), 1.0, planned, np.ones(4, bool), qp,
                                         np.array([0.0, 0.0, 1.0]))
    assert out is ref
    lift_t = core.step_hold._lift_t
    assert np.isfinite(lift_t[[0, 3]]).all() and np.isnan(lift_t[[1, 2]]).all()


def test_held_ground_legs_keep_their_own_wheel_reference_not_the_plans():
    """While the base is held for a step (hold_own_reference), a leg planned on the ground
    that bounces off is a swing leg to the WBC: its wheel reference is its own held place
    (where its wheel stands), not the plan's wheel place; a leg planned in the air keeps
    the plan's (its stepping swing)."""
    core = LocomotionCore(load_description(), ImpedanceGains(),
                          params=LocomotionParams(stall_brake=True, hold_own_reference=True))
    core.use_plan(object())  # any plan: builds the tracker
    qp = np.zeros(23)
    qp[:3], qp[6] = (1.0, 0.0, 0.6), 1.0
    qp[7:] = core.desc.q_stand_joints
    n = np.array([0.0, 0.0, 1.0])
    plan = _ref(base_x=0.8)  # the plan's wheels 0.2 m behind the robot's
    planned = np.array([True, True, True, False])
    out = core.step_hold.held(_ref(), plan, planned, qp, np.zeros(22), n, DT, None, 1.0,
                              np.ones(4, bool))
    own = core._tracker.wheel_centres(qp)
    assert np.allclose(out.wheel_pos_W[:3], own[:3], atol=1e-3)
    assert np.allclose(out.wheel_pos_W[3], plan.wheel_pos_W[3])
    assert np.allclose(out.wheel_vel_W[:3], 0.0) and np.allclose(out.wheel_acc_W[:3], 0.0)
    assert np.allclose(out.wheel_vel_W[3], plan.wheel_vel_W[3])
    assert np.allclose(out.contact_pos_W[:3], core._tracker.contact_points(qp, n)[:3], atol=1e-3)


def _standing_qp(core: LocomotionCore) -> np.ndarray:
    qp = np.zeros(23)
    qp[:3], qp[6] = (1.0, 0.0, 0.6), 1.0
    qp[7:] = core.desc.q_stand_joints
    return qp


def test_a_leg_planned_down_but_not_yet_felt_keeps_coming_down() -> None:
    """A leg planned on the ground again that has not been felt since it lifted is held
    where its wheel now is (it reaches on down from there), not where the plan's
    touch-down found it."""
    core = LocomotionCore(load_description(), ImpedanceGains(), params=LocomotionParams(
        stall_brake=True, hold_own_reference=True))
    core.use_plan(object())  # any plan: builds the tracker
    qp, n = _standing_qp(core), np.array([0.0, 0.0, 1.0])
    rh_up = np.array([True, True, True, False])
    core.step_hold.held(_ref(), _ref(), rh_up, qp, np.zeros(22), n, DT, None, 1.0, rh_up)
    qp2 = qp.copy()
    qp2[7 + 4 * 3 + 2] += 0.3  # RH's knee: its wheel moves
    out = core.step_hold.held(_ref(), _ref(), np.ones(4, bool), qp2, np.zeros(22), n, DT, None,
                              1.0 + DT, rh_up)
    now, then = core._tracker.wheel_centres(qp2)[3], core._tracker.wheel_centres(qp)[3]
    assert np.linalg.norm(now - then) > 0.02
    assert np.allclose(out.wheel_pos_W[3], now, atol=2e-3)


@pytest.mark.parametrize("hind", [False, True])
def test_the_held_base_brakes_to_a_stop_rolls_back_off_the_riser_and_waits(hind: bool) -> None:
    """Held for a step at 1 m/s, the base reference brakes at brake_mps2 after a front
    stall, at brake_hind_mps2 after a hind one, to a standstill; then it rolls
    stall_retreat_m back at shift_speed_mps and waits there (no leg lifts in the plan)."""
    p = LocomotionParams(stall_brake=True, hold_own_reference=True, brake_mps2=2.0,
                         brake_hind_mps2=4.0)
    core = LocomotionCore(load_description(), ImpedanceGains(), params=p)
    core.use_plan(object())  # any plan: builds the tracker
    qp, vp, n = _standing_qp(core), np.zeros(22), np.array([0.0, 0.0, 1.0])
    vp[0] = 1.0
    core.step_hold._stalled_legs[3] = hind
    plan = SimpleNamespace(contact=np.ones((25, 4), bool), t0_s=1.0, dt_s=0.04)  # no step
    a = p.brake_hind_mps2 if hind else p.brake_mps2
    k = 0

    def tick():  # noqa: ANN202
        nonlocal k
        k += 1
        return core.step_hold.held(_ref(), _ref(), np.ones(4, bool), qp, vp, n, DT, plan,
                                   1.0 + k * DT, np.ones(4, bool))

    out = tick()
    assert out.base_linvel_W[0] == pytest.approx(1.0 - a * DT)
    assert out.base_linacc_W[0] == pytest.approx(-a)
    for _ in range(int(1.0 / (a * DT)) + 2):
        out = tick()
    assert out.base_linacc_W[0] == 0.0
    assert out.base_linvel_W[0] == pytest.approx(-p.shift_speed_mps)  # rolling back
    assert out.base_pos_W[0] == pytest.approx(1.0 + 1.0 / (2 * a), abs=0.01)
    for _ in range(int(p.stall_retreat_m / (p.shift_speed_mps * DT)) + 2):
        out = tick()
    assert np.allclose(out.base_linvel_W, 0.0)
    assert out.base_pos_W[0] == pytest.approx(1.0 + 1.0 / (2 * a) - p.stall_retreat_m,
                                              abs=0.01)
    assert np.allclose(out.contact_vel_W, 0.0)
