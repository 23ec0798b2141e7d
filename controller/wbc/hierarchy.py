"""Hierarchical optimisation: a cascade of QPs in strict priority (Bellicoso et al. 2016).

Level p solves

    min_{x, w}  |A_p x - b_p|^2 + |w|^2
    s.t.        D_p x - f_p <= w,
                x in the optimal set of levels 1..p-1,

where the optimal set of the levels above is kept exactly by a null-space
parametrisation ``x = x*_{p-1} + Z_{p-1} z`` (so every higher equality keeps its optimal
residual) plus the higher inequalities with their optimal slacks,
``D_k x <= f_k + w*_k``. After level p, ``Z_p = Z_{p-1} null(A_p Z_{p-1})``: the optimal
``A_p x`` is unique (strictly convex in it) whatever inequalities were active.

Exact shortcuts keep the cascade small (measured in benchmarks/wbc_bench.py):

* fast path: run the cascade with every inequality dropped (closed-form null-space
  least squares, no QP). If the result meets every inequality with zero slack, it is
  also the constrained optimum of every level (each level then reaches its
  unconstrained lower bound), so it is accepted.
* when it is not, the QP cascade reuses the fast path's null-space steps (the bases
  depend on the A's only), and at every level first tries the closed-form step: if it
  meets every inequality the level's QP would hold it to, it is that QP's optimum (the
  unconstrained minimum, zero slacks) and no QP is solved. On drive_course this leaves
  one QP (the level below the limits, or the one below that) on most limit-active ticks.
* an inequality-only level (the priority-1 limits) is first imposed as hard
  constraints (its optimal slacks are zero whenever it is feasible) inside the next
  QP; only if that QP is primal infeasible is the slack QP of the level solved.
* a row whose multiplier at a level's QP optimum is positive is active at every optimum
  of that level (complementary slackness holds for every primal-dual optimal pair), so
  the levels below keep it exactly by the null space, ``Z <- Z null(D_act Z)``, rather
  than as an inequality relaxed by ``carry_tol``: that slab, 1e-7 thin around the
  face of the optimal set, took the interior-point method 28-250 iterations (often
  without converging) on drive_course's step. "Positive" is decided from piqp's
  multiplier z and slack s: z > ``active_ratio`` s and z > ``active_min_dual``.

QPs are solved with piqp's dense interior-point solver, one solver object per level
and problem shape, set up afresh for every QP: ``update`` carried state from the
problems the object had solved before (measured: the same drive_course problem
converged or ran out of iterations depending on which earlier ticks had used the
object; 8 of 47 recorded problems solved differently in sequence than alone), and the
setup costs ~4 us more per QP at this size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import piqp
from scipy.linalg.lapack import dgeqrf, dormqr, dtrtrs

from .tasks import EqualityTask, InequalityTask

Status = Literal["solved", "degraded", "infeasible", "failed"]


@dataclass(frozen=True, eq=False)
class Level:
    """One priority level: equality tasks (least squares) and inequality tasks (slacks)."""

    name: str
    equalities: tuple[EqualityTask, ...] = ()
    inequalities: tuple[InequalityTask, ...] = ()


@dataclass(frozen=True, eq=False)
class HierarchySolution:
    """Result of :meth:`HierarchicalSolver.solve`.

    x (n,): the solution. status: "solved"; "degraded" (a QP below the first
    inequality level did not converge: x is the solution of the levels above it, which
    it meets, and the levels from there on are dropped); "infeasible" (some level's inequalities
    needed a slack above ``slack_tol``: x is the least-violating solution); "failed"
    (non-finite input, solver failure: x is not to be used). eq_residual, max_slack:
    |A_p x - b_p| and max(D_p x - f_p, 0) per level. n_qp: QPs solved. path: "fast"
    (closed form) or "qp". message: detail of a failure.
    """

    x: np.ndarray
    status: Status
    eq_residual: tuple[float, ...]
    max_slack: tuple[float, ...]
    n_qp: int
    path: Literal["fast", "qp"]
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "solved"


class _QpFailure(Exception):
    pass


@dataclass
class _Stack:
    A: np.ndarray
    b: np.ndarray
    D: np.ndarray
    f: np.ndarray


@dataclass
class _Problem:
    """Every level's rows in one array per kind (A (m, n), b, D (k, n), f) and each
    level's rows as views of them, so that the checks over all levels are one sum or
    one product."""

    A: np.ndarray
    b: np.ndarray
    D: np.ndarray
    f: np.ndarray
    stacks: list[_Stack]
    eq_rows: list[tuple[int, int]]
    ineq_rows: list[tuple[int, int]]


def _problem(levels: list[Level] | tuple[Level, ...], n: int) -> _Problem:
    eq = [t for lv in levels for t in lv.equalities]
    ineq = [t for lv in levels for t in lv.inequalities]
    A = np.vstack([t.A for t in eq]) if eq else np.zeros((0, n))
    b = np.concatenate([t.b for t in eq]) if eq else np.zeros(0)
    D = np.vstack([t.D for t in ineq]) if ineq else np.zeros((0, n))
    f = np.concatenate([t.f for t in ineq]) if ineq else np.zeros(0)
    stacks, eq_rows, ineq_rows = [], [], []
    i = j = 0
    for lv in levels:
        i1 = i + sum(t.A.shape[0] for t in lv.equalities)
        j1 = j + sum(t.D.shape[0] for t in lv.inequalities)
        stacks.append(_Stack(A[i:i1], b[i:i1], D[j:j1], f[j:j1]))
        eq_rows.append((i, i1))
        ineq_rows.append((j, j1))
        i, j = i1, j1
    return _Problem(A, b, D, f, stacks, eq_rows, ineq_rows)


@dataclass
class _Constraints:
    D: list = field(default_factory=list)
    f: list = field(default_factory=list)

    def matrices(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        if not self.D:
            return np.zeros((0, n)), np.zeros(0)
        return np.vstack(self.D), np.concatenate(self.f)


_WIDE, _TALL, _SVD = 0, 1, 2


@dataclass(frozen=True, eq=False)
class _Step:
    """One null-space step of an equality level over the basis Z (n, nz) with AZ = A Z
    (m, nz): Z_next spans Z null(AZ); :meth:`increment` is Z z for the minimum-norm
    least-squares z of AZ z = r. Z and the steps depend on the A's only, so those of
    the closed-form cascade serve the QP cascade too."""

    Z: np.ndarray
    AZ: np.ndarray
    Z_next: np.ndarray
    kind: int
    f1: np.ndarray  # wide, tall: the QR factors; SVD: U1
    f2: np.ndarray  # wide, tall: tau; SVD: singular values
    f3: object  # wide: (Z Q)[:, :m]; tall: Z; SVD: (Z, V1)

    def increment(self, r: np.ndarray) -> np.ndarray:
        if self.kind == _WIDE:
            y, _ = dtrtrs(self.f1, r[:, None], trans=1)
            return self.f3 @ y[:, 0]
        if self.kind == _TALL:
            nz = self.f1.shape[1]
            Qtr, _, _ = dormqr("L", "T", self.f1, self.f2, r[:, None], 64)
            z, _ = dtrtrs(self.f1, Qtr[:nz])
            return self.f3 @ z[:, 0]
        Z, V1 = self.f3
        return Z @ (V1 @ ((self.f1.T @ r) / self.f2))


class HierarchicalSolver:
    """Solves a list of :class:`Level` (highest priority first) over x in R^n.

    Args:
        n: number of decision variables.
        rank_tol: relative singular-value threshold defining the null spaces.
        slack_tol: largest inequality slack still reported as "solved".
        carry_tol: margin added to inequalities carried to lower levels, so that the
            interior-point tolerance of one level never makes the next infeasible.
        fast_path: try the closed-form cascade first (exact when accepted).
        active_ratio, active_min_dual: a row of a level's QP with multiplier z and slack
            s is strictly active when z > active_ratio * s and z > active_min_dual;
            None: never (every row stays an inequality relaxed by carry_tol).
    """

    def __init__(self, n: int, rank_tol: float = 1e-9, slack_tol: float = 1e-6,
                 carry_tol: float = 1e-7, fast_path: bool = True,
                 active_ratio: float | None = 1e3, active_min_dual: float = 1e-9) -> None:
        self.n = n
        self.rank_tol = rank_tol
        self.slack_tol = slack_tol
        self.carry_tol = carry_tol
        self.fast_path = fast_path
        self.active_ratio = active_ratio
        self.active_min_dual = active_min_dual
        self._last_dual: tuple[np.ndarray, np.ndarray] | None = None
        self._solvers: dict[tuple, piqp.DenseSolver] = {}
        self._eye = np.eye(n)

    # --- linear algebra -------------------------------------------------------------
    def _lsq_null(self, AZ: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Minimum-norm least-squares z of AZ z = r and a basis of null(AZ)."""
        nz = AZ.shape[1]
        return self._reduce(np.zeros(nz), np.eye(nz), AZ, r)

    def _reduce(self, x: np.ndarray, Z: np.ndarray, AZ: np.ndarray,
                r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One null-space step: (x + Z z, Z N) with z the minimum-norm least-squares
        solution of AZ z = r and N an orthonormal basis of null(AZ)."""
        if AZ.shape[0] == 0:
            return x, Z
        step = self._factor(Z, AZ)
        return x + step.increment(r), step.Z_next

    def _factor(self, Z: np.ndarray, AZ: np.ndarray) -> _Step:
        """The factorization of one null-space step over the basis Z (n, nz), AZ (m, nz),
        m > 0: Householder QR straight from LAPACK (Q applied to Z, never formed; a few us
        instead of ~25 for np.linalg.qr at this size) when AZ has full row or column
        rank by its triangular factor's diagonal; the SVD otherwise.
        """
        m, nz = AZ.shape
        tol = self.rank_tol * 1e3
        if m <= nz:  # wide: AZ^T = Q R, z = Q1 R1^-T r, null = Q2
            qr, tau, _, info = dgeqrf(AZ.T)
            d = np.abs(qr.diagonal())
            if info == 0 and d.min() > tol * max(d.max(), 1.0):
                ZQ, _, _ = dormqr("R", "N", qr, tau, Z, max(64 * Z.shape[0], 1))
                return _Step(Z, AZ, ZQ[:, m:], _WIDE, qr, tau, ZQ[:, :m])
        else:  # tall: AZ = Q R, z = R^-1 Q^T r, null(AZ) = {0}
            qr, tau, _, info = dgeqrf(AZ)
            d = np.abs(qr.diagonal())
            if info == 0 and d.min() > tol * max(d.max(), 1.0):
                return _Step(Z, AZ, Z[:, :0], _TALL, qr, tau, Z)
        U, s, Vt = np.linalg.svd(AZ, full_matrices=True)
        rank = int(np.sum(s > self.rank_tol * max(s[0], 1.0))) if s.size else 0
        return _Step(Z, AZ, Z @ Vt[rank:].T, _SVD, U[:, :rank], s[:rank],
                     (Z, Vt[:rank].T))

    def _null(self, AZ: np.ndarray) -> np.ndarray:
        return self._lsq_null(AZ, np.zeros(AZ.shape[0]))[1]

    # --- QP -------------------------------------------------------------------------
    def _qp(self, key: int, P: np.ndarray, c: np.ndarray, G: np.ndarray,
            h: np.ndarray) -> tuple[np.ndarray, int]:
        """min 1/2 y'Py + c'y s.t. G y <= h; returns (y, piqp status)."""
        shape = (key, P.shape[0], G.shape[0])
        P = np.asfortranarray(P)
        G = np.asfortranarray(G) if G.shape[0] else None
        h = h if G is not None else None
        solver = self._solvers.get(shape)
        if solver is None:
            solver = piqp.DenseSolver()
            solver.settings.verbose = False
            self._solvers[shape] = solver
        solver.setup(P, c, None, None, G, None, h)
        status = solver.solve()
        res = solver.result
        y = np.array(res.x, copy=True)
        if G is not None:
            self._last_dual = (np.array(res.z_u, copy=True), np.array(res.s_u, copy=True))
        else:
            self._last_dual = None
        return y, status

    def _level_qp(self, key: int, x: np.ndarray, Z: np.ndarray, A: np.ndarray,
                  b: np.ndarray, D: np.ndarray, f: np.ndarray, Dh: np.ndarray,
                  fh: np.ndarray, AZ: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, int]:
        """Level QP over (z, w): |A(x+Zz) - b|^2 + |w|^2, D(x+Zz) - f <= w, Dh(x+Zz) <= fh;
        AZ: A Z when known."""
        nz, k = Z.shape[1], D.shape[0]
        if AZ is None:
            AZ = A @ Z
        r = b - A @ x
        P = np.zeros((nz + k, nz + k))
        P[:nz, :nz] = AZ.T @ AZ
        P[nz:, nz:] = np.eye(k)
        c = np.concatenate([-(AZ.T @ r), np.zeros(k)])
        G = np.zeros((Dh.shape[0] + k, nz + k))
        G[:Dh.shape[0], :nz] = Dh @ Z
        G[Dh.shape[0]:, :nz] = D @ Z
        G[Dh.shape[0]:, nz:] = -np.eye(k)
        h = np.concatenate([fh - Dh @ x, f - D @ x])
        y, status = self._qp(key, P, c, G, h)
        return y[:nz], y[nz:], status

    # --- cascade --------------------------------------------------------------------
    def solve(self, levels: list[Level] | tuple[Level, ...]) -> HierarchySolution:
        """Solve the cascade; never raises for numerical reasons (see ``status``)."""
        n = self.n
        prob = _problem(levels, n)
        stacks = prob.stacks
        # One sum per array is finite for finite entries (short of overflow, when the
        # elementwise check decides).
        if not math.isfinite(float(prob.A.sum()) + float(prob.b.sum()) + float(prob.D.sum())
                             + float(prob.f.sum())):
            if not (np.isfinite(prob.A).all() and np.isfinite(prob.b).all()
                    and np.isfinite(prob.D).all() and np.isfinite(prob.f).all()):
                return self._failure(stacks, "non-finite task matrices")
        try:
            closed = None
            if self.fast_path:
                closed = self._cascade_closed_form(stacks)
                x = closed[1][-1] if closed[1] else np.zeros(n)
                if np.all(prob.D @ x - prob.f <= self.slack_tol * 1e-2):
                    return self._report(prob, x, 0, "fast")
            x, n_qp, dropped = self._cascade_qp(stacks, closed)
        except (_QpFailure, np.linalg.LinAlgError) as e:
            return self._failure(stacks, str(e))
        return self._report(prob, x, n_qp, "qp", dropped)

    def _cascade_closed_form(self, stacks: list[_Stack]) -> tuple[dict, list[np.ndarray]]:
        """The cascade without inequalities: the step of every equality level (by level
        index) and x after each of them, in order."""
        x, Z = np.zeros(self.n), self._eye
        steps, xs = {}, []
        for p, s in enumerate(stacks):
            if s.A.shape[0] == 0 or Z.shape[1] == 0:
                continue
            step = self._factor(Z, s.A @ Z)
            x = x + step.increment(s.b - s.A @ x)
            Z = step.Z_next
            steps[p] = step
            xs.append(x)
        return steps, xs

    def _cascade_qp(self, stacks: list[_Stack],
                    closed: tuple[dict, list[np.ndarray]] | None = None
                    ) -> tuple[np.ndarray, int, str]:
        """The cascade with its inequalities. ``closed``: the closed-form cascade of the
        same stacks; its steps are reused while the bases agree (they depend on the A's
        only), and at a level whose closed-form step meets every inequality the level's
        QP is held to, that step is the QP's optimum (the unconstrained minimum, with
        zero slacks), so no QP is solved."""
        n = self.n
        x, Z = np.zeros(n), self._eye
        steps, xs = closed if closed is not None else ({}, [])
        exact = closed is not None  # x is the closed-form cascade's after n_eq levels
        n_eq = 0
        hard = _Constraints()
        held = False  # some inequality constrains x
        pending: _Stack | None = None  # inequality-only level, imposed hard for now
        n_qp = 0
        tol = self.slack_tol * 1e-2

        def carry(Dl: np.ndarray, fl: np.ndarray, Z: np.ndarray) -> np.ndarray:
            # Every row of the QP just solved (the carried ones and the level's own,
            # relaxed by its optimal slacks) holds below. A row with a positive
            # multiplier is active at every optimum of the level (complementary
            # slackness holds for every primal-dual optimal pair): the levels below
            # keep it by the null space, not by a slab of width carry_tol that the
            # interior-point method crawls through.
            act = self._strictly_active()
            if act is not None and act.any() and Z.shape[1]:
                Z = Z @ self._null(Dl[act] @ Z)
                Dl, fl = Dl[~act], fl[~act]
            hard.D, hard.f = ([Dl], [fl]) if Dl.shape[0] else ([], [])
            return Z

        def resolve_pending(x: np.ndarray, Z: np.ndarray,
                            key: int) -> tuple[np.ndarray, np.ndarray]:
            # Slack QP of the deferred level: its optimal slacks relax its rows.
            nonlocal n_qp
            Dh, fh = hard.matrices(n)
            z, w, status = self._level_qp(key, x, Z, np.zeros((0, n)), np.zeros(0),
                                          pending.D, pending.f, Dh, fh)
            n_qp += 1
            if status != piqp.PIQP_SOLVED:
                raise _QpFailure(f"slack QP status {status}")
            Dl = np.vstack([Dh, pending.D])
            fl = np.concatenate([fh, pending.f + np.maximum(w, 0.0) + self.carry_tol])
            return x + Z @ z, carry(Dl, fl, Z)

        for p, s in enumerate(stacks):
            if Z.shape[1] == 0:
                break
            if s.A.shape[0] == 0:
                if s.D.shape[0] == 0:
                    continue
                if pending is not None:
                    exact = False
                    x, Z = resolve_pending(x, Z, 1000 + p)
                pending = s
                held = True
                continue
            step = steps.get(p)
            if step is None or step.Z is not Z:
                step = self._factor(Z, s.A @ Z)
            xc = xs[n_eq] if exact else x + step.increment(s.b - s.A @ x)
            n_eq += 1
            if self._closed_form_holds(xc, s, hard, pending, tol):
                if pending is not None:
                    hard.D.append(pending.D)
                    hard.f.append(pending.f + self.carry_tol)
                    pending = None
                if s.D.shape[0]:
                    hard.D.append(s.D)
                    hard.f.append(s.f + self.carry_tol)
                    held = True
                x, Z = xc, step.Z_next
                continue
            exact = False
            for attempt in range(2):
                Dh, fh = hard.matrices(n)
                if pending is not None:
                    Dh = np.vstack([Dh, pending.D])
                    fh = np.concatenate([fh, pending.f + self.carry_tol])
                z, w, status = self._level_qp(p, x, Z, s.A, s.b, s.D, s.f, Dh, fh, step.AZ)
                n_qp += 1
                if status == piqp.PIQP_SOLVED:
                    break
                if attempt == 0 and pending is not None and status in (
                        piqp.PIQP_PRIMAL_INFEASIBLE, piqp.PIQP_MAX_ITER_REACHED,
                        piqp.PIQP_NUMERICS):
                    x, Z = resolve_pending(x, Z, 1000 + p)
                    pending = None
                    if Z.shape[1] == 0:  # the limits leave no freedom below
                        return x, n_qp, ""
                    step = self._factor(Z, s.A @ Z)
                    continue
                if pending is None and held:
                    # x meets every level above (and their inequalities): keep it.
                    return x, n_qp, f"levels {p}.. dropped: QP status {status}"
                raise _QpFailure(f"level {p} QP status {status}")
            pending = None
            x = x + Z @ z
            Z = step.Z_next
            Dl, fl = Dh, fh
            if s.D.shape[0]:
                Dl = np.vstack([Dh, s.D])
                fl = np.concatenate([fh, s.f + np.maximum(w, 0.0) + self.carry_tol])
                held = True
            Z = carry(Dl, fl, Z)
        if pending is not None and Z.shape[1] > 0:
            if np.any(pending.D @ x - pending.f > 0.0):
                x, _ = resolve_pending(x, Z, 2000)
        return x, n_qp, ""

    def _strictly_active(self) -> np.ndarray | None:
        """Rows of the last QP whose multiplier dominates their slack by active_ratio."""
        if self.active_ratio is None or self._last_dual is None:
            return None
        z, s = self._last_dual
        return (z > self.active_ratio * s) & (z > self.active_min_dual)

    @staticmethod
    def _closed_form_holds(x: np.ndarray, s: _Stack, hard: _Constraints,
                           pending: _Stack | None, tol: float) -> bool:
        """x meets the level's own and the pending inequalities within ``tol`` (the fast
        path's test) and the carried ones as the level's QP would hold them."""
        for D, f in zip(hard.D, hard.f, strict=True):
            if np.any(D @ x - f > 0.0):
                return False
        for lv in (s, pending):
            if lv is not None and lv.D.shape[0] and np.any(lv.D @ x - lv.f > tol):
                return False
        return True

    def _report(self, prob: _Problem, x: np.ndarray, n_qp: int,
                path: Literal["fast", "qp"], dropped: str = "") -> HierarchySolution:
        e = prob.A @ x - prob.b
        e *= e
        res = tuple(math.sqrt(float(e[i:i1].sum())) for i, i1 in prob.eq_rows)
        g = prob.D @ x - prob.f
        slack = tuple(float(g[j:j1].max(initial=0.0)) for j, j1 in prob.ineq_rows)
        if not np.isfinite(x).all():
            return HierarchySolution(x, "failed", res, slack, n_qp, path, "non-finite x")
        status: Status = "infeasible" if max(slack, default=0.0) > self.slack_tol else "solved"
        if dropped and status == "solved":
            status = "degraded"
        return HierarchySolution(x, status, res, slack, n_qp, path, dropped)

    def _failure(self, stacks: list[_Stack], message: str) -> HierarchySolution:
        nan = tuple(float("nan") for _ in stacks)
        return HierarchySolution(np.full(self.n, np.nan), "failed", nan, nan, 0, "qp", message)
