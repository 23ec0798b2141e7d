"""Evaluation of the locomotion loop against ground truth (scoring; never fed back).

The loop publishes what it believes and wants (``LocomotionState``, every few
ticks); the evaluation keeps the truth of the same ticks. Matched by tick at the end:
estimator accuracy (``estimator.accuracy``), velocity and yaw-rate tracking of the
WBC's reference (ticks in ``wbc`` mode only), contact detection precision and
recall against the wheels' true contacts, the gait walked (``mission.gait_stats``), and
the MPC's CoM prediction error (eq. 5.8).

Where it runs: beside the plant, in the world process. The plant node
(``robot_sim.node``) hands each tick's truth to the observers it is given
(:class:`robot_sim.node.TruthObserver`) and reports their summaries with its own
statistics; :func:`run_plant` is the plant node as a mission launches it, with this
evaluation attached. The plant itself knows nothing of what is scored: the world
package never imports the mission's.
"""

from __future__ import annotations

import collections
import math
import threading
from typing import Any

import numpy as np

from controller.config import ControllerConfig
from estimator.accuracy import accuracy
from mission.gait_stats import GaitTally
from motion.plan import OK_STATUSES
from robot_model.so3 import rot_from_wxyz, yaw_from_wxyz
from robot_sim import node as plant_node
from robot_sim.plant import Truth
from rwlink.config import from_dict
from rwlink.keys import key
from rwlink.messages import LocomotionState, MpcPlanMsg
from rwlink.node_context import NodeContext
from rwlink.session import NodeIO

#: Below this driven distance position drift is reported in m only, not in %.
MIN_DRIFT_DISTANCE_M = 1.0


def _yaw_rate_W(quat_wxyz: np.ndarray, angvel_B: np.ndarray) -> float:
    """World-z component [rad/s] of a body-frame angular velocity (3,)."""
    return float(rot_from_wxyz(quat_wxyz)[2] @ angvel_B)


