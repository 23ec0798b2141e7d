"""Drive firmware: CiA 402-like state machine, command watchdog, faults, thermal model.

Vectorized over the ``n`` drives of a bank: every array here is (n,). Time is sim time
passed in by the caller (no wall clock). The firmware never raises on a bad control
word: it refuses it and reports it in the returned mask.

States and control words::

    DISABLED --ENABLE--> READY --OPERATE--> OPERATIONAL
    READY/OPERATIONAL --SHUTDOWN--> DISABLED      OPERATIONAL --ENABLE--> READY
    any --(error)--> FAULT --FAULT_RESET--> DISABLED  (refused while a cause persists)

A word that names the current state's own transition target (e.g. OPERATE while
OPERATIONAL) is an accepted no-op. What the drive applies: DISABLED -> zero current
(limp joint); READY -> FREEZE at the position on entry; OPERATIONAL -> the commanded
mode; FAULT -> the configured safe reaction (FREEZE or DAMPING).

Position limits (design choice): a drive outside the caller's [q_min, q_max] and moving
further out latches POSITION_LIMIT (-> FAULT, safe reaction). A joint at rest or moving
back in does not re-trigger, so after FAULT_RESET it can be commanded back inside.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag

import numpy as np

from actuator_emulator.drives.params import FirmwareParams, SafeReaction, ThermalParams


class DriveState(IntEnum):
    DISABLED = 0
    READY = 1
    OPERATIONAL = 2
    FAULT = 3


class ControlWord(IntEnum):
    NONE = 0
    SHUTDOWN = 1
    ENABLE = 2
    OPERATE = 3
    FAULT_RESET = 4


class Mode(IntEnum):
    """Joint-level command modes (what OPERATIONAL applies)."""

    FREEZE = 0
    TORQUE = 1
    JOINT_PD = 2
    VELOCITY = 3   # wheel drives only
    DISABLE = 4


class ErrorCode(IntFlag):
    NONE = 0
    OVER_CURRENT = 1
    OVER_TEMPERATURE = 2
    POSITION_LIMIT = 4
    COMMAND_TIMEOUT = 8
    BUS_ERROR = 16


_S = DriveState
_W = ControlWord
# (state, word) -> next state; everything else (except NONE) is refused.
_TRANSITIONS: dict[tuple[int, int], int] = {
    (_S.DISABLED, _W.ENABLE): _S.READY,
    (_S.DISABLED, _W.SHUTDOWN): _S.DISABLED,
    (_S.READY, _W.OPERATE): _S.OPERATIONAL,
    (_S.READY, _W.SHUTDOWN): _S.DISABLED,
    (_S.READY, _W.ENABLE): _S.READY,
    (_S.OPERATIONAL, _W.SHUTDOWN): _S.DISABLED,
    (_S.OPERATIONAL, _W.ENABLE): _S.READY,
    (_S.OPERATIONAL, _W.OPERATE): _S.OPERATIONAL,
}
_NEXT = np.full((4, 5), -1, dtype=np.int8)
for (_s, _w), _t in _TRANSITIONS.items():
    _NEXT[_s, _w] = _t
_NEXT[:, _W.NONE] = np.arange(4)


class Firmware:
    """State machine, watchdog and fault supervision of ``n`` drives.

    Args:
        n: number of drives.
        params: firmware parameters.
        thermal: winding thermal model.
        q_min_rad, q_max_rad: (n,) joint position limits (None: no limit).
        t0_s: sim time at construction (watchdog starts here).
    """

    def __init__(self, n: int, params: FirmwareParams, thermal: ThermalParams,
                 q_min_rad: np.ndarray | None = None, q_max_rad: np.ndarray | None = None,
                 t0_s: float = 0.0) -> None:
        self.n = n
        self.params = params
        self.thermal = thermal
        self.q_min = np.full(n, -np.inf) if q_min_rad is None else np.asarray(q_min_rad, float)
        self.q_max = np.full(n, np.inf) if q_max_rad is None else np.asarray(q_max_rad, float)
        self.state = np.full(n, DriveState.DISABLED, dtype=np.int8)
        self.errors = np.zeros(n, dtype=np.int64)
        self.temperature_c = np.full(n, thermal.ambient_c)
        self.saturated_time_s = np.zeros(n)
        self.last_command_s = np.full(n, t0_s)
        #: Sim time at which each drive last entered FAULT (nan: never).
        self.fault_time_s = np.full(n, np.nan)

    # -- control words ------------------------------------------------------------
    def control(self, words: np.ndarray) -> np.ndarray:
        """Apply control words (n,) int; returns (n,) bool: True where refused."""
        w = np.asarray(words, dtype=np.int64)
        bad_word = (w < 0) | (w > 4)
        w = np.where(bad_word, 0, w)
        nxt = _NEXT[self.state, w].astype(np.int64)
        reset = (self.state == DriveState.FAULT) & (w == ControlWord.FAULT_RESET)
        if reset.any():
            # Refused while the cause persists: winding still hot.
            hot = self.temperature_c > self.thermal.reset_temperature_c
            ok = reset & ~hot
            nxt = np.where(ok, DriveState.DISABLED, nxt)
            self.errors = np.where(ok, 0, self.errors)
            self.saturated_time_s = np.where(ok, 0.0, self.saturated_time_s)
        refused = bad_word | (nxt < 0)
        self.state = np.where(nxt < 0, self.state, nxt).astype(np.int8)
        return refused

    # -- supervision ----------------------------------------------------------------
    def _fault(self, mask: np.ndarray, code: ErrorCode, t_s: float) -> None:
        if mask.any():
            newly = mask & (self.state != DriveState.FAULT)
            self.fault_time_s = np.where(newly, t_s, self.fault_time_s)
            self.errors = np.where(mask, self.errors | int(code), self.errors)
            self.state = np.where(mask, DriveState.FAULT, self.state).astype(np.int8)

    def supervise(self, t_s: float, command_valid: np.ndarray, q: np.ndarray, dq: np.ndarray,
                  bus_error: np.ndarray | None = None) -> None:
        """Per-tick checks at sim time t_s: watchdog, position limits, bus errors."""
        self.last_command_s = np.where(command_valid, t_s, self.last_command_s)
        active = self.state != DriveState.DISABLED
        # A watchdog only matters while the drive is energised and expects commands.
        timeout = (active & (self.state != DriveState.FAULT)
                   & (t_s - self.last_command_s > self.params.command_timeout_s))
        self._fault(timeout, ErrorCode.COMMAND_TIMEOUT, t_s)
        out_hi = (q > self.q_max) & (dq > 0)
        out_lo = (q < self.q_min) & (dq < 0)
        self._fault(active & (out_hi | out_lo), ErrorCode.POSITION_LIMIT, t_s)
        if bus_error is not None:
            self._fault(np.asarray(bus_error, bool), ErrorCode.BUS_ERROR, t_s)

    def account(self, t_s: float, dt_s: float, current_sq_mean_a2: np.ndarray,
                saturated_fraction: np.ndarray) -> None:
        """After a tick of length dt_s: thermal model (exact first-order step), over-current."""
        th = self.thermal
        tau = th.thermal_resistance_k_per_w * th.thermal_capacitance_j_per_k
        t_inf = th.ambient_c + th.thermal_resistance_k_per_w * th.winding_resistance_ohm \
            * current_sq_mean_a2
        self.temperature_c = t_inf + (self.temperature_c - t_inf) * np.exp(-dt_s / tau)
        self._fault(self.temperature_c > th.temperature_limit_c, ErrorCode.OVER_TEMPERATURE, t_s)
        # "Sustained": saturated for most of each tick, reset by one unsaturated tick.
        sustained = saturated_fraction >= 0.5
        self.saturated_time_s = np.where(sustained, self.saturated_time_s + dt_s, 0.0)
        self._fault(self.saturated_time_s > self.params.over_current_time_s,
                    ErrorCode.OVER_CURRENT, t_s)

    # -- what to apply ----------------------------------------------------------------
    def reaction(self, mode: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Resolve state x commanded mode into (freeze, damping, limp) masks (n,) bool;
        where none is set the commanded mode applies."""
        st = self.state
        op = st == DriveState.OPERATIONAL
        fault = st == DriveState.FAULT
        fr = self.params.safe_reaction is SafeReaction.FREEZE
        freeze = (st == DriveState.READY) | (op & (mode == Mode.FREEZE)) | (fault & fr)
        damping = fault & (not fr)
        limp = (st == DriveState.DISABLED) | (op & (mode == Mode.DISABLE))
        return freeze, damping, limp
