"""The cascade's QP path on problems recorded in drive_course, against main's solutions.

``data/wbc_qp_path_problems.npz``: 30 WBC inputs of drive_course ticks (in process,
through the emulated drives, seed 0) whose closed-form cascade broke a limit at the
0.20 m step, the bumps and the incline (every 8th such tick), with the solution of the
cascade as it was at commit 772b706 (``x_main``; ``degraded_main``: it dropped the
lowest level after a QP that did not converge, 250 piqp iterations).

What must agree: the optimal task values of the levels above the lowest (unique in a
strictly prioritized cascade) and the limits. The lowest level is only required not to
be worse than main's beyond tolerance: main solved it by an interior-point QP held
inside a ``carry_tol`` slab around the rows active at the level above (which it crawled
through, or ran out of iterations in), the new cascade keeps those rows active exactly.
At tick 1088 that slab let main's solution move 0.7 along a direction in which two
active torque rows change by 1.5e-7 per unit; the exact solution keeps them, and the
lowest level's residual is 0.21 of 266 higher than main's (bounded below).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.wbc import (
    HierarchicalSolver,
    WbcInput,
    WbcParams,
    WbcReference,
    WholeBodyController,
)
from controller.wbc.tasks import NX

DATA = Path(__file__).parent / "data" / "wbc_qp_path_problems.npz"
TOL = 1e-6
CARRY_SLAB_TICKS = {1088: 0.25}  # tick: largest excess of the lowest level's residual


@pytest.fixture(scope="module")
def problems():
    d = np.load(DATA)
    wbc = WholeBodyController(WbcParams())
    fields = [f for f in WbcReference.__dataclass_fields__ if "ref_" + f in d]
    out = []
    for k, tick in enumerate(d["tick"]):
        ref = WbcReference(**{f: d["ref_" + f][k] for f in fields})
        inp = WbcInput(d["q"][k], d["v"][k], d["contact"][k], d["normal"][k], ref)
        dyn, levels = wbc.build(inp)
        out.append((int(tick), levels, d["x_main"][k], bool(d["degraded_main"][k])))
    return wbc, out


def _residuals(levels, x):
    res, vals = [], []
    for lv in levels:
        if lv.equalities:
            A = np.vstack([t.A for t in lv.equalities])
            b = np.concatenate([t.b for t in lv.equalities])
            vals.append(A @ x)
            res.append(float(np.linalg.norm(A @ x - b)))
    return res, vals


def test_recorded_problems_take_the_qp_path_and_match_main(problems):
    wbc, cases = problems
    assert len(cases) == 30
    for tick, levels, x_main, degraded_main in cases:
        solver = HierarchicalSolver(NX, rank_tol=wbc.params.rank_tol)
        sol = solver.solve(levels)
        assert sol.path == "qp" and sol.ok, (tick, sol.status, sol.message)
        assert max(sol.max_slack) <= TOL, tick
        res, vals = _residuals(levels, sol.x)
        res_main, vals_main = _residuals(levels, x_main)
        for p in range(len(res) - 1):  # every level above the lowest: the same optimum
            np.testing.assert_allclose(vals[p], vals_main[p], atol=1e-5, err_msg=str(tick))
            assert abs(res[p] - res_main[p]) <= TOL * max(1.0, res_main[p]), (tick, p)
        excess = res[-1] - res_main[-1]
        if degraded_main:  # main kept the level above: the new one solves the lowest too
            assert excess <= TOL, (tick, excess)
        else:
            assert excess <= CARRY_SLAB_TICKS.get(tick, TOL * max(1.0, res_main[-1])), \
                (tick, excess)


def test_qp_path_with_and_without_the_closed_form_attempt_agree(problems):
    """Reusing the closed-form cascade's steps (fast path on) against building every
    step afresh (fast path off): the same solution to solver tolerance."""
    wbc, cases = problems
    for tick, levels, _, _ in cases[::3]:
        a = HierarchicalSolver(NX, rank_tol=wbc.params.rank_tol).solve(levels)
        b = HierarchicalSolver(NX, rank_tol=wbc.params.rank_tol, fast_path=False).solve(levels)
        assert a.ok and b.ok, tick
        ra, _ = _residuals(levels, a.x)
        rb, _ = _residuals(levels, b.x)
        np.testing.assert_allclose(ra, rb, rtol=1e-6, atol=1e-6, err_msg=str(tick))


def test_a_problem_solves_the_same_whatever_was_solved_before(problems):
    """One solver through every recorded problem, in order and reversed: the same x,
    bitwise, as a fresh solver per problem (piqp's ``update`` carried state across
    problems; 8 of 47 such problems solved differently in sequence than alone)."""
    wbc, cases = problems
    alone = [HierarchicalSolver(NX, rank_tol=wbc.params.rank_tol).solve(lv).x
             for _, lv, _, _ in cases]
    for order in (cases, cases[::-1]):
        solver = HierarchicalSolver(NX, rank_tol=wbc.params.rank_tol)
        xs = {tick: solver.solve(lv).x for tick, lv, _, _ in order}
        for (tick, _, _, _), x in zip(cases, alone, strict=True):
            assert np.array_equal(xs[tick], x), tick
