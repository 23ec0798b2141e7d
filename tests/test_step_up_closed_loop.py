"""step_up closed loop in process, through the emulated drives on in-process CAN: the seeds
that load the step hold's held ground legs most (seed 2: a ground leg bouncing off the
step, held at its own place, not the plan's; seed 5: a held leg unloaded in the roll-back,
reaching only held_reach_depth_m) get up the step without a fall. The replica reproduces
the launched runs (same drive noise)."""

from __future__ import annotations

import pytest

from benchmarks.step_up_replica import mission_dict, run

STEP_EDGE_X_M = 2.5  # step_up.yaml
# base height 1 s after all four wheels are up, less the riser [m]; measured 0.595-0.599
# on 0.10-0.20 m risers
STAND_Z_M = 0.6


@pytest.mark.parametrize("seed", [2, 5])
def test_step_up_through_can_gets_on_top_without_a_fall(seed: int) -> None:
    res = run(mission_dict("step_up", seed), can=True)
    assert res["falls"] == 0 and res["fall_t"] is None
    assert res["x_end"] > STEP_EDGE_X_M + 2.0  # the whole robot beyond the edge, driving on
    assert set(res["statuses"]) == {"solved"}


@pytest.mark.parametrize("height_m", [0.10, 0.125])
def test_a_lower_step_than_the_swing_was_shaped_for_is_climbed_too(height_m: float) -> None:
    """The reflex is blind: the same mission with a 0.10 or 0.125 m riser (the swing's
    apex and held places were measured on 0.20 m) gets all four wheels up without a fall:
    the stepped front wheel, not yet felt down, keeps reaching down from where it is
    (held where the plan's touch-down found it, it would stand unloaded over the step)."""
    terrain = ("plant.terrain=[{type: flat}, {type: step, start_x_m: 2.5, "
               f"height_m: {height_m}, length_m: 6.0, width_m: 3.0}}]")
    res = run(mission_dict("step_up", 0, [terrain]), until_s=12.5)
    assert res["falls"] == 0 and res["fall_t"] is None
    # all four wheels up for 1 s (z_up is the base height then): on top, standing
    assert res["z_up"] == pytest.approx(STAND_Z_M + height_m, abs=0.03)
    assert res["x_end"] > STEP_EDGE_X_M + 0.5  # the base over the step, driving on
