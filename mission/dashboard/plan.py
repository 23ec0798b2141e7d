"""The whole-body MPC's plans (``MpcPlanMsg``, ~50 Hz, ~22 kB each; only from a planner)
-> the planner's status series, the planned contact lanes and, in 3D, the planned base and
CoM trajectories over the horizon and the first node's contact forces.

Plans are stamped at their first node's time ``t0_s``. The 3D drawing is sampled at
``plan_hz`` (5 Hz: a plan every 0.2 s), the series at ``scalar_hz``. A drawing older than
``plan_stale_s`` (planner stopped) is cleared: a frozen plan must not look live.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import rerun as rr

from motion.plan_message import from_message
from robot_model.so3 import rot_from_wxyz_batch
from rwlink.messages import MpcPlanMsg

from . import paths as p
from .columns import Out, Sampler, lanes, lanes_style, step_style, time_column
from .locomotion import stance_points


class PlanLog:
    """Args: out; scalar_dt / plan_dt: sampling periods [s]; plan_stale_s: clear the drawing
    this long after the last plan (0: never); stance_B: the nominal stance in the base frame
    (``None``: no force arrows); force_scale_m_per_n; event: the event log."""

    def __init__(self, out: Out, scalar_dt: float, plan_dt: float, plan_stale_s: float,
                 stance_B: np.ndarray | None, force_scale_m_per_n: float,
                 event: Callable[[float, str, str], None]) -> None:
        self.out = out
        self.plan_stale_s = plan_stale_s
        self.stance_B = stance_B
        self.force_scale = force_scale_m_per_n
        self.event = event
        self._sampler = Sampler(scalar_dt)
        self._sampler_3d = Sampler(plan_dt)
        self._series: list[MpcPlanMsg] = []
        self._drawings: list[MpcPlanMsg] = []
        self._ok: bool | None = None
        self._status: str | None = None
        self._latest_t = -math.inf  # t0 of the latest plan
        self._drawn = False  # a plan drawing is shown (not cleared)

    def on_plan(self, m: MpcPlanMsg) -> None:
        t = m.t0_s
        ok = m.status in p.PLAN_OK_STATUSES
        if ok != self._ok:  # solved <-> max_iter flips are routine: not events
            if self._ok is None:
                self.event(t, f"planner: first plan ({m.status})", "INFO" if ok else "WARN")
            else:
                self.event(t, f"planner: {self._status} -> {m.status} "
                              f"(solve {m.solve_ms:.1f} ms)", "INFO" if ok else "WARN")
            self._ok = ok
        self._status = m.status
        self._latest_t = t
        if self._sampler.take(t):
            self._series.append(m)
        if self._sampler_3d.take(t):
            self._drawings.append(m)

    def flush(self, latest_t: float) -> int:
        n = 0
        if self._series:
            n += self._flush_series(self._series)
            self._series = []
        if self._drawings:
            n += self._flush_drawings(self._drawings)
            self._drawings = []
        return n + self._clear_stale(latest_t)

    def _flush_series(self, ms: list[MpcPlanMsg]) -> int:
        send = self.out.series
        k = len(ms)
        t = time_column(np.fromiter((m.t0_s for m in ms), float, k))
        scal = np.array([(m.status in p.PLAN_OK_STATUSES, m.solve_ms, m.iterations) for m in ms],
                        dtype=np.float64)
        n = send(f"{p.TS_PLANNER}/status_ok", ("plan ok (1) / rejected (0)",), t, scal[:, 0:1],
                 lambda: step_style("plan ok (1) / rejected (0)"))
        n += send(f"{p.TS_PLANNER}/solve_ms", ("MPC solve [ms]",), t, scal[:, 1:2])
        n += send(f"{p.TS_PLANNER}/iterations", ("SQP iterations",), t, scal[:, 2:3])
        n += send(f"{p.CONTACT_SCHEDULE}/planned", (), t,
                  lanes(np.array([m.contact[:4] for m in ms])),  # the first node's
                  lanes_style("planned", p.CONTACT_PLAN_RGBA, 3.0))
        return n

    def _flush_drawings(self, ms: list[MpcPlanMsg]) -> int:
        """Each sampled plan's base and CoM line strips (one strip per time) and, with
        kinematics, its first node's contact forces from the nominal stance under the
        planned base; a rejected solve's (fallback) plan is drawn red."""
        plans = [from_message(m) for m in ms]
        k = len(plans)
        idx = [time_column(np.fromiter((q.t0_s for q in plans), float, k))]
        ones = np.ones(k, dtype=np.int64)
        ok = np.array([q.ok for q in plans])
        rec = self.out.rec
        for path, field_, rgba, radius in ((p.PLAN_BASE, "base_pos_W", p.PLAN_BASE_RGBA, 0.012),
                                           (p.PLAN_COM, "com_pos_W", p.PLAN_COM_RGBA, 0.008)):
            col = np.where(ok[:, None], np.array(rgba), np.array(p.PLAN_REJECTED_RGBA))
            rec.send_columns(path, indexes=idx, columns=rr.LineStrips3D.columns(
                strips=[getattr(q, field_) for q in plans], radii=np.full(k, radius),
                colors=col.astype(np.uint8)).partition(ones))
        n = 2 * k
        if self.stance_B is not None:
            pos = np.array([q.base_pos_W[0] for q in plans])
            R = rot_from_wxyz_batch(np.array([q.base_quat_xyzw[0] for q in plans])[:, [3, 0, 1, 2]])
            feet = stance_points(self.stance_B, pos, R)
            force = np.array([q.forces_W[0] for q in plans])  # (k, 4, 3)
            flags = np.array([q.contact[0] for q in plans], dtype=bool)
            col = np.where(flags[..., None], np.array(p.PLAN_FORCE_RGBA), np.array(p.IN_AIR_RGBA))
            rec.send_columns(p.PLAN_FORCES, indexes=idx, columns=rr.Arrows3D.columns(
                origins=feet.reshape(-1, 3), vectors=(force * self.force_scale).reshape(-1, 3),
                colors=col.reshape(-1, 4).astype(np.uint8)).partition(np.full(k, 4)))
            n += k
        self._drawn = True
        return n

    def _clear_stale(self, latest_t: float) -> int:
        """Once no plan came for ``plan_stale_s`` (planner stopped or silent), clear the
        drawing from then on."""
        t_clear = self._latest_t + self.plan_stale_s
        if not self._drawn or self.plan_stale_s <= 0 or latest_t < t_clear:
            return 0
        self.out.rec.send_columns(p.PLAN, indexes=[time_column([t_clear])],
                                  columns=rr.Clear.columns(is_recursive=[True]))
        self._drawn = False
        return 1
