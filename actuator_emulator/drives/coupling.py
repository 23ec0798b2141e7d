"""Drive <-> plant exchange records and the per-tick driver common to all drive banks.

Exchange (every tick, 2.5 ms): the plant sends the joint position/velocity (q_k, dq_k)
at tick k; the drive integrates its own state over the next tick at its substep rate
against ``q(t) = q_k + dq_k (t - t_k)`` and returns what it applies over that tick.

SEA joints return an *impedance*, not a torque: "the spring's motor end sits at
theta_out moving at dtheta_out, with stiffness k and damping d". Mapped onto the plant's
rule ``tau = tau_ff + kp (q_des - q) + kd (dq_des - dq)`` (held over the tick, evaluated
against the plant's own q at every 0.5 ms substep) as ``kp = k``, ``kd = d``,
``tau_ff = 0``, ``dq_des = mean dtheta over the tick`` and ``q_des = mean spring
deflection (theta - q_extrapolated) over the drive substeps + the extrapolated q at the
mean of the plant's sample times`` -- i.e. the tick-mean motor position, corrected for
the plant sampling q at the *start* of each 0.5 ms substep. Why: with this anchor the
spring gives the link exactly the impulse (to the accuracy of the q extrapolation) that
the drive's spring gave the motor side, so the two integrators agree on the momentum
exchanged, and the spring is evaluated where it physically is: against the plant's
current q, so its stiffness acts within the tick (a plain tick-mean theta leaves a bias
k dq h_p / 2, 7.5 Nm at 10 rad/s, that accelerates a fast joint past the speed limit). A
torque held over the tick (the naive alternative, :meth:`DriveCouplingOutput.as_torque`)
ignores the spring's reaction to the link motion within the tick and pumps energy into
spring-link oscillations (see tests/test_drive_coupling.py).

Wheel joints (no spring) return ``tau_ff`` = mean output torque over the tick, kp = kd = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from actuator_emulator.drives.firmware import (
    _NEXT64,
    ControlWord,
    DriveState,
    ErrorCode,
    Firmware,
    Mode,
    as_list,
    fw_control,
    fw_reaction,
    fw_supervise,
)
from actuator_emulator.drives.kernels import setpoint_law, take_commands
from actuator_emulator.drives.params import FirmwareParams
from rwlink.errors import ConfigError


@dataclass(frozen=True)
class DriveCommand:
    """Joint-level command of n drives, all (n,).

    mode: :class:`Mode` values; tau_ff Nm (TORQUE: the torque setpoint); q_des rad;
    dq_des rad/s; kp Nm/rad; kd Nm s/rad; valid: a fresh command arrived this tick
    (feeds the watchdog). Where not valid, the drive keeps its last valid command.
    """

    mode: np.ndarray
    tau_ff: np.ndarray
    q_des: np.ndarray
    dq_des: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    valid: np.ndarray

    @staticmethod
    def make(n: int, mode: Mode | np.ndarray = Mode.FREEZE, tau_ff=0.0, q_des=0.0, dq_des=0.0,
             kp=0.0, kd=0.0, valid=True) -> DriveCommand:
        """Broadcast scalars or arrays to (n,)."""
        def f(x, dt=float):
            a = np.asarray(x, dtype=dt)
            if a.shape == (n,):
                return a.copy()
            if a.ndim == 0:
                return np.full(n, a, dtype=dt)
            return np.broadcast_to(a, (n,)).copy()
        return DriveCommand(f(mode, np.int64), f(tau_ff), f(q_des), f(dq_des), f(kp), f(kd),
                            f(valid, bool))

    @staticmethod
    def none(n: int) -> DriveCommand:
        """No command this tick (the watchdog runs)."""
        return DriveCommand.make(n, valid=False)


@dataclass(frozen=True)
class DriveCouplingOutput:
    """What n drives apply over the next tick, in the plant's joint-level form, all (n,):
    tau = tau_ff + kp (q_des - q) + kd (dq_des - dq); units Nm, rad, rad/s, Nm/rad, Nm s/rad."""

    q_des: np.ndarray
    dq_des: np.ndarray
    tau_ff: np.ndarray
    kp: np.ndarray
    kd: np.ndarray

    def torque(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """The plant's rule at joint state (q, dq), Nm (n,)."""
        return self.tau_ff + self.kp * (self.q_des - q) + self.kd * (self.dq_des - dq)

    def as_torque(self, q: np.ndarray, dq: np.ndarray) -> DriveCouplingOutput:
        """The naive exchange: the torque at (q, dq) held constant over the tick."""
        z = np.zeros_like(self.tau_ff)
        return DriveCouplingOutput(z, z.copy(), self.torque(q, dq), z.copy(), z.copy())

    def to_targets(self):
        """As :class:`robot_sim.plant.JointTargets` (needs n == 16)."""
        from robot_sim.plant import JointTargets
        return JointTargets(self.q_des.copy(), self.dq_des.copy(), self.tau_ff.copy(),
                            self.kp.copy(), self.kd.copy())

    @staticmethod
    def scatter(n: int, parts: list[tuple[np.ndarray, DriveCouplingOutput]]) -> DriveCouplingOutput:
        """Assemble (index array, part) pairs into one n-joint output."""
        arrs = {k: np.zeros(n) for k in ("q_des", "dq_des", "tau_ff", "kp", "kd")}
        for idx, part in parts:
            for k, a in arrs.items():
                a[idx] = getattr(part, k)
        return DriveCouplingOutput(**arrs)


