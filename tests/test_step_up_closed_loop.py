"""step_up closed loop in process (mission.harness), through the emulated drives on
in-process CAN: the seeds that load the step hold's held ground legs most (seed 2: a
ground leg bouncing off the step, held at its own place, not the plan's; seed 5: a held
leg unloaded in the roll-back, reaching only held_reach_depth_m) get up the step without
a fall. The harness reproduces the launched runs (the launched nodes' generators: the
same drive noise)."""

from __future__ import annotations

import pytest

from mission.harness import ClosedLoop, HarnessConfig
from robot_sim.terrain import Flat, Step

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]

STEP_EDGE_X_M = 2.5  # step_up.yaml
# base height 1 s after all four wheels are up, less the riser [m]; measured 0.595-0.599
# on 0.10-0.20 m risers
STAND_Z_M = 0.6


@pytest.mark.parametrize("seed", [2, 5])
def test_step_up_through_can_gets_on_top_without_a_fall(seed: int) -> None:
    loop = ClosedLoop(HarnessConfig("step_up", seed=seed, actuators="emulated"))
    traj = loop.run()
    assert traj.falls == 0 and traj.first_fall_s is None
    assert traj.base_pos_m[-1, 0] > STEP_EDGE_X_M + 2.0  # the whole robot beyond the edge, driving on
    assert set(traj.planner_statuses) == {"solved"}


@pytest.mark.parametrize("height_m", [0.10, 0.125])
def test_a_lower_step_than_the_swing_was_shaped_for_is_climbed_too(height_m: float) -> None:
    """The reflex is blind: the same mission with a 0.10 or 0.125 m riser (the swing's
    apex and held places were measured on 0.20 m) gets all four wheels up without a fall:
    the stepped front wheel, not yet felt down, keeps reaching down from where it is
    (held where the plan's touch-down found it, it would stand unloaded over the step)."""
    terrain = (Flat(), Step(start_x_m=STEP_EDGE_X_M, height_m=height_m, length_m=6.0, width_m=3.0))
    loop = ClosedLoop(HarnessConfig("step_up", terrain=terrain, seed=0, actuators="ideal",
                                    duration_s=12.5))
    traj = loop.run()
    assert traj.falls == 0 and traj.first_fall_s is None
    (crossing,) = traj.step_crossings
    assert crossing["crossed"], crossing
    # all four wheels up for 1 s (the base height then): on top, standing
    z_up = traj.base_pos_m[traj.row_at(crossing["all_up_s"] + 1.0), 2]
    assert z_up == pytest.approx(STAND_Z_M + height_m, abs=0.03)
    assert traj.base_pos_m[-1, 0] > STEP_EDGE_X_M + 0.5  # the base over the step, driving on
