"""In-process CAN path for tests: plant, the four buses' drive emulators and the drive
master exchanging real encoded frames, with no sockets and no processes.

The order per tick k is the lockstep order of the launched run: the drives take
COMMAND(k-1), sample at the tick and integrate over [k, k+1]; STATE(k) reports the tick
instant (the launched drives send it after integrating, with the same content);
the locomotion loop computes from the IMU sample of tick k and STATE(k) and sends
COMMAND(k); the plant steps with what the drives apply.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from actuator_emulator.bus_core import BusEmulator
from actuator_emulator.protocol.codec import BUS_NAMES, CanCodec
from controller.drive_master import DriveMaster
from robot_sim.plant import JointTargets, Plant

BRINGUP = 255


class InProcessDrives:
    def __init__(self, plant: Plant, rng: np.random.Generator) -> None:
        self.plant = plant
        codec = CanCodec()
        d = plant.desc
        # rng: one generator spawned per bus, or a sequence of four (one per bus, as the
        # launched drives node derives them: see benchmarks/step_up_replica.py).
        rngs = rng.spawn(4) if isinstance(rng, np.random.Generator) else list(rng)
        self.cores = {b: BusEmulator(b, codec, d.position_lower[4 * i:4 * i + 4],
                                     d.position_upper[4 * i:4 * i + 4], r, plant.cfg.tick_s)
                      for i, (b, r) in enumerate(zip(BUS_NAMES, rngs, strict=True))}
        self.master = DriveMaster(codec)
        self.frames = 0

    def _to_drives(self, counter: int, mode: str, q, dq, tau, kp, kd, t: float,
                   control: str | None = None) -> None:
        for b, core in self.cores.items():
            for m in self.master.command_frames(b, counter, mode, q, dq, tau, kp, kd, t, control):
                core.on_frame(m)
                self.frames += 1

    def _to_master(self, counter: int, t: float) -> None:
        for b, core in self.cores.items():
            for m in core.state_frames(counter, t):
                self.master.on_frame(b, m)
                self.frames += 1

    def bring_up(self) -> None:
        q = self.plant.truth().joint_pos_rad
        z = np.zeros(16)
        for i, core in enumerate(self.cores.values()):
            core.prepare(q[4 * i:4 * i + 4])
        for _ in range(20):
            self._to_drives(BRINGUP, "FREEZE", q, z, z, z, z, 0.0)
            for core in self.cores.values():
                core.apply_control_words_now()
            self._to_master(BRINGUP, 0.0)
            if self.master.all_operational():
                return
        raise RuntimeError("drives did not come up: " + ", ".join(self.master.not_operational()))

    def run(self, ticks: int, loop: Callable, on_tick: Callable | None = None) -> int:
        """``loop(k, t, sensing, q, dq, tau) -> (q_des, dq_des, tau_ff, kp, kd)``; returns
        the ticks run (fewer if ``on_tick(k, truth)`` returns True: stop)."""
        p = self.plant
        for k in range(ticks):
            t = k * p.cfg.tick_s
            truth = p.truth()
            for i, core in enumerate(self.cores.values()):
                j = slice(4 * i, 4 * i + 4)
                core.begin_tick(t, truth.joint_pos_rad[j], truth.joint_vel_radps[j],
                                (k - 1) & 0xFF)
            self._to_master(k & 0xFF, t)  # STATE(k), sampled at the tick
            outs = [core.finish_tick() for core in self.cores.values()]
            q, dq, tau = self.master.joint_state()
            cmd = loop(k, t, p.sense(), q, dq, tau)
            self._to_drives(k & 0xFF, "JOINT_PD", *cmd, t)
            p.step(JointTargets(*(np.concatenate([getattr(o, f) for o in outs])
                                  for f in ("q_des", "dq_des", "tau_ff", "kp", "kd"))))
            if on_tick is not None and on_tick(k, p.truth()):
                return k + 1
        return ticks
