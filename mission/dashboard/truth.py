"""Ground truth (``TruthState``) -> the base and leg series, the true contact lanes, the gait
diagram, and in 3D the posed robot, its wheel contacts, rolling directions and path.

Series are sampled at ``scalar_hz``, the 3D poses at ``pose_hz``, the path at
``trail_hz`` (sim time); the gait diagram takes every transition of every message.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import rerun as rr

from robot_model.so3 import quat_xyzw_from_rot_batch, rot_from_wxyz_batch
from robot_sim.terrain import Element, height_at
from rwlink.messages import TruthState

from . import paths as p
from .columns import (
    Out,
    Sampler,
    States,
    Trail,
    coloured,
    heading_frame,
    lanes,
    lanes_style,
    role,
    time_column,
)
from .robot_meshes import RobotPoser


class TruthLog:
    """Args: out; scalar_dt / pose_dt: sampling periods [s] (0: every message); poser: FK
    (``None``: no robot poses, contacts or rolling arrows); terrain: for the base height
    above ground; arrow_horizon_s: a rolling arrow is as long as the wheel rolls in this
    time (clipped to 0.05..1 m)."""

    def __init__(self, out: Out, scalar_dt: float, pose_dt: float, poser: RobotPoser | None,
                 terrain: Iterable[Element] = (), arrow_horizon_s: float = 0.5,
                 trail_dt: float = 0.1) -> None:
        self.out = out
        self.poser = poser
        self.terrain = tuple(terrain)
        self.arrow_horizon_s = arrow_horizon_s
        self._sampler = Sampler(scalar_dt)
        self._pose_sampler = Sampler(pose_dt)
        self._series: list[TruthState] = []
        self._poses: list[TruthState] = []
        self.gait = [States(f"{p.GAIT}/{leg}") for leg in p.LEGS]
        self._last_contact: tuple[bool, ...] | None = None
        self.trail = Trail(p.PATH_TRUTH, p.PATH_TRUTH_RGBA, 0.01, trail_dt)

    def start(self) -> None:
        rec = self.out.rec
        rec.log(p.BASE_TRUTH, rr.TransformAxes3D(0.3), static=True)
        h = p.FOLLOW_DISTANCE_M / 1.5 / np.sqrt(3.0)  # the corners of a cube of that sphere
        rec.log(p.FOLLOW, rr.Points3D([[-h, -h, -h], [h, h, h]], radii=[1e-4, 1e-4],
                                      colors=[(0, 0, 0, 0), (0, 0, 0, 0)]), static=True)
        for g in self.gait:
            rec.log(g.path, rr.StateConfiguration(values=["stance", "swing"],
                                                  labels=["stance", "swing"],
                                                  colors=[p.STANCE_RGBA, p.SWING_RGBA]),
                    static=True)

    def on_truth(self, m: TruthState) -> None:
        t = m.sim_time_s
        wc = tuple(m.wheel_contact)
        if wc != self._last_contact:
            for i, g in enumerate(self.gait):
                g.set(t, "stance" if wc[i] else "swing")
            self._last_contact = wc
        if self._sampler.take(t):
            self._series.append(m)
        if self.poser is not None and self._pose_sampler.take(t):
            self._poses.append(m)
        self.trail.add(t, m.base_pos_m)

    def flush(self) -> int:
        n = 0
        if self._series:
            n += self._flush_series(self._series)
            self._series = []
        if self._poses:
            n += self._flush_poses(self._poses)
            self._poses = []
        for g in self.gait:
            n += g.flush(self.out.rec)
        return n + self.trail.flush(self.out.rec)

    def _flush_series(self, ms: list[TruthState]) -> int:
        send = self.out.series
        k = len(ms)
        pos = np.array([m.base_pos_m for m in ms])
        vel = np.array([m.base_linvel_mps for m in ms])
        omega_b = np.array([m.base_angvel_radps for m in ms])
        q = np.array([m.joint_pos_rad for m in ms])
        dq = np.array([m.joint_vel_radps for m in ms])
        tau = np.array([m.joint_tau_nm for m in ms])
        R = rot_from_wxyz_batch(np.array([m.base_quat_wxyz for m in ms]))
        yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
        pitch = np.arcsin(np.clip(-R[:, 2, 0], -1.0, 1.0))
        roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
        yaw_rate = np.einsum("nj,nj->n", R[:, 2, :], omega_b)  # (R @ w_B)_z
        if self.terrain:
            ground = np.array([height_at(self.terrain, x, y) for x, y in pos[:, :2]])
            ground[~np.isfinite(ground)] = 0.0
        else:
            ground = np.zeros(k)
        b = p.TS_BASE
        xyz, rpy, joints = p.XYZ_RGBA, p.XYZ_RGBA, p.JOINT_RGBA
        t = time_column(np.fromiter((m.sim_time_s for m in ms), float, k))
        v_h = heading_frame(R, vel)
        n = send(f"{b}/velocity/truth", ("vx (heading)", "vy (heading)", "vz"), t, v_h,
                 coloured(("vx (heading)", "vy (heading)", "vz"), xyz))
        n += send(p.BASE_FORWARD_TRUTH, ("truth",), t, v_h[:, :1], role("truth", "truth"))
        n += send(f"{b}/yaw_rate/truth", ("truth",), t, yaw_rate[:, None], role("truth", "truth"))
        n += send(f"{b}/height/truth", ("height above terrain",), t, (pos[:, 2] - ground)[:, None],
                  role("height above terrain", "truth"))
        n += send(f"{b}/attitude", ("roll", "pitch", "yaw"), t,
                  np.degrees(np.stack([roll, pitch, yaw], -1)), coloured(("roll", "pitch", "yaw"), rpy))
        n += send(f"{b}/position", ("x", "y", "z"), t, pos, coloured(("x", "y", "z"), xyz))
        names = ("wx (base)", "wy (base)", "wz (base)")
        n += send(f"{b}/angular_velocity", names, t, omega_b, coloured(names, xyz))
        n += send(f"{p.CONTACT_SCHEDULE}/truth", (), t,
                  lanes(np.array([m.wheel_contact for m in ms])),
                  lanes_style("truth", p.CONTACT_TRUTH_RGBA, 6.0))
        for i, leg in enumerate(p.LEGS):
            j = 4 * i
            n += send(f"{p.TS_LEGS}/{leg}/q", p.LEG_JOINTS3, t, q[:, j:j + 3],
                      coloured(p.LEG_JOINTS3, joints, 2.0))
            n += send(f"{p.TS_LEGS}/{leg}/tau", p.LEG_JOINTS4, t, tau[:, j:j + 4],
                      coloured(p.LEG_JOINTS4, joints))
            n += send(f"{p.TS_LEGS}/{leg}/wheel_speed", ("wheel speed",), t, dq[:, j + 3:j + 4],
                      coloured(("wheel speed",), joints[3:], 2.0))
        return n

    def _flush_poses(self, ms: list[TruthState]) -> int:
        poser = self.poser
        k = len(ms)
        nb = len(poser.bodies)
        T = np.empty((k, nb, 3))
        Rb = np.empty((k, nb, 3, 3))
        axes = np.empty((k, 4, 3))
        contacts = np.empty((k, 4, 3))
        for s, m in enumerate(ms):
            T[s], Rb[s] = poser.poses(m.base_pos_m, m.base_quat_wxyz, m.joint_pos_rad)
            _, axes[s], contacts[s] = poser.wheels()
        Q = quat_xyzw_from_rot_batch(Rb)
        idx = [time_column(np.fromiter((m.sim_time_s for m in ms), float, k))]
        rec = self.out.rec
        for b, body in enumerate(poser.bodies):
            rec.send_columns(f"{p.ROBOT}/{body}", indexes=idx,
                             columns=rr.Transform3D.columns(translation=T[:, b], quaternion=Q[:, b]))
        quat = np.array([m.base_quat_wxyz for m in ms])
        base = np.array([m.base_pos_m for m in ms])
        rec.send_columns(p.BASE_TRUTH, indexes=idx, columns=rr.Transform3D.columns(
            translation=base, quaternion=quat[:, [1, 2, 3, 0]]))
        rec.send_columns(p.FOLLOW, indexes=idx, columns=rr.Transform3D.columns(translation=base))
        flags = np.array([m.wheel_contact for m in ms], dtype=bool)
        rec.send_columns(p.CONTACTS, indexes=idx, columns=rr.Points3D.columns(
            positions=contacts[flags].reshape(-1, 3), radii=np.full(int(flags.sum()), 0.025),
            colors=np.tile(p.IN_CONTACT_RGBA, (int(flags.sum()), 1))).partition(flags.sum(1)))
        # rolling direction: the wheel centre's velocity for a positive wheel rate is
        # omega r (a x n), n the ground normal (flat ground assumed: z)
        d = np.cross(axes, np.array([0.0, 0.0, 1.0]))
        d /= np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
        speed = np.array([m.joint_vel_radps[3::4] for m in ms]) * poser.desc.wheel.radius_m
        length = np.clip(np.abs(speed) * self.arrow_horizon_s, 0.05, 1.0)
        vec = d * (np.where(speed < 0.0, -1.0, 1.0) * length)[..., None]
        col = np.where(flags[..., None], np.array(p.IN_CONTACT_RGBA), np.array(p.IN_AIR_RGBA))
        rec.send_columns(p.WHEEL_DIRECTIONS, indexes=idx, columns=rr.Arrows3D.columns(
            origins=contacts.reshape(-1, 3), vectors=vec.reshape(-1, 3),
            colors=col.reshape(-1, 4).astype(np.uint8)).partition(np.full(k, 4)))
        return k * (nb + 3)
