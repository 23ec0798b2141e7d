"""Whole-body MPC of the wheeled quadruped (Bjelonic 2021, ch. 5): kinodynamic model,
contact constraints, tracking cost, multiple-shooting SQP (real-time iteration) on piqp.

Public API:

* Its parameters: :class:`~planner.config.MpcParams`, :class:`~planner.config.CostWeights`,
  :class:`~planner.config.SolverSettings` (``planner.config``).
* :class:`KinodynamicModel`, :class:`RobotConstants`, state/input layout (``model``).
* :func:`reference_from_command`, :class:`TorsoReference` (``cost``).
* :func:`linearize`, :func:`build_qp`, :class:`QpProblem` (``qp_build``; pure, no solver).
* :class:`WholeBodyMpc`, :func:`solve_qp` (``sqp``).
* :func:`make_plan`, :func:`fallback_plan` (``plan``): the plan it hands out is
  ``motion.plan.MpcPlan``.

Pure library: no I/O, no wall clock; time is sim time passed in.
"""

from .constraints import contact_velocity, friction_pyramid, swing_normal_velocity
from .cost import TorsoReference, input_reference, reference_from_command, weight_diagonals
from .model import NU, NX, KinodynamicModel, LegKinematics, RobotConstants, euler_from_matrix, rot_zyx
from .plan import fallback_plan, make_plan
from .qp_build import Linearization, QpProblem, build_qp, linearize
from .sqp import QpSolution, WholeBodyMpc, solve_qp

__all__ = [
    "NU",
    "NX",
    "KinodynamicModel",
    "LegKinematics",
    "Linearization",
    "QpProblem",
    "QpSolution",
    "RobotConstants",
    "TorsoReference",
    "WholeBodyMpc",
    "build_qp",
    "contact_velocity",
    "euler_from_matrix",
    "friction_pyramid",
    "input_reference",
    "fallback_plan",
    "linearize",
    "make_plan",
    "reference_from_command",
    "rot_zyx",
    "solve_qp",
    "swing_normal_velocity",
    "weight_diagonals",
]
