"""The IMU (``SensorFrame`` or ``ImuSample``) and the joint rules (``JointCommand``: the
controller's command, or the drives' 16-joint output through CAN) -> the IMU and
command / drive series (per leg, which is per CAN bus).

Each stream is sampled at ``scalar_hz`` (sim time); a command is stamped at its due tick.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from rwlink.messages import ImuSample, JointCommand, SensorFrame

from . import paths as p
from .columns import Out, Sampler, coloured, time_column


class ActuationLog:
    """Args: out; tick_s: plant tick (commands carry ticks only); scalar_dt [s]."""

    def __init__(self, out: Out, tick_s: float, scalar_dt: float) -> None:
        self.out = out
        self.tick_s = tick_s
        self._dt = scalar_dt
        self._samplers: dict[str, Sampler] = {}
        self._imu: list[tuple[float, Sequence[float], Sequence[float]]] = []
        self._cmd: list[JointCommand] = []
        self._drive: list[JointCommand] = []

    def _take(self, stream: str, t: float) -> bool:
        s = self._samplers.get(stream)
        if s is None:
            s = self._samplers[stream] = Sampler(self._dt)
        return s.take(t)

    def on_sensors(self, m: SensorFrame) -> None:
        if self._take("imu", m.sim_time_s):
            self._imu.append((m.sim_time_s, m.imu_accel_mps2, m.imu_gyro_radps))

    def on_imu(self, m: ImuSample) -> None:
        if self._take("imu", m.sim_time_s):
            self._imu.append((m.sim_time_s, m.accel_mps2, m.gyro_radps))

    def on_command(self, m: JointCommand) -> None:
        if self._take("command", m.due_tick * self.tick_s):
            self._cmd.append(m)

    def on_drive_output(self, m: JointCommand) -> None:
        """The drives' output (16 joints, the rule each drive applies)."""
        if self._take("drives", m.due_tick * self.tick_s):
            self._drive.append(m)

    def flush(self) -> int:
        n = 0
        send = self.out.series
        if self._imu:
            t = time_column(np.fromiter((s[0] for s in self._imu), float, len(self._imu)))
            for name, i, names in (("accel", 1, ("ax", "ay", "az")), ("gyro", 2, ("gx", "gy", "gz"))):
                n += send(f"{p.TS_IMU}/{name}", names, t, np.array([s[i] for s in self._imu]),
                          coloured(names, p.XYZ_RGBA))
            self._imu = []
        for root, msgs in ((p.TS_COMMAND, self._cmd), (p.TS_DRIVES, self._drive)):
            if not msgs:
                continue
            t = time_column(np.fromiter((m.due_tick for m in msgs), float, len(msgs)) * self.tick_s)
            arrs = _rule_arrays(msgs)
            for i, leg in enumerate(p.LEGS):
                n += self._send_rule(f"{root}/{leg}", t, arrs, slice(4 * i, 4 * i + 4))
        self._cmd, self._drive = [], []
        return n

    def _send_rule(self, root: str, t: rr.TimeColumn, arrs: tuple[np.ndarray, ...], j: slice) -> int:
        send = self.out.series
        q_des, dq_des, tau_ff, kp, kd = (a[:, j] for a in arrs)
        des = [f"{n} des" for n in p.LEG_JOINTS3]
        n = send(f"{root}/q_des", des, t, q_des[:, :3], coloured(des, p.JOINT_DES_RGBA, 1.0))
        n += send(f"{root}/wheel_speed_des", ("wheel speed des",), t, dq_des[:, 3:4],
                  coloured(("wheel speed des",), p.JOINT_DES_RGBA[3:], 1.0))
        for name, v in (("tau_ff", tau_ff), ("kp", kp), ("kd", kd)):
            n += send(f"{root}/{name}", p.LEG_JOINTS4, t, v, coloured(p.LEG_JOINTS4, p.JOINT_RGBA))
        return n


def _rule_arrays(msgs: list) -> tuple[np.ndarray, ...]:
    return (np.array([m.q_des_rad for m in msgs]), np.array([m.dq_des_radps for m in msgs]),
            np.array([m.tau_ff_nm for m in msgs]), np.array([m.kp_nm_per_rad for m in msgs]),
            np.array([m.kd_nms_per_rad for m in msgs]))
