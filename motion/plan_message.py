"""MpcPlan <-> MpcPlanMsg: the plan on the wire between the planner and the loop."""

from __future__ import annotations

import numpy as np

from motion.plan import MpcPlan
from rwlink.messages import MpcPlanMsg

_SHAPES = {"x": (24,), "u": (24,), "contact": (4,), "forces_W": (4, 3), "base_pos_W": (3,),
           "base_quat_xyzw": (4,), "base_linvel_W": (3,), "base_angvel_W": (3,),
           "com_pos_W": (3,), "joint_pos": (16,), "joint_vel": (16,), "contact_vel_W": (4, 3)}


def to_message(plan: MpcPlan, due_tick: int, source_tick: int, solve_ms: float) -> MpcPlanMsg:
    """The wire form of ``plan``, to be used from ``due_tick`` on."""
    arrays = {f: np.asarray(getattr(plan, f)).reshape(-1).tolist() for f in _SHAPES}
    arrays["contact"] = [bool(c) for c in arrays["contact"]]
    return MpcPlanMsg(due_tick, source_tick, float(plan.t0_s), float(plan.dt_s),
                      int(plan.n_intervals), str(plan.status)[:64], int(plan.iterations),
                      int(plan.qp_iterations), **arrays, max_defect=float(plan.max_defect),
                      max_contact_vel=float(plan.max_contact_vel), solve_ms=float(solve_ms),
                      swing_apex_m=([] if plan.swing_apex_m is None
                                    else [float(a) for a in plan.swing_apex_m]))


def from_message(msg: MpcPlanMsg) -> MpcPlan:
    """The plan a (validated) message carries."""
    arrays = {}
    for f, _width, nodes in MpcPlanMsg.LAYOUT:
        n = msg.n + 1 if nodes == "n1" else msg.n
        arrays[f] = np.asarray(getattr(msg, f), dtype=bool if f == "contact" else float
                               ).reshape((n, *_SHAPES[f]))
    apex = np.asarray(msg.swing_apex_m, dtype=float) if msg.swing_apex_m else None
    return MpcPlan(msg.t0_s, msg.dt_s, msg.status, msg.iterations, msg.qp_iterations,
                   max_defect=msg.max_defect, max_contact_vel=msg.max_contact_vel,
                   swing_apex_m=apex, **arrays)
