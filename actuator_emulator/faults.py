"""Drive faults, inside the drive emulators' model and firmware.

:class:`DriveFaults` holds a run's ``drive.*`` faults (the others are ignored) and acts
on the drives of the buses it is given, tick by tick at sim time:

* ``encoder_offset`` / ``encoder_stuck`` / ``encoder_noise``: the joint encoder's reading
  (what STATE reports), through a wrapper of the bus's encoder model;
* ``torque_loss``: the motor's output scaled (what the drive applies to the joint);
* ``locked_joint``: the joint held where it was at the injection, stiffly;
* ``over_temperature``: the winding heated; the firmware's thermal supervision derates
  and faults OVER_TEMPERATURE by itself;
* ``fault_state``: the firmware latched in FAULT (or reset to disabled): its safe
  reaction acts, and STATE reports the state;

Each fault draws from its own generator (run seed and place in the list).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from actuator_emulator.drives import DriveCouplingOutput, DriveState, ErrorCode
from faults.spec import FaultSpec, seed_sequence
from robot_model.params import JOINT_NAMES

#: Stiffness [Nm/rad] and damping [Nm s/rad] of a jammed gear train.
LOCK_KP, LOCK_KD = 3000.0, 60.0


@dataclass
class _Fault:
    spec: FaultSpec
    index: int
    joint: int
    rng: np.random.Generator
    injected_at_s: float | None = None
    hold: float | None = None


class _FaultyEncoders:
    """A bus's encoder model with the encoder faults of its joints applied."""

    def __init__(self, inner, faults: DriveFaults, j0: int) -> None:  # noqa: ANN001
        self.inner, self.faults, self.j0 = inner, faults, j0

    def measure_floats(self, q, dq):  # noqa: ANN001, ANN201
        q_m, dq_m = self.inner.measure_floats(q, dq)
        return self.faults.encoders(self.j0, list(q_m), list(dq_m))

    def __getattr__(self, name: str):  # noqa: ANN204
        return getattr(self.inner, name)


#: The drive types this module injects.
INJECTED = ("drive.encoder_offset", "drive.encoder_stuck", "drive.encoder_noise",
            "drive.torque_loss", "drive.locked_joint", "drive.over_temperature",
            "drive.fault_state")


class DriveFaults:
    def __init__(self, specs: Sequence[FaultSpec], run_seed: int) -> None:
        self.faults = [_Fault(s, i, JOINT_NAMES.index(str(s.target)),
                              np.random.default_rng(seed_sequence(run_seed, i)))
                       for i, s in enumerate(specs) if s.type.startswith("drive.")]
        self.t_s = 0.0
        self._last_q: dict[int, float] = {}

    @property
    def empty(self) -> bool:
        return not self.faults

    def attach(self, cores: Sequence) -> None:  # noqa: ANN001 - BusEmulator
        """Wrap the encoders of the buses (in BUS_NAMES order) whose joints have faults."""
        for i, core in enumerate(cores):
            if any(f.joint // 4 == i for f in self.faults):
                core.encoders = _FaultyEncoders(core.encoders, self, 4 * i)

    def _active(self, f: _Fault) -> bool:
        on = f.spec.active(self.t_s)
        if on and f.injected_at_s is None:
            f.injected_at_s = self.t_s
        return on

    def encoders(self, j0: int, q: list[float], dq: list[float]) -> tuple[list, list]:
        for f in self.faults:
            i = f.joint - j0
            if not 0 <= i < len(q) or not f.spec.type.startswith("drive.encoder_"):
                continue
            if not self._active(f):
                f.hold = None
                continue
            kind = f.spec.type[6:]
            if kind == "encoder_offset":
                q[i] += float(f.spec.param("offset_rad"))
            elif kind == "encoder_noise":
                q[i] += float(f.spec.param("std_rad")) * float(f.rng.standard_normal())
            elif kind == "encoder_stuck":
                if f.hold is None:
                    f.hold = q[i]
                q[i], dq[i] = f.hold, 0.0
        return q, dq

    def begin_tick(self, t_s: float, cores: Sequence, q: np.ndarray) -> None:  # noqa: ANN001
        """At the tick instant, before the drives sample: firmware faults. ``q`` (16,)
        the joints' true positions."""
        self.t_s = t_s
        for f in self.faults:
            kind = f.spec.type[6:]
            if kind not in ("over_temperature", "fault_state"):
                continue
            core = cores[f.joint // 4]
            i = f.joint % 4
            bank, k = (core.wheel, 0) if i == 3 else (core.sea, i)
            if bank is None or not self._active(f):
                continue
            fw = bank.fw
            if kind == "over_temperature":
                fw.temperature_c[k] += float(f.spec.param("heat_c_per_s")) * core.tick_s
            elif kind == "fault_state" and f.hold is None:
                f.hold = 1.0
                if f.spec.param("kind") == "fault":
                    fw.state[k] = int(DriveState.FAULT)
                    fw.errors[k] |= int(ErrorCode.BUS_ERROR)
                    fw.fault_time_s[k] = t_s
                else:
                    fw.state[k] = int(DriveState.DISABLED)

    def output(self, out: DriveCouplingOutput, q: np.ndarray) -> DriveCouplingOutput:
        """What the drives apply (16 joints) with the output faults: torque loss, lock."""
        if not any(f.spec.type in ("drive.torque_loss", "drive.locked_joint")
                   for f in self.faults):
            return out
        a = {k: getattr(out, k).copy() for k in ("q_des", "dq_des", "tau_ff", "kp", "kd")}
        for f in self.faults:
            j = f.joint
            if f.spec.type == "drive.torque_loss" and self._active(f):
                s = float(f.spec.param("scale"))
                for k in ("tau_ff", "kp", "kd"):
                    a[k][j] *= s
            elif f.spec.type == "drive.locked_joint" and self._active(f):
                if f.hold is None:
                    f.hold = float(q[j])
                a["q_des"][j], a["dq_des"][j], a["tau_ff"][j] = f.hold, 0.0, 0.0
                a["kp"][j], a["kd"][j] = LOCK_KP, LOCK_KD
        return DriveCouplingOutput(**a)

    def injections(self) -> dict[int, float]:
        return {f.index: f.injected_at_s for f in self.faults if f.injected_at_s is not None}
