"""Multiple-shooting SQP in real-time-iteration form on piqp's sparse solver.

Each :meth:`WholeBodyMpc.solve` shifts the previous solution to the new start time (the
warm start), linearises the model along it, builds one QP (qp_build) and takes the full
step; ``SolverSettings.rti_iterations`` > 1 repeats this (a plain Gauss-Newton SQP).
A QP that piqp does not solve, a non-finite step, a step or a resulting dynamics defect
beyond the limits of :class:`SolverSettings` rejects the solve: the plan then reports
why in its status and carries the previous safe plan re-sampled from the new start.
Nothing here raises on bad numbers or inputs, and nothing reads the wall clock.
"""

from __future__ import annotations

import logging

import numpy as np

from planner.config import MpcParams

from .constraints import contact_velocity, swing_normal_velocity
from .cost import TorsoReference, input_reference, weight_diagonals
from .model import FRC, NU, NX, QJ, TH, KinodynamicModel
from .plan import MpcPlan, fallback_plan, make_plan, resample_trajectory
from .qp_build import build_qp, linearize, node_normal_B, unpack
from .qp_solver import QpSolution, QpSolver, solve_qp

log = logging.getLogger(__name__)


class WholeBodyMpc:
    """Whole-body MPC of the wheeled quadruped (thesis ch. 5), one instance per planner.

    Keeps the last accepted solution as the warm start and as the fallback plan.
    """

    def __init__(self, params: MpcParams = MpcParams(), model: KinodynamicModel | None = None) -> None:
        self.params = params
        self.model = model if model is not None else KinodynamicModel()
        self.Q, self.R = weight_diagonals(params.weights)
        self.N = params.n_intervals
        self._last: MpcPlan | None = None
        self.qp_solver = QpSolver(params)  # set up once per QP pattern (qp_solver)

    @property
    def last_plan(self) -> MpcPlan | None:
        """The last accepted plan (None before the first success)."""
        return self._last

    def reset(self) -> None:
        """Forget the warm start (e.g. after a fall or a teleport)."""
        self._last = None

    def solve(self, x0: np.ndarray, t0_s: float, reference: TorsoReference, contact: np.ndarray,
              normal_W: np.ndarray = (0.0, 0.0, 1.0), iterations: int | None = None,
              swing_apex_m: float | np.ndarray | None = None,
              swing_elapsed_s: np.ndarray | None = None,
              swing_height_error_m: np.ndarray | None = None,
              state_weight_scale: np.ndarray | None = None) -> MpcPlan:
        """One MPC update at sim time t0_s [s] from the measured state x0 (24,).

        Args:
            reference: torso reference with N+1 nodes (``reference_from_command``).
            contact: (N, 4) bool contact sequence at t0_s + k dt (ContactScheduler.horizon).
            normal_W: terrain normal (3,) in W (normalised here).
            iterations: SQP iterations (default ``params.solver.rti_iterations``).
            swing_apex_m: swing apex [m], one or per leg (4,) (default ``params.swing_apex_m``).
            swing_elapsed_s, swing_height_error_m: (4,) the swings in progress at t0: time
                since lift-off [s] and height error [m] (see ``swing_normal_velocity``).
            state_weight_scale: (24,) factors on the state weights Q for this solve (e.g. a
                stiffer velocity tracking while the base has to stop); None: 1.

        Returns:
            The plan; never raises. Check ``plan.ok`` / ``plan.status``.
        """
        p = self.params
        N = self.N
        try:
            x0 = np.asarray(x0, dtype=float).reshape(NX)
            contact = np.asarray(contact, dtype=bool).reshape(N, 4)
            n = np.asarray(normal_W, dtype=float).reshape(3)
            n = n / np.linalg.norm(n)
            x_ref = np.asarray(reference.x, dtype=float).reshape(N + 1, NX)
        except (ValueError, TypeError, AttributeError) as exc:
            log.warning("MPC input rejected: %s", exc)
            return self._reject("invalid_input", np.full(NX, np.nan), t0_s, np.ones((N, 4), bool),
                                np.array([0.0, 0.0, 1.0]))
        if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(x_ref)) and np.all(np.isfinite(n))
                and np.isfinite(t0_s)):
            return self._reject("non_finite", x0, t0_s, contact, n)
        try:
            apex = p.swing_apex_m if swing_apex_m is None else swing_apex_m
            swing = swing_normal_velocity(contact, p.dt_s, p.nominal_swing_s, apex,
                                          swing_elapsed_s, swing_height_error_m)
            Q = self.Q if state_weight_scale is None else self.Q * np.asarray(
                state_weight_scale, dtype=float).reshape(NX)
            return self._solve(x0, float(t0_s), x_ref, contact, n,
                               p.solver.rti_iterations if iterations is None else int(iterations),
                               swing, Q)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError, RuntimeError) as exc:
            log.warning("MPC solve failed: %s", exc)
            return self._reject("qp_failed", x0, t0_s, contact, n)

    # internals ---------------------------------------------------------------------------

    def _reject(self, status: str, x0, t0_s, contact, n) -> MpcPlan:
        t0 = float(t0_s) if np.isfinite(t0_s) else (self._last.t0_s if self._last is not None else 0.0)
        return fallback_plan(self.model, self._last, x0, t0, self.params.dt_s, contact, n, status)

    def _warm_start(self, x0: np.ndarray, t0_s: float, x_ref: np.ndarray, contact: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        u_ref = input_reference(contact, self.model.const.mass_kg, self.model.gravity_W)
        if self._last is None:
            xs = x_ref.copy()
            xs[0] = x0
            return xs, u_ref
        xs, us = resample_trajectory(self._last.x, self._last.u, t0_s - self._last.t0_s, self.params.dt_s)
        # legs that will be in the air carry no force; those that land start from their share
        f = us[:, FRC].reshape(self.N, 4, 3)
        fref = u_ref[:, FRC].reshape(self.N, 4, 3)
        f = np.where(contact[:, :, None], np.where(np.any(f != 0, axis=-1, keepdims=True), f, fref), 0.0)
        us[:, FRC] = f.reshape(self.N, 12)
        # keep the yaw of the warm start on the measurement's branch
        xs[:, TH][:, 2] += 2 * np.pi * np.round((x0[TH][2] - xs[0, TH][2]) / (2 * np.pi))
        return xs, us

    def _solve(self, x0, t0_s, x_ref, contact, n, iterations, swing, Q) -> MpcPlan:
        p, m = self.params, self.model
        xs, us = self._warm_start(x0, t0_s, x_ref, contact)
        u_ref = input_reference(contact, m.const.mass_kg, m.gravity_W)
        mg = m.const.mass_kg * 9.81
        status, done, qp_iter = "solved", 0, 0
        budget = max(iterations, 1)
        extra = p.solver.defect_iterations
        while True:
            for _ in range(budget):
                lin = linearize(m, xs, us, n, p)
                qp = build_qp(lin, x0, x_ref, u_ref, Q, self.R, contact, swing, n,
                              m.const.q_lower, m.const.q_upper, p)
                sol = self.qp_solver.solve(qp)
                qp_iter = sol.iterations
                if sol.z is None:
                    return self._reject(f"qp_failed:{sol.status}" if sol.status else "qp_failed", x0,
                                        t0_s, contact, n)
                if not np.all(np.isfinite(sol.z)):
                    return self._reject("non_finite", x0, t0_s, contact, n)
                dx, du = unpack(sol.z, self.N)
                if np.abs(dx).max() > p.solver.max_state_step:
                    return self._reject("diverged", x0, t0_s, contact, n)
                xs, us = xs + dx, us + du
                done += 1
                status = sol.status
                step = max(np.abs(dx).max(), np.abs(du[:, FRC]).max() / mg, np.abs(du[:, 12:]).max())
                if step < p.solver.step_tol:
                    break
            defect, vel = self._residuals(xs, us, contact, n)
            if (np.isfinite(defect) and defect <= p.solver.max_defect) or extra <= 0:
                break
            budget, extra = 1, extra - 1  # one more iteration while the defect is too large
        if not (np.isfinite(defect) and defect <= p.solver.max_defect):
            return self._reject("diverged", x0, t0_s, contact, n)
        plan = make_plan(m, t0_s, p.dt_s, xs, us, contact, n, status, done, qp_iter, defect, vel)
        self._last = plan
        return plan

    def _residuals(self, xs, us, contact, n) -> tuple[float, float]:
        """Largest dynamics defect and ground-leg lateral/normal velocity [m/s] of (xs, us)."""
        m, p = self.model, self.params
        xk = xs[:-1]
        nB = node_normal_B(xk, n)
        kin = m.leg_kinematics(xk[:, QJ], nB)
        xn, _, _ = m.step(xk, us, nB, p.dt_s, p.integrator, kin=kin)
        cv = contact_velocity(xk, us, kin, m.const.com_B, n)
        vel = np.concatenate([np.abs(cv.lateral[contact]), np.abs(cv.normal[contact])])
        return float(np.abs(xn - xs[1:]).max()), float(vel.max()) if vel.size else 0.0


__all__ = ["NU", "QpSolution", "WholeBodyMpc", "solve_qp"]