@dataclass(frozen=True)
class DriveStatus:
    """Per-drive status after a tick, all (n,): state (DriveState), errors (ErrorCode bits),
    refused: the control word of this tick was refused, joint_torque_nm: measured joint
    torque at the tick end, current_a: motor current at the tick end, temperature_c."""

    state: np.ndarray
    errors: np.ndarray
    refused: np.ndarray
    joint_torque_nm: np.ndarray
    current_a: np.ndarray
    temperature_c: np.ndarray

    def has(self, code: ErrorCode) -> np.ndarray:
        return (self.errors & int(code)) != 0


class DriveBank:
    """Firmware + per-tick command handling shared by the SEA and wheel banks.

    Subclasses implement ``_advance(q, dq, law, powered) -> (output, torque, current,
    current_sq_mean, saturated_fraction)`` over one tick, where ``law`` is the
    setpoint law, rows tau_ff, q_des, dq_des, kp, kd of a (5, n) array, evaluated at the
    substep rate; every input and output is an (n,) array and ``output`` a
    :class:`DriveCouplingOutput`. The per-tick firmware and law logic runs in compiled
    functions (``firmware.fw_*``, ``kernels``) on the bank's state arrays.
    """

    SUPPORTED_MODES: tuple[Mode, ...] = ()

    def __init__(self, n: int, firmware: FirmwareParams, thermal, tick_s: float,
                 rate_hz: float, q_min_rad=None, q_max_rad=None, t0_s: float = 0.0) -> None:
        m = tick_s * rate_hz
        if tick_s <= 0 or abs(m - round(m)) > 1e-6 or round(m) < 1:
            raise ConfigError(f"tick_s={tick_s} must be a whole number of drive substeps "
                              f"(1/{rate_hz} s)")
        self.n = n
        self.tick_s = tick_s
        self.substeps = int(round(m))
        self.fw = Firmware(n, firmware, thermal, q_min_rad, q_max_rad, t0_s)
        # Last valid command: mode (n,) and rows tau_ff, q_des, dq_des, kp, kd (5, n).
        self._mode = np.full(n, int(Mode.FREEZE), dtype=np.int64)
        self._cmd = np.zeros((5, n))
        self._hold_q = np.zeros(n)
        self._freezing = np.zeros(n, dtype=bool)
        self._supported = np.zeros(len(Mode), dtype=bool)
        self._supported[[int(x) for x in self.SUPPORTED_MODES]] = True
        self.status: DriveStatus | None = None
        self._pending: tuple | None = None  # begin() -> finish()

    def _velocity_gain(self) -> float:
        return 0.0

    def tick(self, t_s: float, q: np.ndarray, dq: np.ndarray, command: DriveCommand | None = None,
             control_words: np.ndarray | None = None,
             bus_error: np.ndarray | None = None) -> DriveCouplingOutput:
        """One exchange tick starting at sim time t_s with the joint state (q, dq), (n,) each.

        Returns what the drives apply over [t_s, t_s + tick_s]; status in ``self.status``.
        Same as :meth:`begin` then :meth:`finish`.
        """
        self.begin(t_s, q, dq, command, control_words, bus_error)
        return self.finish()

    def begin(self, t_s: float, q: np.ndarray, dq: np.ndarray,
              command: DriveCommand | None = None, control_words: np.ndarray | None = None,
              bus_error: np.ndarray | None = None) -> None:
        """The instant t_s of a tick: control words, command watchdog, position limits and
        the setpoint law. Afterwards ``fw`` holds the state at t_s (what a STATE frame
        sampled at the tick reports); :meth:`finish` then integrates over the tick."""
        n = self.n
        if command is None:
            cmd = None
        else:
            c = command
            cmd = (as_list(c.mode, n, None), as_list(c.tau_ff, n), as_list(c.q_des, n),
                   as_list(c.dq_des, n), as_list(c.kp, n), as_list(c.kd, n),
                   as_list(c.valid, n, bool))
        self.begin_lists(t_s, as_list(q, n), as_list(dq, n), cmd,
                         None if control_words is None else as_list(control_words, n, np.int64),
                         None if bus_error is None else as_list(bus_error, n, bool))

    def begin_lists(self, t_s: float, ql, dql, cmd: tuple | None, words=None,
                    bus_error=None) -> None:
        """:meth:`begin` on sequences of n each (lists or arrays; the per-tick path of a
        caller that has lists already): ``cmd`` = (mode ints, tau_ff, q_des, dq_des, kp,
        kd, valid bools) or None; ``words`` control word ints or None; ``bus_error``
        bools or None."""
        n = self.n
        fw = self.fw
        q, dq = np.array(ql, dtype=float), np.array(dql, dtype=float)
        refused = np.zeros(n, dtype=bool)
        if words is not None:
            fw_control(fw.state, fw.errors, fw.saturated_time_s, fw.temperature_c,
                       np.array(words, dtype=np.int64), _NEXT64, fw.reset_temperature_c,
                       refused)
        valid = np.zeros(n, dtype=bool)
        if cmd is not None:
            take_commands(self._mode, self._cmd, np.array(cmd[0], dtype=np.int64),
                          np.array(cmd[1:6], dtype=float), np.array(cmd[6], dtype=bool),
                          self._supported, valid)
        fw_supervise(fw.state, fw.errors, fw.last_command_s, fw.fault_time_s, float(t_s),
                     valid, q, dq, fw.q_min, fw.q_max, float(fw.params.command_timeout_s),
                     fw.no_bus_error if bus_error is None else np.array(bus_error, dtype=bool))
        freeze, damping, limp = (np.zeros(n, dtype=bool) for _ in range(3))
        fw_reaction(fw.state, self._mode, fw.safe_freeze, freeze, damping, limp)
        fp = fw.params
        law = np.empty((5, n))
        setpoint_law(q, self._mode, self._cmd, freeze, damping, self._hold_q, self._freezing,
                     float(fp.freeze_kp_nm_per_rad), float(fp.freeze_kd_nms_per_rad),
                     float(fp.damping_kd_nms_per_rad), float(self._velocity_gain()), law)
        self._pending = (t_s, q, dq, law, ~limp, refused)

    def finish(self) -> DriveCouplingOutput:
        """Integrate the tick :meth:`begin` opened; returns what the drives apply over it."""
        if self._pending is None:
            raise RuntimeError("DriveBank.finish() without begin()")
        (t_s, q, dq, law, powered, refused), self._pending = self._pending, None
        fw = self.fw
        out, torque, current, i2, sat = self._advance(q, dq, law, powered)
        fw.account(t_s + self.tick_s, self.tick_s, i2, sat)
        self.status = DriveStatus(fw.state.copy(), fw.errors.copy(), refused,
                                  np.asarray(torque, float), np.asarray(current, float),
                                  fw.temperature_c.copy())
        return out

    def _advance(self, q, dq, law, powered):  # pragma: no cover - abstract
        raise NotImplementedError


__all__ = ["ControlWord", "DriveBank", "DriveCommand", "DriveCouplingOutput", "DriveState",
           "DriveStatus", "ErrorCode", "Mode"]
