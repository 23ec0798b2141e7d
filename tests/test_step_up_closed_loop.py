"""step_up closed loop in process, through the emulated drives on in-process CAN: the seeds
whose launched runs fell before the step hold's fixes (seed 2: a bouncing ground leg sent
to the plan's wheel place; seed 5: a held leg sent 0.25 m into flat ground) get up the
step without a fall. The replica reproduces the launched runs (same drive noise)."""

from __future__ import annotations

import pytest

from benchmarks.step_up_replica import mission_dict, run

STEP_EDGE_X_M = 2.5  # step_up.yaml


@pytest.mark.parametrize("seed", [2, 5])
def test_step_up_through_can_gets_on_top_without_a_fall(seed: int) -> None:
    res = run(mission_dict("step_up", seed), can=True)
    assert res["falls"] == 0 and res["fall_t"] is None
    assert res["x_end"] > STEP_EDGE_X_M + 2.0  # the whole robot beyond the edge, driving on
    assert set(res["statuses"]) == {"solved"}
