"""Hierarchical whole-body controller (thesis chapter 3): pure library.

Public API: :class:`WholeBodyController` (``step(WbcInput) -> WbcCommand``),
:class:`WbcParams`, :class:`WbcReference` and the driving reference generator
(:func:`drive_reference`, :class:`StanceGeometry`, on the plan frame of
``motion.plan_frame``), the task builders (:mod:`.tasks`), the cascade solver
(:class:`HierarchicalSolver`, :class:`Level`) and the rigid-body terms
(:class:`DynamicsModel`).
"""

from .controller import WbcCommand, WbcInput, WholeBodyController, build_levels
from .dynamics import Dynamics, DynamicsModel, WheelTerms
from .hierarchy import HierarchicalSolver, HierarchySolution, Level
from .params import JointGains, TaskGains, WbcParams
from .references import StanceGeometry, WbcReference, drive_reference, hold_reference

__all__ = [
    "Dynamics",
    "DynamicsModel",
    "HierarchicalSolver",
    "HierarchySolution",
    "JointGains",
    "Level",
    "StanceGeometry",
    "TaskGains",
    "WbcCommand",
    "WbcInput",
    "WbcParams",
    "WbcReference",
    "WheelTerms",
    "WholeBodyController",
    "build_levels",
    "drive_reference",
    "hold_reference",
]
