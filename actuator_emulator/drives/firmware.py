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

import numba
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


def as_list(x, n: int, dtype=float) -> list:
    """``x`` broadcast to (n,) as a Python list (dtype None: keep x's dtype)."""
    a = np.asarray(x, dtype)
    if a.shape != (n,):
        a = np.broadcast_to(a, (n,))
    return a.tolist()


def as_array(x, n: int, dtype=float) -> np.ndarray:
    """``x`` broadcast to a fresh contiguous (n,) array of ``dtype``."""
    a = np.asarray(x, dtype)
    return np.array(np.broadcast_to(a, (n,)) if a.shape != (n,) else a, dtype)


# -- the per-tick logic, compiled with numba (see .kernels for why); arrays are (n,) ------
# Signatures are given: they compile (or load from the cache) on import, never inside a
# running loop, where a first-call compilation would stall the lockstep chain for seconds.
# State codes: DISABLED 0, READY 1, OPERATIONAL 2, FAULT 3; control word FAULT_RESET 4;
# modes FREEZE 0, TORQUE 1, JOINT_PD 2, VELOCITY 3, DISABLE 4; error bits as ErrorCode.
_NEXT64 = _NEXT.astype(np.int64)


@numba.njit("void(int8[::1], int64[::1], float64[::1], float64[::1], int64[::1], "
            "int64[:, ::1], float64, boolean[::1])", cache=True, nogil=True)
def fw_control(state, errors, sat_t, temp, words, next_state, reset_temp_c,
               refused):  # pragma: no cover - compiled
    """Apply control words (int64) to ``state`` (int8) in place; ``refused`` (bool) out."""
    for i in range(state.shape[0]):
        w = words[i]
        bad = w < 0 or w > 4
        if bad:
            w = 0
        cur = state[i]
        nxt = next_state[cur, w]
        # FAULT_RESET is refused while the cause persists: winding still hot.
        if cur == 3 and w == 4 and not temp[i] > reset_temp_c:
            nxt = 0
            errors[i] = 0
            sat_t[i] = 0.0
        refused[i] = bad or nxt < 0
        if nxt >= 0:
            state[i] = nxt


@numba.njit("void(int8[::1], int64[::1], float64[::1], boolean[::1], int64, float64)",
            cache=True, nogil=True)
def fw_fault(state, errors, fault_t, mask, code, t_s):  # pragma: no cover - compiled
    """Latch error ``code`` and FAULT where ``mask``; the entry time where newly faulted."""
    for i in range(state.shape[0]):
        if mask[i]:
            if state[i] != 3:
                fault_t[i] = t_s
            errors[i] |= code
            state[i] = 3


@numba.njit("void(int8[::1], int64[::1], float64[::1], float64[::1], float64, boolean[::1], "
            "float64[::1], float64[::1], float64[::1], float64[::1], float64, boolean[::1])",
            cache=True, nogil=True)
def fw_supervise(state, errors, last, fault_t, t_s, valid, q, dq, q_min, q_max, timeout_s,
                 bus_error):  # pragma: no cover - compiled
    """Watchdog, position limits and bus errors at sim time t_s (``bus_error`` bool (n,))."""
    n = state.shape[0]
    timeout = np.zeros(n, np.bool_)
    limit = np.zeros(n, np.bool_)
    for i in range(n):
        if valid[i]:
            last[i] = t_s
        active = state[i] != 0
        # A watchdog only matters while the drive is energised and expects commands.
        timeout[i] = active and state[i] != 3 and t_s - last[i] > timeout_s
        limit[i] = active and ((q[i] > q_max[i] and dq[i] > 0) or (q[i] < q_min[i] and dq[i] < 0))
    fw_fault(state, errors, fault_t, timeout, 8, t_s)  # COMMAND_TIMEOUT
    fw_fault(state, errors, fault_t, limit, 4, t_s)  # POSITION_LIMIT
    fw_fault(state, errors, fault_t, bus_error, 16, t_s)  # BUS_ERROR


@numba.njit("void(int8[::1], int64[::1], float64[::1], float64[::1], float64[::1], float64, "
            "float64, float64[::1], float64[::1], float64, float64, float64, float64, float64)",
            cache=True, nogil=True)
def fw_account(state, errors, fault_t, temp, sat_t, t_s, dt_s, i2, sat, decay, ambient_c,
               limit_c, r_th_r_w, over_current_s):  # pragma: no cover - compiled
    """Thermal model (exact first-order step over dt_s) and sustained saturation."""
    n = state.shape[0]
    hot = np.zeros(n, np.bool_)
    over = np.zeros(n, np.bool_)
    for i in range(n):
        t_inf = ambient_c + r_th_r_w * i2[i]
        temp[i] = t_inf + (temp[i] - t_inf) * decay
        hot[i] = temp[i] > limit_c
        # "Sustained": saturated for most of each tick, reset by one unsaturated tick.
        sat_t[i] = sat_t[i] + dt_s if sat[i] >= 0.5 else 0.0
        over[i] = sat_t[i] > over_current_s
    fw_fault(state, errors, fault_t, hot, 2, t_s)  # OVER_TEMPERATURE
    fw_fault(state, errors, fault_t, over, 1, t_s)  # OVER_CURRENT


