"""Eq. 5.8 scoring (mission.evaluation): the plan's CoM prediction against the realized
CoM, free of the estimator's accumulated drift, over constant commands only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mission.evaluation import LocomotionEvaluation
from rwlink.messages import LocomotionState, MpcPlanMsg

TICK_S = 0.0025
N, DT = 20, 0.05


def _quat_wxyz(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _plan(t0_s: float, com: np.ndarray, yaw: float) -> MpcPlanMsg:
    """A plan whose CoM runs through ``com`` (N+1, 3) at the base yaw ``yaw`` [rad]."""
    q = _quat_wxyz(yaw)
    xyzw = np.tile([q[1], q[2], q[3], q[0]], N + 1)
    z = lambda *shape: np.zeros(shape).ravel().tolist()  # noqa: E731
    return MpcPlanMsg(
        due_tick=int(round(t0_s / TICK_S)), source_tick=int(round(t0_s / TICK_S)), t0_s=t0_s, dt_s=DT, n=N,
        status="solved", iterations=1, qp_iterations=1, x=z(N + 1, 24), u=z(N, 24),
        contact=[True] * (4 * N), forces_W=z(N, 4, 3), base_pos_W=com.ravel().tolist(),
        base_quat_xyzw=xyzw.tolist(), base_linvel_W=z(N + 1, 3), base_angvel_W=z(N + 1, 3),
        com_pos_W=com.ravel().tolist(), joint_pos=z(N + 1, 16), joint_vel=z(N, 16),
        contact_vel_W=z(N, 4, 3), max_defect=0.0, max_contact_vel=0.0, solve_ms=1.0)


def _state(tick: int, forward_mps: float) -> LocomotionState:
    return LocomotionState(
        tick=tick, sim_time_s=tick * TICK_S, est_pos_m=[0.0] * 3, est_quat_wxyz=[1.0, 0, 0, 0],
        est_linvel_mps=[0.0] * 3, est_angvel_radps=[0.0] * 3, contact=[True] * 4,
        contact_force_n=[0.0] * 12, terrain_normal=[0.0, 0.0, 1.0],
        cmd_forward_mps=forward_mps, cmd_yaw_rate_radps=0.0, ref_linvel_mps=[0.0] * 3,
        ref_yaw_rate_radps=0.0, mode="wbc", qp_failures=0, solve_ms=0.0)


def _drive(ev: LocomotionEvaluation, yaw_true: float, v: float, ticks: range,
           cmd=lambda k: 1.0) -> None:  # noqa: ANN001
    """The true robot drives straight at v [m/s] along yaw_true; states every 4 ticks."""
    h = np.array([math.cos(yaw_true), math.sin(yaw_true), 0.0])
    for k in ticks:
        ev.on_com(k, np.array([0.3, -0.2, 0.5]) + v * k * TICK_S * h, _quat_wxyz(yaw_true))
        if k % 4 == 0:
            ev.on_state(_state(k, cmd(k)))


def _straight_plan(start: int, v: float, offset: np.ndarray, yaw_est: float) -> MpcPlanMsg:
    """The estimator's view: 1 m off and yawed, the same motion in its own frame."""
    h = np.array([math.cos(yaw_est), math.sin(yaw_est), 0.0])
    t = np.arange(N + 1) * DT
    com = offset + v * t[:, None] * h
    return _plan(start * TICK_S, com, yaw_est)


def test_a_right_prediction_in_a_drifted_frame_scores_zero() -> None:
    ev = LocomotionEvaluation(4, tick_s=TICK_S)
    yaw_true, yaw_est, v = 0.3, 0.3 + math.radians(2.0), 1.5
    _drive(ev, yaw_true, v, range(0, 41))
    ev.on_plan(_straight_plan(40, v, np.array([1.0, 0.7, 0.5]), yaw_est), TICK_S)
    _drive(ev, yaw_true, v, range(41, 400))
    pl = ev.summary()["planner"]
    assert pl["prediction_samples"] == 1
    assert pl["prediction_error_m"] == pytest.approx(0.0, abs=1e-9)


def test_a_wrong_speed_scores_its_displacement_error() -> None:
    ev = LocomotionEvaluation(4, tick_s=TICK_S)
    _drive(ev, 0.0, 1.0, range(0, 41))
    ev.on_plan(_straight_plan(40, 1.1, np.array([5.0, 0.0, 0.5]), 0.0), TICK_S)  # 10 % fast
    _drive(ev, 0.0, 1.0, range(41, 400))
    pl = ev.summary()["planner"]
    assert pl["prediction_error_m"] == pytest.approx(0.1 * 0.8, rel=1e-9)


def test_a_command_change_over_the_horizon_is_not_scored() -> None:
    ev = LocomotionEvaluation(4, tick_s=TICK_S)
    cmd = lambda k: 1.0 if k < 200 else 2.0  # noqa: E731 - changes 0.4 s after the start
    _drive(ev, 0.0, 1.0, range(0, 41), cmd)
    ev.on_plan(_straight_plan(40, 1.0, np.zeros(3), 0.0), TICK_S)
    _drive(ev, 0.0, 1.0, range(41, 400), cmd)
    pl = ev.summary()["planner"]
    assert pl["prediction_samples"] == 0 and pl["prediction_error_m"] is None
    assert pl["prediction_samples_command_varied"] == 1
