"""piqp's sparse solver for the MPC's QPs, set up once per sparsity pattern.

``setup`` analyses the KKT structure (the multistage backend finds its stage blocks) and
allocates; ``update`` only copies the new numbers in. The QP's pattern follows the contact
sequence over the horizon (lateral-velocity rows and friction rows of ground legs,
zero-force rows of swing legs), so it repeats while the robot drives and between the
RTIs of a gait in which no transition crosses a node. :class:`QpSolver` keeps the solver
of the last pattern and updates it when the next QP has the same one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import piqp
import scipy.sparse as sp

from planner.config import MpcParams

from .qp_build import QpProblem

_PIQP_OK = {piqp.PIQP_SOLVED: "solved", piqp.PIQP_MAX_ITER_REACHED: "max_iter"}


@dataclass(frozen=True, eq=False)
class QpSolution:
    """piqp's answer: status name, step z (or None), iterations."""

    status: str
    z: np.ndarray | None
    iterations: int


def _pattern(qp: QpProblem) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """Shapes and the CSC index arrays of P, A and G: what ``update`` must see unchanged."""
    mats: list[sp.csc_matrix] = [qp.P, qp.A, qp.G]
    return (tuple(d for m in mats for d in m.shape),
            [a for m in mats for a in (m.indptr, m.indices)])


class QpSolver:
    """Solves QPs with piqp's sparse solver; a QP with the pattern of the previous one
    reuses its solver (``update``), any other gets a fresh ``setup``.

    The result is the same as a fresh solver's: piqp starts every solve from its own
    initial point, and the KKT ordering depends on the pattern only (a test holds the
    two to each other). ``setups`` and ``updates`` count the two paths.
    """

    def __init__(self, params: MpcParams) -> None:
        self.params = params
        self._solver: piqp.SparseSolver | None = None
        self._shape: tuple[int, ...] = ()
        self._index: list[np.ndarray] = []
        self.setups = 0
        self.updates = 0

    def _fresh(self) -> piqp.SparseSolver:
        s = piqp.SparseSolver()
        st, sv = s.settings, self.params.solver
        st.eps_abs = sv.qp_eps_abs
        st.eps_rel = sv.qp_eps_rel
        st.max_iter = sv.qp_max_iter
        st.kkt_solver = getattr(piqp.KKTSolver, sv.qp_kkt_solver)
        st.verbose = False
        return s

    def solve(self, qp: QpProblem) -> QpSolution:
        shape, index = _pattern(qp)
        args = (qp.P, qp.c, qp.A, qp.b, qp.G, qp.h_l, qp.h_u, qp.x_l, qp.x_u)
        same = (self._solver is not None and shape == self._shape
                and all(np.array_equal(a, b) for a, b in zip(index, self._index, strict=True)))
        if same:
            assert self._solver is not None
            s = self._solver
            s.update(*args)
            self.updates += 1
        else:
            self._solver = None  # a failed setup must not leave a solver of another pattern
            s = self._fresh()
            s.setup(*args)
            self._solver, self._shape = s, shape
            self._index = [a.copy() for a in index]
            self.setups += 1
        status = s.solve()
        name = _PIQP_OK.get(status, str(status).rsplit(".", 1)[-1].lower())
        z = np.array(s.result.x) if status in _PIQP_OK else None
        return QpSolution(name, z, int(s.result.info.iter))


def solve_qp(qp: QpProblem, params: MpcParams) -> QpSolution:
    """Solve one QP with a fresh solver (no reuse)."""
    return QpSolver(params).solve(qp)


__all__ = ["QpSolution", "QpSolver", "solve_qp"]
