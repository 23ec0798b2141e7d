"""mission.harness: its configuration, its tick order (command latency, plan hand-over),
determinism and the trajectory it returns, on short runs of the stand mission."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mission.config import MissionConfig
from mission.harness import ClosedLoop, HarnessConfig, LoopInput, resolve_mission
from robot_sim.terrain import Flat, Step
from rwlink.errors import ConfigError
from rwlink.node_context import NodeContext, node_rng

SHORT = dict(mission="stand", actuators="ideal", duration_s=0.05)  # 20 ticks


@pytest.mark.parametrize("kw,fragment", [
    (dict(actuators="hydraulic"), "valid choices: ideal, emulated"),
    (dict(command_latency_ticks=2), "valid choices: 0, 1"),
    (dict(duration_s=-1.0), "HarnessConfig.duration_s=-1.0: must be a finite number > 0"),
    (dict(stop_after_fall_s=-0.1), "HarnessConfig.stop_after_fall_s=-0.1"),
    (dict(mission=MissionConfig("m"), sets=("seed=1",)), "dataclasses.replace"),
    (dict(mission=3), "mission=3"),
])
def test_bad_configs_are_rejected_naming_the_value(kw: dict, fragment: str) -> None:
    with pytest.raises(ConfigError, match=fragment.replace("(", r"\(").replace(".", r"\.")):
        HarnessConfig(**kw)


def test_unknown_mission_and_latency_0_through_the_drives_are_rejected() -> None:
    with pytest.raises(ConfigError, match="built-in missions: .*stand"):
        resolve_mission(HarnessConfig("no_such_mission"))
    with pytest.raises(ConfigError, match="command_latency_ticks=0 with emulated"):
        resolve_mission(HarnessConfig("stand", actuators="emulated", command_latency_ticks=0))
    with pytest.raises(ConfigError, match="planner.enabled needs controller.type: wbc"):
        resolve_mission(HarnessConfig("stand", planner=True))


def test_overrides_apply_to_the_mission() -> None:
    terrain = (Flat(), Step(start_x_m=1.5, height_m=0.1, length_m=2.0, width_m=3.0))
    m = resolve_mission(HarnessConfig("step_up", sets=("controller.locomotion.stand_s=0.7",),
                                      terrain=terrain, actuators="ideal", planner=False, seed=3,
                                      duration_s=1.5))
    assert (m.seed, m.duration_s, m.actuators, m.planner.enabled) == (3, 1.5, "ideal", False)
    assert m.controller.locomotion.stand_s == 0.7 and m.plant.terrain == terrain
    assert m.ticks == 600


def test_the_plant_draws_what_the_launched_plant_node_draws() -> None:
    ctx = NodeContext("run", "/tmp", "plant", "world", "lockstep", 0.0025, 1.0, 7, None, {})
    assert ctx.rng(0).random() == node_rng(7, "plant").random()
    a, b = (ClosedLoop(HarnessConfig(**SHORT, seed=7)).plant.sense() for _ in range(2))
    c = ClosedLoop(HarnessConfig(**SHORT, seed=7), plant_rng=node_rng(7, "plant")).plant.sense()
    assert np.array_equal(a.imu_accel_mps2, b.imu_accel_mps2)
    assert np.array_equal(a.imu_accel_mps2, c.imu_accel_mps2)


class Push:
    """1 N m on every joint at tick 0, nothing after; records what it was given."""

    def __init__(self) -> None:
        self.inputs: list[LoopInput] = []

    def step(self, inp: LoopInput) -> SimpleNamespace:
        self.inputs.append(inp)
        z = np.zeros(16)
        return SimpleNamespace(q_des=z, dq_des=z, tau_ff=np.full(16, 1.0 if inp.k == 0 else 0.0),
                               kp=z, kd=z)


@pytest.mark.parametrize("latency", [0, 1])
def test_the_command_of_tick_k_acts_over_tick_k_plus_latency(latency: int) -> None:
    push = Push()
    loop = ClosedLoop(HarnessConfig(**SHORT, command_latency_ticks=latency), onboard=push)
    taus = [loop.step().truth.joint_tau_nm for _ in range(3)]
    for k, tau in enumerate(taus):
        assert np.allclose(tau, 1.0 if k == latency else 0.0), (k, tau)
    # the loop's input: the tick's time and truth at its start (the end of the previous)
    assert [i.t_s for i in push.inputs] == [0.0, 0.0025, 0.005]
    assert np.array_equal(push.inputs[1].truth.joint_tau_nm, taus[0])


@pytest.mark.parametrize("latency", [1, 3])
def test_plans_reach_the_core_for_its_step_at_k_plus_latency(latency: int) -> None:
    class Planner:
        period_ticks, latency_ticks = 4, latency
        asked: list[int] = []

        def plan(self, tick, core):  # noqa: ANN001, ANN201
            self.asked.append(tick.input.k)
            return None if tick.input.k == 8 else f"plan of {tick.input.k}"

    loop = ClosedLoop(HarnessConfig(**SHORT), planner=Planner())
    handed: list[tuple[int, str]] = []
    loop.core.use_plan = lambda plan: handed.append((loop.k, plan))  # the next tick the core steps
    loop.run()
    assert Planner.asked == [0, 4, 8, 12, 16]
    assert handed == [(k + latency, f"plan of {k}") for k in (0, 4, 12, 16) if k + latency < 20]


def test_same_seed_same_trajectory_other_seed_differs() -> None:
    a, b = (ClosedLoop(HarnessConfig(**SHORT, seed=1)).run() for _ in range(2))
    c = ClosedLoop(HarnessConfig(**SHORT, seed=2)).run()
    assert a.ticks == 20 and a.base_pos_m.shape == (20, 3) and a.base_quat_wxyz.shape == (20, 4)
    assert np.array_equal(a.t_s, np.arange(20) * 0.0025)
    assert np.array_equal(a.base_pos_m, b.base_pos_m)
    assert not np.array_equal(a.base_pos_m, c.base_pos_m)  # the start's joint jitter
    assert a.row_at(0.0025) == 0 and a.row_at(0.05) == 19 and a.row_at(9.0) == 19
    assert a.falls == 0 and a.first_fall_s is None and a.step_crossings == []


def test_emulated_actuators_read_the_joints_from_the_drive_master() -> None:
    seen: list[LoopInput] = []
    loop = ClosedLoop(HarnessConfig(**dict(SHORT, actuators="emulated")))
    traj = loop.run(lambda tick: seen.append(tick.input))
    assert traj.ticks == 20 and loop.drives.frames > 0
    inp = seen[-1]
    # the drives' encoders, not the plant's: close to the truth, not the same numbers
    assert not np.array_equal(inp.joint_pos_rad, inp.sensing.joint_pos_rad)
    assert np.allclose(inp.joint_pos_rad, inp.truth.joint_pos_rad, atol=1e-3)


def test_a_run_ends_stop_after_fall_s_after_the_first_fall() -> None:
    limp = Push()
    limp.step = lambda inp: SimpleNamespace(**{f: np.zeros(16) for f in
                                               ("q_des", "dq_des", "tau_ff", "kp", "kd")})
    cfg = HarnessConfig(**dict(SHORT, duration_s=5.0), stop_after_fall_s=0.1)
    traj = ClosedLoop(cfg, onboard=limp).run()
    assert traj.falls == 1 and traj.first_fall_s is not None
    assert traj.fallen[traj.row_at(traj.first_fall_s + traj.tick_s)]
    assert traj.t_s[-1] - traj.first_fall_s == pytest.approx(0.1, abs=traj.tick_s)
    assert traj.ticks < 2000  # ended long before the duration
