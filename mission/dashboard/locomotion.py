"""The locomotion loop's own view (``LocomotionState``, ~100 Hz, only from the WBC) -> the
command / reference / estimate series, the WBC's status, the estimated contact lanes and,
in 3D, the estimated base, its path, contact forces and terrain normal.

Series at ``scalar_hz``, 3D at ``pose_hz`` (sim time). Estimator errors pair each sampled
state with the ground truth of the same tick (either may arrive first; a pair whose truth
never comes, e.g. with 50 Hz ``truth/preview``, is skipped).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import rerun as rr

from robot_model.so3 import rot_from_wxyz_batch
from rwlink.messages import LocomotionState, TruthState

from . import paths as p
from .columns import Out, Sampler, Trail, heading_frame, lanes, lanes_style, role, step_style, time_column


class LocomotionLog:
    """Args: out; scalar_dt / pose_dt: sampling periods [s]; flush_s: the batch length (how
    long a state waits for its tick's truth); stance_B: the nominal stance's contact points
    in the base frame (4, 3) [m], where estimated forces are drawn from (``None``: no force
    arrows); force_scale_m_per_n, normal_length_m: drawn lengths; event: the event log."""

    def __init__(self, out: Out, scalar_dt: float, pose_dt: float, flush_s: float,
                 stance_B: np.ndarray | None, force_scale_m_per_n: float,
                 normal_length_m: float, event: Callable[[float, str, str], None],
                 trail_dt: float = 0.1) -> None:
        self.out = out
        self.flush_s = flush_s
        self.stance_B = stance_B
        self.force_scale = force_scale_m_per_n
        self.normal_length_m = normal_length_m
        self.event = event
        self._sampler = Sampler(scalar_dt)
        self._pose_sampler = Sampler(pose_dt)
        self._series: list[LocomotionState] = []
        self._poses: list[LocomotionState] = []
        self.err_pending: list[LocomotionState] = []
        self._truth_by_tick: dict[int, TruthState] = {}
        self._latest_truth_tick = -1
        self._mode: str | None = None
        self._styled = False
        self.trail = Trail(p.PATH_ESTIMATE, p.ESTIMATE_RGBA, 0.008, trail_dt)

    def on_truth(self, m: TruthState) -> None:
        self._truth_by_tick[m.tick] = m
        if m.tick > self._latest_truth_tick:
            self._latest_truth_tick = m.tick

    def on_locomotion(self, m: LocomotionState) -> None:
        t = m.sim_time_s
        if m.mode != self._mode:
            level = "WARN" if m.mode == "fallback" else "INFO"
            self.event(t, f"controller mode: {self._mode or '-'} -> {m.mode} "
                          f"(qp failures {m.qp_failures})", level)
            self._mode = m.mode
        if self._sampler.take(t):
            self._series.append(m)
        if self._pose_sampler.take(t):
            self._poses.append(m)
        self.trail.add(t, m.est_pos_m)

    def flush(self, latest_t: float) -> int:
        n = 0
        if self._series:
            n += self._flush_series(self._series)
            self.err_pending += self._series
            self._series = []
        if self.err_pending:
            n += self._flush_estimator_error(latest_t)
        self._prune_truth_by_tick(latest_t)
        if self._poses:
            n += self._flush_poses(self._poses)
            self._poses = []
        return n + self.trail.flush(self.out.rec)

    def _flush_series(self, ms: list[LocomotionState]) -> int:
        send = self.out.series
        k = len(ms)
        R = rot_from_wxyz_batch(np.array([m.est_quat_wxyz for m in ms]))
        omega_b = np.array([m.est_angvel_radps for m in ms])
        v_h = heading_frame(R, np.array([m.est_linvel_mps for m in ms]))
        ref_fwd = heading_frame(R, np.array([m.ref_linvel_mps for m in ms]))[:, 0]
        t = time_column(np.fromiter((m.sim_time_s for m in ms), float, k))
        scal = np.array([(m.cmd_forward_mps, m.cmd_yaw_rate_radps, m.ref_yaw_rate_radps,
                          m.solve_ms, m.qp_failures, p.MODE_CODE.get(m.mode, -1)) for m in ms],
                        dtype=np.float64)
        n = send(p.BASE_VELOCITY_CMD, ("command",), t, scal[:, 0:1], role("command", "command"))
        n += send(p.BASE_VELOCITY_REF, ("reference",), t, ref_fwd[:, None],
                  role("reference", "reference"))
        n += send(p.BASE_VELOCITY_EST, ("estimate",), t, v_h[:, :1], role("estimate", "estimate"))
        n += send(p.BASE_YAW_RATE_CMD, ("command",), t, scal[:, 1:2], role("command", "command"))
        n += send(p.BASE_YAW_RATE_REF, ("reference",), t, scal[:, 2:3],
                  role("reference", "reference"))
        n += send(p.BASE_YAW_RATE_EST, ("estimate",), t,
                  np.einsum("nj,nj->n", R[:, 2, :], omega_b)[:, None], role("estimate", "estimate"))
        n += send(f"{p.TS_LOCO}/solve_ms", ("WBC solve [ms]",), t, scal[:, 3:4])
        n += send(f"{p.TS_LOCO}/qp_failures", ("QP failures",), t, scal[:, 4:5])
        n += send(f"{p.TS_LOCO}/mode", ("mode",), t, scal[:, 5:6], lambda: step_style("mode"))
        n += send(f"{p.CONTACT_SCHEDULE}/estimated", (), t,
                  lanes(np.array([m.contact for m in ms])),
                  lanes_style("estimated", p.CONTACT_EST_RGBA, 1.5))
        return n

    def _flush_estimator_error(self, latest_t: float) -> int:
        """|est - truth| of position and velocity for the pending samples whose truth (same
        tick) has arrived; those newer than the latest truth wait for the next flush."""
        by_tick = self._truth_by_tick
        pairs = [(m, by_tick[m.tick]) for m in self.err_pending if m.tick in by_tick]
        stale = latest_t - 2.0 * self.flush_s  # no truth at all: don't pile up
        self.err_pending = [m for m in self.err_pending
                            if m.tick not in by_tick and m.tick > self._latest_truth_tick
                            and m.sim_time_s >= stale]
        if not pairs:
            return 0
        k = len(pairs)
        t = time_column(np.fromiter((m.sim_time_s for m, _ in pairs), float, k))
        dp = np.array([np.subtract(m.est_pos_m, g.base_pos_m) for m, g in pairs])
        dv = np.array([np.subtract(m.est_linvel_mps, g.base_linvel_mps) for m, g in pairs])
        n = self.out.series(f"{p.TS_LOCO}/estimator_error/position", ("position [m]",),
                            t, np.linalg.norm(dp, axis=1)[:, None])
        n += self.out.series(f"{p.TS_LOCO}/estimator_error/velocity", ("velocity [m/s]",), t,
                             np.linalg.norm(dv, axis=1)[:, None])
        return n

    def _prune_truth_by_tick(self, latest_t: float) -> None:
        """Keep one batch of truth history: a LocomotionState up to ``flush_s`` late (or
        still waiting) still finds its truth."""
        if not self._truth_by_tick:
            return
        horizon = latest_t - self.flush_s - 1e-9
        oldest = min((m.tick for m in self.err_pending), default=None)
        self._truth_by_tick = {k: m for k, m in self._truth_by_tick.items()
                               if m.sim_time_s >= horizon or (oldest is not None and k >= oldest)}

    def _flush_poses(self, ms: list[LocomotionState]) -> int:
        rec = self.out.rec
        if not self._styled:
            rec.log(p.BASE_ESTIMATE, rr.TransformAxes3D(0.2), static=True)
            rec.log(p.BASE_ESTIMATE, rr.Boxes3D(half_sizes=[p.BASE_BOX_HALF_M],
                                                colors=[p.ESTIMATE_RGBA], radii=0.004,
                                                fill_mode="MajorWireframe"), static=True)
            rec.log(p.TERRAIN_NORMAL_EST, rr.Arrows3D.from_fields(colors=[p.NORMAL_RGBA]),
                    static=True)
            self._styled = True
        k = len(ms)
        idx = [time_column(np.fromiter((m.sim_time_s for m in ms), float, k))]
        pos = np.array([m.est_pos_m for m in ms])
        quat = np.array([m.est_quat_wxyz for m in ms])
        quat /= np.linalg.norm(quat, axis=1, keepdims=True)
        rec.send_columns(p.BASE_ESTIMATE, indexes=idx, columns=rr.Transform3D.columns(
            translation=pos, quaternion=quat[:, [1, 2, 3, 0]]))
        n = k
        normal = np.array([m.terrain_normal for m in ms])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        if self.stance_B is not None:
            feet = stance_points(self.stance_B, pos, rot_from_wxyz_batch(quat))  # (k, 4, 3)
            force = np.array([m.contact_force_n for m in ms]).reshape(k, 4, 3)
            flags = np.array([m.contact for m in ms], dtype=bool)
            col = np.where(flags[..., None], np.array(p.FORCE_RGBA), np.array(p.IN_AIR_RGBA))
            rec.send_columns(p.CONTACT_FORCES_EST, indexes=idx, columns=rr.Arrows3D.columns(
                origins=feet.reshape(-1, 3), vectors=(force * self.force_scale).reshape(-1, 3),
                colors=col.reshape(-1, 4).astype(np.uint8)).partition(np.full(k, 4)))
            ground = feet.mean(axis=1)
            n += k
        else:  # no kinematics: the normal starts at the base
            ground = pos
        rec.send_columns(p.TERRAIN_NORMAL_EST, indexes=idx, columns=rr.Arrows3D.columns(
            origins=ground, vectors=normal * self.normal_length_m))
        return n + k


def stance_points(stance_B: np.ndarray, pos: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The nominal stance's contact points (k, 4, 3) in W under base poses ``pos`` (k, 3)
    [m], ``R`` (k, 3, 3): where forces without contact points are drawn from."""
    return pos[:, None, :] + np.einsum("nij,lj->nli", R, stance_B)