@numba.njit("void(int8[::1], int64[::1], boolean, boolean[::1], boolean[::1], boolean[::1])",
            cache=True, nogil=True)
def fw_reaction(state, mode, safe_freeze, freeze, damping, limp):  # pragma: no cover - compiled
    """State x commanded mode -> (freeze, damping, limp) masks, written out."""
    for i in range(state.shape[0]):
        st, m = state[i], mode[i]
        op = st == 2
        fault = st == 3
        freeze[i] = st == 1 or (op and m == 0) or (fault and safe_freeze)
        damping[i] = fault and not safe_freeze
        limp[i] = st == 0 or (op and m == 4)


class Firmware:
    """State machine, watchdog and fault supervision of ``n`` drives.

    Args:
        n: number of drives.
        params: firmware parameters.
        thermal: winding thermal model.
        q_min_rad, q_max_rad: (n,) joint position limits (None: no limit).
        t0_s: sim time at construction (watchdog starts here).

    The state lives in the (n,) arrays below, updated in place by the compiled ``fw_*``
    functions (the drive banks call them directly in their per-tick path).
    """

    def __init__(self, n: int, params: FirmwareParams, thermal: ThermalParams,
                 q_min_rad: np.ndarray | None = None, q_max_rad: np.ndarray | None = None,
                 t0_s: float = 0.0) -> None:
        self.n = n
        self.params = params
        self.thermal = thermal
        self.q_min = np.full(n, -np.inf) if q_min_rad is None else as_array(q_min_rad, n)
        self.q_max = np.full(n, np.inf) if q_max_rad is None else as_array(q_max_rad, n)
        self.state = np.full(n, DriveState.DISABLED, dtype=np.int8)
        self.errors = np.zeros(n, dtype=np.int64)
        self.temperature_c = np.full(n, float(thermal.ambient_c))
        self.saturated_time_s = np.zeros(n)
        self.last_command_s = np.full(n, float(t0_s))
        #: Sim time at which each drive last entered FAULT (nan: never).
        self.fault_time_s = np.full(n, np.nan)
        self._decay_key: tuple | None = None
        self._decay = 1.0
        self.no_bus_error = np.zeros(n, dtype=bool)
        self.reset_temperature_c = float(thermal.reset_temperature_c)
        self.safe_freeze = params.safe_reaction is SafeReaction.FREEZE

    # -- control words ------------------------------------------------------------
    def control(self, words: np.ndarray) -> np.ndarray:
        """Apply control words (n,) int; returns (n,) bool: True where refused."""
        refused = np.zeros(self.n, dtype=bool)
        fw_control(self.state, self.errors, self.saturated_time_s, self.temperature_c,
                   as_array(words, self.n, np.int64), _NEXT64, self.reset_temperature_c,
                   refused)
        return refused

    # -- supervision ----------------------------------------------------------------
    def _fault(self, mask: np.ndarray, code: ErrorCode, t_s: float) -> None:
        fw_fault(self.state, self.errors, self.fault_time_s, as_array(mask, self.n, bool),
                 int(code), float(t_s))

    def supervise(self, t_s: float, command_valid: np.ndarray, q: np.ndarray, dq: np.ndarray,
                  bus_error: np.ndarray | None = None) -> None:
        """Per-tick checks at sim time t_s: watchdog, position limits, bus errors."""
        n = self.n
        fw_supervise(self.state, self.errors, self.last_command_s, self.fault_time_s,
                     float(t_s), as_array(command_valid, n, bool), as_array(q, n),
                     as_array(dq, n), self.q_min, self.q_max,
                     float(self.params.command_timeout_s),
                     self.no_bus_error if bus_error is None else as_array(bus_error, n, bool))

    def thermal_decay(self, dt_s: float) -> float:
        """exp(-dt / tau) of the winding's first-order thermal model (cached per dt)."""
        th = self.thermal
        key = (dt_s, th)
        if self._decay_key != key:
            tau = th.thermal_resistance_k_per_w * th.thermal_capacitance_j_per_k
            self._decay = float(np.exp(-dt_s / tau))
            self._decay_key = key
        return self._decay

    def account(self, t_s: float, dt_s: float, current_sq_mean_a2: np.ndarray,
                saturated_fraction: np.ndarray) -> None:
        """After a tick of length dt_s: thermal model (exact first-order step), over-current."""
        th = self.thermal
        fw_account(self.state, self.errors, self.fault_time_s, self.temperature_c,
                   self.saturated_time_s, float(t_s), float(dt_s),
                   as_array(current_sq_mean_a2, self.n), as_array(saturated_fraction, self.n),
                   self.thermal_decay(dt_s), float(th.ambient_c), float(th.temperature_limit_c),
                   float(th.thermal_resistance_k_per_w * th.winding_resistance_ohm),
                   float(self.params.over_current_time_s))

    # -- what to apply ----------------------------------------------------------------
    def reaction(self, mode: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Resolve state x commanded mode into (freeze, damping, limp) masks (n,) bool;
        where none is set the commanded mode applies."""
        n = self.n
        freeze, damping, limp = (np.zeros(n, dtype=bool) for _ in range(3))
        fw_reaction(self.state, as_array(mode, n, np.int64), self.safe_freeze, freeze,
                    damping, limp)
        return freeze, damping, limp
