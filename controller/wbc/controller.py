"""The whole-body controller: one control step from the state and the references.

``WholeBodyController.step(WbcInput) -> WbcCommand`` builds the task levels of
table 3.2 from the rigid-body terms, solves the cascade and maps the optimal
accelerations and contact forces to joint torques (eq 3.14). It never raises: a
failed or infeasible step is reported in ``WbcCommand.status`` and counted, and the
caller switches to its safe controller (``controller.impedance``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Literal

import numpy as np

from robot_model.robot import RobotDescription, load_description, pin_model
from robot_model.so3 import rot_from_xyzw

from . import tasks as T
from .dynamics import NV, Dynamics, DynamicsModel
from .hierarchy import HierarchicalSolver, HierarchySolution, Level
from .params import WbcParams
from .references import WbcReference

log = logging.getLogger(__name__)

CommandStatus = Literal["ok", "degraded", "infeasible", "failed", "invalid_input"]


@dataclass(frozen=True, eq=False)
class WbcInput:
    """One step's input. q (23,), v (22,) Pinocchio state; contact (4,) bool planned or
    estimated contacts (LEGS order); terrain_normal (3,) world; reference."""

    q: np.ndarray
    v: np.ndarray
    contact: np.ndarray
    terrain_normal: np.ndarray
    reference: WbcReference


@dataclass(frozen=True, eq=False)
class WbcCommand:
    """Drive command and diagnostics of one step.

    tau_ff, q_des, dq_des, kp, kd (16,): the joint-level command
    tau = tau_ff + kp (q_des - q) + kd (dq_des - dq) [N m, rad, rad/s].
    udot (22,), forces (4, 3) [N, world]: the optimal solution (NaN on failure).
    status: "ok"; "degraded" (a lower-priority level was dropped after a QP failure;
    the torques meet every priority above it and are usable); "infeasible" (the
    priority-1 limits could not all be met; the torques are clipped to the limits);
    "failed" (solver failure or exception: do not use);
    "invalid_input" (non-finite or malformed input: do not use).
    n_failures: steps not "ok" since construction. n_qp: QPs solved; path: "fast"/"qp".
    residuals: |A_p xi - b_p| per level of :func:`build_levels` (how far each priority
    is from its references); max_slack: largest inequality violation per level.
    """

    tau_ff: np.ndarray
    q_des: np.ndarray
    dq_des: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    udot: np.ndarray
    forces: np.ndarray
    status: CommandStatus
    n_failures: int
    n_qp: int = 0
    path: str = ""
    message: str = ""
    residuals: tuple[float, ...] = ()
    max_slack: tuple[float, ...] = ()

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def build_levels(dyn: Dynamics, contact: np.ndarray, ref: WbcReference,
                 params: WbcParams, tau_max: np.ndarray,
                 knee_sign: np.ndarray | None = None) -> list[Level]:
    """The task levels of table 3.2, highest priority first.

    Priority 1 is split in two levels: its equalities (equations of motion, rolling
    constraint, zero swing forces) are always consistent, hence met exactly, and its
    inequalities (torque limits, friction pyramid, and, beyond table 3.2, the leg-joint
    speed limits and the knee guard when ``knee_sign`` (4,) is given) come strictly
    after them.
    """
    g = params.gains
    contact = np.asarray(contact, dtype=bool)
    R_des = rot_from_xyzw(ref.base_quat_xyzw)
    p1_eq = [T.floating_base_eom(dyn), T.rolling_constraint(dyn, contact)]
    p2 = [T.base_motion(dyn, ref.base_pos_W, R_des, ref.base_linvel_W, ref.base_angvel_W,
                        ref.base_linacc_W, ref.base_angacc_W, g)]
    if not contact.all():
        p1_eq.append(T.swing_force_zero(contact))
        p2.append(T.swing_leg_motion(dyn, contact, ref.wheel_pos_W, ref.wheel_vel_W,
                                     ref.wheel_acc_W, g))
        p2.append(T.swing_wheel_damping(dyn, contact, g.swing_wheel_kd))
    p1_ineq = [T.torque_limits(dyn, tau_max)]
    if knee_sign is not None and params.knee_min_bend_rad > 0.0:
        p1_ineq.append(T.knee_bend(dyn, knee_sign, params.knee_min_bend_rad,
                                   params.knee_horizon_s))
    if params.joint_speed_max_radps > 0.0:
        speed = T.joint_speed_limits(dyn, params.joint_speed_max_radps,
                                     params.joint_speed_horizon_s)
        if speed.D.shape[0]:
            p1_ineq.append(speed)
    if contact.any():
        p1_ineq.append(T.friction_pyramid(dyn, contact, params.friction_mu,
                                          params.min_normal_force_n))
    forces = None if ref.contact_force_W is None else np.where(
        contact[:, None], np.asarray(ref.contact_force_W, dtype=float), 0.0)
    p3 = [T.contact_force_minimization(params.force_weight, forces)]
    if contact.any():
        p3.insert(0, T.ground_leg_motion(dyn, contact, ref.contact_pos_W, ref.contact_vel_W,
                                         ref.contact_acc_W, g, params.ground_weight))
    return [
        Level("p1_dynamics", equalities=tuple(p1_eq)),
        Level("p1_limits", inequalities=tuple(p1_ineq)),
        Level("p2_motion", equalities=tuple(p2)),
        Level("p3_ground_and_forces", equalities=tuple(p3)),
    ]


_REF_FIELDS = tuple(WbcReference.__dataclass_fields__)


def _valid_input(inp: WbcInput) -> str:
    shapes = {"q": (23,), "v": (22,), "contact": (4,), "terrain_normal": (3,)}
    for name, shape in shapes.items():
        a = np.asarray(getattr(inp, name))
        if a.shape != shape:
            return f"{name} has shape {a.shape}, expected {shape}"
    r = inp.reference
    values = [np.asarray(inp.q, dtype=float), np.asarray(inp.v, dtype=float),
              np.asarray(inp.terrain_normal, dtype=float)]
    values += [np.asarray(getattr(r, name), dtype=float).ravel() for name in _REF_FIELDS
               if getattr(r, name) is not None]
    if not np.isfinite(np.concatenate(values)).all():  # one check; name the culprit after
        names = [f"reference.{f}" for f in _REF_FIELDS if getattr(r, f) is not None]
        for name, a in zip(("q", "v", "terrain_normal", *names),
                           values, strict=True):
            if not np.isfinite(a).all():
                return f"{name} is not finite"
    if np.linalg.norm(inp.q[3:7]) < 1e-6 or np.linalg.norm(inp.terrain_normal) < 1e-6:
        return "zero quaternion or terrain normal"
    return ""


class WholeBodyController:
    """Hierarchical whole-body controller (thesis chapter 3).

    Args:
        params: controller parameters.
        desc: robot description (default: :func:`load_description`).
    """

    def __init__(self, params: WbcParams | None = None,
                 desc: RobotDescription | None = None) -> None:
        self.params = params or WbcParams()
        self.desc = desc or load_description()
        self.dynamics = DynamicsModel(pin_model(self.desc.wheel), self.desc)
        self.solver = HierarchicalSolver(T.NX, rank_tol=self.params.rank_tol,
                                         fast_path=self.params.fast_path)
        self.tau_max = np.asarray(self.desc.effort_limits, dtype=float) * self.params.torque_margin
        # Each knee's bend direction: the sign of its stance angle (front -, hind +).
        self.knee_sign = np.sign(self.desc.q_stand_pin()[7 + 4 * np.arange(4) + 2])
        jg = self.params.joint_gains
        self.kp = np.tile([jg.kp_leg_nm_per_rad] * 3 + [jg.kp_wheel_nm_per_rad], 4)
        self.kd = np.tile([jg.kd_leg_nms_per_rad] * 3 + [jg.kd_wheel_nms_per_rad], 4)
        self.n_failures = 0
        self.last_solution: HierarchySolution | None = None

    def build(self, inp: WbcInput) -> tuple[Dynamics, list[Level]]:
        """Rigid-body terms and task levels of one input (pure, no solve)."""
        dyn = self.dynamics.compute(np.asarray(inp.q, dtype=float),
                                    np.asarray(inp.v, dtype=float), inp.terrain_normal)
        return dyn, build_levels(dyn, inp.contact, inp.reference, self.params, self.tau_max,
                                 self.knee_sign)

    def step(self, inp: WbcInput) -> WbcCommand:
        """One control step; never raises (see :class:`WbcCommand` ``status``)."""
        try:
            problem = _valid_input(inp)
            if problem:
                return self._bad(inp, "invalid_input", problem)
            dyn, levels = self.build(inp)
            sol = self.solver.solve(levels)
            self.last_solution = sol
            if sol.status == "failed":
                return self._bad(inp, "failed", sol.message, sol)
            tau = T.joint_torques(dyn, sol.x)
            status: CommandStatus = {"solved": "ok", "degraded": "degraded"}.get(
                sol.status, "infeasible")
            if status != "ok":
                self.n_failures += 1
            if status == "infeasible":
                tau = np.clip(tau, -self.tau_max, self.tau_max)
            dt = self.params.dt_s
            qdd = sol.x[6:NV]
            dq = np.asarray(inp.v[6:], dtype=float)
            dq_des = dq + qdd * dt
            q_des = np.asarray(inp.q[7:], dtype=float) + dq * dt + 0.5 * qdd * dt * dt
            return WbcCommand(tau, q_des, dq_des, self.kp, self.kd, sol.x[:NV].copy(),
                              sol.x[NV:].reshape(4, 3).copy(), status, self.n_failures,
                              sol.n_qp, sol.path, residuals=sol.eq_residual,
                              max_slack=sol.max_slack, message=sol.message)
        except Exception as e:  # the control loop must keep running: report, don't raise
            log.exception("WBC step failed")
            return self._bad(inp, "failed", f"{type(e).__name__}: {e}")

    def _bad(self, inp: WbcInput, status: CommandStatus, message: str,
             sol: HierarchySolution | None = None) -> WbcCommand:
        self.n_failures += 1
        nan = np.full(16, np.nan)
        try:
            q_des = np.array(inp.q[7:], dtype=float)
        except Exception:
            q_des = nan.copy()
        return WbcCommand(np.zeros(16), q_des, np.zeros(16), self.kp, self.kd,
                          np.full(NV, np.nan), np.full((4, 3), np.nan), status,
                          self.n_failures, sol.n_qp if sol else 0, sol.path if sol else "",
                          message)