class LocomotionEvaluation:
    """Truth of every ``every``-th tick, the loop's states as they come (any thread).

    A :class:`robot_sim.node.TruthObserver`: the plant node calls :meth:`attach` once and
    :meth:`observe` every tick, and reports :meth:`summary` under ``evaluation``.

    Args:
        every: the loop's ``state_every_ticks``; only those ticks' truth is kept.
        max_ticks: bound on the memory kept (oldest dropped).
        tick_s: the plant's tick [s].
    """

    name = "evaluation"

    def __init__(self, every: int, max_ticks: int = 400_000, tick_s: float = 0.0025) -> None:
        self.every = every
        self.tick_s = tick_s
        self.gait = GaitTally(every * tick_s)
        self._truth: collections.OrderedDict[int, tuple] = collections.OrderedDict()
        self._states: dict[int, LocomotionState] = {}
        self._lock = threading.Lock()
        self.max_ticks = max_ticks
        # eq. 5.8: CoM predicted T ahead by each accepted plan, by the tick it is for, as
        # (prediction (3,) W true [m], the plan's start tick)
        self._predicted: dict[int, tuple[np.ndarray, int]] = {}
        # the true CoM (3,) [m] and base quaternion (w, x, y, z) of recent ticks: where a
        # plan started
        self._com_hist: collections.OrderedDict[int, tuple[np.ndarray, tuple]] = \
            collections.OrderedDict()
        self.prediction_errors: list[tuple[int, int, float]] = []  # (start, end tick, err m)
        self.plans = 0

    def attach(self, io: NodeIO, run_id: str) -> None:
        """Subscribe to what it scores: the loop's states and the planner's plans."""
        io.subscribe(key(run_id, "lpc", "controller", "state"), LocomotionState, self.on_state)
        io.subscribe(key(run_id, "lpc", "planner", "plan"), MpcPlanMsg,
                     lambda m: self.on_plan(m, self.tick_s))

    def observe(self, tick: int, truth: Truth, com_W: np.ndarray) -> None:
        """One tick's truth and the realized whole-body CoM (3,) [m] (from the plant)."""
        self.on_truth(tick, truth)
        self.on_com(tick, com_W, truth.base_quat_wxyz)

    def on_plan(self, msg: MpcPlanMsg, tick_s: float, horizon_s: float = 0.8) -> None:
        """An MPC plan (any thread): keep its CoM prediction ``horizon_s`` ahead.

        The plan lives in the estimator's frame, which has drifted from the true one by
        the time the plan starts (~1 % of the distance driven). Scoring it against the
        true CoM as it stands would count that drift as prediction error. So the
        predicted CoM displacement over ``horizon_s`` is rotated by the estimator's yaw
        error at the plan's start and laid from the true CoM there: what remains is what
        the plan got wrong over its horizon (from the state it started from).
        """
        if msg.status not in OK_STATUSES or horizon_s > msg.n * msg.dt_s:
            return
        com = np.asarray(msg.com_pos_W).reshape(msg.n + 1, 3)
        s = horizon_s / msg.dt_s
        k = min(int(s), msg.n - 1)
        w = s - k
        d_plan = (1.0 - w) * com[k] + w * com[k + 1] - com[0]
        x, y, z, qw = msg.base_quat_xyzw[:4]
        yaw_plan = yaw_from_wxyz(qw, x, y, z)
        start = int(round(msg.t0_s / tick_s))
        with self._lock:
            self.plans += 1
            at_start = self._com_hist.get(start)
            if at_start is None:  # started before the history kept: not scored
                return
            c0, quat0 = at_start
            dy = yaw_from_wxyz(*quat0) - yaw_plan
            cy, sy = math.cos(dy), math.sin(dy)
            d = np.array([cy * d_plan[0] - sy * d_plan[1], sy * d_plan[0] + cy * d_plan[1],
                          d_plan[2]])
            self._predicted[int(round((msg.t0_s + horizon_s) / tick_s))] = (c0 + d, start)
            while len(self._predicted) > 4096:
                del self._predicted[min(self._predicted)]

    def on_com(self, tick: int, com_W: np.ndarray, base_quat_wxyz: np.ndarray) -> None:
        """The realized whole-body CoM (3,) [m] and the true base orientation at ``tick``."""
        with self._lock:  # (the yaw is taken only where a plan starts)
            self._com_hist[tick] = (np.array(com_W, dtype=float), tuple(base_quat_wxyz))
            while len(self._com_hist) > 1024:
                self._com_hist.popitem(last=False)
            pred = self._predicted.pop(tick, None)
        if pred is not None:
            self.prediction_errors.append((pred[1], tick, float(np.linalg.norm(pred[0] - com_W))))

    def _constant_command_errors(self, states: dict[int, LocomotionState]) -> tuple[np.ndarray, int]:
        """Eq. 5.8 is defined for constant reference velocities: the errors (m) of the
        predictions over whose horizon the loop's command did not change, and how many
        others were dropped."""
        ticks = np.array(sorted(states), dtype=np.int64)
        if not ticks.size:
            return np.zeros(0), len(self.prediction_errors)
        cmd = np.array([(states[t].cmd_forward_mps, states[t].cmd_yaw_rate_radps)
                        for t in ticks])
        kept = []
        for start, end, err in self.prediction_errors:
            i, j = np.searchsorted(ticks, start), np.searchsorted(ticks, end, side="right")
            if j - i >= 2 and np.ptp(cmd[i:j], axis=0).max() <= 1e-9:
                kept.append(err)
        return np.asarray(kept), len(self.prediction_errors) - len(kept)

    def on_truth(self, tick: int, t: Truth) -> None:
        if tick % self.every:
            return
        self.gait.update(t.wheel_contact)
        self._truth[tick] = (t.base_pos_m.copy(), t.base_quat_wxyz.copy(),
                             t.base_linvel_mps.copy(),
                             _yaw_rate_W(t.base_quat_wxyz, t.base_angvel_radps),
                             t.wheel_contact.copy())
        while len(self._truth) > self.max_ticks:
            self._truth.popitem(last=False)

    def on_state(self, msg: LocomotionState) -> None:
        with self._lock:
            if len(self._states) < self.max_ticks:
                self._states[msg.tick] = msg

    def summary(self) -> dict[str, Any]:
        """{"estimator": {...}, "tracking": {...}, "contact": {...}, "samples": n}; values
        None where nothing was measured."""
        with self._lock:
            states = dict(self._states)
        ticks = sorted(t for t in states if t in self._truth)
        errs, varying = self._constant_command_errors(states)
        out: dict[str, Any] = {"samples": len(ticks), "estimator": {}, "tracking": {},
                               "contact": {}, "planner": {
                                   "prediction_error_m": float(errs.mean()) if errs.size else None,
                                   "prediction_error_std_m": float(errs.std()) if errs.size else None,
                                   "prediction_samples": int(errs.size),
                                   "prediction_samples_command_varied": varying,
                                   "plans_scored": self.plans,
                                   "gait": self.gait.summary()}}
        if len(ticks) < 2:
            return out
        s = [states[t] for t in ticks]
        tr = [self._truth[t] for t in ticks]
        out["estimator"] = accuracy(
            np.array([m.est_pos_m for m in s]), np.array([m.est_quat_wxyz for m in s]),
            np.array([m.est_linvel_mps for m in s]), np.array([x[0] for x in tr]),
            np.array([x[1] for x in tr]), np.array([x[2] for x in tr]))
        est = {k: (None if not math.isfinite(v) else float(v))
               for k, v in out["estimator"].items()}
        p_true = np.array([x[0] for x in tr])
        e_p = np.array([m.est_pos_m for m in s]) - p_true
        est["position_drift_m"] = float(np.linalg.norm(e_p[-1] - e_p[0]))
        est["distance_m"] = float(np.linalg.norm(np.diff(p_true, axis=0), axis=1).sum())
        if est["distance_m"] < MIN_DRIFT_DISTANCE_M:  # a percentage of ~0 m says nothing
            est["position_drift_pct"] = None
        out["estimator"] = est
        wbc = [i for i, m in enumerate(s) if m.mode == "wbc"]
        if wbc:
            dv = np.array([np.subtract(s[i].ref_linvel_mps[:2], tr[i][2][:2]) for i in wbc])
            dw = np.array([s[i].ref_yaw_rate_radps - tr[i][3] for i in wbc])
            out["tracking"] = {
                "base_velocity_rmse_mps": float(np.sqrt(np.mean(np.sum(dv * dv, axis=1)))),
                "yaw_rate_rmse_radps": float(np.sqrt(np.mean(dw * dw))),
                "wbc_fraction": len(wbc) / len(s)}
        est_c = np.array([m.contact for m in s], dtype=bool)
        true_c = np.array([x[4] for x in tr], dtype=bool)
        tp = int((est_c & true_c).sum())
        fp = int((est_c & ~true_c).sum())
        fn = int((~est_c & true_c).sum())
        out["contact"] = {"precision": tp / (tp + fp) if tp + fp else None,
                          "recall": tp / (tp + fn) if tp + fn else None}
        return out


def run_plant(ctx: NodeContext) -> None:
    """The plant node of a mission's world process, with the locomotion evaluation attached
    (``robot_sim.node.run``; the evaluation reads the loop's ``state_every_ticks``)."""
    every = from_dict(ControllerConfig, ctx.mission.get("controller"), "$.controller").state_every_ticks
    plant_node.run(ctx, observers=(LocomotionEvaluation(every, tick_s=ctx.tick_s),))
