"""The IMU (``SensorFrame`` or ``ImuSample``) and the joint rules (``JointCommand`` from the
controller, ``BusDriveOutput`` per drive bus) -> the IMU and command / drive series.

Each stream is sampled at ``scalar_hz`` (sim time); a command is stamped at its due tick.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from rwlink.messages import BusDriveOutput, ImuSample, JointCommand, SensorFrame

from . import paths as p
from .columns import Out, Sampler, time_column


class ActuationLog:
    """Args: out; tick_s: plant tick (commands carry ticks only); scalar_dt [s]."""

    def __init__(self, out: Out, tick_s: float, scalar_dt: float) -> None:
        self.out = out
        self.tick_s = tick_s
        self._dt = scalar_dt
        self._samplers: dict[str, Sampler] = {}
        self._imu: list[tuple[float, Sequence[float], Sequence[float]]] = []
        self._cmd: list[JointCommand] = []
        self._drive: dict[str, list[BusDriveOutput]] = {}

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

    def on_drive(self, m: BusDriveOutput) -> None:
        if self._take(f"drive_{m.bus}", m.due_tick * self.tick_s):
            self._drive.setdefault(m.bus, []).append(m)

    def flush(self) -> int:
        n = 0
        send = self.out.series
        if self._imu:
            t = time_column(np.fromiter((s[0] for s in self._imu), float, len(self._imu)))
            n += send(f"{p.TS_IMU}/accel", ("ax", "ay", "az"), t, np.array([s[1] for s in self._imu]))
            n += send(f"{p.TS_IMU}/gyro", ("gx", "gy", "gz"), t, np.array([s[2] for s in self._imu]))
            self._imu = []
        if self._cmd:
            c = self._cmd
            t = time_column(np.fromiter((m.due_tick for m in c), float, len(c)) * self.tick_s)
            arrs = _rule_arrays(c)
            for i, leg in enumerate(p.LEGS):
                n += self._send_rule(f"{p.TS_COMMAND}/{leg}", t, arrs, slice(4 * i, 4 * i + 4))
            self._cmd = []
        for bus, msgs in self._drive.items():
            if msgs:
                t = time_column(np.fromiter((m.due_tick for m in msgs), float, len(msgs))
                                * self.tick_s)
                n += self._send_rule(f"{p.TS_DRIVES}/{bus}", t, _rule_arrays(msgs), slice(0, 4))
                self._drive[bus] = []
        return n

    def _send_rule(self, root: str, t: rr.TimeColumn, arrs: tuple[np.ndarray, ...], j: slice) -> int:
        send = self.out.series
        q_des, dq_des, tau_ff, kp, kd = (a[:, j] for a in arrs)
        n = send(f"{root}/q_des", p.LEG_JOINTS3, t, q_des[:, :3])
        n += send(f"{root}/wheel_speed_des", ("wheel speed des",), t, dq_des[:, 3:4])
        n += send(f"{root}/tau_ff", p.LEG_JOINTS4, t, tau_ff)
        n += send(f"{root}/kp", p.LEG_JOINTS4, t, kp)
        n += send(f"{root}/kd", p.LEG_JOINTS4, t, kd)
        return n


def _rule_arrays(msgs: list) -> tuple[np.ndarray, ...]:
    return (np.array([m.q_des_rad for m in msgs]), np.array([m.dq_des_radps for m in msgs]),
            np.array([m.tau_ff_nm for m in msgs]), np.array([m.kp_nm_per_rad for m in msgs]),
            np.array([m.kd_nms_per_rad for m in msgs]))
